//! ISO 25178-2 areal roughness parameters of a height map (paper 2, section 3, where Sa … Sku of
//! turbine-blade regions measured by confocal microscopy are compared with BRDF parameters).
//!
//! The height map `z(x, y)` is first levelled by removing its least-squares plane
//! `z ≈ a + b·x + c·y` (the F-operator of ISO 25178-2 in its simplest form), then the height
//! parameters are computed on the residual heights `η`:
//! `Sa = mean|η|`, `Sq = √mean(η²)`, `Sp = max η`, `Sv = |min η|`, `Sz = Sp + Sv`,
//! `Ssk = mean(η³)/Sq³`, `Sku = mean(η⁴)/Sq⁴`. Heights are in micrometres; the sampling distance
//! (micrometres) sets the x/y coordinates of the plane fit. Points that are NaN (not measured) are
//! left out of the plane fit and the statistics. Sums run in f64. A map flat to within f64
//! rounding (residual RMS at most `1e-12` of the largest height magnitude; f64 carries 16
//! digits and the levelling loses a few) has all residuals zero: Sa … Sz are then 0, and Ssk
//! and Sku, which divide by Sq, are undefined (JSON `null`), not figures of rounding noise.
//!
//! Beyond the height parameters, [`analyse`] computes on the same levelled map (optionally
//! filtered into the SL-surface by [`filter::Filters`]: ISO 16610-61 Gaussian S- and L-filters)
//! the texture direction `Std` and the angular spectrum ([`spectrum`]), the spatial parameters
//! `Sal` and `Str` from the autocorrelation function ([`autocorrelation`]) and the hybrid
//! parameters `Sdq` and `Sdr` ([`hybrid`]); [`lobe`] sets the direction of a fitted BRDF lobe
//! of the same pixels (`n_x`, `n_y` of `surfmap brdf`'s `params.npy`) beside `Std`. Axis
//! convention everywhere: x along the columns, y along the rows (row 0 first); angles in
//! degrees, counter-clockwise from +x with y pointing up the displayed map (row 0 at the top),
//! in `[0°, 180°)`. Lengths are micrometres.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub mod autocorrelation;
mod fft;
pub mod filter;
pub mod hybrid;
pub mod lobe;
pub mod spectrum;

pub use filter::Filters;
pub use spectrum::AngularSpectrum;

/// A height map: `rows × cols` heights in micrometres, row-major; NaN marks points not measured.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightMap {
    /// Number of rows (y direction).
    pub rows: usize,
    /// Number of columns (x direction).
    pub cols: usize,
    /// Heights in micrometres, row-major, `rows * cols` values.
    pub heights_um: Vec<f64>,
}

/// The ISO 25178-2 height parameters; JSON keys are the ISO symbols.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Roughness {
    /// Arithmetic mean height, µm.
    #[serde(rename = "Sa")]
    pub sa: f64,
    /// Root-mean-square height, µm.
    #[serde(rename = "Sq")]
    pub sq: f64,
    /// Maximum peak height, µm.
    #[serde(rename = "Sp")]
    pub sp: f64,
    /// Maximum pit depth (positive), µm.
    #[serde(rename = "Sv")]
    pub sv: f64,
    /// Maximum height `Sp + Sv`, µm.
    #[serde(rename = "Sz")]
    pub sz: f64,
    /// Skewness (dimensionless); `None` (JSON `null`) for a flat map (Sq = 0).
    #[serde(rename = "Ssk")]
    pub ssk: Option<f64>,
    /// Kurtosis (dimensionless); `None` (JSON `null`) for a flat map (Sq = 0).
    #[serde(rename = "Sku")]
    pub sku: Option<f64>,
}

/// The least-squares plane `z = offset + slope_x·x + slope_y·y` (x, y in µm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Height at x = y = 0 (the first sample), µm.
    pub offset_um: f64,
    /// dz/dx, dimensionless.
    pub slope_x: f64,
    /// dz/dy, dimensionless.
    pub slope_y: f64,
}

impl HeightMap {
    /// A height map from row-major heights; checks the size.
    pub fn new(rows: usize, cols: usize, heights_um: Vec<f64>) -> Result<Self> {
        if rows * cols != heights_um.len() {
            return Err(Error::InvalidInput(format!(
                "height map of {rows}x{cols} needs {} values, got {}",
                rows * cols,
                heights_um.len()
            )));
        }
        Ok(HeightMap {
            rows,
            cols,
            heights_um,
        })
    }

