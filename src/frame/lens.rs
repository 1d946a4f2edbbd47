//! Lens distortion of a camera: the ROS `sensor_msgs/CameraInfo` models `plumb_bob` and
//! `rational_polynomial` (OpenCV's `projectPoints` model), the map from an ideal pinhole point to
//! the distorted point the sensor records, and its inverse for back-projection.
//!
//! With (x, y) = (X/Z, Y/Z) the ideal normalised image point of a point (X, Y, Z) in the optical
//! frame (dimensionless: metres per metre of depth) and r² = x² + y²,
//!
//! ```text
//! radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! x_d    = x · radial + 2 p1 x y + p2 (r² + 2 x²)
//! y_d    = y · radial + p1 (r² + 2 y²) + 2 p2 x y
//! u      = fx x_d + cx,   v = fy y_d + cy
//! ```
//!
//! `plumb_bob` is D = (k1, k2, p1, p2, k3) with k4 = k5 = k6 = 0; `rational_polynomial` is
//! D = (k1, k2, p1, p2, k3, k4, k5, k6). A D of zeros (any model name, or none) is the pinhole
//! camera. Undistortion solves `distort(x, y) = (x_d, y_d)` by Newton's method with the analytic
//! Jacobian, from (x_d, y_d); it converges in a few steps wherever the map is one-to-one, which
//! [`LensDistortion::check_over_image`] checks over the whole image once per camera (a
//! polynomial fitted to a lens folds back on itself beyond the image it was fitted on).
//! [`PixelRays`] holds the undistorted ray of every pixel, so that back-projecting a frame of a
//! distorted camera costs a table lookup per pixel.

use serde::{Deserialize, Serialize};

/// Newton steps allowed for one undistortion.
const MAX_NEWTON_STEPS: usize = 30;
/// Convergence of an undistortion: residual in normalised image units (1e-12 ≈ 1e-9 px).
const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// Distortion coefficients in OpenCV / ROS order (k1, k2, p1, p2, k3, k4, k5, k6).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "DistortionJson", into = "DistortionJson")]
pub struct LensDistortion {
    /// The eight coefficients (k1, k2, p1, p2, k3, k4, k5, k6); all zero for a pinhole camera.
    pub coefficients: [f64; 8],
}

/// `camera.json`'s form of the distortion: `{"model": "plumb_bob", "d": [k1, k2, p1, p2, k3]}`,
/// the same names and order as a ROS `CameraInfo`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DistortionJson {
    model: String,
    d: Vec<f64>,
}

impl TryFrom<DistortionJson> for LensDistortion {
    type Error = String;
    fn try_from(j: DistortionJson) -> Result<Self, String> {
        LensDistortion::from_ros(&j.model, &j.d)
    }
}

impl From<LensDistortion> for DistortionJson {
    fn from(d: LensDistortion) -> Self {
        let (model, d) = d.to_ros();
        DistortionJson {
            model: model.to_string(),
            d,
        }
    }
}

impl LensDistortion {
    /// No distortion (the pinhole camera).
    pub const NONE: LensDistortion = LensDistortion {
        coefficients: [0.0; 8],
    };

    /// `plumb_bob` coefficients (k1, k2, p1, p2, k3).
    pub fn plumb_bob(d: [f64; 5]) -> Self {
        let mut coefficients = [0.0; 8];
        coefficients[..5].copy_from_slice(&d);
        LensDistortion { coefficients }
    }

    /// True for the pinhole camera (every coefficient zero).
    pub fn is_none(&self) -> bool {
        self.coefficients.iter().all(|&c| c == 0.0)
    }

    /// From a ROS `CameraInfo`'s `distortion_model` and `D`. A D of zeros (or empty) is the
    /// pinhole camera whatever the model; otherwise the model must be `plumb_bob` (5
    /// coefficients) or `rational_polynomial` (8), and every coefficient finite. The message
    /// says what is wrong.
    pub fn from_ros(model: &str, d: &[f64]) -> Result<Self, String> {
        if let Some(bad) = d.iter().find(|v| !v.is_finite()) {
            return Err(format!("distortion coefficient {bad} is not finite"));
        }
        if d.iter().all(|&v| v == 0.0) {
            return Ok(Self::NONE);
        }
        let n = match model {
            "plumb_bob" => 5,
            "rational_polynomial" => 8,
            other => {
                return Err(format!(
                    "distortion model {other:?} is not supported (plumb_bob, rational_polynomial)"
                ))
            }
        };
        // OpenCV's longer vectors (thin prism, tilt) are accepted when those terms are zero.
        if d.len() < n || d[n..].iter().any(|&v| v != 0.0) {
            return Err(format!(
                "distortion model {model} takes {n} coefficients, got {}",
                d.len()
            ));
        }
        let mut coefficients = [0.0; 8];
        coefficients[..n].copy_from_slice(&d[..n]);
        Ok(LensDistortion { coefficients })
    }

