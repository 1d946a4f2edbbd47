//! The per-surfel BRDF fit of a surface map (issue 7, part 5; neither paper does it): a robot sweep
//! sees each surfel under many light and view directions, and the map keeps a bounded set of
//! reflectance samples per surfel ([`crate::map::ReflectanceSample`], URDF root frame). Each
//! sample becomes a [`LightSample`] — value = Rec. 709 luminance of its linear RGB (or one
//! channel), light intensity `E = light_intensity / r²` with `r` the surfel–light distance in
//! metres — and the Ashikhmin–Shirley model (paper 2, section 2.1) is fitted by the bounded
//! cosine-weighted least squares of paper 2, section 3.2.3 ([`super::fit`]) in the tangent frame
//! of the surfel: its fused normal (the map's, from depth, not re-estimated), and `s_x` along a
//! reference direction of the structure's geometry projected onto the tangent plane — by default
//! the principal axis of the map's surfel positions ([`principal_axes`]: the long axis of a beam or
//! a channel), the second principal axis where the first is within 12° of the normal.
//!
//! **Which surfels are fitted.** A sample is usable when no channel is saturated (all < 1), its
//! value is above `dark_threshold` (shadowed otherwise), and the light and the camera are both
//! above the tangent plane. A surfel is fitted when it has at least `fit.min_samples` usable
//! samples *and* their half-vectors `h = (l + v)/‖l + v‖` spread over at least `min_spread_deg`
//! (the largest angle between two of them): with the light beside the camera `h` is nearly the
//! view direction, so a surfel seen from one direction only has nothing to separate the diffuse
//! part from the lobe. Other surfels get no parameters ([`SurfelBrdf::fit`] is `None`; NaN in the
//! PLY) but keep their usable-sample count and spread.
//!
//! **When the lobe counts.** The specular parameters of the best fit are kept only when the lobe
//! is resolved: `R_s ≥ 0.005`, `max(n_x, n_y) ≥ 1` (a "lobe" broader than a cosine only stands in
//! for the shape of the diffuse term — on a Lambertian surface the fit otherwise trades R_d for
//! R_s ≈ 0.7 with n ≈ 0 at a lower residual), and its fall-off is sampled: at least two usable
//! samples see the lobe at half its peak or more and at least two at a quarter or less
//! (`(n·h)^(…)` of the fit; otherwise R_s and the exponents are not determined by the data — a
//! lobe covering every sample is again a change of the diffuse shape). Where it is not, the surfel is fitted diffuse-only (R_s = 0, closed-form R_d of the same
//! cosine-weighted error) and its exponents are NaN ([`SurfelBrdf::lobe`] false).
//!
//! **Units of the light.** The model's pixel value is `i = E π f_r cos θ_i` with `E` in the units
//! of the samples (linear 8-bit value / 255), so `light_intensity` is the value a white Lambertian
//! surface facing the light at 1 m would have — the same units as K_d (`I r² / cos θ_i`, paper 1
//! eq. 10, intensity · m²): a Lambertian surface of albedo ρ has `K_d = light_intensity · ρ`. The
//! light calibration measures exactly this product on its plane (`kd_grey` of `light.json`, the
//! mean-of-channels K_d of the diffuse plane pixels), so with the calibration target's known
//! albedo ρ_t, `light_intensity = kd_grey / ρ_t` ([`LightScale::from_calibration`]). It cannot be
//! fitted per surfel (it trades against R_d and R_s). Without a target albedo the scale is 1
//! ([`LightScale::unit`]) and R_d, R_s come out in K_d units (intensity · m²), directly comparable
//! with the K_d columns of the export but not absolute reflectances.
//!
//! **Against the simulator** (paper 1's Torrance–Sparrow, `src/sim/material.rs`): the model
//! differs, so only comparable quantities are compared. Its Lambertian albedo `k_d` corresponds
//! to the R_d that the model's (non-Lambertian) diffuse term fits to a Lambertian surface at the
//! same sample geometry ([`lambertian_rd`], 0.88–0.99 · k_d for incidences 0–40°); a Gaussian
//! facet lobe of spread σ corresponds to exponents `n_x = n_y ≈ 1/σ²` (`cosⁿ α ≈ exp(−n α²/2)`)
//! and peak height `k_s` to `R_s ≈ 8 k_s / (n + 1)` ([`torrance_sparrow_equivalent`]).