    /// Read a height map from a 2-D float32/float64 `.npy` file or a CSV file (one row of the map
    /// per line, values separated by commas, semicolons or white space). `unit_to_um` converts the
    /// stored values to micrometres (1 for µm, 1000 for mm).
    pub fn read(path: &Path, unit_to_um: f64) -> Result<Self> {
        let is_csv = path
            .extension()
            .map(|e| e.eq_ignore_ascii_case("csv") || e.eq_ignore_ascii_case("txt"))
            .unwrap_or(false);
        let map = if is_csv {
            read_csv(path)?
        } else {
            let a = crate::npy::read_f64(path)?;
            if a.shape.len() != 2 {
                return Err(Error::invalid_file(
                    path,
                    format!(
                        "height map must be a 2-D array (rows x cols), got shape {:?}",
                        a.shape
                    ),
                ));
            }
            HeightMap {
                rows: a.shape[0],
                cols: a.shape[1],
                heights_um: a.data,
            }
        };
        if map.rows < 2 || map.cols < 2 {
            return Err(Error::invalid_file(
                path,
                format!(
                    "height map of {}x{} is too small: need at least 2x2 points for plane levelling",
                    map.rows, map.cols
                ),
            ));
        }
        if map.heights_um.iter().any(|v| v.is_infinite()) {
            return Err(Error::invalid_file(
                path,
                "height map has infinite values (use NaN for points not measured)",
            ));
        }
        let heights_um = map.heights_um.iter().map(|v| v * unit_to_um).collect();
        Ok(HeightMap { heights_um, ..map })
    }
}

fn read_csv(path: &Path) -> Result<HeightMap> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut rows = 0usize;
    let mut cols = 0usize;
    let mut heights = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut n = 0usize;
        for field in line
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|s| !s.is_empty())
        {
            let v: f64 = if field.eq_ignore_ascii_case("nan") {
                f64::NAN
            } else {
                field.parse().map_err(|_| {
                    Error::invalid_file(
                        path,
                        format!("line {}: '{field}' is not a number", lineno + 1),
                    )
                })?
            };
            heights.push(v);
            n += 1;
        }
        if rows == 0 {
            cols = n;
        } else if n != cols {
            return Err(Error::invalid_file(
                path,
                format!(
                    "line {}: {n} values but the first row has {cols}",
                    lineno + 1
                ),
            ));
        }
        rows += 1;
    }
    Ok(HeightMap {
        rows,
        cols,
        heights_um: heights,
    })
}

/// The least-squares plane through the measured (non-NaN) points; `None` when the points do not
/// determine a plane (fewer than 3, or all on one line).
pub fn fit_plane(map: &HeightMap, spacing_um: f64) -> Option<Plane> {
    // Centre coordinates for conditioning; solve the 3×3 normal equations.
    let cx = (map.cols as f64 - 1.0) / 2.0 * spacing_um;
    let cy = (map.rows as f64 - 1.0) / 2.0 * spacing_um;
    let mut s = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for row in 0..map.rows {
        for col in 0..map.cols {
            let z = map.heights_um[row * map.cols + col];
            if z.is_nan() {
                continue;
            }
            let b = [
                1.0,
                col as f64 * spacing_um - cx,
                row as f64 * spacing_um - cy,
            ];
            for i in 0..3 {
                for j in 0..3 {
                    s[i][j] += b[i] * b[j];
                }
                r[i] += b[i] * z;
            }
        }
    }
    let sol = solve3(s, r)?;
    Some(Plane {
        offset_um: sol[0] - sol[1] * cx - sol[2] * cy,
        slope_x: sol[1],
        slope_y: sol[2],
    })
}

/// Solve the 3×3 normal equations; `None` if they are (nearly) singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let m = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
    let scale = m.amax();
    if scale == 0.0 {
        return None;
    }
    let chol = nalgebra::Cholesky::new(m)?;
    let d = chol.l_dirty().diagonal();
    if d.min() <= 1e-7 * scale.sqrt() {
        return None;
    }
    let x = chol.solve(&nalgebra::Vector3::from(b));
    Some([x[0], x[1], x[2]])
}

