//! The anisotropic Phong BRDF of Ashikhmin and Shirley as used in paper 2 (section 2.1):
//! `f_r = f_s + f_d` with
//! `f_s = √((n_x+1)(n_y+1)) / (8π) · (n·h)^((n_x (h·s_x)² + n_y (h·s_y)²)/(1−(n·h)²))
//!        / ((h·v) · max(n·l, n·v)) · F(v·h)`,
//! Schlick's Fresnel factor `F = R_s + (1 − R_s)(1 − v·h)⁵` and
//! `f_d = 28 R_d / (23π) · (1 − R_s) · (1 − (1 − n·l/2)⁵) · (1 − (1 − n·v/2)⁵)`.
//! (The paper's text lost the square root of the normalisation; it is the original model's.)
//!
//! Vectors are unit vectors in the camera optical frame pointing away from the surface point:
//! `l` towards the light, `v` towards the camera, `n` the outward normal, `s_x, s_y` the tangent
//! frame of the lobe exponents. The image model is `i = E · π · f_r(l, v) · cos θ_i` with
//! `cos θ_i = n·l` and `E` the light's intensity, so that a white Lambertian surface facing a light
//! of intensity `E` has the pixel value `E` (pixel values linear, scaled to [0, 1]).

use std::f64::consts::PI;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The four model parameters of paper 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrdfParams {
    /// Specular reflectance at normal incidence R_s ∈ [0, 1].
    pub rs: f64,
    /// Diffuse reflectance R_d ∈ [0, 1].
    pub rd: f64,
    /// Lobe exponent along the tangent `s_x` (≥ 0).
    pub nx: f64,
    /// Lobe exponent along the bitangent `s_y` (≥ 0).
    pub ny: f64,
}

/// A right-handed orthonormal frame at a surface point: `tangent_x × tangent_y = normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentFrame {
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Unit tangent `s_x` (direction of the exponent `n_x`).
    pub tangent_x: Vector3<f64>,
    /// Unit bitangent `s_y = n × s_x` (direction of the exponent `n_y`).
    pub tangent_y: Vector3<f64>,
}

impl TangentFrame {
    /// The frame whose `s_x` is `reference` projected onto the tangent plane of `normal`
    /// (normalised), falling back to the optical frame's y axis when `reference` is (nearly)
    /// parallel to the normal. For images the reference is the camera x axis (image rows).
    pub fn from_normal(normal: Vector3<f64>, reference: Vector3<f64>) -> Self {
        let n = normal.normalize();
        let mut t = reference - n * n.dot(&reference);
        if t.norm() < 1e-6 {
            let alt = Vector3::new(0.0, 1.0, 0.0);
            t = alt - n * n.dot(&alt);
            if t.norm() < 1e-6 {
                let alt = Vector3::new(0.0, 0.0, 1.0);
                t = alt - n * n.dot(&alt);
            }
        }
        let tangent_x = t.normalize();
        let tangent_y = n.cross(&tangent_x);
        TangentFrame {
            normal: n,
            tangent_x,
            tangent_y,
        }
    }

    /// The frame of an image pixel: `s_x` along the camera x axis (image rows).
    pub fn for_image(normal: Vector3<f64>) -> Self {
        Self::from_normal(normal, Vector3::new(1.0, 0.0, 0.0))
    }
}

/// The parameter-independent parts of the model for one light/view pair, precomputed once per
/// sample so that evaluating the model and its derivatives costs one `exp`:
/// `i = g · [√((n_x+1)(n_y+1)) · d · exp(n_x w_x + n_y w_y) · (s5 + R_s (1 − s5)) + R_d (1 − R_s) a]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleTerms {
    /// `E · π · cos θ_i`.
    pub g: f64,
    /// `1 / (8π (h·v) max(n·l, n·v))`.
    pub d: f64,
    /// `(h·s_x)² · ln(n·h) / (1 − (n·h)²)` (≤ 0).
    pub wx: f64,
    /// `(h·s_y)² · ln(n·h) / (1 − (n·h)²)` (≤ 0).
    pub wy: f64,
    /// `(1 − v·h)⁵` of Schlick's approximation.
    pub s5: f64,
    /// `28/(23π) (1 − (1 − n·l/2)⁵)(1 − (1 − n·v/2)⁵)`.
    pub a: f64,
    /// `cos θ_i = n·l`, the weight of the cosine-weighted error.
    pub cos_i: f64,
}

