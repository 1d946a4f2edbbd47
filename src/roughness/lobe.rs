//! The fitted BRDF lobe's direction beside the texture direction `Std` (paper 2, section 4 and
//! its Figures 12 and 15, which set the angular spectrum of a height map beside the map of
//! `n_diff = n_y − n_x` of the anisotropic Phong fit): over the pixels of a height map, the
//! medians of the lobe exponents `n_x`, `n_y` of a `params.npy` of the same pixel grid (H×W×4,
//! `R_s, R_d, n_x, n_y`, NaN where not fitted, as `surfmap brdf` writes it), the median of the
//! per-pixel `n_diff` clamped to ±200 as the paper does ([`NDIFF_CLAMP`]), the fraction of
//! pixels fitted, and the lobe's axis in `Std`'s angle convention.
//!
//! **Frames.** The exponents belong to the tangent frame of
//! [`TangentFrame::for_image`](crate::brdf::TangentFrame::for_image): `s_x`
//! is the camera's x axis (optical frame: x right, y down) projected onto the tangent plane, and
//! `s_y = n × s_x`. For a pixel whose normal faces the camera, `n = (0, 0, −1)`, that is
//! `s_x = (1, 0, 0)`, along the image columns, and `s_y = (0, −1, 0)`, *up* the image. The
//! height map shares the pixel grid (row 0 at the top), and `Std` is measured counter-clockwise
//! from +x (the columns) with y pointing up the map ([`super::spectrum`]): so `s_x` is Std's 0°
//! and `s_y` its 90°. Seen along the optical axis this holds too for a sample tilted about one
//! image axis (the projections of `s_x`, `s_y` onto the image stay on the row and the column);
//! a tilt about both turns `s_x` away from the row by an angle of second order in the tilt
//! (4.1° for 15° about each axis; `s_y` stays on the column; tested below).
//!
//! **Which way the lobe points.** The lobe term of the model is
//! `(n·h)^((n_x (h·s_x)² + n_y (h·s_y)²)/(1−(n·h)²))`: a half-vector tilted by `α` from the
//! normal towards `s_x` is weighted by `cos^{n_x} α`, towards `s_y` by `cos^{n_y} α`, so the lobe's
//! angular width along an axis goes as `1/√n` and the smaller exponent is the axis along which the
//! light scatters widely. Microfacet reading: the mirror direction follows the local surface
//! normal, which a surface tilts in the direction its heights vary. Grooves along y (heights
//! varying along x, `Std = 0°`) tilt the normals in the x–z plane only, so the highlight spreads
//! along x, across the grooves: `n_x < n_y`, `n_diff > 0` (red in `ndiff.png`; the paper's
//! "vertical structures red"). The lobe's axis is therefore the axis of the smaller exponent,
//! `0°` when `n_diff > 0` and `90°` when `n_diff < 0`, undefined (`None`) for `n_diff = 0`
//! (an isotropic lobe), and it is compared with `Std` directly. It is taken from the sign of the
//! median of the per-pixel `n_diff`. The model's tangent frame is fixed to the image axes, so the
//! axis is one of the two. A lobe turned by 45° is symmetric under swapping x and y, so its fit
//! is expected to come out with `n_x ≈ n_y` (not tested here); and whichever axis a fit leans
//! to, [`LobeDirection::angle_to_std_deg`], the angle between the axes in `[0°, 90°]`, is 45°
//! for a texture at 45°.
//!
//! Pixels: those where the height map is measured (not NaN); a pixel is fitted where `n_x` and
//! `n_y` are both numbers (not NaN). Medians of an even count are the mean of the two middle
//! values; `None` (JSON `null`) when no pixel is fitted.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::HeightMap;
use crate::brdf::classes::NDIFF_CLAMP;
use crate::error::{Error, Result};

/// Parameters a pixel of `params.npy` holds: `R_s, R_d, n_x, n_y`.
const CHANNELS: usize = 4;

/// The lobe exponents of a parameter image, per pixel, row-major; `None` where not fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct LobeExponents {
    /// Image rows.
    pub rows: usize,
    /// Image columns.
    pub cols: usize,
    /// `(n_x, n_y)` per pixel, row-major; `None` where not fitted.
    pub exponents: Vec<Option<(f64, f64)>>,
}

