//! PLY point clouds of the map (binary little-endian by default, ASCII on request), readable by
//! Open3D, CloudCompare and plyfile. One vertex per surfel with the properties
//! `x y z` (float, metres), `nx ny nz`, `red green blue` (class colour), `label` (uchar),
//! `confidence` (float, max posterior), `prob_<class>` per class, `entropy` (nats),
//! `observations` (uint, frames), `pixels` (uint), `area` (m²), `kd_r kd_g kd_b` (mean K_d, NaN if
//! none) and `incidence` (best incidence, degrees). The class names are also in a
//! `comment classes ...` header line. With the per-surfel BRDF fit ([`write_with_brdf`], see
//! [`crate::brdf::surfel`]) these are followed by `brdf_rs brdf_rd brdf_nx brdf_ny` (the
//! Ashikhmin–Shirley parameters), `brdf_residual` (RMS of the cosine-weighted error, sample
//! units), `brdf_repeatability` (fraction of starts that reached the best solution) — all float,
//! NaN where the surfel was not fitted (the exponents also where no lobe is resolved; R_s is then
//! 0) — and `brdf_samples` (uint, usable samples), with
//! `comment brdf ...` lines giving the light intensity and tangent axes used. [`read`] reads such
//! files back (for tests and tools).

use std::path::Path;

use super::brdf::MapBrdf;
use super::table::SurfelRow;
use crate::brdf::surfel::SurfelBrdf;
use crate::error::{Error, Result};

/// PLY encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    /// `binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `ascii 1.0`.
    Ascii,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Ty {
    Float,
    UChar,
    UInt,
}

/// A property name made of `[A-Za-z0-9_]` (anything else becomes `_`).
pub fn property_name(class: &str) -> String {
    class
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A comment line's text in ASCII, as a PLY header must be (plyfile refuses anything else):
/// line breaks become spaces, `·` `*`, `²` `^2`, `³` `^3`, `µ` `u`, `°` ` deg`, any other
/// non-ASCII character `?`.
pub fn ascii_comment(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '\n' | '\r' => out.push(' '),
            '·' => out.push('*'),
            '²' => out.push_str("^2"),
            '³' => out.push_str("^3"),
            'µ' | 'μ' => out.push('u'),
            '°' => out.push_str(" deg"),
            c if c.is_ascii() => out.push(c),
            _ => out.push('?'),
        }
    }
    out
}

fn schema(classes: &[String], brdf: bool) -> Vec<(String, Ty)> {
    let mut p: Vec<(String, Ty)> = ["x", "y", "z", "nx", "ny", "nz"]
        .iter()
        .map(|n| (n.to_string(), Ty::Float))
        .collect();
    for n in ["red", "green", "blue", "label"] {
        p.push((n.into(), Ty::UChar));
    }
    p.push(("confidence".into(), Ty::Float));
    for c in classes {
        p.push((format!("prob_{}", property_name(c)), Ty::Float));
    }
    p.push(("entropy".into(), Ty::Float));
    p.push(("observations".into(), Ty::UInt));
    p.push(("pixels".into(), Ty::UInt));
    for n in ["area", "kd_r", "kd_g", "kd_b", "incidence"] {
        p.push((n.into(), Ty::Float));
    }
    if brdf {
        for n in BRDF_FLOATS {
            p.push((n.into(), Ty::Float));
        }
        p.push(("brdf_samples".into(), Ty::UInt));
    }
    p
}

/// The float properties of the BRDF fit, in file order (then `brdf_samples`, uint).
pub const BRDF_FLOATS: [&str; 6] = [
    "brdf_rs",
    "brdf_rd",
    "brdf_nx",
    "brdf_ny",
    "brdf_residual",
    "brdf_repeatability",
];

enum Value {
    F(f32),
    B(u8),
    U(u32),
}