impl SampleTerms {
    /// The terms of light direction `l` and view direction `v` (unit, away from the surface) for a
    /// light of intensity `e`; `None` if the light or the camera is below the tangent plane.
    pub fn new(
        frame: &TangentFrame,
        l: &Vector3<f64>,
        v: &Vector3<f64>,
        e: f64,
    ) -> Option<SampleTerms> {
        let n = &frame.normal;
        let nl = n.dot(l);
        let nv = n.dot(v);
        if nl <= 0.0 || nv <= 0.0 {
            return None;
        }
        let hs = l + v;
        let hn = hs.norm();
        if hn < 1e-12 {
            return None;
        }
        let h = hs / hn;
        let nh = n.dot(&h).clamp(-1.0, 1.0);
        let vh = v.dot(&h).max(1e-12);
        let hx = h.dot(&frame.tangent_x);
        let hy = h.dot(&frame.tangent_y);
        let sin2 = 1.0 - nh * nh;
        // ln(n·h)/(1 − (n·h)²) → −1/2 as n·h → 1.
        let ratio = if sin2 < 1e-10 {
            -0.5
        } else {
            nh.max(1e-300).ln() / sin2
        };
        let one_minus = |c: f64| 1.0 - (1.0 - c / 2.0).powi(5);
        Some(SampleTerms {
            g: e * PI * nl,
            d: 1.0 / (8.0 * PI * vh * nl.max(nv)),
            wx: hx * hx * ratio,
            wy: hy * hy * ratio,
            s5: (1.0 - vh).powi(5),
            a: 28.0 / (23.0 * PI) * one_minus(nl) * one_minus(nv),
            cos_i: nl,
        })
    }

    /// The model pixel value `i` for `p`.
    #[inline]
    pub fn intensity(&self, p: &BrdfParams) -> f64 {
        let (spec, diff) = self.parts(p);
        spec + diff
    }

    /// The specular and diffuse parts of the model pixel value.
    #[inline]
    pub fn parts(&self, p: &BrdfParams) -> (f64, f64) {
        let q = ((p.nx + 1.0) * (p.ny + 1.0)).sqrt();
        let lobe = (p.nx * self.wx + p.ny * self.wy).exp();
        let f = self.s5 + p.rs * (1.0 - self.s5);
        (
            self.g * q * self.d * lobe * f,
            self.g * p.rd * (1.0 - p.rs) * self.a,
        )
    }
}

/// `f_r(l, v)` of the model (1/sr); 0 when the light or the camera is below the tangent plane.
pub fn brdf(p: &BrdfParams, frame: &TangentFrame, l: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    match SampleTerms::new(frame, l, v, 1.0) {
        Some(t) => t.intensity(p) / t.g,
        None => 0.0,
    }
}

