//! Diffuse reflectance per pixel and colour channel (paper 1, section II.C, eqs. 10–12):
//! `K_d = I r² / cos θ_i`, with `I` the linear intensity in [0, 1] (8-bit value / 255),
//! `L = S − P` the vector from the surface point `P` to the light `S` (camera optical frame,
//! metres), `r = ‖L‖` (eq. 12) and `cos θ_i = L·N / (‖L‖‖N‖)` (eq. 11) with the PCA normal `N`.
//! K_d is in intensity · m². It is NaN where the pixel has no depth or normal, where any channel
//! is saturated (the diffuse model does not hold there), where `cos θ_i` is below
//! `min_cos_incidence` (grazing light: a small normal error becomes a large K_d error), or where
//! the pixel is too dark to measure (its brightest channel below `min_signal_dn`).
//!
//! The dark limit is a noise limit, not a tuned number. K_d inherits the relative noise of the
//! intensity, `σ_K / K = σ_I / I`, with `σ_I² = I / g + σ_read² + 1/12` (shot noise with `g`
//! photo-electrons per DN, read noise, 8-bit quantisation). A measurement is "acceptable" at a
//! signal-to-noise ratio of 10 (the criterion of ISO 12232's noise-based speed); for the sensor
//! the simulator models (g = 40 e⁻/DN, σ_read = 0.8 DN, a typical small machine-vision camera),
//! SNR = 10 at I = 9.9 DN, so a pixel whose brightest channel is below 10 DN gives a K_d vector
//! noisier than 10 % in every channel and is left unclassified (NaN), like a saturated one. Set
//! `min_signal_dn` from your camera's noise figures (EMVA 1288 data sheet); 0 disables the
//! limit.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::LightSource;
use crate::features::FeatureImage;
use crate::frame::RgbImage;
use crate::geometry::cloud::is_valid_point;
use crate::geometry::{NormalImage, OrganizedCloud};

/// Settings of the K_d computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KdParams {
    /// An 8-bit value at or above this in any channel marks the pixel saturated.
    pub saturation_level: u8,
    /// Smallest `cos θ_i` trusted (0.2 ≈ 78° incidence).
    pub min_cos_incidence: f64,
    /// A pixel whose brightest channel is below this 8-bit value is too dark to measure
    /// (signal-to-noise ratio below 10, see the module documentation); 0 = no limit.
    pub min_signal_dn: u8,
}

/// Default [`KdParams::min_signal_dn`]: SNR 10 for the simulated sensor (module documentation).
pub const DEFAULT_MIN_SIGNAL_DN: u8 = 10;

impl Default for KdParams {
    fn default() -> Self {
        KdParams {
            saturation_level: 255,
            min_cos_incidence: 0.2,
            min_signal_dn: DEFAULT_MIN_SIGNAL_DN,
        }
    }
}

/// The light geometry of one surface point: distance to the light and incidence cosine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incidence {
    /// `r = ‖S − P‖`, metres (eq. 12).
    pub distance_m: f64,
    /// `cos θ_i` (eq. 11); negative when the light is behind the surface.
    pub cos_incidence: f64,
}

impl Incidence {
    /// Incidence at `point` with unit `normal` for the light at `light_m`.
    #[inline]
    pub fn at(point: &Point3<f64>, normal: &Vector3<f64>, light_m: &Vector3<f64>) -> Self {
        let l = light_m - point.coords;
        let r = l.norm();
        Incidence {
            distance_m: r,
            cos_incidence: l.dot(normal) / (r * normal.norm()),
        }
    }

    /// The factor `r² / cos θ_i` that turns intensity into K_d (eq. 10).
    #[inline]
    pub fn kd_factor(&self) -> f64 {
        self.distance_m * self.distance_m / self.cos_incidence
    }
}

/// K_d of one pixel from its 8-bit colour, point and normal; `None` where undefined. The same
/// eqs. 10–12 as [`Incidence`] in f32 (K_d needs 1e-4, f32 gives 1e-7) with one square root
/// and one division: `r²/cos θ_i = r² · √(r² |N|²) / (L·N)`.
#[inline]
pub fn kd_pixel(
    rgb: [u8; 3],
    point: &Point3<f32>,
    normal: &Vector3<f32>,
    light: &LightSource,
    params: &KdParams,
) -> Option<[f32; 3]> {
    if !is_valid_point(point) || !normal.x.is_finite() {
        return None;
    }
    if rgb.iter().any(|&c| c >= params.saturation_level) {
        return None;
    }
    if rgb.iter().all(|&c| c < params.min_signal_dn) {
        return None;
    }
    let s = &light.position_m;
    let l = Vector3::new(
        s.x as f32 - point.x,
        s.y as f32 - point.y,
        s.z as f32 - point.z,
    );
    let r2 = l.norm_squared();
    let ln = l.dot(normal);
    let rn = (r2 * normal.norm_squared()).sqrt();
    // cos θ_i = ln / rn; `!(≥)` also rejects NaN
    let trusted = ln >= params.min_cos_incidence as f32 * rn;
    if !trusted {
        return None;
    }
    let k = r2 * rn / (ln * 255.0);
    Some(rgb.map(|c| c as f32 * k))
}

/// The K_d image (3 channels) of a frame's colour, points and normals.
pub fn kd_image(
    rgb: &RgbImage,
    cloud: &OrganizedCloud,
    normals: &NormalImage,
    light: &LightSource,
    params: &KdParams,
) -> FeatureImage {
    let mut out = FeatureImage::nan(cloud.width, cloud.height, 3);
    kd_image_into(rgb, cloud, normals, light, params, &mut out);
    out
}

