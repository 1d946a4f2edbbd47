//! Diffuse reflectance per pixel and colour channel (paper 1, section II.C, eqs. 10–12):
//! `K_d = I r² / cos θ_i`, with `I` the linear intensity in [0, 1] (8-bit value / 255),
//! `L = S − P` the vector from the surface point `P` to the light `S` (camera optical frame,
//! metres), `r = ‖L‖` (eq. 12) and `cos θ_i = L·N / (‖L‖‖N‖)` (eq. 11) with the PCA normal `N`.
//! K_d is in intensity · m². It is NaN where the pixel has no depth or normal, where any channel
//! is saturated (the diffuse model does not hold there), where `cos θ_i` is below
//! `min_cos_incidence` (grazing light: a small normal error becomes a large K_d error), or where
//! the pixel is too dark to measure (the K_d vector's signal-to-noise ratio below `min_snr`).
//!
//! The dark limit is a noise limit, not a tuned number. Each channel's intensity has the noise
//! `σ_c² = I_c / g + σ_read² + 1/12` (DN², shot noise with `g` photo-electrons per DN, read noise,
//! 8-bit quantisation; [`SensorNoise`]), and K_d inherits it: `δK_c = δI_c · r² / (255 cos θ_i)`,
//! the same factor for all three channels. The classifier sees the K_d *vector*: its RBF kernel
//! depends on the Euclidean distance `‖K − K_sv‖`, so the error that moves a pixel in feature
//! space is `‖δK‖`, with `E‖δK‖² ∝ Σ σ_c²`. The vector's signal-to-noise ratio is therefore
//! `SNR = ‖I‖ / √(Σ_c σ_c²)` (the geometry factor cancels), and a K_d vector is trusted when it is
//! measured to 10 %, SNR ≥ 10 (the "acceptable" criterion of ISO 12232's noise-based speed);
//! below that it is left unclassified (NaN), like a saturated pixel. By the mediant inequality
//! `Σ I_c² / Σ σ_c² ≤ max_c I_c² / σ_c²`, so this rejects every pixel whose *brightest* channel
//! is below SNR 10 (the earlier rule, 10 DN for the simulated sensor) and also the pixels whose
//! brightest channel just passes while the others are near the read-noise floor (timber or rust
//! far from the light: red 15 DN, green 8, blue 4 gives SNR 10.3; red 12, green 6, blue 3 gives
//! 8.4 and is rejected, which the brightest-channel rule accepted). It is weaker than requiring
//! SNR 10 in every channel, which would reject a surface whose true K_d has a near-zero channel
//! (rust's blue) at any distance although that channel's small absolute error hardly moves the
//! vector. The default [`SensorNoise`] is the sensor the simulator models (g = 40 e⁻/DN,
//! σ_read = 0.8 DN, a typical small machine-vision camera); set it from your camera's EMVA 1288
//! data sheet. `min_snr` 0 disables the limit.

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
    /// Noise model of the colour sensor, for the dark limit.
    pub noise: SensorNoise,
    /// Smallest signal-to-noise ratio of the K_d vector, `‖I‖ / √(Σ σ_c²)`, at which K_d is
    /// trusted (module documentation); 0 = no limit.
    pub min_snr: f64,
}

/// Default [`KdParams::min_snr`]: a measurement to 10 % (ISO 12232's "acceptable" SNR).
pub const DEFAULT_MIN_SNR: f64 = 10.0;

impl Default for KdParams {
    fn default() -> Self {
        KdParams {
            saturation_level: 255,
            min_cos_incidence: 0.2,
            noise: SensorNoise::default(),
            min_snr: DEFAULT_MIN_SNR,
        }
    }
}

/// Temporal noise of an 8-bit linear colour sensor, per channel, in DN:
/// `σ² = I / electrons_per_dn + read_noise_dn² + 1/12` (shot, read and quantisation noise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Photo-electrons per DN (the conversion gain's inverse; shot noise σ = √(I / this) DN).
    pub electrons_per_dn: f64,
    /// Read noise, DN (standard deviation).
    pub read_noise_dn: f64,
}

impl Default for SensorNoise {
    /// The sensor the simulator renders (`sim::render::RenderOptions::default`).
    fn default() -> Self {
        SensorNoise {
            electrons_per_dn: 40.0,
            read_noise_dn: 0.8,
        }
    }
}

impl SensorNoise {
    /// Noise variance of a channel that reads `dn`, DN².
    #[inline]
    pub fn variance_dn2(&self, dn: f64) -> f64 {
        dn.max(0.0) / self.electrons_per_dn + self.read_noise_dn * self.read_noise_dn + 1.0 / 12.0
    }

    /// Signal-to-noise ratio of a colour vector, `‖I‖ / √(Σ σ_c²)` (module documentation).
    pub fn vector_snr(&self, rgb: [u8; 3]) -> f64 {
        let s2: f64 = rgb.iter().map(|&c| (c as f64).powi(2)).sum();
        let n2: f64 = rgb.iter().map(|&c| self.variance_dn2(c as f64)).sum();
        (s2 / n2).sqrt()
    }