/// The model pixel value `E · π · f_r · cos θ_i` for a light of intensity `e`.
pub fn pixel_value(
    p: &BrdfParams,
    frame: &TangentFrame,
    l: &Vector3<f64>,
    v: &Vector3<f64>,
    e: f64,
) -> f64 {
    SampleTerms::new(frame, l, v, e).map_or(0.0, |t| t.intensity(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat() -> TangentFrame {
        TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0))
    }

    fn dir(theta_deg: f64, phi_deg: f64) -> Vector3<f64> {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        Vector3::new(t.sin() * p.cos(), t.sin() * p.sin(), -t.cos())
    }

    #[test]
    fn frame_is_orthonormal_and_right_handed() {
        let f = TangentFrame::for_image(Vector3::new(0.3, -0.2, -1.0));
        assert!((f.tangent_x.cross(&f.tangent_y) - f.normal).norm() < 1e-12);
        assert!(f.normal.dot(&f.tangent_x).abs() < 1e-12);
        assert!((f.tangent_x.norm() - 1.0).abs() < 1e-12);
        // Fallback when the reference is parallel to the normal.
        let g = TangentFrame::from_normal(Vector3::x(), Vector3::x());
        assert!(g.tangent_x.dot(&Vector3::x()).abs() < 1e-12);
    }

    #[test]
    fn diffuse_part_matches_hand_computed_value() {
        // Normal incidence, light and view along the normal: f_d = 28/(23π) R_d (1−R_s) (31/32)².
        let p = BrdfParams {
            rs: 0.0,
            rd: 0.5,
            nx: 10.0,
            ny: 10.0,
        };
        let t = SampleTerms::new(&flat(), &dir(0.0, 0.0), &dir(0.0, 0.0), 1.0).unwrap();
        let (_, diff) = t.parts(&p);
        let want = PI * 28.0 / (23.0 * PI) * 0.5 * (31.0f64 / 32.0).powi(2);
        assert!((diff - want).abs() < 1e-12);
    }

    #[test]
    fn specular_peak_matches_hand_computed_value() {
        // Mirror configuration, h = n: lobe = 1, h·v = cos θ, F = R_s + (1−R_s)(1−cos θ)⁵.
        let p = BrdfParams {
            rs: 0.3,
            rd: 0.0,
            nx: 20.0,
            ny: 50.0,
        };
        let (l, v) = (dir(30.0, 0.0), dir(30.0, 180.0));
        let fs = brdf(&p, &flat(), &l, &v);
        let c = 30f64.to_radians().cos();
        let f = 0.3 + 0.7 * (1.0 - c).powi(5);
        let want = (21.0f64 * 51.0).sqrt() / (8.0 * PI) / (c * c) * f;
        assert!((fs - want).abs() < 1e-9 * want, "{fs} vs {want}");
    }

    #[test]
    fn lobe_is_anisotropic_along_the_tangent_frame() {
        // A half-vector tilted towards s_x falls off with n_x, towards s_y with n_y.
        let p = BrdfParams {
            rs: 0.5,
            rd: 0.0,
            nx: 5.0,
            ny: 100.0,
        };
        let v = dir(0.0, 0.0);
        let along_x = brdf(&p, &flat(), &dir(20.0, 0.0), &v);
        let along_y = brdf(&p, &flat(), &dir(20.0, 90.0), &v);
        // Same geometry otherwise: the ratio is (n·h)^(n_x − n_y) with n·h = cos 10°.
        let want = 10f64.to_radians().cos().powf(5.0 - 100.0);
        assert!(
            (along_x / along_y - want).abs() < 1e-9 * want,
            "{along_x} {along_y}"
        );
    }

    #[test]
    fn reciprocity_holds() {
        let p = BrdfParams {
            rs: 0.2,
            rd: 0.6,
            nx: 15.0,
            ny: 40.0,
        };
        let f = TangentFrame::for_image(Vector3::new(0.1, 0.2, -1.0));
        for (a, b) in [((25.0, 10.0), (40.0, 200.0)), ((60.0, 300.0), (5.0, 45.0))] {
            let (l, v) = (dir(a.0, a.1), dir(b.0, b.1));
            let x = brdf(&p, &f, &l, &v);
            let y = brdf(&p, &f, &v, &l);
            assert!((x - y).abs() < 1e-12 * x.max(1.0));
        }
    }

    #[test]
    fn below_horizon_is_zero() {
        let p = BrdfParams {
            rs: 0.2,
            rd: 0.6,
            nx: 1.0,
            ny: 1.0,
        };
        let below = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(pixel_value(&p, &flat(), &below, &dir(0.0, 0.0), 1.0), 0.0);
    }
}