/// [`kd_image`] into an existing image (resized as needed), for per-frame loops.
pub fn kd_image_into(
    rgb: &RgbImage,
    cloud: &OrganizedCloud,
    normals: &NormalImage,
    light: &LightSource,
    params: &KdParams,
    out: &mut FeatureImage,
) {
    let n = cloud.width * cloud.height;
    out.width = cloud.width;
    out.height = cloud.height;
    out.channels = 3;
    out.data.clear();
    out.data.resize(3 * n, f32::NAN);
    if rgb.data.len() != 3 * n || normals.normals.len() != n || cloud.points.len() != n {
        return;
    }
    let w = cloud.width.max(1);
    out.data
        .par_chunks_mut(3 * w)
        .zip(rgb.data.par_chunks(3 * w))
        .zip(
            cloud
                .points
                .par_chunks(w)
                .zip(normals.normals.par_chunks(w)),
        )
        .for_each(|((orow, crow), (prow, nrow))| {
            for (((o, c), p), nrm) in orow
                .chunks_exact_mut(3)
                .zip(crow.chunks_exact(3))
                .zip(prow)
                .zip(nrow)
            {
                if let Some(k) = kd_pixel([c[0], c[1], c[2]], p, nrm, light, params) {
                    o.copy_from_slice(&k);
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_worked_pixel() {
        // point 1 m ahead, normal facing the camera, light 0.1 m to the right of the camera
        let light = LightSource::at(0.1, 0.0, 0.0);
        let p = Point3::new(0.0f32, 0.0, 1.0);
        let n = Vector3::new(0.0f32, 0.0, -1.0);
        let k = kd_pixel([51, 102, 204], &p, &n, &light, &KdParams::default()).unwrap();
        // r² = 1.01, cos θ_i = 1/√1.01
        let factor = 1.01 * 1.01f64.sqrt();
        for (c, v) in [51.0, 102.0, 204.0].iter().zip(k) {
            assert!((v as f64 - c / 255.0 * factor).abs() < 1e-6);
        }
    }

    proptest::proptest! {
        /// The f32 pixel path equals eq. 10 through the f64 [`Incidence`] within 1e-5.
        #[test]
        fn f32_pixel_agrees_with_incidence(
            px in -0.5f32..0.5, py in -0.4f32..0.4, pz in 0.3f32..2.0,
            a in -1.0f32..1.0, b in -1.0f32..1.0, lx in -0.1f64..0.1, ly in -0.1f64..0.1,
            c in 10u8..250,
        ) {
            let p = Point3::new(px, py, pz);
            let n = Vector3::new(a, b, -1.5).normalize();
            let light = LightSource::at(lx, ly, 0.0);
            let prm = KdParams::default();
            let inc = Incidence::at(
                &Point3::new(px as f64, py as f64, pz as f64),
                &Vector3::new(n.x as f64, n.y as f64, n.z as f64),
                &light.position_m,
            );
            match kd_pixel([c, c, c], &p, &n, &light, &prm) {
                Some(k) => {
                    let truth = c as f64 / 255.0 * inc.kd_factor();
                    proptest::prop_assert!((k[0] as f64 / truth - 1.0).abs() < 1e-5);
                }
                None => proptest::prop_assert!(inc.cos_incidence < prm.min_cos_incidence + 1e-6),
            }
        }
    }

    #[test]
    fn undefined_pixels_are_none() {
        let light = LightSource::at(0.0, 0.0, 0.0);
        let prm = KdParams::default();
        let p = Point3::new(0.0f32, 0.0, 1.0);
        let n = Vector3::new(0.0f32, 0.0, -1.0);
        assert!(kd_pixel([255, 10, 10], &p, &n, &light, &prm).is_none());
        let nan = Point3::new(f32::NAN, f32::NAN, f32::NAN);
        assert!(kd_pixel([10, 10, 10], &nan, &n, &light, &prm).is_none());
        assert!(kd_pixel([10, 10, 10], &p, &Vector3::repeat(f32::NAN), &light, &prm).is_none());
        // grazing: normal at 80° to the light direction
        let g = Vector3::new(80f32.to_radians().sin(), 0.0, -80f32.to_radians().cos());
        assert!(kd_pixel([10, 10, 10], &p, &g, &light, &prm).is_none());
        // back-facing
        assert!(kd_pixel([10, 10, 10], &p, &-n, &light, &prm).is_none());
        // too dark: every channel below the signal limit
        assert!(kd_pixel([9, 3, 1], &p, &n, &light, &prm).is_none());
        assert!(kd_pixel([10, 3, 1], &p, &n, &light, &prm).is_some());
        let no_limit = KdParams {
            min_signal_dn: 0,
            ..prm
        };
        assert!(kd_pixel([0, 0, 0], &p, &n, &light, &no_limit).is_some());
    }

    #[test]
    fn default_dark_limit_is_snr_10_of_the_simulated_sensor() {
        // σ² = I/g + σ_read² + 1/12 with the simulator's g = 40 e⁻/DN and σ_read = 0.8 DN
        let o = crate::sim::render::RenderOptions::default();
        let snr =
            |i: f64| i / (i / o.electrons_per_dn + o.read_noise_dn.powi(2) + 1.0 / 12.0).sqrt();
        let limit = DEFAULT_MIN_SIGNAL_DN as f64;
        assert!(
            snr(limit) >= 10.0 && snr(limit - 1.0) < 10.0,
            "SNR {} at {limit} DN",
            snr(limit)
        );
    }
}