fn values(r: &SurfelRow, brdf: Option<&SurfelBrdf>, colours: &[[u8; 3]], out: &mut Vec<Value>) {
    out.clear();
    for v in r.position.iter().chain(&r.normal) {
        out.push(Value::F(*v as f32));
    }
    for c in colours.get(r.label as usize).copied().unwrap_or([0, 0, 0]) {
        out.push(Value::B(c));
    }
    out.push(Value::B(r.label));
    out.push(Value::F(r.confidence as f32));
    for p in &r.probabilities {
        out.push(Value::F(*p as f32));
    }
    out.push(Value::F(r.entropy as f32));
    out.push(Value::U(r.observations));
    out.push(Value::U(r.pixels.min(u32::MAX as u64) as u32));
    for v in [r.area_m2, r.kd[0], r.kd[1], r.kd[2], r.best_incidence_deg] {
        out.push(Value::F(v as f32));
    }
    if let Some(b) = brdf {
        let v = b.fit.map_or([f64::NAN; 6], |f| {
            [
                f.params.rs,
                f.params.rd,
                f.params.nx,
                f.params.ny,
                f.rms_error,
                f.repeatability,
            ]
        });
        for x in v {
            out.push(Value::F(x as f32));
        }
        out.push(Value::U(b.usable_samples.min(u32::MAX as usize) as u32));
    }
}

/// Write the table as a PLY file, atomically.
pub fn write(path: &Path, rows: &[SurfelRow], classes: &[String], format: PlyFormat) -> Result<()> {
    write_with_brdf(path, rows, classes, format, None)
}

/// Write the table as a PLY file, atomically, with the BRDF fit's properties when `brdf` is given
/// (its fits aligned with `rows`).
pub fn write_with_brdf(
    path: &Path,
    rows: &[SurfelRow],
    classes: &[String],
    format: PlyFormat,
    brdf: Option<&MapBrdf>,
) -> Result<()> {
    if let Some(b) = brdf {
        if b.fits.len() != rows.len() {
            return Err(Error::InvalidInput(format!(
                "PLY export: {} BRDF fits for {} surfels",
                b.fits.len(),
                rows.len()
            )));
        }
    }
    let props = schema(classes, brdf.is_some());
    let colours = crate::classify::palette::class_colours(classes);
    crate::atomic::write_with(path, |w| {
        let fmt = match format {
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
            PlyFormat::Ascii => "ascii",
        };
        writeln!(w, "ply\nformat {fmt} 1.0")?;
        writeln!(
            w,
            "comment surfmap {} surface-type map",
            env!("CARGO_PKG_VERSION")
        )?;
        writeln!(w, "comment classes {}", ascii_comment(&classes.join(" ")))?;
        if let Some(b) = brdf {
            for c in b.ply_comments() {
                writeln!(w, "comment {}", ascii_comment(&c))?;
            }
        }
        writeln!(w, "element vertex {}", rows.len())?;
        for (n, t) in &props {
            let t = match t {
                Ty::Float => "float",
                Ty::UChar => "uchar",
                Ty::UInt => "uint",
            };
            writeln!(w, "property {t} {n}")?;
        }
        writeln!(w, "end_header")?;
        let mut vals = Vec::with_capacity(props.len());
        let mut line = String::new();
        for (i, r) in rows.iter().enumerate() {
            values(r, brdf.map(|b| &b.fits[i]), &colours, &mut vals);
            match format {
                PlyFormat::BinaryLittleEndian => {
                    for v in &vals {
                        match v {
                            Value::F(x) => w.write_all(&x.to_le_bytes())?,
                            Value::B(x) => w.write_all(&[*x])?,
                            Value::U(x) => w.write_all(&x.to_le_bytes())?,
                        }
                    }
                }
                PlyFormat::Ascii => {
                    use std::fmt::Write as _;
                    line.clear();
                    for (j, v) in vals.iter().enumerate() {
                        if j > 0 {
                            line.push(' ');
                        }
                        let _ = match v {
                            Value::F(x) => write!(line, "{x}"),
                            Value::B(x) => write!(line, "{x}"),
                            Value::U(x) => write!(line, "{x}"),
                        };
                    }
                    line.push('\n');
                    w.write_all(line.as_bytes())?;
                }
            }
        }
        Ok(())
    })
}

/// The vertices of a PLY file read back: property names and one row of values per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyVertices {
    /// Property names in file order.
    pub names: Vec<String>,
    /// Comment lines of the header.
    pub comments: Vec<String>,
    /// Values per vertex, in property order.
    pub rows: Vec<Vec<f64>>,
}

