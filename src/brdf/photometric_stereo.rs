//! Photometric stereo after Woodham (paper 2, section 2.2, and 3.2.2): with pixel values
//! `I_k = α E_k (l_k · n)` under lights of direction `l_k` and intensity `E_k`, the scaled normal
//! `g = α n` is the least-squares solution of `(Σ E_k² l_k l_kᵀ) g = Σ E_k I_k l_k`; the albedo is
//! `α = |g|`, the normal `n = g/|g|` (optical frame, pointing away from the surface).
//!
//! Shadowed and saturated samples are left out by the caller (NaN or below a threshold); the
//! brightest samples can be trimmed to keep specular highlights out of the first estimate.
//! [`corrected_normal`] re-solves with values corrected by a fitted Ashikhmin–Shirley model
//! (specular part subtracted, diffuse fall-off `1 − (1 − n·l/2)⁵` divided out), which makes the
//! Lambertian assumption hold for that model; alternating it with the BRDF fit removes the bias
//! that highlights and the non-Lambertian diffuse term put into the plain estimate.

use nalgebra::{Matrix3, Vector3};

use super::ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
use super::fit::LightSample;

/// A normal and albedo estimated by photometric stereo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalEstimate {
    /// Unit normal, optical frame, pointing away from the surface.
    pub normal: Vector3<f64>,
    /// Albedo `α` (pixel value of the surface facing a light of intensity 1).
    pub albedo: f64,
    /// Number of samples used.
    pub lights_used: usize,
}

/// Smallest accepted ratio of the smallest to the largest eigenvalue of `Σ E² l lᵀ` (lights must
/// not be (nearly) coplanar).
const MIN_CONDITION: f64 = 1e-6;

/// Woodham's least-squares normal from `(direction, intensity, value)` of the usable samples.
/// `None` with fewer than 3 samples, lights (nearly) coplanar, or a zero solution.
pub fn woodham<'a>(samples: impl IntoIterator<Item = &'a LightSample>) -> Option<NormalEstimate> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    let mut n = 0usize;
    for s in samples {
        let el = s.light_dir * s.intensity;
        a.ger(1.0, &el, &el, 1.0);
        b += el * s.value;
        n += 1;
    }
    solve(a, b, n)
}

fn solve(a: Matrix3<f64>, b: Vector3<f64>, n: usize) -> Option<NormalEstimate> {
    if n < 3 {
        return None;
    }
    let eig = a.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    if hi.is_nan() || hi <= 0.0 || lo < MIN_CONDITION * hi {
        return None;
    }
    let g = a.cholesky()?.solve(&b);
    let albedo = g.norm();
    if !(albedo.is_finite() && albedo > 0.0) {
        return None;
    }
    Some(NormalEstimate {
        normal: g / albedo,
        albedo,
        lights_used: n,
    })
}

/// Woodham's estimate after leaving out the brightest `trim_fraction` of the samples (specular
/// highlights), keeping at least 3.
pub fn woodham_trimmed(samples: &[LightSample], trim_fraction: f64) -> Option<NormalEstimate> {
    let n = samples.len();
    let drop =
        ((n as f64 * trim_fraction.clamp(0.0, 1.0)).floor() as usize).min(n.saturating_sub(3));
    if drop == 0 {
        return woodham(samples);
    }
    // The value at rank n − drop: samples at or above it (first `drop` of them) are left out.
    let mut values: Vec<f64> = samples.iter().map(|s| s.value).collect();
    let k = n - drop;
    values.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    let cut = values[k];
    let mut left = drop;
    woodham(samples.iter().filter(|s| {
        if s.value >= cut && left > 0 {
            left -= 1;
            false
        } else {
            true
        }
    }))
}