/// The lobe's direction over the pixels of a height map; JSON keys under `"lobe"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LobeDirection {
    /// Pixels compared: those where the height map is measured.
    pub pixels: usize,
    /// Of those, the pixels with a fitted lobe.
    pub pixels_fitted: usize,
    /// `pixels_fitted / pixels` (0 when there are no pixels).
    pub fitted_fraction: f64,
    /// Median `n_x` of the fitted pixels.
    #[serde(rename = "n_x_median")]
    pub nx_median: Option<f64>,
    /// Median `n_y` of the fitted pixels.
    #[serde(rename = "n_y_median")]
    pub ny_median: Option<f64>,
    /// Median of the per-pixel `n_diff = n_y − n_x`, each clamped to ±200.
    #[serde(rename = "n_diff_median")]
    pub ndiff_median: Option<f64>,
    /// The lobe's axis (the axis of the smaller exponent: where the light scatters widely, the
    /// direction in which the heights vary), degrees in `Std`'s convention: 0 or 90.
    pub axis_deg: Option<f64>,
    /// Angle between the lobe's axis and `Std`, degrees in `[0, 90]`.
    #[serde(rename = "angle_to_Std_deg")]
    pub angle_to_std_deg: Option<f64>,
}

impl LobeExponents {
    /// The exponents of a parameter array of `shape` (`[rows, cols, 4]`, `R_s, R_d, n_x, n_y`)
    /// for a height map of `rows × cols`. Errors (a message without the file name): another
    /// shape, one of `n_x`, `n_y` NaN without the other, an exponent negative or infinite.
    pub fn from_params(
        rows: usize,
        cols: usize,
        shape: &[usize],
        data: &[f32],
    ) -> std::result::Result<Self, String> {
        let expected = [rows, cols, CHANNELS];
        if shape != expected {
            return Err(format!(
                "shape {shape:?} does not fit the height map of {rows} × {cols}: needs \
                 {expected:?} (R_s, R_d, n_x, n_y per pixel, as `surfmap brdf` writes params.npy)"
            ));
        }
        let mut exponents = Vec::with_capacity(rows * cols);
        for (i, px) in data.chunks_exact(CHANNELS).enumerate() {
            let (nx, ny) = (px[2] as f64, px[3] as f64);
            let at = || format!("row {}, column {}", i / cols, i % cols);
            match (nx.is_nan(), ny.is_nan()) {
                (true, true) => exponents.push(None),
                (false, false) => {
                    for (name, n) in [("n_x", nx), ("n_y", ny)] {
                        if !(n.is_finite() && n >= 0.0) {
                            return Err(format!(
                                "{name} = {n} at {} is not a lobe exponent (a number ≥ 0)",
                                at()
                            ));
                        }
                    }
                    exponents.push(Some((nx, ny)));
                }
                _ => {
                    return Err(format!(
                        "one of n_x, n_y is NaN and the other not at {}: NaN marks a pixel not \
                         fitted in both",
                        at()
                    ))
                }
            }
        }
        Ok(LobeExponents {
            rows,
            cols,
            exponents,
        })
    }

    /// Read a `params.npy` (float32 or float64) for a height map of `rows × cols`; errors name
    /// the file.
    pub fn read(path: &Path, rows: usize, cols: usize) -> Result<Self> {
        let a = crate::npy::read(path)?;
        Self::from_params(rows, cols, &a.shape, &a.data).map_err(|m| Error::invalid_file(path, m))
    }
}

/// The lobe's direction over the measured pixels of `map`, compared with `std_deg` (the map's
/// `Std`, if defined). Error: the exponents are of another pixel grid.
pub fn lobe_direction(
    exponents: &LobeExponents,
    map: &HeightMap,
    std_deg: Option<f64>,
) -> Result<LobeDirection> {
    if (exponents.rows, exponents.cols) != (map.rows, map.cols) {
        return Err(Error::InvalidInput(format!(
            "lobe exponents of {} × {} pixels for a height map of {} × {}",
            exponents.rows, exponents.cols, map.rows, map.cols
        )));
    }
    let (mut nx, mut ny, mut nd) = (Vec::new(), Vec::new(), Vec::new());
    let mut pixels = 0usize;
    for (e, z) in exponents.exponents.iter().zip(&map.heights_um) {
        if z.is_nan() {
            continue;
        }
        pixels += 1;
        if let Some((x, y)) = *e {
            nx.push(x);
            ny.push(y);
            nd.push(ndiff(x, y));
        }
    }
    let ndiff_median = median(&mut nd);
    let axis_deg = ndiff_median.and_then(axis_deg);
    Ok(LobeDirection {
        pixels,
        pixels_fitted: nx.len(),
        fitted_fraction: if pixels == 0 {
            0.0
        } else {
            nx.len() as f64 / pixels as f64
        },
        nx_median: median(&mut nx),
        ny_median: median(&mut ny),
        ndiff_median,
        axis_deg,
        angle_to_std_deg: axis_deg.zip(std_deg).map(|(a, s)| axis_angle_deg(a, s)),
    })
}

/// `n_y − n_x` clamped to ±[`NDIFF_CLAMP`] (paper 2, section 4).
pub fn ndiff(nx: f64, ny: f64) -> f64 {
    (ny - nx).clamp(-NDIFF_CLAMP, NDIFF_CLAMP)
}