use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
use super::fit::{fit_samples, fit_terms, push_usable_terms, BrdfFit, FitOptions, LightSample};
use super::stack::Channel;
use crate::error::{Error, Result};
use crate::map::{ReflectanceSample, Surfel, SurfelMap};

/// Settings of the per-surfel fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfelFitOptions {
    /// The fit (its `min_samples` is the least number of usable samples a surfel needs).
    pub fit: FitOptions,
    /// Light intensity at 1 m: the pixel value (0–1) of a white Lambertian surface facing the
    /// light at 1 m distance (see the module doc and [`LightScale`]).
    pub light_intensity: f64,
    /// Which colour channel is fitted.
    pub channel: Channel,
    /// Samples at or below this value count as shadowed.
    pub dark_threshold: f64,
    /// Least angle between the most different half-vectors of the usable samples, degrees.
    pub min_spread_deg: f64,
}

impl Default for SurfelFitOptions {
    fn default() -> Self {
        SurfelFitOptions {
            fit: FitOptions {
                min_samples: 8,
                ..FitOptions::default()
            },
            light_intensity: 1.0,
            channel: Channel::Luminance,
            dark_threshold: 0.005,
            min_spread_deg: 10.0,
        }
    }
}

/// Where the light intensity scale of the fit comes from (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightScale {
    /// Light intensity at 1 m in sample units (value of a white Lambertian surface facing the
    /// light at 1 m).
    pub intensity: f64,
    /// How it was obtained, for the outputs.
    pub source: String,
}

impl LightScale {
    /// Scale 1: R_d and R_s in K_d units (intensity · m²), not absolute reflectances.
    pub fn unit() -> Self {
        LightScale {
            intensity: 1.0,
            source: "unit scale (no light intensity given): R_d and R_s are in K_d units, \
                     intensity·m²"
                .into(),
        }
    }

    /// A scale given directly (e.g. `--light-intensity`).
    pub fn given(intensity: f64) -> Result<Self> {
        if !(intensity.is_finite() && intensity > 0.0) {
            return Err(Error::InvalidInput(format!(
                "light intensity {intensity} must be a positive number (the 0-1 pixel value of a \
                 white Lambertian surface facing the light at 1 m)"
            )));
        }
        Ok(LightScale {
            intensity,
            source: format!("given: {intensity}"),
        })
    }

    /// The scale from a light calibration (`light.json` of `surfmap calibrate`, its `kd_grey`)
    /// and the diffuse albedo of the calibration target (mean of its linear R, G, B):
    /// `kd_grey / target_albedo`.
    pub fn from_calibration(path: &Path, target_albedo: f64) -> Result<Self> {
        if !(target_albedo.is_finite() && target_albedo > 0.0 && target_albedo <= 1.0) {
            return Err(Error::InvalidInput(format!(
                "calibration target albedo {target_albedo} must be in (0, 1]"
            )));
        }
        let v: serde_json::Value = crate::atomic::read_json(path)?;
        let kd = v.get("kd_grey").and_then(|k| k.as_f64()).ok_or_else(|| {
            Error::invalid_file(
                path,
                "no numeric \"kd_grey\" key (expected the light.json of surfmap calibrate)",
            )
        })?;
        if !(kd.is_finite() && kd > 0.0) {
            return Err(Error::invalid_file(
                path,
                format!("\"kd_grey\" is {kd}, expected a positive K_d of the calibration plane"),
            ));
        }
        Ok(LightScale {
            intensity: kd / target_albedo,
            source: format!(
                "{}: kd_grey {kd:.6} / calibration target albedo {target_albedo}",
                path.display()
            ),
        })
    }
}

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// The usable [`LightSample`]s of a surfel's map samples (before the tangent-plane test).
pub fn light_samples(samples: &[ReflectanceSample], opts: &SurfelFitOptions) -> Vec<LightSample> {
    samples
        .iter()
        .filter(|s| s.intensity().iter().all(|&c| c < 1.0) && s.light_distance_m() > 0.0)
        .filter_map(|s| {
            let [r, g, b] = s.intensity().map(|c| c as f64);
            let value = match opts.channel {
                Channel::Luminance => 0.2126 * r + 0.7152 * g + 0.0722 * b,
                Channel::Red => r,
                Channel::Green => g,
                Channel::Blue => b,
            };
            let (l, v) = (v3(s.light_dir()), v3(s.view_dir()));
            if value.is_nan() || value <= opts.dark_threshold || l.norm() < 0.5 || v.norm() < 0.5 {
                return None;
            }
            let d = s.light_distance_m() as f64;
            Some(LightSample {
                light_dir: l.normalize(),
                view_dir: v.normalize(),
                intensity: opts.light_intensity / (d * d),
                value,
            })
        })
        .collect()
}

