//! The per-surfel BRDF fit of a surface map (issue 7, part 5; neither paper does it): a robot sweep
//! sees each surfel under many light and view directions, and the map keeps a bounded set of
//! reflectance samples per surfel ([`crate::map::ReflectanceSample`], URDF root frame). Each
//! sample becomes a [`LightSample`] — value = Rec. 709 luminance of its linear RGB (or one
//! channel), light intensity `E = light_intensity / r²` with `r` the surfel–light distance in
//! metres — and the Ashikhmin–Shirley model is fitted by [`fit_samples`] in the tangent frame
//! of the surfel: its fused normal, and `s_x` along a reference direction of the structure's
//! geometry (e.g. a member's axis) projected onto the tangent plane. Saturated samples (any
//! channel at 1) and dark ones (at or below `dark_threshold`) are left out. The normal is the
//! map's (from depth), not re-estimated.

use nalgebra::Vector3;

use super::ashikhmin_shirley::TangentFrame;
use super::fit::{fit_samples, BrdfFit, FitOptions, LightSample};
use super::stack::Channel;
use crate::map::{ReflectanceSample, Surfel};

/// Settings of the per-surfel fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfelFitOptions {
    /// The fit.
    pub fit: FitOptions,
    /// Light intensity at 1 m: the pixel value of a white Lambertian surface facing the light at
    /// 1 m distance (the map's light calibration).
    pub light_intensity: f64,
    /// Which colour channel is fitted.
    pub channel: Channel,
    /// Samples at or below this value count as shadowed.
    pub dark_threshold: f64,
}

impl Default for SurfelFitOptions {
    fn default() -> Self {
        SurfelFitOptions {
            fit: FitOptions::default(),
            light_intensity: 1.0,
            channel: Channel::Luminance,
            dark_threshold: 0.005,
        }
    }
}

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// The usable [`LightSample`]s of a surfel's map samples.
pub fn light_samples(samples: &[ReflectanceSample], opts: &SurfelFitOptions) -> Vec<LightSample> {
    samples
        .iter()
        .filter(|s| s.intensity.iter().all(|&c| c < 1.0) && s.light_distance_m > 0.0)
        .filter_map(|s| {
            let [r, g, b] = s.intensity.map(|c| c as f64);
            let value = match opts.channel {
                Channel::Luminance => 0.2126 * r + 0.7152 * g + 0.0722 * b,
                Channel::Red => r,
                Channel::Green => g,
                Channel::Blue => b,
            };
            let (l, v) = (v3(s.light_dir), v3(s.view_dir));
            if value.is_nan() || value <= opts.dark_threshold || l.norm() < 0.5 || v.norm() < 0.5 {
                return None;
            }
            let d = s.light_distance_m as f64;
            Some(LightSample {
                light_dir: l.normalize(),
                view_dir: v.normalize(),
                intensity: opts.light_intensity / (d * d),
                value,
            })
        })
        .collect()
}

/// Fit the model to map samples of a surface point with unit `normal` (root frame); `s_x`
/// follows `tangent_reference`. `None` with too few usable samples.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::ashikhmin_shirley::{pixel_value, BrdfParams};
    use crate::brdf::rng::SplitMix64;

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
            samples.push(ReflectanceSample {
                light_dir: [l.x as f32, l.y as f32, l.z as f32],
                view_dir: [v.x as f32, v.y as f32, v.z as f32],
                light_distance_m: light.norm() as f32,
                intensity: [value as f32; 3],
                hash: k,
            });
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
        let s = |i: f32| ReflectanceSample {
            light_dir: [0.0, 0.0, 1.0],
            view_dir: [0.0, 0.0, 1.0],
            light_distance_m: 0.5,
            intensity: [i; 3],
            hash: 0,
        };
        let kept = light_samples(&[s(1.0), s(0.001), s(0.4)], &SurfelFitOptions::default());
        assert_eq!(kept.len(), 1);
        assert!((kept[0].intensity - 4.0).abs() < 1e-9);
    }
}
