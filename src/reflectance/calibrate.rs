//! Light-source calibration from one frame of a glossy plane (paper 1, section II.B, eqs. 5–9).
//!
//! 1. The saturated region `I ≥ T_s` (grey = mean of the linear channels, 0–255) is found and its
//!    largest 4-connected blob kept; its centroid pixel is taken as the point of mirror
//!    reflection, α = 0.
//! 2. The plane is found by RANSAC on the frame's points (ref. \[18\]) and its normal `N_p` turned
//!    towards the camera; `P_p` is where the centroid pixel's ray meets the plane (the depth of a
//!    highlight is often missing or noisy), `V_p = −P_p/‖P_p‖`.
//! 3. Eq. 5: `L_p = 2(N_p·V_p)N_p − V_p`; eq. 6: `S(t) = P_p + t L_p`.
//! 4. Eqs. 7–9: over the diffuse region `Ω_d` (plane inliers with `I_min ≤ I < T_r`),
//!    `u(t) = I r(t)² / cos θ_i(t)` must be constant (one albedo). The distance `r_p` minimises the
//!    spread of `u`: its relative variance `Var(u)/mean(u)²` — eq. 8 divided by `mean(u)²`, which
//!    leaves the minimiser of noise-free data unchanged but removes eq. 8's pull towards small t
//!    (u grows as t²) — found by a log-spaced scan and golden-section search. The scan first
//!    minimises a robust spread (MAD / median) and pixels more than 3.5 robust deviations from
//!    the median `u` (the tails of the specular lobe, shadows) are dropped before the final fit.
//!
//! Positions are in the camera optical frame (x right, y down, z forward), metres.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::geometry::ransac::{fit_plane_ransac, RansacParams};
use crate::geometry::OrganizedCloud;

pub use super::light::LightCalibration;

/// Settings of [`calibrate_light`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationParams {
    /// T_s: grey level (0–255) at or above which a pixel belongs to the highlight.
    pub saturation_threshold: f64,
    /// T_r: grey level below which a plane pixel is diffuse (eq. 7).
    pub diffuse_threshold: f64,
    /// Diffuse pixels darker than this are not used (8-bit quantisation dominates them).
    pub min_diffuse_level: f64,
    /// Fewest pixels in the highlight blob.
    pub min_saturated_pixels: usize,
    /// Fewest diffuse pixels for the fit.
    pub min_diffuse_pixels: usize,
    /// Plane detection settings.
    pub ransac: RansacParams,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            saturation_threshold: 250.0,
            diffuse_threshold: 240.0,
            min_diffuse_level: 10.0,
            min_saturated_pixels: 4,
            min_diffuse_pixels: 200,
            ransac: RansacParams::default(),
        }
    }
}

/// One diffuse pixel: its point on the plane and its grey intensity in [0, 1].
#[derive(Debug, Clone, Copy)]
struct DiffuseSample {
    point: Point3<f64>,
    intensity: f64,
}