    /// The ROS `distortion_model` and `D` of these coefficients: `plumb_bob` with 5 unless a
    /// rational term is non-zero.
    pub fn to_ros(&self) -> (&'static str, Vec<f64>) {
        let c = &self.coefficients;
        if c[5..].iter().all(|&v| v == 0.0) {
            ("plumb_bob", c[..5].to_vec())
        } else {
            ("rational_polynomial", c.to_vec())
        }
    }

    /// The distorted normalised point of the ideal normalised point (x, y).
    #[inline]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        self.distort_with_jacobian(x, y).0
    }

    /// [`Self::distort`] and its Jacobian ∂(x_d, y_d)/∂(x, y), row-major.
    fn distort_with_jacobian(&self, x: f64, y: f64) -> ((f64, f64), [f64; 4]) {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.coefficients;
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        let radial = num / den;
        // d(radial)/d(r²)
        let dnum = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
        let drad = (dnum * den - num * dden) / (den * den);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        // ∂r²/∂x = 2x, ∂r²/∂y = 2y
        let j00 = radial + x * drad * 2.0 * x + 2.0 * p1 * y + 6.0 * p2 * x;
        let j01 = x * drad * 2.0 * y + 2.0 * p1 * x + 2.0 * p2 * y;
        let j10 = y * drad * 2.0 * x + 2.0 * p1 * x + 2.0 * p2 * y;
        let j11 = radial + y * drad * 2.0 * y + 6.0 * p1 * y + 2.0 * p2 * x;
        ((xd, yd), [j00, j01, j10, j11])
    }

    /// The ideal normalised point whose distorted point is (xd, yd), by Newton's method; `None`
    /// where it does not converge or the map is not locally one-to-one (Jacobian determinant
    /// ≤ 0, the lens model folded back).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        if self.is_none() {
            return Some((xd, yd));
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..MAX_NEWTON_STEPS {
            let ((fx, fy), [a, b, c, d]) = self.distort_with_jacobian(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            let det = a * d - b * c;
            if det.is_nan() || det <= 0.0 {
                return None;
            }
            if ex.abs().max(ey.abs()) < UNDISTORT_TOLERANCE {
                return Some((x, y));
            }
            x -= (d * ex - b * ey) / det;
            y -= (a * ey - c * ex) / det;
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
        }
        None
    }

    /// Check that the lens model is one-to-one over an image of `width × height` pixels with
    /// focal lengths `fx`, `fy` and principal point `cx`, `cy`: every pixel on the image border
    /// (sampled every 4 px) and on the straight lines from the principal point to the corners
    /// undistorts, with a positive Jacobian determinant, and the undistorted radius grows along
    /// each of those lines (so the interior, bounded by them, cannot fold either).
    pub fn check_over_image(
        &self,
        width: u32,
        height: u32,
        [fx, fy, cx, cy]: [f64; 4],
    ) -> Result<(), String> {
        if self.is_none() {
            return Ok(());
        }
        let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
        let fails = |u: f64, v: f64| self.undistort((u - cx) / fx, (v - cy) / fy).is_none();
        let step = 4.0;
        let border =
            |len: f64| (0..=(len / step).ceil() as usize).map(move |i| (i as f64 * step).min(len));
        for t in border(w) {
            for (u, v) in [(t, 0.0), (t, h)] {
                if fails(u, v) {
                    return Err(folds(u, v));
                }
            }
        }
        for t in border(h) {
            for (u, v) in [(0.0, t), (w, t)] {
                if fails(u, v) {
                    return Err(folds(u, v));
                }
            }
        }
        for (u1, v1) in [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)] {
            let steps = 256;
            let mut last_r = -1.0;
            for i in 0..=steps {
                let t = i as f64 / steps as f64;
                let (u, v) = (cx + t * (u1 - cx), cy + t * (v1 - cy));
                let Some((x, y)) = self.undistort((u - cx) / fx, (v - cy) / fy) else {
                    return Err(folds(u, v));
                };
                let r = x.hypot(y);
                if r < last_r {
                    return Err(folds(u, v));
                }
                last_r = r;
            }
        }
        Ok(())
    }
}

