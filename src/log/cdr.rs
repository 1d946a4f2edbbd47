//! CDR (OMG XCDR1, as ROS 2's rmw implementations write it) with its 4-byte encapsulation header:
//! bytes 0–1 are the representation identifier (big-endian u16: `0x0000` CDR big endian,
//! `0x0001` CDR little endian), bytes 2–3 the options (ignored). Alignment is counted from the
//! byte after the header. Parameter lists (`PL_CDR`, 0x0002/0x0003) and every XCDR2 identifier
//! (0x0006–0x000b) are refused by name. Decoding borrows from the input (`&[u8]` image data is not
//! copied).

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

/// Byte order of a CDR payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    /// `CDR_BE` (0x0000).
    Big,
    /// `CDR_LE` (0x0001).
    Little,
}

/// Read the encapsulation header; the error says what the bytes are.
pub fn encapsulation(bytes: &[u8]) -> Result<Endian, String> {
    if bytes.len() < 4 {
        return Err(format!(
            "CDR payload of {} bytes is shorter than its 4-byte encapsulation header",
            bytes.len()
        ));
    }
    match u16::from_be_bytes([bytes[0], bytes[1]]) {
        0x0000 => Ok(Endian::Big),
        0x0001 => Ok(Endian::Little),
        0x0002 | 0x0003 => Err(
            "CDR encapsulation PL_CDR (parameter list) is not supported; \
                                 only plain CDR (XCDR1) is"
                .into(),
        ),
        id @ 0x0006..=0x000b => Err(format!(
            "CDR encapsulation 0x{id:04x} is XCDR2, which is not supported; \
             record with an rmw that writes plain CDR (XCDR1, id 0x0000/0x0001)"
        )),
        id => Err(format!("unknown CDR encapsulation identifier 0x{id:04x}")),
    }
}

/// Decode a CDR message (header included). Decoded values may borrow from `bytes`.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, String> {
    let endian = encapsulation(bytes)?;
    let body = &bytes[4..];
    let r = match endian {
        Endian::Little => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        Endian::Big => cdr_encoding::from_bytes::<T, BigEndian>(body),
    };
    r.map(|(v, _)| v)
        .map_err(|e| format!("CDR decoding failed: {e}"))
}

/// Encode a message as little-endian CDR with its encapsulation header.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(value)
        .map_err(|e| format!("CDR encoding failed: {e}"))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Encode as big-endian CDR (for tests of the big-endian path).
pub fn encode_big_endian<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<T, BigEndian>(value)
        .map_err(|e| format!("CDR encoding failed: {e}"))?;
    let mut out = vec![0x00, 0x00, 0x00, 0x00];
    out.extend_from_slice(&body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct T<'a> {
        a: u8,
        b: f64,
        s: String,
        #[serde(borrow, with = "serde_bytes")]
        data: &'a [u8],
    }

    #[test]
    fn hand_encoded_little_endian() {
        // u8 at 0, pad to 8, f64, u32 length 3 + "hi\0", pad to 4, u32 length 2 + bytes.
        let mut b = vec![0x00, 0x01, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        b.extend_from_slice(&1.5f64.to_le_bytes());
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(b"hi\0");
        b.push(0);
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(&[9, 8]);
        let t: T = decode(&b).unwrap();
        assert_eq!(
            t,
            T {
                a: 7,
                b: 1.5,
                s: "hi".into(),
                data: &[9, 8]
            }
        );
        assert_eq!(encode(&t).unwrap(), b);
    }

    #[test]
    fn big_endian_round_trip() {
        let t = T {
            a: 1,
            b: -2.25,
            s: "frame".into(),
            data: &[1, 2, 3],
        };
        let b = encode_big_endian(&t).unwrap();
        assert_eq!(&b[..2], &[0, 0]);
        assert_eq!(decode::<T>(&b).unwrap(), t);
    }

    #[test]
    fn xcdr2_and_short_input_refused() {
        let e = decode::<T>(&[0x00, 0x07, 0, 0, 1]).unwrap_err();
        assert!(e.contains("XCDR2"), "{e}");
        assert!(decode::<T>(&[0x00]).unwrap_err().contains("shorter"));
        assert!(decode::<T>(&[0x00, 0x03, 0, 0])
            .unwrap_err()
            .contains("PL_CDR"));
        // A sequence claiming 4 GB of data in a 20-byte message fails without allocating it.
        let mut b = vec![0x00, 0x01, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        b.extend_from_slice(&1.5f64.to_le_bytes());
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode::<T>(&b).is_err());
    }
}
