//! Test support (compiled only for unit tests): a seeded Gaussian generator, angle and median
//! helpers, and an analytic renderer of one plane lit by a near-field point light — Lambertian
//! diffuse plus a Torrance–Sparrow highlight (paper 1, eq. 3), 1/r² fall-off, 8-bit saturation —
//! for checking the geometry and reflectance maths against known truth. Not the simulator.

use nalgebra::Vector3;

use crate::frame::{CameraIntrinsics, DepthImage, Frame, RgbImage};
use crate::rng::SplitMix64;

/// Standard normal samples from SplitMix64 (the crate's [`SplitMix64`] stream) through
/// Box–Muller.
pub struct Gaussian(SplitMix64);

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Gaussian(SplitMix64::new(seed))
    }
    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.0.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn sample(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

/// Angle between two vectors in degrees.
pub fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm()))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Median of finite values.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One plane under a near-field point light, seen by a pinhole camera at the origin.
#[derive(Debug, Clone)]
pub struct PlaneScene {
    pub camera: CameraIntrinsics,
    /// A point of the plane (metres, optical frame).
    pub point: Vector3<f64>,
    /// Unit normal of the plane, towards the camera.
    pub normal: Vector3<f64>,
    /// Light position (metres, optical frame).
    pub light: Vector3<f64>,
    /// Diffuse reflectance per channel: 8-bit intensity = 255 · K_d cos θ_i / r² (r in metres).
    pub kd: [f64; 3],
    /// Specular reflectance (same units) and lobe width σ (radians).
    pub ks: f64,
    pub roughness: f64,
    /// Gaussian depth noise seed (Kinect-like σ(z)), `None` for exact depth.
    pub depth_noise: Option<u64>,
    /// Round depth to whole millimetres as depth.png does.
    pub quantise_depth: bool,
}

impl PlaneScene {
    /// The plane's point seen through pixel (u, v), if in front of the camera.
    pub fn hit(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        let ray = self.camera.ray(u, v);
        let t = self.normal.dot(&self.point) / self.normal.dot(&ray);
        (t > 0.0).then(|| ray * t)
    }

    pub fn render(&self) -> Frame {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let mut rgb = RgbImage::new(w, h);
        let mut depth = DepthImage::new(w, h);
        let mut g = self.depth_noise.map(Gaussian::new);
        for v in 0..h {
            for u in 0..w {
                let Some(p) = self.hit(u as f64, v as f64) else {
                    continue;
                };
                let i = v * w + u;
                let to_light = self.light - p;
                let r = to_light.norm();
                let l = to_light / r;
                let view = -p.normalize();
                let cos_i = self.normal.dot(&l);
                let cos_r = self.normal.dot(&view);
                if cos_r <= 0.0 {
                    continue;
                }
                let half = (l + view).normalize();
                let alpha = self.normal.dot(&half).clamp(-1.0, 1.0).acos();
                let spec = if cos_i > 0.0 {
                    self.ks / cos_r * (-alpha * alpha / (2.0 * self.roughness.powi(2))).exp()
                } else {
                    0.0
                };
                for c in 0..3 {
                    let lin = (self.kd[c] * cos_i.max(0.0) + spec) / (r * r);
                    rgb.data[3 * i + c] = (255.0 * lin).round().clamp(0.0, 255.0) as u8;
                }
                let mut z = p.z;
                if let Some(g) = g.as_mut() {
                    z += (0.0012 + 0.0019 * (z - 0.4).powi(2)) * g.sample();
                }
                if self.quantise_depth {
                    z = (z * 1e3).round() * 1e-3;
                }
                depth.data[i] = z as f32;
            }
        }
        Frame {
            camera: self.camera,
            rgb,
            depth,
            labels: None,
        }
    }
}