/// The command-line form `K1,K2,P1,P2,K3` (`plumb_bob`) or `K1,K2,P1,P2,K3,K4,K5,K6`
/// (`rational_polynomial`), in ROS / OpenCV order.
impl std::str::FromStr for LensDistortion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let d = s
            .split(',')
            .map(|t| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("{t:?} is not a number"))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        let model = match d.len() {
            5 => "plumb_bob",
            8 => "rational_polynomial",
            n => {
                return Err(format!(
                    "give 5 coefficients K1,K2,P1,P2,K3 (plumb_bob) or 8 (rational_polynomial), not {n}"
                ))
            }
        };
        Self::from_ros(model, &d)
    }
}

fn folds(u: f64, v: f64) -> String {
    format!(
        "the distortion coefficients fold the image back on itself at pixel ({u:.0}, {v:.0}): \
         they do not describe this camera's lens over its image"
    )
}

/// The undistorted ray (x, y, 1) of every pixel of one camera, row-major (index v × width + u),
/// as (x, y) in f32; NaN where the pixel has no ray (never for a camera whose distortion passed
/// [`LensDistortion::check_over_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PixelRays {
    camera: super::CameraIntrinsics,
    rays: Vec<[f32; 2]>,
}

impl PixelRays {
    /// The rays of every pixel of `camera` (parallel over rows).
    pub fn new(camera: &super::CameraIntrinsics) -> Self {
        use rayon::prelude::*;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut rays = vec![[f32::NAN; 2]; w * h];
        if w > 0 {
            rays.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
                for (u, r) in row.iter_mut().enumerate() {
                    let ray = camera.ray(u as f64, v as f64);
                    *r = [ray.x as f32, ray.y as f32];
                }
            });
        }
        PixelRays {
            camera: *camera,
            rays,
        }
    }

    /// The camera the table was built for.
    pub fn camera(&self) -> &super::CameraIntrinsics {
        &self.camera
    }

    /// The rays, row-major.
    pub fn rays(&self) -> &[[f32; 2]] {
        &self.rays
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A strong barrel lens of a wide camera (about an OpenCV calibration of a 90° webcam).
    fn barrel() -> LensDistortion {
        LensDistortion::plumb_bob([-0.28, 0.07, 0.0008, -0.0005, 0.0])
    }

    #[test]
    fn distortion_is_the_opencv_model_at_a_hand_worked_point() {
        // x = 0.3, y = -0.2: r² = 0.13; radial = 1 + 0.1·0.13 + 0.01·0.0169 = 1.013169;
        // x_d = 0.3·1.013169 + 2·0.001·0.3·(−0.2) + 0.002·(0.13 + 0.18) = 0.3039507 − 0.00012 + 0.00062
        // y_d = −0.2·1.013169 + 0.001·(0.13 + 0.08) + 2·0.002·0.3·(−0.2) = −0.2026338 + 0.00021 − 0.00024
        let d = LensDistortion::plumb_bob([0.1, 0.01, 0.001, 0.002, 0.0]);
        let (xd, yd) = d.distort(0.3, -0.2);
        assert!((xd - 0.3044507).abs() < 1e-12, "{xd}");
        assert!((yd - -0.2026638).abs() < 1e-12, "{yd}");
        // the rational denominator divides the radial factor
        let r = LensDistortion {
            coefficients: [0.1, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0],
        };
        let (xd, _) = r.distort(0.3, -0.2);
        assert!((xd - 0.3).abs() < 1e-15);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = LensDistortion {
            coefficients: [-0.2, 0.05, 0.001, -0.002, 0.01, 0.05, -0.01, 0.002],
        };
        let (x, y, e) = (0.21, -0.33, 1e-7);
        let (_, j) = d.distort_with_jacobian(x, y);
        let (a, b) = (d.distort(x + e, y), d.distort(x - e, y));
        let (c, f) = (d.distort(x, y + e), d.distort(x, y - e));
        let fd = [
            (a.0 - b.0) / (2.0 * e),
            (c.0 - f.0) / (2.0 * e),
            (a.1 - b.1) / (2.0 * e),
            (c.1 - f.1) / (2.0 * e),
        ];
        for k in 0..4 {
            assert!((j[k] - fd[k]).abs() < 1e-7, "{k}: {} vs {}", j[k], fd[k]);
        }
    }

    #[test]
    fn ros_models_parse_and_round_trip() {
        let d = LensDistortion::from_ros("plumb_bob", &[0.1, -0.2, 0.001, 0.002, 0.03]).unwrap();
        assert_eq!(
            d,
            LensDistortion::plumb_bob([0.1, -0.2, 0.001, 0.002, 0.03])
        );
        assert_eq!(d.to_ros().0, "plumb_bob");
        let r8 = [0.1, -0.2, 0.001, 0.002, 0.03, 0.1, 0.0, 0.0];
        let r = LensDistortion::from_ros("rational_polynomial", &r8).unwrap();
        assert_eq!(r.to_ros(), ("rational_polynomial", r8.to_vec()));
        // zeros are the pinhole camera whatever the model; empty too
        assert!(LensDistortion::from_ros("equidistant", &[0.0; 4])
            .unwrap()
            .is_none());
        assert!(LensDistortion::from_ros("", &[]).unwrap().is_none());
        // OpenCV's 14-vector with zero thin-prism terms is a rational model
        let mut d14 = r8.to_vec();
        d14.extend([0.0; 6]);
        assert_eq!(
            LensDistortion::from_ros("rational_polynomial", &d14).unwrap(),
            r
        );
        let e = LensDistortion::from_ros("equidistant", &[0.1, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(
            e.contains("equidistant") && e.contains("not supported"),
            "{e}"
        );
        let e = LensDistortion::from_ros("plumb_bob", &[0.1, 0.0]).unwrap_err();
        assert!(e.contains("5 coefficients"), "{e}");
        let e = LensDistortion::from_ros("plumb_bob", &[0.1, f64::NAN, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
    }

    #[test]
    fn command_line_form_parses() {
        let d: LensDistortion = "-0.28, 0.07,0.0008,-0.0005,0".parse().unwrap();
        assert_eq!(d, barrel());
        let r: LensDistortion = "0.1,0,0,0,0,0.2,0,0".parse().unwrap();
        assert_eq!(r.coefficients[5], 0.2);
        assert!("0.1,0.2"
            .parse::<LensDistortion>()
            .unwrap_err()
            .contains("not 2"));
        assert!("0.1,x,0,0,0"
            .parse::<LensDistortion>()
            .unwrap_err()
            .contains("\"x\""));
    }

    #[test]
    fn camera_json_form_round_trips() {
        let d = barrel();
        let text = serde_json::to_string(&d).unwrap();
        assert!(text.contains("\"model\":\"plumb_bob\""), "{text}");
        let back: LensDistortion = serde_json::from_str(&text).unwrap();
        assert_eq!(back, d);
        let err = serde_json::from_str::<LensDistortion>(r#"{"model":"fisheye","d":[0.1]}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("fisheye"), "{err}");
    }

    #[test]
    fn a_lens_that_folds_inside_the_image_is_refused() {
        // 640×480, f = 320 px: the corners are at r ≈ 1.25. With k1 = −0.5 alone the distorted
        // radius r(1 − 0.5 r²) peaks at r = 0.816 (r_d = 0.544 < 1.25): the corners have no ray.
        let k = [320.0, 320.0, 319.5, 239.5];
        let fold = LensDistortion::plumb_bob([-0.5, 0.0, 0.0, 0.0, 0.0]);
        let e = fold.check_over_image(640, 480, k).unwrap_err();
        assert!(e.contains("fold"), "{e}");
        barrel().check_over_image(640, 480, k).unwrap();
        LensDistortion::NONE.check_over_image(640, 480, k).unwrap();
    }

    proptest! {
        #[test]
        fn undistort_inverts_distort(x in -0.9f64..0.9, y in -0.7f64..0.7) {
            let d = barrel();
            let (xd, yd) = d.distort(x, y);
            let (ux, uy) = d.undistort(xd, yd).unwrap();
            prop_assert!((ux - x).abs() < 1e-10 && (uy - y).abs() < 1e-10);
        }

        #[test]
        fn distort_inverts_undistort(xd in -0.6f64..0.6, yd in -0.45f64..0.45) {
            let d = LensDistortion {
                coefficients: [0.12, -0.05, 0.0007, -0.0012, 0.01, 0.02, 0.0, 0.001],
            };
            let (x, y) = d.undistort(xd, yd).unwrap();
            let (bx, by) = d.distort(x, y);
            prop_assert!((bx - xd).abs() < 1e-11 && (by - yd).abs() < 1e-11);
        }
    }
}