/// Locate the light from a frame of a glossy plane. Errors (as [`Error::Calibration`]) name what
/// is missing: a highlight, a plane, or enough diffuse pixels.
pub fn calibrate_light(frame: &Frame, params: &CalibrationParams) -> Result<LightCalibration> {
    frame.check_sizes()?;
    let (w, h) = (frame.width(), frame.height());
    let grey: Vec<f64> = frame
        .rgb
        .data
        .par_chunks(3)
        .map(|c| (c[0] as f64 + c[1] as f64 + c[2] as f64) / 3.0)
        .collect();

    // 1. highlight
    let blob = largest_blob(&grey, w, h, params.saturation_threshold);
    if blob.len() < params.min_saturated_pixels.max(1) {
        let max = grey.iter().cloned().fold(0.0, f64::max);
        return Err(Error::Calibration(format!(
            "no highlight: {} pixels reach the saturation threshold T_s = {} (brightest grey \
             {max:.0}); use a glossy plane that shows the light's reflection, or lower \
             --saturation-threshold",
            blob.len(),
            params.saturation_threshold
        )));
    }
    let (su, sv) = blob.iter().fold((0.0, 0.0), |(a, b), &i| {
        (a + (i % w) as f64, b + (i / w) as f64)
    });
    let centroid = [su / blob.len() as f64, sv / blob.len() as f64];

    // 2. plane
    let cloud = OrganizedCloud::from_frame(frame);
    let fit = fit_plane_ransac(&cloud.points, &params.ransac).map_err(|e| {
        Error::Calibration(format!(
            "{e}; the calibration frame must show one plane filling most of the view"
        ))
    })?;
    let plane = fit.plane.oriented_towards(&Point3::origin());
    let cam = &frame.camera;
    let p_p = plane
        .intersect_ray_from_origin(&cam.ray(centroid[0], centroid[1]))
        .ok_or_else(|| {
            Error::Calibration(format!(
                "the highlight at pixel ({:.1}, {:.1}) does not lie on the plane",
                centroid[0], centroid[1]
            ))
        })?;
    let n_p = plane.normal;
    let v_p = -p_p.coords.normalize();
    // 3. eq. 5
    let l_p = 2.0 * n_p.dot(&v_p) * n_p - v_p;

    // 4. diffuse region, eq. 7 (plane inliers only)
    let thr = params.ransac.inlier_threshold_m;
    let candidates: Vec<DiffuseSample> = (0..w * h)
        .into_par_iter()
        .filter_map(|i| {
            let g = grey[i];
            if !(g >= params.min_diffuse_level && g < params.diffuse_threshold) {
                return None;
            }
            let q = cloud.points[i];
            if !crate::geometry::cloud::is_valid_point(&q) {
                return None;
            }
            let q = Point3::new(q.x as f64, q.y as f64, q.z as f64);
            if plane.signed_distance(&q).abs() > thr {
                return None;
            }
            let on_plane =
                plane.intersect_ray_from_origin(&cam.ray((i % w) as f64, (i / w) as f64))?;
            Some(DiffuseSample {
                point: on_plane,
                intensity: g / 255.0,
            })
        })
        .collect();
    if candidates.len() < params.min_diffuse_pixels {
        return Err(Error::Calibration(format!(
            "only {} diffuse plane pixels with {} <= grey < T_r = {} (need {}); raise \
             --diffuse-threshold or expose the plane brighter",
            candidates.len(),
            params.min_diffuse_level,
            params.diffuse_threshold,
            params.min_diffuse_pixels
        )));
    }

    // eqs. 8–9: scan, robust fit, drop outliers, final fit
    let scale = p_p.coords.norm();
    let (t_lo, t_hi) = (0.2 * scale, 5.0 * scale);
    let light_at = |t: f64| p_p.coords + l_p * t;
    let robust = |t: f64| robust_spread(&candidates, &n_p, &light_at(t));
    let t0 = minimise_log_scan(robust, t_lo, t_hi, 80);
    let kept = drop_outliers(&candidates, &n_p, &light_at(t0), 3.5);
    if kept.len() < params.min_diffuse_pixels {
        return Err(Error::Calibration(format!(
            "only {} of {} diffuse pixels fit one albedo; the plane must be of one uniform surface",
            kept.len(),
            candidates.len()
        )));
    }
    let lo = t0 / 1.5;
    let hi = (t0 * 1.5).min(t_hi);
    let t = minimise_log_scan(|t| relative_variance(&kept, &n_p, &light_at(t)), lo, hi, 40);
    if t <= t_lo * 1.01 || t >= t_hi * 0.99 {
        return Err(Error::Calibration(format!(
            "the light distance fit ran to the end of its range ({:.3}–{:.3} m): the diffuse \
             fall-off does not fit a point light",
            t_lo, t_hi
        )));
    }
    let s = light_at(t);
    let (mean, var) = mean_var(&kept, &n_p, &s);
    Ok(LightCalibration {
        position_m: [s.x, s.y, s.z],
        residual: var.max(0.0).sqrt() / mean,
        saturated_pixels: blob.len(),
        diffuse_pixels: kept.len(),
        diffuse_candidates: candidates.len(),
        highlight_pixel: centroid,
        highlight_point_m: [p_p.x, p_p.y, p_p.z],
        light_distance_m: t,
        plane_normal: [n_p.x, n_p.y, n_p.z],
        plane_offset_m: plane.offset,
        plane_rms_m: fit.rms_m,
        plane_inliers: fit.inliers.len(),
        kd_grey: mean,
        saturation_threshold: params.saturation_threshold,
        diffuse_threshold: params.diffuse_threshold,
    })
}

