//! RVL, the lossless run-length / variable-length depth codec of A. D. Wilson, "Fast Lossless
//! Depth Image Compression" (ACM ISS 2017), as compressed_depth_image_transport implements it
//! (`rvl_codec.cpp`, format string `"<encoding>; compressedDepth rvl"`). The pixels (16-bit,
//! row-major) are coded as alternating runs: a count of zeros, a count of non-zeros, then each
//! non-zero value as the zigzag-coded difference to the previous non-zero value
//! (`(d << 1) ^ (d >> 31)`). Every number is a variable-length code of 4-bit nibbles, least
//! significant 3 bits first, the nibble's top bit set when more follow; nibbles fill 32-bit words
//! from the most significant end, and the words are stored in the host's (little-endian) byte
//! order. A last, partial word is padded with zero nibbles. Decoding checks every read and every
//! run against the buffer and the pixel count, so a corrupt stream is an error, never a panic.

/// Reads the nibbles of an RVL stream.
struct NibbleReader<'a> {
    bytes: &'a [u8],
    next: usize,
    word: u32,
    left: u32,
}

impl NibbleReader<'_> {
    fn nibble(&mut self) -> Result<u32, String> {
        if self.left == 0 {
            let b = self.bytes.get(self.next..self.next + 4).ok_or_else(|| {
                format!(
                    "RVL stream of {} bytes ends inside a code (truncated or corrupt)",
                    self.bytes.len()
                )
            })?;
            self.word = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            self.next += 4;
            self.left = 8;
        }
        let n = self.word >> 28;
        self.word <<= 4;
        self.left -= 1;
        Ok(n)
    }

    /// One variable-length number (at most 11 nibbles: 33 bits).
    fn number(&mut self) -> Result<u32, String> {
        let mut value: u64 = 0;
        for k in 0..11 {
            let n = self.nibble()?;
            value |= ((n & 0x7) as u64) << (3 * k);
            if n & 0x8 == 0 {
                return u32::try_from(value)
                    .map_err(|_| "RVL code larger than 32 bits (corrupt stream)".to_string());
            }
        }
        Err("RVL code longer than 11 nibbles (corrupt stream)".into())
    }
}

/// Decode an RVL stream into `out` (its length is the pixel count).
pub fn decode(bytes: &[u8], out: &mut [u16]) -> Result<(), String> {
    let mut r = NibbleReader {
        bytes,
        next: 0,
        word: 0,
        left: 0,
    };
    let n = out.len();
    let mut i = 0usize;
    let mut previous: u16 = 0;
    let run = |count: u32, i: usize, what: &str| -> Result<usize, String> {
        let end = i as u64 + count as u64;
        if end > n as u64 {
            return Err(format!(
                "RVL run of {count} {what} at pixel {i} passes the image's {n} pixels (corrupt stream)"
            ));
        }
        Ok(end as usize)
    };
    while i < n {
        let zeros = r.number()?;
        let end = run(zeros, i, "zeros")?;
        out[i..end].fill(0);
        i = end;
        let nonzeros = r.number()?;
        let end = run(nonzeros, i, "values")?;
        for v in &mut out[i..end] {
            let positive = r.number()?;
            let delta = ((positive >> 1) as i32) ^ -((positive & 1) as i32);
            previous = (previous as i32).wrapping_add(delta) as u16;
            *v = previous;
        }
        i = end;
    }
    Ok(())
}

/// Writes nibbles into 32-bit little-endian words.
struct NibbleWriter {
    out: Vec<u8>,
    word: u32,
    written: u32,
}

impl NibbleWriter {
    fn number(&mut self, mut value: u32) {
        loop {
            let mut nibble = value & 0x7;
            value >>= 3;
            if value != 0 {
                nibble |= 0x8;
            }
            self.word = (self.word << 4) | nibble;
            self.written += 1;
            if self.written == 8 {
                self.out.extend_from_slice(&self.word.to_le_bytes());
                self.word = 0;
                self.written = 0;
            }
            if value == 0 {
                break;
            }
        }
    }
}

/// Encode 16-bit pixels as an RVL stream (what `CompressRVL` writes).
pub fn encode(values: &[u16]) -> Vec<u8> {
    let mut w = NibbleWriter {
        out: Vec::with_capacity(values.len() + 8),
        word: 0,
        written: 0,
    };
    let mut i = 0usize;
    let mut previous: u16 = 0;
    while i < values.len() {
        let zeros = values[i..].iter().take_while(|&&v| v == 0).count();
        w.number(zeros as u32);
        i += zeros;
        let nonzeros = values[i..].iter().take_while(|&&v| v != 0).count();
        w.number(nonzeros as u32);
        for &v in &values[i..i + nonzeros] {
            let delta = v as i32 - previous as i32;
            w.number(((delta << 1) ^ (delta >> 31)) as u32);
            previous = v;
        }
        i += nonzeros;
    }
    if w.written > 0 {
        let last = w.word << (4 * (8 - w.written));
        w.out.extend_from_slice(&last.to_le_bytes());
    }
    w.out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn hand_coded_stream() {
        // Pixels [0, 0, 5, 3]: zeros 2 → nibble 0x2; nonzeros 2 → 0x2; delta +5 → zigzag 10 =
        // 0b001_010 → nibbles 0xA (010 + more), 0x1; delta −2 → zigzag 3 → 0x3. Five nibbles
        // 2 2 A 1 3, padded with three zero nibbles: the word 0x22A13000, little endian.
        let bytes = encode(&[0, 0, 5, 3]);
        assert_eq!(bytes, 0x22A1_3000u32.to_le_bytes().to_vec());
        let mut out = [9u16; 4];
        decode(&bytes, &mut out).unwrap();
        assert_eq!(out, [0, 0, 5, 3]);
    }

    #[test]
    fn corrupt_streams_are_errors() {
        let bytes = encode(&[0, 0, 5, 3]);
        // More pixels than the stream holds: it ends inside a code.
        let mut out = [0u16; 40];
        assert!(decode(&bytes, &mut out)
            .unwrap_err()
            .contains("ends inside"));
        // A zero run longer than the image.
        let mut out = [0u16; 1];
        assert!(decode(&bytes, &mut out)
            .unwrap_err()
            .contains("passes the image"));
        // Nothing at all.
        assert!(decode(&[], &mut [0u16; 3]).is_err());
        // Only continuation nibbles.
        assert!(decode(&[0xff; 16], &mut [0u16; 3])
            .unwrap_err()
            .contains("longer than 11"));
    }

    proptest! {
        #[test]
        fn round_trip(values in proptest::collection::vec(
            prop_oneof![Just(0u16), any::<u16>(), 400u16..420], 0..300)) {
            let bytes = encode(&values);
            prop_assert_eq!(bytes.len() % 4, 0);
            let mut out = vec![1u16; values.len()];
            decode(&bytes, &mut out).unwrap();
            prop_assert_eq!(out, values);
        }
    }
}