impl PlyVertices {
    /// Column of property `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.names.iter().position(|n| n == name)?;
        Some(self.rows.iter().map(|r| r[j]).collect())
    }
}

/// Read the `vertex` element of a PLY file with scalar properties (ASCII or binary little-endian;
/// char/uchar/short/ushort/int/uint/float/double). Other elements after it are ignored.
pub fn read(path: &Path) -> Result<PlyVertices> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |m: String| Error::invalid_file(path, m);
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| bad("no end_header line: not a PLY file".into()))?;
    let header =
        std::str::from_utf8(&bytes[..end]).map_err(|_| bad("header is not text".into()))?;
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err(bad("does not start with 'ply'".into()));
    }
    let (mut ascii, mut count, mut in_vertex) = (false, 0usize, false);
    let mut names = Vec::new();
    let mut types = Vec::new();
    let mut comments = Vec::new();
    for l in lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["format", "ascii", _] => ascii = true,
            ["format", "binary_little_endian", _] => ascii = false,
            ["format", f, _] => return Err(bad(format!("unsupported PLY format {f}"))),
            ["comment", rest @ ..] => comments.push(rest.join(" ")),
            ["element", "vertex", n] => {
                count = n
                    .parse()
                    .map_err(|_| bad(format!("bad vertex count {n}")))?;
                in_vertex = true;
            }
            ["element", ..] => in_vertex = false,
            ["property", ty, name] if in_vertex => {
                let size = match *ty {
                    "char" | "uchar" | "int8" | "uint8" => 1,
                    "short" | "ushort" | "int16" | "uint16" => 2,
                    "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
                    "double" | "float64" => 8,
                    _ => return Err(bad(format!("unsupported property type {ty}"))),
                };
                names.push(name.to_string());
                types.push((ty.to_string(), size));
            }
            _ => {}
        }
    }
    let body = &bytes[end + 11..];
    let mut rows = Vec::with_capacity(count.min(body.len()));
    if ascii {
        let text = std::str::from_utf8(body).map_err(|_| bad("body is not text".into()))?;
        for (i, l) in text.lines().take(count).enumerate() {
            let r: std::result::Result<Vec<f64>, _> =
                l.split_whitespace().map(|x| x.parse::<f64>()).collect();
            let r = r.map_err(|_| bad(format!("vertex {i}: not numbers")))?;
            if r.len() != names.len() {
                return Err(bad(format!(
                    "vertex {i}: {} values, expected {}",
                    r.len(),
                    names.len()
                )));
            }
            rows.push(r);
        }
    } else {
        let stride: usize = types.iter().map(|t| t.1).sum();
        if body.len() < stride * count {
            return Err(bad(format!(
                "truncated: {count} vertices need {} bytes, {} present",
                stride * count,
                body.len()
            )));
        }
        for v in body.chunks_exact(stride).take(count) {
            let mut at = 0;
            let mut r = Vec::with_capacity(names.len());
            for (ty, size) in &types {
                let b = &v[at..at + size];
                at += size;
                r.push(match ty.as_str() {
                    "char" | "int8" => b[0] as i8 as f64,
                    "uchar" | "uint8" => b[0] as f64,
                    "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
                    "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
                    "int" | "int32" => i32::from_le_bytes(b.try_into().unwrap()) as f64,
                    "uint" | "uint32" => u32::from_le_bytes(b.try_into().unwrap()) as f64,
                    "float" | "float32" => f32::from_le_bytes(b.try_into().unwrap()) as f64,
                    _ => f64::from_le_bytes(b.try_into().unwrap()),
                });
            }
            rows.push(r);
        }
    }
    if rows.len() != count {
        return Err(bad(format!("{} vertices, header says {count}", rows.len())));
    }
    Ok(PlyVertices {
        names,
        comments,
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_are_made_ascii() {
        assert_eq!(
            ascii_comment("R_d in K_d units, intensity·m²\nnext"),
            "R_d in K_d units, intensity*m^2 next"
        );
        assert_eq!(
            ascii_comment("10 µm at 45°, Größe"),
            "10 um at 45 deg, Gr??e"
        );
        assert!(ascii_comment("ü·²³µ°\r").is_ascii());
    }
}