/// Eq. 9: `u = I r² / cos θ_i` of one sample for the light at `s`; NaN if the light is behind.
#[inline]
fn u_value(x: &DiffuseSample, n: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
    let l = s - x.point.coords;
    let r2 = l.norm_squared();
    let cos = n.dot(&l) / r2.sqrt();
    if cos > 1e-6 {
        x.intensity * r2 / cos
    } else {
        f64::NAN
    }
}

/// Mean and variance of u over the samples.
fn mean_var(samples: &[DiffuseSample], n: &Vector3<f64>, s: &Vector3<f64>) -> (f64, f64) {
    let (k, s1, s2) = samples
        .par_iter()
        .map(|x| {
            let u = u_value(x, n, s);
            if u.is_finite() {
                (1.0, u, u * u)
            } else {
                (0.0, 0.0, 0.0)
            }
        })
        // summed in sample order (not rayon's tree, which depends on the thread timing), so a
        // calibration gives the same light in every run
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    if k < samples.len() as f64 {
        return (f64::NAN, f64::INFINITY);
    }
    let mean = s1 / k;
    (mean, s2 / k - mean * mean)
}

/// Var(u) / mean(u)²: eq. 8 made independent of the scale of u.
fn relative_variance(samples: &[DiffuseSample], n: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
    let (m, v) = mean_var(samples, n, s);
    if m.is_finite() && m > 0.0 {
        v / (m * m)
    } else {
        f64::INFINITY
    }
}

/// Median and median absolute deviation of u.
fn median_mad(samples: &[DiffuseSample], n: &Vector3<f64>, s: &Vector3<f64>) -> Option<(f64, f64)> {
    let mut u: Vec<f64> = samples.par_iter().map(|x| u_value(x, n, s)).collect();
    if u.iter().any(|v| !v.is_finite()) || u.is_empty() {
        return None;
    }
    let mid = u.len() / 2;
    let (_, med, _) = u.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let med = *med;
    u.iter_mut().for_each(|v| *v = (*v - med).abs());
    let (_, mad, _) = u.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some((med, *mad))
}

/// MAD(u) / median(u): a spread that the specular tail cannot drag.
fn robust_spread(samples: &[DiffuseSample], n: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
    match median_mad(samples, n, s) {
        Some((med, mad)) if med > 0.0 => mad / med,
        _ => f64::INFINITY,
    }
}

/// The samples whose u lies within `k` robust standard deviations (1.4826 MAD) of the median.
fn drop_outliers(
    samples: &[DiffuseSample],
    n: &Vector3<f64>,
    s: &Vector3<f64>,
    k: f64,
) -> Vec<DiffuseSample> {
    let Some((med, mad)) = median_mad(samples, n, s) else {
        return Vec::new();
    };
    let limit = k * 1.4826 * mad.max(1e-12 * med);
    samples
        .par_iter()
        .copied()
        .filter(|x| (u_value(x, n, s) - med).abs() <= limit)
        .collect()
}