    /// Whether `rgb` is measured at a vector SNR of at least `min_snr` (f32, neither square root
    /// nor division: `g Σ I² ≥ snr² (Σ I + 3 g (σ_read² + 1/12))`, i.e. `Σ I² ≥ snr² Σ σ²`;
    /// always true for `min_snr` ≤ 0).
    #[inline]
    pub fn bright_enough(&self, rgb: [u8; 3], min_snr: f64) -> bool {
        if min_snr <= 0.0 {
            return true;
        }
        let [r, g, b] = rgb.map(|c| c as f32);
        let gain = self.electrons_per_dn as f32;
        let snr2 = (min_snr * min_snr) as f32;
        let floor = (3.0
            * self.electrons_per_dn
            * (self.read_noise_dn * self.read_noise_dn + 1.0 / 12.0)) as f32;
        (r * r + g * g + b * b) * gain >= snr2 * (r + g + b + floor)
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
    if !params.noise.bright_enough(rgb, params.min_snr) {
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
    // every pixel is written below (the buffer of an earlier frame is reused as it is)
    out.data.resize(3 * n, f32::NAN);
    if rgb.data.len() != 3 * n || normals.normals.len() != n || cloud.points.len() != n {
        out.data.fill(f32::NAN);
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
                match kd_pixel([c[0], c[1], c[2]], p, nrm, light, params) {
                    Some(k) => o.copy_from_slice(&k),
                    None => o.fill(f32::NAN),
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
        // too dark: the K_d vector's SNR below 10
        assert!(kd_pixel([9, 3, 1], &p, &n, &light, &prm).is_none());
        // brightest channel at 10–12 DN but the others near the read-noise floor: SNR 6.6, 8.4
        assert!(kd_pixel([10, 3, 1], &p, &n, &light, &prm).is_none());
        assert!(kd_pixel([12, 6, 3], &p, &n, &light, &prm).is_none());
        // SNR 10.35
        assert!(kd_pixel([15, 8, 4], &p, &n, &light, &prm).is_some());
        assert!(kd_pixel([10, 10, 10], &p, &n, &light, &prm).is_some());
        let no_limit = KdParams {
            min_snr: 0.0,
            ..prm
        };
        assert!(kd_pixel([0, 0, 0], &p, &n, &light, &no_limit).is_some());
    }

    #[test]
    fn default_noise_is_the_simulated_sensor() {
        let o = crate::sim::render::RenderOptions::default();
        let n = SensorNoise::default();
        assert_eq!(n.electrons_per_dn, o.electrons_per_dn);
        assert_eq!(n.read_noise_dn, o.read_noise_dn);
    }

    #[test]
    fn hand_worked_vector_snr() {
        let n = SensorNoise::default();
        // σ² = I/40 + 0.64 + 1/12 per channel
        let floor = 0.64f64 + 1.0 / 12.0;
        let snr = (225.0f64 + 64.0 + 16.0).sqrt() / (27.0 / 40.0 + 3.0 * floor).sqrt();
        assert!((n.vector_snr([15, 8, 4]) - snr).abs() < 1e-12);
        assert!((snr - 10.354).abs() < 1e-3, "{snr}");
        // a grey pixel: the vector SNR is the channel SNR, 10 at 9.9 DN as for one channel
        let channel = |i: f64| i / n.variance_dn2(i).sqrt();
        assert!((n.vector_snr([9, 9, 9]) - channel(9.0)).abs() < 1e-12);
        assert!(n.vector_snr([10, 10, 10]) >= 10.0 && n.vector_snr([9, 9, 9]) < 10.0);
    }

    proptest::proptest! {
        /// The vector SNR lies between the darkest and the brightest channel's SNR (mediant
        /// inequality), so the rule rejects whatever the brightest-channel rule rejected; the
        /// f32 test agrees with it.
        #[test]
        fn vector_snr_is_between_the_channel_snrs(r in 0u8..255, g in 0u8..255, b in 0u8..255,
                                                  limit in 1.0f64..30.0) {
            let n = SensorNoise::default();
            let rgb = [r, g, b];
            let ch: Vec<f64> = rgb.iter().map(|&c| c as f64 / n.variance_dn2(c as f64).sqrt()).collect();
            let v = n.vector_snr(rgb);
            let (lo, hi) = (ch.iter().cloned().fold(f64::INFINITY, f64::min),
                            ch.iter().cloned().fold(0.0, f64::max));
            proptest::prop_assert!(v >= lo - 1e-9 && v <= hi + 1e-9, "{v} not in [{lo}, {hi}]");
            if (v - limit).abs() > 1e-4 {
                proptest::prop_assert_eq!(n.bright_enough(rgb, limit), v >= limit);
            }
        }
    }
}