/// The largest angle between the half-vectors of two samples, degrees (0 for fewer than two).
pub fn half_vector_spread_deg(samples: &[LightSample]) -> f64 {
    let h: Vec<Vector3<f64>> = samples
        .iter()
        .filter_map(|s| (s.light_dir + s.view_dir).try_normalize(1e-12))
        .collect();
    let mut min_cos = 1.0f64;
    for (i, a) in h.iter().enumerate() {
        for b in &h[i + 1..] {
            min_cos = min_cos.min(a.dot(b));
        }
    }
    min_cos.clamp(-1.0, 1.0).acos().to_degrees()
}

/// The outcome of the fit of one surfel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurfelBrdf {
    /// The fit, `None` when the surfel has too few or too poorly spread usable samples.
    pub fit: Option<BrdfFit>,
    /// Usable samples (unsaturated, lit, light and camera above the tangent plane).
    pub usable_samples: usize,
    /// Spread of their half-vectors, degrees ([`half_vector_spread_deg`]).
    pub spread_deg: f64,
    /// Whether the specular lobe is resolved (else R_s = 0 and the exponents are NaN).
    pub lobe: bool,
}

/// Whether the lobe of `p` is resolved by `terms` (module doc).
fn lobe_resolved(p: &BrdfParams, terms: &[SampleTerms]) -> bool {
    if p.rs < 0.005 || p.nx.max(p.ny) < 1.0 {
        return false;
    }
    let ln2 = std::f64::consts::LN_2;
    let (mut inside, mut outside) = (0, 0);
    for t in terms {
        let ln_lobe = p.nx * t.wx + p.ny * t.wy;
        inside += (ln_lobe >= -ln2) as usize;
        outside += (ln_lobe <= -2.0 * ln2) as usize;
    }
    inside >= 2 && outside >= 2
}