/// The lobe's axis in `Std`'s convention from `n_diff = n_y − n_x`: the axis of the smaller
/// exponent, 0° (`s_x`, the columns) for `n_diff > 0`, 90° (`s_y`, up the map) for `n_diff < 0`,
/// `None` for an isotropic lobe.
pub fn axis_deg(ndiff: f64) -> Option<f64> {
    if ndiff > 0.0 {
        Some(0.0)
    } else if ndiff < 0.0 {
        Some(90.0)
    } else {
        None
    }
}

/// The angle between two axes given in degrees (axes: `θ` and `θ + 180°` are the same), in
/// `[0°, 90°]`.
pub fn axis_angle_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// The median of `v` (the mean of the two middle values for an even count); `None` if empty.
fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::TangentFrame;
    use nalgebra::Vector3;

    fn params(rows: usize, cols: usize, px: impl Fn(usize) -> [f32; 4]) -> Vec<f32> {
        (0..rows * cols).flat_map(px).collect()
    }

    #[test]
    fn image_tangent_frame_is_std_frame_for_a_surface_facing_the_camera() {
        // the derivation in the module doc: s_x along +x (columns), s_y up the image (−y optical)
        let f = TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0));
        assert!((f.tangent_x - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((f.tangent_y - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn tangent_axes_stay_on_the_image_axes_for_a_tilt_about_one_axis() {
        // the image direction of a tangent (orthographic: drop z), degrees from +x with y up
        let image_angle = |t: Vector3<f64>| (-t.y).atan2(t.x).to_degrees();
        let tilted = |about_x: f64, about_y: f64| {
            let (a, b) = (about_y.to_radians(), about_x.to_radians());
            TangentFrame::for_image(Vector3::new(a.sin(), b.sin(), -a.cos() * b.cos()))
        };
        for (ax, ay) in [(30.0, 0.0), (0.0, 30.0), (-20.0, 0.0)] {
            let f = tilted(ax, ay);
            assert!(image_angle(f.tangent_x).abs() < 1e-9, "{ax} {ay}");
            assert!((image_angle(f.tangent_y) - 90.0).abs() < 1e-9, "{ax} {ay}");
        }
        // about both: s_x ∝ x − n n_x projects to (1 − n_x², −n_x n_y), turned by
        // atan(n_x n_y / (1 − n_x²)) = 4.09° for 15° about each axis; s_y stays up the image
        let f = tilted(15.0, 15.0);
        let n = f.normal;
        let want = (n.x * n.y / (1.0 - n.x * n.x)).atan().to_degrees();
        assert!((image_angle(f.tangent_x) - want).abs() < 1e-9);
        assert!((want - 4.09).abs() < 0.01, "{want}");
        assert!((image_angle(f.tangent_y) - 90.0).abs() < 1e-9);
    }

    #[test]
    fn smaller_exponent_is_the_wide_axis_of_the_lobe() {
        use crate::brdf::ashikhmin_shirley::{brdf, BrdfParams};
        // n_x < n_y: a highlight 15° off the mirror direction is brighter tilted along s_x
        // (the axis reported) than along s_y
        let p = BrdfParams {
            rs: 0.3,
            rd: 0.0,
            nx: 15.0,
            ny: 45.0,
        };
        let f = TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0));
        let v = Vector3::new(0.0, 0.0, -1.0);
        let light = |tilt: Vector3<f64>| {
            let t = 30f64.to_radians();
            (v * t.cos() + tilt * t.sin()).normalize()
        };
        let along_x = brdf(&p, &f, &light(f.tangent_x), &v);
        let along_y = brdf(&p, &f, &light(f.tangent_y), &v);
        assert!(along_x > 2.0 * along_y, "{along_x} {along_y}");
        assert_eq!(axis_deg(ndiff(p.nx, p.ny)), Some(0.0));
    }

    #[test]
    fn axis_follows_the_sign_of_ndiff() {
        assert_eq!(axis_deg(30.0), Some(0.0));
        assert_eq!(axis_deg(-0.5), Some(90.0));
        assert_eq!(axis_deg(0.0), None);
        assert_eq!(ndiff(10.0, 700.0), 200.0);
        assert_eq!(ndiff(700.0, 10.0), -200.0);
        assert_eq!(ndiff(10.0, 25.0), 15.0);
    }

    #[test]
    fn angle_between_axes_wraps_at_180() {
        assert_eq!(axis_angle_deg(0.0, 0.0), 0.0);
        assert_eq!(axis_angle_deg(0.0, 179.5), 0.5);
        assert_eq!(axis_angle_deg(90.0, 0.0), 90.0);
        assert_eq!(axis_angle_deg(90.0, 30.0), 60.0);
        assert_eq!(axis_angle_deg(0.0, 135.0), 45.0);
    }

    #[test]
    fn medians_fraction_and_axis_by_hand() {
        // 2 × 3 map, one unmeasured point (pixel 5), pixel 1 not fitted:
        // fitted (n_x, n_y) = (10, 40), (20, 30), (5, 400), (50, 45) → n_diff 30, 10, 200
        // (clamped from 395), −5 → median n_diff (10 + 30)/2 = 20; n_x median (10+20)/2 = 15,
        // n_y median (40 + 45)/2 = 42.5
        let nan = f32::NAN;
        let px = [
            [0.1, 0.5, 10.0, 40.0],
            [nan, nan, nan, nan],
            [0.1, 0.5, 20.0, 30.0],
            [0.1, 0.5, 5.0, 400.0],
            [0.1, 0.5, 50.0, 45.0],
            [0.1, 0.5, 1.0, 1000.0],
        ];
        let e = LobeExponents::from_params(2, 3, &[2, 3, 4], &params(2, 3, |i| px[i])).unwrap();
        let mut z = vec![0.0; 6];
        z[5] = f64::NAN;
        let map = HeightMap::new(2, 3, z).unwrap();
        let d = lobe_direction(&e, &map, Some(178.0)).unwrap();
        assert_eq!((d.pixels, d.pixels_fitted), (5, 4));
        assert_eq!(d.fitted_fraction, 0.8);
        assert_eq!(d.nx_median, Some(15.0));
        assert_eq!(d.ny_median, Some(42.5));
        assert_eq!(d.ndiff_median, Some(20.0));
        assert_eq!(d.axis_deg, Some(0.0));
        assert_eq!(d.angle_to_std_deg, Some(2.0));
        let json = serde_json::to_value(d).unwrap();
        assert_eq!(json["angle_to_Std_deg"], 2.0);
        assert_eq!(json["n_diff_median"], 20.0);
        // swapping n_x and n_y swaps the medians and the axis and negates n_diff
        let swapped = LobeExponents::from_params(
            2,
            3,
            &[2, 3, 4],
            &params(2, 3, |i| [px[i][0], px[i][1], px[i][3], px[i][2]]),
        )
        .unwrap();
        let s = lobe_direction(&swapped, &map, Some(178.0)).unwrap();
        assert_eq!((s.nx_median, s.ny_median), (Some(42.5), Some(15.0)));
        assert_eq!(s.ndiff_median, Some(-20.0));
        assert_eq!(s.axis_deg, Some(90.0));
        assert_eq!(s.angle_to_std_deg, Some(88.0));
    }

    #[test]
    fn nothing_fitted_gives_no_direction() {
        let e = LobeExponents::from_params(1, 2, &[1, 2, 4], &[f32::NAN; 8]).unwrap();
        let map = HeightMap::new(1, 2, vec![0.0, 1.0]).unwrap();
        let d = lobe_direction(&e, &map, Some(0.0)).unwrap();
        assert_eq!((d.pixels, d.pixels_fitted, d.fitted_fraction), (2, 0, 0.0));
        assert_eq!(
            (d.nx_median, d.ndiff_median, d.axis_deg),
            (None, None, None)
        );
        assert_eq!(d.angle_to_std_deg, None);
        // an isotropic lobe has no axis either
        let iso = LobeExponents::from_params(1, 2, &[1, 2, 4], &[0.1, 0.5, 20.0, 20.0].repeat(2))
            .unwrap();
        let d = lobe_direction(&iso, &map, Some(0.0)).unwrap();
        assert_eq!((d.ndiff_median, d.axis_deg), (Some(0.0), None));
    }

    #[test]
    fn wrong_shapes_and_values_are_refused() {
        let ok = [0.1f32, 0.5, 1.0, 2.0];
        for shape in [
            &[1usize, 1][..],
            &[1, 1, 3],
            &[1, 2, 4],
            &[2, 1, 4],
            &[1, 1, 4, 1],
        ] {
            let err = LobeExponents::from_params(1, 1, shape, &ok).unwrap_err();
            assert!(err.contains("[1, 1, 4]"), "{err}");
        }
        for (px, needle) in [
            ([0.1, 0.5, -1.0, 2.0], "n_x = -1"),
            ([0.1, 0.5, 1.0, f32::INFINITY], "n_y = inf"),
            ([0.1, 0.5, f32::NAN, 2.0], "NaN"),
        ] {
            let err = LobeExponents::from_params(1, 1, &[1, 1, 4], &px).unwrap_err();
            assert!(
                err.contains(needle) && err.contains("row 0, column 0"),
                "{err}"
            );
        }
        let e = LobeExponents::from_params(1, 1, &[1, 1, 4], &ok).unwrap();
        let map = HeightMap::new(1, 2, vec![0.0, 1.0]).unwrap();
        assert!(lobe_direction(&e, &map, None).is_err());
    }
}