/// Re-estimate the normal with values corrected by the model `params` at the current normal:
/// `I′_k = (I_k − specular_k) / ((1 − (1 − n·l_k/2)⁵) / (31/32))`. Samples below the current
/// tangent plane are left out.
pub fn corrected_normal(
    samples: &[LightSample],
    frame: &TangentFrame,
    params: &BrdfParams,
) -> Option<NormalEstimate> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    let mut n = 0usize;
    for s in samples {
        let Some(t) = SampleTerms::new(frame, &s.light_dir, &s.view_dir, s.intensity) else {
            continue;
        };
        let (spec, _) = t.parts(params);
        let nl = t.cos_i;
        let shape = (1.0 - (1.0 - nl / 2.0).powi(5)) / (31.0 / 32.0);
        let value = (s.value - spec) / shape;
        let el = s.light_dir * s.intensity;
        a.ger(1.0, &el, &el, 1.0);
        b += el * value;
        n += 1;
    }
    solve(a, b, n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::ashikhmin_shirley::pixel_value;
    use crate::brdf::test_lights::ring_lights;

    /// Directions of a 42-LED hemisphere (rows at 20°, 35°, 50°, 65° from the axis).
    fn lights() -> Vec<Vector3<f64>> {
        ring_lights(&[(20.0, 6), (35.0, 10), (50.0, 12), (65.0, 14)], 0.25)
    }

    #[test]
    fn lambertian_normal_and_albedo_are_exact() {
        let n = Vector3::new(0.2, -0.1, -1.0).normalize();
        let v = Vector3::new(0.0, 0.0, -1.0);
        let samples: Vec<LightSample> = lights()
            .into_iter()
            .filter(|l| l.dot(&n) > 0.0)
            .map(|l| LightSample {
                light_dir: l,
                view_dir: v,
                intensity: 0.7,
                value: 0.6 * 0.7 * l.dot(&n),
            })
            .collect();
        let e = woodham(&samples).unwrap();
        assert!((e.normal - n).norm() < 1e-12);
        assert!((e.albedo - 0.6).abs() < 1e-12);
    }

    #[test]
    fn coplanar_or_too_few_lights_are_rejected() {
        let v = Vector3::new(0.0, 0.0, -1.0);
        let s = |l: Vector3<f64>| LightSample {
            light_dir: l.normalize(),
            view_dir: v,
            intensity: 1.0,
            value: 0.5,
        };
        assert!(woodham(&[
            s(Vector3::new(0.0, 0.1, -1.0)),
            s(Vector3::new(0.1, 0.0, -1.0))
        ])
        .is_none());
        // Three lights in one plane through the origin.
        let coplanar = [
            s(Vector3::new(1.0, 0.0, -1.0)),
            s(Vector3::new(-1.0, 0.0, -1.0)),
            s(Vector3::new(0.0, 0.0, -1.0)),
        ];
        assert!(woodham(&coplanar).is_none());
    }

    #[test]
    fn model_correction_removes_the_bias_of_a_glossy_tilted_surface() {
        let n = Vector3::new(0.15, 0.1, -1.0).normalize();
        let frame = TangentFrame::for_image(n);
        let p = BrdfParams {
            rs: 0.2,
            rd: 0.4,
            nx: 20.0,
            ny: 20.0,
        };
        let v = Vector3::new(0.0, 0.0, -1.0);
        let samples: Vec<LightSample> = lights()
            .into_iter()
            .map(|l| LightSample {
                light_dir: l,
                view_dir: v,
                intensity: 1.0,
                value: pixel_value(&p, &frame, &l, &v, 1.0),
            })
            .filter(|s| s.value > 0.0)
            .collect();
        let plain = woodham(&samples).unwrap();
        let err_plain = plain.normal.angle(&n).to_degrees();
        let corrected = corrected_normal(&samples, &frame, &p).unwrap();
        let err_corr = corrected.normal.angle(&n).to_degrees();
        assert!(
            err_plain > 0.5,
            "plain estimate unexpectedly unbiased: {err_plain}"
        );
        assert!(err_corr < 1e-6, "{err_corr}");
        // Albedo of the corrected estimate: 28/23 R_d (1 − R_s) (31/32)(1 − (1 − n·v/2)⁵).
        let nv = n.dot(&v);
        let want = 28.0 / 23.0 * 0.4 * 0.8 * (31.0 / 32.0) * (1.0 - (1.0 - nv / 2.0).powi(5));
        assert!((corrected.albedo - want).abs() < 1e-9);
        let trimmed = woodham_trimmed(&samples, 0.25).unwrap();
        assert!(trimmed.normal.angle(&n).to_degrees() < err_plain);
    }
}