/// The diffuse-only fit (R_s = 0): closed-form R_d minimising the cosine-weighted error, clamped
/// to [0, 1], exponents NaN.
fn diffuse_only(terms: &[SampleTerms], values: &[f64]) -> BrdfFit {
    let (mut num, mut den) = (0.0, 0.0);
    for (t, v) in terms.iter().zip(values) {
        let (w2, m) = (t.cos_i * t.cos_i, t.g * t.a);
        num += w2 * v * m;
        den += w2 * m * m;
    }
    let rd = if den > 0.0 {
        (num / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let sse: f64 = terms
        .iter()
        .zip(values)
        .map(|(t, v)| ((t.g * t.a * rd - v) * t.cos_i).powi(2))
        .sum();
    BrdfFit {
        params: BrdfParams {
            rs: 0.0,
            rd,
            nx: f64::NAN,
            ny: f64::NAN,
        },
        rms_error: (sse / terms.len().max(1) as f64).sqrt(),
        repeatability: 1.0,
        samples: terms.len(),
    }
}

/// Fit the model to usable `samples` in `frame` under the rule of the module doc; `stream`
/// seeds the random starts (e.g. the voxel key), so the result does not depend on thread order.
pub fn fit_light_samples(
    samples: &[LightSample],
    frame: &TangentFrame,
    opts: &SurfelFitOptions,
    stream: u64,
) -> SurfelBrdf {
    let mut terms = Vec::with_capacity(samples.len());
    let mut values = Vec::with_capacity(samples.len());
    let mut kept = Vec::with_capacity(samples.len());
    push_usable_terms(samples, frame, &mut terms, &mut values, |s| kept.push(*s));
    let spread_deg = half_vector_spread_deg(&kept);
    let full = if kept.len() >= opts.fit.min_samples && spread_deg >= opts.min_spread_deg {
        fit_terms(&terms, &values, &opts.fit, stream, None)
    } else {
        None
    };
    let lobe = full.is_some_and(|f| lobe_resolved(&f.params, &terms));
    let fit = match full {
        Some(f) if lobe => Some(f),
        Some(_) => Some(diffuse_only(&terms, &values)),
        None => None,
    };
    SurfelBrdf {
        fit,
        usable_samples: kept.len(),
        spread_deg,
        lobe,
    }
}

/// Fit the model to map samples of a surface point with unit `normal` (root frame); `s_x`
/// follows `tangent_reference`. `None` with too few usable samples (the spread rule is not
/// applied here; see [`fit_light_samples`]).
pub fn fit_map_samples(
    samples: &[ReflectanceSample],
    normal: &Vector3<f64>,
    tangent_reference: &Vector3<f64>,
    opts: &SurfelFitOptions,
) -> Option<BrdfFit> {
    let frame = TangentFrame::from_normal(*normal, *tangent_reference);
    fit_samples(&light_samples(samples, opts), &frame, &opts.fit)
}

/// Fit the model to a surfel of the map (its fused normal and kept samples).
pub fn fit_surfel(
    surfel: &Surfel,
    tangent_reference: &Vector3<f64>,
    opts: &SurfelFitOptions,
) -> Option<BrdfFit> {
    fit_map_samples(&surfel.samples, &surfel.normal(), tangent_reference, opts)
}

/// The two reference directions of the tangent frames: the first and second principal axes of
/// the surfel positions (eigenvectors of their covariance with the largest eigenvalues), each
/// signed so that its largest component is positive. Falls back to root x and y for fewer than
/// three surfels or a degenerate spread.
pub fn principal_axes(map: &SurfelMap) -> [Vector3<f64>; 2] {
    let n = map.len();
    let fallback = [Vector3::x(), Vector3::y()];
    if n < 3 {
        return fallback;
    }
    let mean = map
        .surfels()
        .iter()
        .fold(Vector3::zeros(), |a, s| a + s.position().coords)
        / n as f64;
    let cov = map.surfels().iter().fold(Matrix3::zeros(), |a, s| {
        let d = s.position().coords - mean;
        a + d * d.transpose()
    }) / n as f64;
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    if eig.eigenvalues[order[1]].is_nan() || eig.eigenvalues[order[1]] <= 1e-12 {
        return fallback;
    }
    let signed = |v: Vector3<f64>| {
        let i = v.iamax();
        if v[i] < 0.0 {
            -v
        } else {
            v
        }
    };
    [
        signed(eig.eigenvectors.column(order[0]).into_owned()),
        signed(eig.eigenvectors.column(order[1]).into_owned()),
    ]
}

/// The tangent frame of a surfel with unit `normal`: `s_x` along `axes[0]` projected onto the
/// tangent plane, or along `axes[1]` when `axes[0]` is within 12° of the normal.
pub fn surfel_frame(normal: &Vector3<f64>, axes: &[Vector3<f64>; 2]) -> TangentFrame {
    let n = normal.normalize();
    let tangential = |a: &Vector3<f64>| (a - n * n.dot(a)).norm();
    let reference = if tangential(&axes[0]) >= 12f64.to_radians().sin() {
        axes[0]
    } else {
        axes[1]
    };
    TangentFrame::from_normal(n, reference)
}

/// Fit every surfel of `map` (in parallel), in the map's surfel order, with the tangent frames
/// of [`surfel_frame`] for `axes`.
pub fn fit_map(
    map: &SurfelMap,
    axes: &[Vector3<f64>; 2],
    opts: &SurfelFitOptions,
) -> Vec<SurfelBrdf> {
    map.surfels()
        .par_iter()
        .map(|s| {
            let frame = surfel_frame(&s.normal(), axes);
            fit_light_samples(&light_samples(&s.samples, opts), &frame, opts, s.key.pack())
        })
        .collect()
}

/// The R_d the model's diffuse term fits (with R_s = 0, cosine-weighted least squares as in the
/// fit) to an ideal Lambertian surface of albedo `albedo` seen at the geometries of `samples`
/// (their values are ignored) — with a lobe, compare it with the effective diffuse reflectance
/// `R_d (1 − R_s)` of the model: `R_d = ρ Σ c⁴ A / Σ c⁴ A²` with `c = cos θ_i` and
/// `A = 28/(23π)·π·(1 − (1 − n·l/2)⁵)(1 − (1 − n·v/2)⁵)` the diffuse term per unit R_d. This is
/// what a Lambertian simulator's albedo corresponds to. NaN when no sample is above the plane.
pub fn lambertian_rd(albedo: f64, samples: &[LightSample], frame: &TangentFrame) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for s in samples {
        if let Some(t) = SampleTerms::new(frame, &s.light_dir, &s.view_dir, 1.0) {
            let c = t.cos_i;
            let a = std::f64::consts::PI * t.a;
            // model i = E c A R_d, Lambertian i = E c ρ; error weighted by c.
            num += c.powi(4) * a;
            den += c.powi(4) * a * a;
        }
    }
    if den > 0.0 {
        albedo * num / den
    } else {
        f64::NAN
    }
}

/// The isotropic Ashikhmin–Shirley lobe comparable with a Torrance–Sparrow lobe of peak `k_s`
/// and facet spread `sigma_rad` (paper 1, eq. 1): `n = 1/σ²`, `R_s = 8 k_s / (n + 1)` (equal peak
/// height near normal incidence with the light beside the camera), `R_d = 0` (see
/// [`lambertian_rd`] for the diffuse part).
pub fn torrance_sparrow_equivalent(k_s: f64, sigma_rad: f64) -> BrdfParams {
    let n = 1.0 / (sigma_rad * sigma_rad);
    BrdfParams {
        rs: (8.0 * k_s / (n + 1.0)).min(1.0),
        rd: 0.0,
        nx: n,
        ny: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::ashikhmin_shirley::{pixel_value, BrdfParams};
    use crate::rng::SplitMix64;

    #[test]
    fn recovers_parameters_from_sweep_like_samples() {
        // A surfel facing +z of the root frame, seen from 40 random camera poses on the
        // hemisphere with the light 6 cm beside the camera, at 0.4–0.8 m.
        let normal = Vector3::new(0.0, 0.0, 1.0);
        let axis = Vector3::new(1.0, 0.0, 0.0);
        let truth = BrdfParams {
            rs: 0.2,
            rd: 0.35,
            nx: 12.0,
            ny: 30.0,
        };
        let frame = TangentFrame::from_normal(normal, axis);
        let mut rng = SplitMix64::new(11);
        let power = 0.3; // white Lambertian at 1 m facing the light: 0.3
        let mut samples = Vec::new();
        for k in 0..40 {
            let theta = rng.range(0.0, 55f64.to_radians());
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let dist = rng.range(0.4, 0.8);
            let cam = Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ) * dist;
            let side = Vector3::new(-phi.sin(), phi.cos(), 0.0) * 0.06;
            let light = cam + side;
            let (l, v) = (light.normalize(), cam.normalize());
            let e = power / light.norm_squared();
            let value = pixel_value(&truth, &frame, &l, &v, e);
            samples.push(ReflectanceSample::new(
                [l.x as f32, l.y as f32, l.z as f32],
                [v.x as f32, v.y as f32, v.z as f32],
                light.norm() as f32,
                [value as f32; 3],
                k,
            ));
        }
        let opts = SurfelFitOptions {
            light_intensity: power,
            fit: FitOptions {
                starts: 4,
                ..FitOptions::default()
            },
            ..SurfelFitOptions::default()
        };
        let fit = fit_map_samples(&samples, &normal, &axis, &opts).unwrap();
        let p = fit.params;
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(p.rd, truth.rd) < 0.01, "{p:?}");
        assert!(rel(p.rs, truth.rs) < 0.02, "{p:?}");
        assert!(
            rel(p.nx, truth.nx) < 0.05 && rel(p.ny, truth.ny) < 0.05,
            "{p:?}"
        );
        assert!(fit.samples >= 30);
    }

    #[test]
    fn saturated_and_dark_samples_are_left_out() {
        let s = |i: f32| ReflectanceSample::new([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.5, [i; 3], 0);
        let kept = light_samples(&[s(1.0), s(0.001), s(0.4)], &SurfelFitOptions::default());
        assert_eq!(kept.len(), 1);
        assert!((kept[0].intensity - 4.0).abs() < 1e-9);
    }

    fn sample_at(theta_deg: f64, phi_deg: f64, value: f64) -> LightSample {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        let d = Vector3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
        LightSample {
            light_dir: d,
            view_dir: d,
            intensity: 1.0,
            value,
        }
    }

    #[test]
    fn half_vector_spread_is_the_widest_pair() {
        let s = [
            sample_at(0.0, 0.0, 0.1),
            sample_at(12.0, 0.0, 0.1),
            sample_at(8.0, 180.0, 0.1),
        ];
        assert!((half_vector_spread_deg(&s) - 20.0).abs() < 1e-9);
        assert_eq!(half_vector_spread_deg(&s[..1]), 0.0);
    }

    #[test]
    fn one_direction_or_too_few_samples_is_not_fitted() {
        let frame = TangentFrame::from_normal(Vector3::z(), Vector3::x());
        let opts = SurfelFitOptions::default();
        // 12 samples within 4° of each other: enough samples, too little spread.
        let narrow: Vec<LightSample> = (0..12)
            .map(|k| sample_at(2.0, 30.0 * k as f64, 0.2))
            .collect();
        let r = fit_light_samples(&narrow, &frame, &opts, 1);
        assert!(r.fit.is_none());
        assert_eq!(r.usable_samples, 12);
        assert!(r.spread_deg < 4.1);
        // 7 well-spread samples: one short of the default 8.
        let few: Vec<LightSample> = (0..7)
            .map(|k| sample_at(5.0 * k as f64, 50.0 * k as f64, 0.2))
            .collect();
        assert!(fit_light_samples(&few, &frame, &opts, 1).fit.is_none());
        // samples below the tangent plane are not usable
        let below = [sample_at(100.0, 0.0, 0.2)];
        assert_eq!(
            fit_light_samples(&below, &frame, &opts, 1).usable_samples,
            0
        );
    }

    #[test]
    fn lambertian_rd_hand_computed_at_normal_incidence() {
        // n·l = n·v = 1: A = 28/23 (31/32)², so R_d = ρ / A.
        let frame = TangentFrame::from_normal(Vector3::z(), Vector3::x());
        let a = 28.0 / 23.0 * (31.0f64 / 32.0).powi(2);
        let rd = lambertian_rd(0.3, &[sample_at(0.0, 0.0, 0.0)], &frame);
        assert!((rd - 0.3 / a).abs() < 1e-12, "{rd}");
        // grazing samples make the diffuse term smaller, so R_d grows towards ρ
        let wide = [sample_at(0.0, 0.0, 0.0), sample_at(40.0, 0.0, 0.0)];
        assert!(lambertian_rd(0.3, &wide, &frame) > rd);
    }

    #[test]
    fn torrance_sparrow_equivalent_matches_the_lobe_near_its_peak() {
        // Light beside the camera (retro-reflection): TS k_s / cos θ_r exp(−α²/2σ²) against the
        // specular part of the equivalent model, α = θ_r = θ.
        let (ks, sigma) = (0.05, 0.2);
        let p = torrance_sparrow_equivalent(ks, sigma);
        assert!((p.nx - 25.0).abs() < 1e-12 && (p.rs - 8.0 * 0.05 / 26.0).abs() < 1e-12);
        let frame = TangentFrame::from_normal(Vector3::z(), Vector3::x());
        for theta in [0.0f64, 5.0, 10.0] {
            let s = sample_at(theta, 20.0, 0.0);
            let t = SampleTerms::new(&frame, &s.light_dir, &s.view_dir, 1.0).unwrap();
            let (spec, _) = t.parts(&p);
            let a = theta.to_radians();
            let ts = ks / a.cos() * (-a * a / (2.0 * sigma * sigma)).exp();
            assert!((spec / ts - 1.0).abs() < 0.03, "θ {theta}: {spec} vs {ts}");
        }
    }

    #[test]
    fn light_scale_from_calibration_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("light.json");
        std::fs::write(&p, r#"{"position_m":[0.06,-0.04,0.0],"kd_grey":0.0963}"#).unwrap();
        let s = LightScale::from_calibration(&p, 0.2733).unwrap();
        assert!((s.intensity - 0.0963 / 0.2733).abs() < 1e-12);
        assert!(s.source.contains("light.json"));
        std::fs::write(&p, r#"{"position_m":[0.06,-0.04,0.0]}"#).unwrap();
        let e = LightScale::from_calibration(&p, 0.27)
            .unwrap_err()
            .to_string();
        assert!(e.contains("light.json") && e.contains("kd_grey"), "{e}");
        assert!(LightScale::from_calibration(&p, 0.0).is_err());
        assert!(LightScale::given(-1.0).is_err());
        assert_eq!(LightScale::given(0.35).unwrap().intensity, 0.35);
    }

    #[test]
    fn surfel_frame_falls_back_to_the_second_axis() {
        let axes = [Vector3::y(), Vector3::z()];
        // a web facing −x: s_x along the beam (y)
        let f = surfel_frame(&-Vector3::x(), &axes);
        assert!((f.tangent_x - Vector3::y()).norm() < 1e-12);
        // a face whose normal is the beam axis: s_x along the second axis
        let g = surfel_frame(&Vector3::new(0.0, 1.0, 0.1), &axes);
        assert!(g.tangent_x.dot(&Vector3::z()) > 0.99);
    }

    /// Sweep-like samples of a surface facing +z: cameras uniformly 0–40° off the normal (so some
    /// are inside a lobe of n ≈ 30, some outside), the light beside the camera, values from
    /// `value(l, v, e)`.
    fn sweep_samples(value: impl Fn(&Vector3<f64>, &Vector3<f64>, f64) -> f64) -> Vec<LightSample> {
        let mut rng = SplitMix64::new(5);
        (0..16)
            .map(|_| {
                let theta = 40f64.to_radians() * rng.range(0.0, 1.0);
                let phi = rng.range(0.0, std::f64::consts::TAU);
                let cam = Vector3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                ) * 0.6;
                let light = cam + Vector3::new(-phi.sin(), phi.cos(), 0.0) * 0.06;
                let (l, v) = (light.normalize(), cam.normalize());
                let e = 0.35 / light.norm_squared();
                LightSample {
                    light_dir: l,
                    view_dir: v,
                    intensity: e,
                    value: value(&l, &v, e),
                }
            })
            .collect()
    }

    #[test]
    fn lambertian_surface_is_fitted_diffuse_only_and_a_glossy_one_keeps_its_lobe() {
        let frame = TangentFrame::from_normal(Vector3::z(), Vector3::x());
        let opts = SurfelFitOptions::default();
        // Lambert, albedo 0.3: i = E ρ cos θ_i
        let lambert = sweep_samples(|l, _, e| e * 0.3 * l.z);
        let r = fit_light_samples(&lambert, &frame, &opts, 3);
        let f = r.fit.unwrap();
        assert!(!r.lobe, "{f:?}");
        assert_eq!(f.params.rs, 0.0);
        assert!(f.params.nx.is_nan() && f.params.ny.is_nan());
        let want = lambertian_rd(0.3, &lambert, &frame);
        assert!(
            (f.params.rd - want).abs() < 1e-9,
            "{} vs {want}",
            f.params.rd
        );
        // the model's own glossy lobe is resolved and recovered
        let truth = BrdfParams {
            rs: 0.1,
            rd: 0.3,
            nx: 20.0,
            ny: 40.0,
        };
        let glossy = sweep_samples(|l, v, e| pixel_value(&truth, &frame, l, v, e));
        let r = fit_light_samples(&glossy, &frame, &opts, 3);
        let p = r.fit.unwrap().params;
        assert!(r.lobe);
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(p.rd, 0.3) < 0.01 && rel(p.rs, 0.1) < 0.02, "{p:?}");
        assert!(rel(p.nx, 20.0) < 0.05 && rel(p.ny, 40.0) < 0.05, "{p:?}");
    }
}
