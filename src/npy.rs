//! NumPy `.npy` (format 1.0) arrays: little-endian float32 writing for feature, posterior and
//! parameter images (H×W×C, C order), and reading of float32/float64 arrays of any shape (height
//! maps for roughness). The format is a magic string, a version, a Python-dict header padded to a
//! multiple of 64 bytes, then the raw data.

use std::path::Path;

use crate::error::{Error, Result};

/// An n-dimensional float array read from or written to `.npy`, in C (row-major) order, of
/// `f32` (images) or `f64` ([`read_f64`]: height maps, which keep a float64 file's precision).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray<T = f32> {
    /// Shape, outermost first (e.g. `[H, W, C]`).
    pub shape: Vec<usize>,
    /// Values in C order; `data.len()` is the product of `shape`.
    pub data: Vec<T>,
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// Encode a float32 array of `shape` as `.npy` bytes.
pub fn encode_f32(shape: &[usize], data: &[f32]) -> Vec<u8> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "npy shape/data mismatch"
    );
    let shape_txt = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // magic(6) + version(2) + header_len(2) + header + '\n' must be a multiple of 64
    let total = 10 + header.len() + 1;
    let pad = (64 - total % 64) % 64;
    header.extend(std::iter::repeat_n(' ', pad));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Write a float32 array to `path` atomically.
pub fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    if shape.iter().product::<usize>() != data.len() {
        return Err(Error::InvalidInput(format!(
            "{}: array of {} values does not have shape {shape:?}",
            path.display(),
            data.len()
        )));
    }
    crate::atomic::write_bytes(path, &encode_f32(shape, data))
}

/// Read a little- or big-endian float32 or float64 `.npy` file (C order) as f32.
pub fn read(path: &Path) -> Result<NpyArray> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode(&bytes).map_err(|m| Error::invalid_file(path, m))
}

/// Read a little- or big-endian float32 or float64 `.npy` file (C order) as f64: a float64
/// file's values exactly, a float32 file's widened.
pub fn read_f64(path: &Path) -> Result<NpyArray<f64>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_f64(&bytes).map_err(|m| Error::invalid_file(path, m))
}

/// Decode `.npy` bytes as f32 (float64 values rounded); the error is a message without the file
/// name.
pub fn decode(bytes: &[u8]) -> std::result::Result<NpyArray, String> {
    let a = decode_f64(bytes)?;
    Ok(NpyArray {
        shape: a.shape,
        data: a.data.into_iter().map(|v| v as f32).collect(),
    })
}

/// Decode `.npy` bytes as f64; the error is a message without the file name.
pub fn decode_f64(bytes: &[u8]) -> std::result::Result<NpyArray<f64>, String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a NumPy .npy file (bad magic)".into());
    }
    let (hlen, hstart) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated .npy header".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes
        .get(hstart..hstart + hlen)
        .ok_or("truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "non-UTF-8 .npy header")?;
    let descr = dict_value(header, "descr").ok_or("no 'descr' in .npy header")?;
    let descr = descr
        .split(',')
        .next()
        .unwrap_or("")
        .trim()
        .trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(header, "fortran_order").ok_or("no 'fortran_order' in .npy header")?;
    if fortran.starts_with("True") {
        return Err(
            "Fortran-order arrays are not supported; save with np.ascontiguousarray".into(),
        );
    }
    let shape_txt = dict_value(header, "shape").ok_or("no 'shape' in .npy header")?;
    let inner = shape_txt
        .trim()
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or("bad 'shape' in .npy header")?;
    let mut shape = Vec::new();
    for part in inner.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        shape.push(
            part.parse::<usize>()
                .map_err(|_| format!("bad dimension '{part}' in .npy shape"))?,
        );
    }
    let n: usize = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or("absurd .npy shape")?;
    let (size, little, is64) = match descr {
        "<f4" | "=f4" => (4, true, false),
        ">f4" => (4, false, false),
        "<f8" | "=f8" => (8, true, true),
        ">f8" => (8, false, true),
        d => {
            return Err(format!(
                "unsupported dtype '{d}': only float32 and float64 are read"
            ))
        }
    };
    let body = &bytes[hstart + hlen..];
    if body.len() != n.checked_mul(size).ok_or("absurd .npy shape")? {
        return Err(format!(
            "data is {} bytes but shape {shape:?} of {descr} needs {}",
            body.len(),
            n * size
        ));
    }
    let data = body
        .chunks_exact(size)
        .map(|c| match (is64, little) {
            (false, true) => f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64,
            (false, false) => f32::from_be_bytes([c[0], c[1], c[2], c[3]]) as f64,
            (true, true) => f64::from_le_bytes(c.try_into().unwrap()),
            (true, false) => f64::from_be_bytes(c.try_into().unwrap()),
        })
        .collect();
    Ok(NpyArray { shape, data })
}

/// The text after `'key':` in a Python dict literal, up to the next key.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pat1 = format!("'{key}':");
    let pat2 = format!("\"{key}\":");
    let i = header
        .find(&pat1)
        .map(|i| i + pat1.len())
        .or_else(|| header.find(&pat2).map(|i| i + pat2.len()))?;
    Some(header[i..].trim_start())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_3d() {
        let data: Vec<f32> = (0..24).map(|i| i as f32 * 0.5).collect();
        let bytes = encode_f32(&[2, 3, 4], &data);
        assert_eq!((bytes.len() - data.len() * 4) % 64, 0);
        let a = decode(&bytes).unwrap();
        assert_eq!(a.shape, vec![2, 3, 4]);
        assert_eq!(a.data, data);
    }

    #[test]
    fn nan_survives() {
        let a = decode(&encode_f32(&[2], &[f32::NAN, 1.0])).unwrap();
        assert!(a.data[0].is_nan());
        assert_eq!(a.data[1], 1.0);
    }

    #[test]
    fn truncated_is_error() {
        let bytes = encode_f32(&[4], &[1.0, 2.0, 3.0, 4.0]);
        assert!(decode(&bytes[..bytes.len() - 1]).is_err());
        assert!(decode(b"hello").is_err());
    }

    /// A version-1 `.npy` of `descr` and `shape` around `body`.
    fn npy(descr: &str, shape: &str, body: &[u8]) -> Vec<u8> {
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = MAGIC.to_vec();
        out.extend([1, 0]);
        out.extend((header.len() as u16).to_le_bytes());
        out.extend(header.as_bytes());
        out.extend(body);
        out
    }

    #[test]
    fn float64_values_are_read_exactly_in_both_byte_orders() {
        // 1 + 1e-12 and 1234.000000001 µm are not f32 values: f32 would round both
        let values = [1.0 + 1e-12, -0.1, 1234.000000001, f64::NAN];
        let le: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let be: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
        for bytes in [npy("<f8", "(2, 2)", &le), npy(">f8", "(2, 2)", &be)] {
            let a = decode_f64(&bytes).unwrap();
            assert_eq!(a.shape, vec![2, 2]);
            for (g, w) in a.data.iter().zip(values) {
                assert!(g.to_bits() == w.to_bits(), "{g} vs {w}");
            }
            // the f32 reader rounds them
            let b = decode(&bytes).unwrap();
            assert_eq!(b.data[0], 1.0f32);
        }
        // a float32 file widens exactly
        let f: Vec<u8> = [0.1f32, 2.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        let a = decode_f64(&npy("<f4", "(2,)", &f)).unwrap();
        assert_eq!(a.data, vec![0.1f32 as f64, 2.5]);
    }
}