/// Level the map: the least-squares plane removed, unmeasured points kept as NaN; a map flat to
/// within f64 rounding (see the module doc) comes back as exact zeros.
pub fn level(map: &HeightMap, spacing_um: f64) -> Result<HeightMap> {
    if !(spacing_um.is_finite() && spacing_um > 0.0) {
        return Err(Error::InvalidInput(format!(
            "sampling distance {spacing_um} µm must be a positive number"
        )));
    }
    let plane = fit_plane(map, spacing_um).ok_or_else(|| {
        Error::InvalidInput(
            "height map has too few measured (non-NaN) points to fit a levelling plane".into(),
        )
    })?;
    let mut residuals = Vec::with_capacity(map.heights_um.len());
    let mut magnitude = 0f64;
    let (mut sum_sq, mut n) = (0.0f64, 0usize);
    for row in 0..map.rows {
        for col in 0..map.cols {
            let z = map.heights_um[row * map.cols + col];
            if z.is_nan() {
                residuals.push(f64::NAN);
                continue;
            }
            let x = col as f64 * spacing_um;
            let y = row as f64 * spacing_um;
            let level = plane.offset_um + plane.slope_x * x + plane.slope_y * y;
            magnitude = magnitude.max(z.abs()).max(level.abs());
            let e = z - level;
            sum_sq += e * e;
            n += 1;
            residuals.push(e);
        }
    }
    if (sum_sq / n as f64).sqrt() <= FLAT_WITHIN_ROUNDING * magnitude {
        residuals
            .iter_mut()
            .filter(|e| !e.is_nan())
            .for_each(|e| *e = 0.0);
    }
    HeightMap::new(map.rows, map.cols, residuals)
}

/// Level the map (least-squares plane removed) and compute the ISO 25178-2 height parameters.
pub fn roughness(map: &HeightMap, spacing_um: f64) -> Result<Roughness> {
    let levelled = level(map, spacing_um)?;
    let residuals: Vec<f64> = levelled
        .heights_um
        .into_iter()
        .filter(|e| !e.is_nan())
        .collect();
    Ok(height_parameters(&residuals))
}

/// All parameters of `surfmap roughness`: the height parameters and the texture direction, the
/// spatial and the hybrid parameters; JSON keys are the ISO symbols, `null` where undefined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// Sa … Sku.
    #[serde(flatten)]
    pub height: Roughness,
    /// Texture direction, degrees in [0, 180) (see [`spectrum`] for the convention).
    #[serde(rename = "Std")]
    pub std_deg: Option<f64>,
    /// Autocorrelation length (s = 0.2), µm.
    #[serde(rename = "Sal")]
    pub sal_um: Option<f64>,
    /// Texture aspect ratio (s = 0.2), dimensionless.
    #[serde(rename = "Str")]
    pub str_ratio: Option<f64>,
    /// Root-mean-square gradient, dimensionless.
    #[serde(rename = "Sdq")]
    pub sdq: Option<f64>,
    /// Developed interfacial area ratio, percent.
    #[serde(rename = "Sdr")]
    pub sdr_percent: Option<f64>,
}

/// The parameters of a map and its angular spectrum (`None` if the map has unmeasured points).
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// The parameters.
    pub parameters: Parameters,
    /// The angular spectrum `Std` was taken from.
    pub spectrum: Option<AngularSpectrum>,
}

/// Level the map, apply the filters (the SL-surface, then its mean removed), and compute every
/// parameter on the result. `Std`, `Sal`, `Str` and the spectrum need a complete map (`None`
/// with unmeasured points), the filters too (an error); `Sdq` and `Sdr` leave out the differences
/// and cells that touch an unmeasured point.
pub fn analyse(map: &HeightMap, spacing_um: f64, filters: &Filters) -> Result<Analysis> {
    let mut surface = level(map, spacing_um)?;
    if !filters.is_none() {
        surface = filters.apply(&surface, spacing_um)?;
        let mean = surface.heights_um.iter().sum::<f64>() / surface.heights_um.len() as f64;
        surface.heights_um.iter_mut().for_each(|z| *z -= mean);
    }
    let residuals: Vec<f64> = surface
        .heights_um
        .iter()
        .cloned()
        .filter(|e| !e.is_nan())
        .collect();
    let height = height_parameters(&residuals);
    let spectrum =
        spectrum::angular_spectrum(&surface, spacing_um, spectrum::DEFAULT_ANGLE_STEP_DEG);
    let spatial = autocorrelation::spatial_parameters(
        &surface,
        spacing_um,
        autocorrelation::DEFAULT_THRESHOLD,
    );
    Ok(Analysis {
        parameters: Parameters {
            height,
            std_deg: spectrum.as_ref().and_then(|s| s.texture_direction()),
            sal_um: spatial.sal_um,
            str_ratio: spatial.str_ratio,
            sdq: hybrid::sdq(&surface, spacing_um),
            sdr_percent: hybrid::sdr(&surface, spacing_um),
        },
        spectrum,
    })
}