/// Minimum of `f` on [lo, hi]: a scan at `steps` log-spaced points, then golden-section search
/// between the neighbours of the best one.
fn minimise_log_scan(f: impl Fn(f64) -> f64, lo: f64, hi: f64, steps: usize) -> f64 {
    let ratio = (hi / lo).ln();
    let at = |k: usize| lo * (ratio * k as f64 / (steps - 1) as f64).exp();
    let (best, _) = (0..steps)
        .map(|k| (k, f(at(k))))
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let (mut a, mut b) = (at(best.saturating_sub(1)), at((best + 1).min(steps - 1)));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if (b - a).abs() < 1e-7 * (a + b) {
            break;
        }
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

/// Pixel indices of the largest 4-connected region with grey ≥ `threshold`.
fn largest_blob(grey: &[f64], w: usize, h: usize, threshold: f64) -> Vec<usize> {
    let mut seen = vec![false; w * h];
    let mut best: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if seen[start] || grey[start] < threshold {
            continue;
        }
        let mut blob = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            blob.push(i);
            let (u, v) = (i % w, i / w);
            let mut visit = |j: usize| {
                if !seen[j] && grey[j] >= threshold {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        if blob.len() > best.len() {
            best = blob;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::CameraIntrinsics;
    use crate::geometry::test_scene::PlaneScene;

    fn scene(light: [f64; 3], normal: Vector3<f64>, noise: Option<u64>) -> PlaneScene {
        PlaneScene {
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            point: Vector3::new(0.0, 0.0, 0.5),
            normal: normal.normalize(),
            light: Vector3::from(light),
            kd: [0.16, 0.13, 0.10],
            ks: 0.3,
            roughness: 0.06,
            depth_noise: noise,
            quantise_depth: true,
        }
    }

    #[test]
    fn locates_light_within_5_mm_on_glossy_plane_at_500_mm() {
        let cases = [
            ([0.08, 0.0, 0.0], Vector3::new(0.0, 0.0, -1.0), None),
            ([-0.05, 0.06, 0.01], Vector3::new(0.0, 0.0, -1.0), Some(5)),
            ([0.0, -0.10, 0.0], Vector3::new(0.1, 0.15, -1.0), Some(6)),
        ];
        for (light, normal, noise) in cases {
            let frame = scene(light, normal, noise).render();
            let cal = calibrate_light(&frame, &CalibrationParams::default()).unwrap();
            let err = (Vector3::from(cal.position_m) - Vector3::from(light)).norm();
            eprintln!(
                "light {light:?}: estimate {:.4?}, error {:.2} mm, residual {:.4}, {} saturated, {} diffuse",
                cal.position_m,
                err * 1e3,
                cal.residual,
                cal.saturated_pixels,
                cal.diffuse_pixels
            );
            assert!(
                err <= 0.005,
                "error {:.2} mm for light {light:?}",
                err * 1e3
            );
            assert!(cal.saturated_pixels > 0 && cal.diffuse_pixels > 100_000);
        }
    }

    #[test]
    fn no_highlight_is_a_clear_error() {
        let mut s = scene([0.08, 0.0, 0.0], Vector3::new(0.0, 0.0, -1.0), None);
        s.ks = 0.0;
        let e = calibrate_light(&s.render(), &CalibrationParams::default()).unwrap_err();
        assert!(e.to_string().contains("no highlight"), "{e}");
    }

    #[test]
    fn no_plane_is_a_clear_error() {
        let mut f = scene([0.08, 0.0, 0.0], Vector3::new(0.0, 0.0, -1.0), None).render();
        f.depth.data.iter_mut().for_each(|z| *z = 0.0);
        let e = calibrate_light(&f, &CalibrationParams::default()).unwrap_err();
        assert!(e.to_string().contains("no plane"), "{e}");
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let t = minimise_log_scan(|t| (t - 0.37).powi(2), 0.1, 3.0, 30);
        assert!((t - 0.37).abs() < 1e-6);
    }
}
