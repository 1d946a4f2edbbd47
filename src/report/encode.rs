//! Compact encoding of the point columns for the page: little-endian typed-array bytes
//! (Float32, Uint16, Uint8, Uint32 — what JavaScript's typed arrays read) as base64 text (RFC 4648,
//! standard alphabet, with padding), so a million numbers cost 4 MB of bytes and 5.3 MB of text
//! instead of ~12 MB of JSON.

const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Base64 of `bytes` (standard alphabet, padded).
pub fn base64(bytes: &[u8]) -> String {
    let mut out = Vec::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(ALPHABET[(n >> 18) as usize & 63]);
        out.push(ALPHABET[(n >> 12) as usize & 63]);
        out.push(if chunk.len() > 1 {
            ALPHABET[(n >> 6) as usize & 63]
        } else {
            b'='
        });
        out.push(if chunk.len() > 2 {
            ALPHABET[n as usize & 63]
        } else {
            b'='
        });
    }
    // Only ASCII from the alphabet was pushed.
    String::from_utf8(out).unwrap_or_default()
}

/// Little-endian bytes of f32 values.
pub fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// Little-endian bytes of u32 values.
pub fn u32_bytes(values: impl IntoIterator<Item = u32>) -> Vec<u8> {
    values.into_iter().flat_map(u32::to_le_bytes).collect()
}

/// Values in [0, 1] quantised to u16 (`round(v × 65535)`, clamped; NaN → 0) as little-endian bytes.
pub fn unit_u16_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values
        .into_iter()
        .flat_map(|v| {
            let q = if v.is_nan() {
                0.0
            } else {
                (v.clamp(0.0, 1.0) * 65535.0).round()
            };
            (q as u16).to_le_bytes()
        })
        .collect()
}

/// Unit vector components in [-1, 1] quantised to i8 (`round(v × 127)`, NaN → 0).
pub fn unit_i8_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values
        .into_iter()
        .map(|v| {
            let q = if v.is_nan() {
                0.0
            } else {
                (v.clamp(-1.0, 1.0) * 127.0).round()
            };
            (q as i8) as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc4648_vectors() {
        // RFC 4648 §10 test vectors.
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn typed_array_bytes() {
        assert_eq!(f32_bytes([1.0]), vec![0, 0, 0x80, 0x3f]);
        assert_eq!(u32_bytes([258]), vec![2, 1, 0, 0]);
        assert_eq!(
            unit_u16_bytes([0.0, 1.0, 0.5, 2.0, f32::NAN]),
            vec![0, 0, 255, 255, 0, 128, 255, 255, 0, 0]
        );
        assert_eq!(unit_i8_bytes([1.0, -1.0, 0.0]), vec![127, 129, 0]);
    }
}