/// Residual RMS below this fraction of the largest height magnitude is f64 rounding noise.
const FLAT_WITHIN_ROUNDING: f64 = 1e-12;

/// The height parameters of already levelled heights (µm); `residuals` must not be empty.
pub fn height_parameters(residuals: &[f64]) -> Roughness {
    let n = residuals.len() as f64;
    let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
    let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
    for &e in residuals {
        s1 += e.abs();
        let e2 = e * e;
        s2 += e2;
        s3 += e2 * e;
        s4 += e2 * e2;
        max = max.max(e);
        min = min.min(e);
    }
    let sq = (s2 / n).sqrt();
    let (ssk, sku) = if sq > 0.0 {
        (Some(s3 / n / sq.powi(3)), Some(s4 / n / sq.powi(4)))
    } else {
        (None, None)
    };
    Roughness {
        sa: s1 / n,
        sq,
        sp: max,
        sv: 0.0 - min, // not -min: a flat map has Sv = +0, not -0
        sz: max - min,
        ssk,
        sku,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A centred cosine across whole periods: its least-squares plane is z = 0 exactly.
    fn cosine(rows: usize, cols: usize, period: usize, amp: f64) -> Vec<f64> {
        let mut z = Vec::with_capacity(rows * cols);
        for _ in 0..rows {
            for c in 0..cols {
                let x = c as f64 - (cols as f64 - 1.0) / 2.0;
                z.push(amp * (2.0 * std::f64::consts::PI * x / period as f64).cos());
            }
        }
        z
    }

    #[test]
    fn sine_surface_matches_hand_computed_values() {
        let amp = 2.5;
        let map = HeightMap::new(16, 400, cosine(16, 400, 100, amp)).unwrap();
        let r = roughness(&map, 1.5).unwrap();
        // Sa = 2A/π, Sq = A/√2, Ssk = 0, Sku = 3/2 (discrete sampling of 100 points a period).
        assert!(
            (r.sa - 2.0 * amp / std::f64::consts::PI).abs() < 1e-3 * amp,
            "{r:?}"
        );
        assert!((r.sq - amp / 2f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert!(r.ssk.unwrap().abs() < 1e-9, "{r:?}");
        assert!((r.sku.unwrap() - 1.5).abs() < 1e-9, "{r:?}");
        assert!((r.sp - amp).abs() < 2e-3 * amp && (r.sv - amp).abs() < 2e-3 * amp);
        assert!((r.sz - r.sp - r.sv).abs() < 1e-12);
    }

    #[test]
    fn tilted_plane_is_levelled_away() {
        let amp = 1.0;
        let (rows, cols, dx) = (20, 300, 0.8);
        let flat = HeightMap::new(rows, cols, cosine(rows, cols, 50, amp)).unwrap();
        let mut tilted = flat.clone();
        for row in 0..rows {
            for col in 0..cols {
                tilted.heights_um[row * cols + col] +=
                    40.0 + 0.3 * col as f64 * dx - 0.7 * row as f64 * dx;
            }
        }
        let p = fit_plane(&tilted, dx).unwrap();
        assert!((p.slope_x - 0.3).abs() < 1e-9 && (p.slope_y + 0.7).abs() < 1e-9);
        assert!((p.offset_um - 40.0).abs() < 1e-9);
        let a = roughness(&flat, dx).unwrap();
        let b = roughness(&tilted, dx).unwrap();
        for (x, y) in [
            (a.sa, b.sa),
            (a.sq, b.sq),
            (a.sp, b.sp),
            (a.sv, b.sv),
            (a.ssk.unwrap(), b.ssk.unwrap()),
            (a.sku.unwrap(), b.sku.unwrap()),
        ] {
            assert!((x - y).abs() < 1e-8, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn pure_plane_has_zero_roughness() {
        let (rows, cols) = (5, 7);
        let z = (0..rows * cols)
            .map(|i| 3.0 + 0.1 * (i % cols) as f64 + 0.2 * (i / cols) as f64)
            .collect();
        let r = roughness(&HeightMap::new(rows, cols, z).unwrap(), 1.0).unwrap();
        assert!(r.sa < 1e-9 && r.sq < 1e-9 && r.sz < 1e-9);
    }

    #[test]
    fn plane_flat_within_rounding_has_no_skewness_or_kurtosis() {
        // a tilted plane far from zero: its residuals are f64 rounding noise (about 1e-13 µm),
        // from which Ssk and Sku used to come out as -0.75 and 4.85
        let (rows, cols, dx) = (40, 50, 2.0);
        let z = (0..rows * cols)
            .map(|i| 1234.5 + 0.3 * (i % cols) as f64 * dx - 0.2 * (i / cols) as f64 * dx)
            .collect();
        let r = roughness(&HeightMap::new(rows, cols, z).unwrap(), dx).unwrap();
        assert_eq!(
            (r.sa, r.sq, r.sp, r.sv, r.sz),
            (0.0, 0.0, 0.0, 0.0, 0.0),
            "{r:?}"
        );
        assert_eq!((r.ssk, r.sku), (None, None));
        assert!(r.sv.is_sign_positive(), "Sv printed as -0");
        let json = serde_json::to_value(r).unwrap();
        assert!(json["Ssk"].is_null() && json["Sku"].is_null(), "{json}");
        // a roughness of 1e-9 of the heights is measured, not taken for rounding
        let mut rough = HeightMap::new(rows, cols, cosine(rows, cols, 10, 1e-6)).unwrap();
        rough.heights_um.iter_mut().for_each(|h| *h += 1000.0);
        let r = roughness(&rough, dx).unwrap();
        assert!((r.sq - 1e-6 / 2f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert!((r.sku.unwrap() - 1.5).abs() < 1e-3, "{r:?}");
    }

    #[test]
    fn nan_points_are_left_out() {
        let mut z = cosine(10, 200, 40, 1.0);
        let full = roughness(&HeightMap::new(10, 200, z.clone()).unwrap(), 1.0).unwrap();
        z[5] = f64::NAN;
        let holed = roughness(&HeightMap::new(10, 200, z).unwrap(), 1.0).unwrap();
        assert!((full.sq - holed.sq).abs() < 1e-2);
        assert!(holed.sq.is_finite());
    }

    #[test]
    fn rejects_degenerate_input() {
        let all_nan = HeightMap::new(2, 2, vec![f64::NAN; 4]).unwrap();
        assert!(roughness(&all_nan, 1.0).is_err());
        let ok = HeightMap::new(2, 2, vec![0.0, 1.0, 2.0, 4.0]).unwrap();
        assert!(roughness(&ok, 0.0).is_err());
    }

    proptest! {
        /// Levelling makes the parameters invariant to any added plane, and Sz = Sp + Sv ≥ Sq ≥ Sa.
        #[test]
        fn invariant_under_added_plane(seed in 0u64..1000, a in -50.0f64..50.0,
                                       b in -2.0f64..2.0, c in -2.0f64..2.0) {
            let (rows, cols) = (9, 11);
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            let z: Vec<f64> = (0..rows * cols).map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            }).collect();
            let base = HeightMap::new(rows, cols, z.clone()).unwrap();
            let shifted = HeightMap::new(rows, cols, z.iter().enumerate().map(|(i, v)| {
                v + a + b * (i % cols) as f64 * 2.0 + c * (i / cols) as f64 * 2.0
            }).collect()).unwrap();
            let r1 = roughness(&base, 2.0).unwrap();
            let r2 = roughness(&shifted, 2.0).unwrap();
            prop_assert!((r1.sq - r2.sq).abs() < 1e-8);
            prop_assert!((r1.sku.unwrap() - r2.sku.unwrap()).abs() < 1e-6);
            prop_assert!(r1.sz >= r1.sq && r1.sq >= r1.sa);
        }
    }
}
