//! Camera intrinsics (`camera.json`) and the projection between pixels and rays in the ROS
//! optical frame (x right, y down, z forward, metres). Pixel (u, v) has its centre at (u, v); its
//! distorted normalised point is ((u − cx)/fx, (v − cy)/fy), and its ray is (x, y, 1) with (x, y)
//! that point undistorted by the lens model ([`super::lens`]; the identity for a pinhole camera,
//! where `camera.json` has no `distortion`).

use std::path::Path;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::lens::LensDistortion;
use crate::error::{Error, Result};

/// Intrinsics: image size in pixels, focal lengths and principal point in pixels, lens distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Lens distortion (`camera.json` key `distortion`, `{"model": "plumb_bob", "d": [k1, k2,
    /// p1, p2, k3]}` as in a ROS `CameraInfo`; absent for a pinhole camera).
    #[serde(default, skip_serializing_if = "LensDistortion::is_none")]
    pub distortion: LensDistortion,
}

/// Largest image side accepted anywhere (guards against absurd declared sizes).
pub const MAX_IMAGE_SIDE: u32 = 16384;

impl CameraIntrinsics {
    /// Intrinsics with the given size and focal length, principal point at the image centre.
    pub fn centred(width: u32, height: u32, focal_px: f64) -> Self {
        CameraIntrinsics {
            width,
            height,
            fx: focal_px,
            fy: focal_px,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            distortion: LensDistortion::NONE,
        }
    }

    /// These intrinsics with the lens distortion `distortion`.
    pub fn with_distortion(self, distortion: LensDistortion) -> Self {
        CameraIntrinsics { distortion, ..self }
    }

    /// Check that the values make a usable camera; the message says which value is wrong.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} must be positive",
                self.width, self.height
            ));
        }
        if self.width > MAX_IMAGE_SIDE || self.height > MAX_IMAGE_SIDE {
            return Err(format!(
                "image size {}x{} is larger than {MAX_IMAGE_SIDE} pixels a side",
                self.width, self.height
            ));
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} = {v} must be a positive number of pixels"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(format!("{name} = {v} must be finite"));
            }
        }
        self.distortion.check_over_image(
            self.width,
            self.height,
            [self.fx, self.fy, self.cx, self.cy],
        )
    }

    /// Read and validate `camera.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let cam: CameraIntrinsics = serde_json::from_str(&text)
            .map_err(|e| Error::invalid_file(path, format!("invalid camera description: {e}")))?;
        cam.validate().map_err(|m| Error::invalid_file(path, m))?;
        Ok(cam)
    }

    /// Write `camera.json` atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::atomic::write_json(path, self)
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The point at z-depth `z` (metres) seen through pixel (u, v), in the optical frame.
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::from(self.ray(u, v) * z)
    }

    /// The unnormalised ray direction (z = 1) of pixel (u, v), through the lens model; NaN
    /// where the lens model has no ray (outside the image of a camera that passed
    /// [`Self::validate`]).
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        match self.distortion.undistort(xd, yd) {
            Some((x, y)) => Vector3::new(x, y, 1.0),
            None => Vector3::new(f64::NAN, f64::NAN, 1.0),
        }
    }

    /// Pixel coordinates (u, v) of a point in the optical frame, through the lens model;
    /// `None` behind the camera.
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        if p.z <= 0.0 {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let (xd, yd) = if self.distortion.is_none() {
            (x, y)
        } else {
            self.distortion.distort(x, y)
        };
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_back_project() {
        let c = CameraIntrinsics {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 520.0,
            cx: 319.5,
            cy: 239.5,
            distortion: LensDistortion::NONE,
        };
        let p = c.back_project(100.0, 400.0, 0.8);
        let (u, v) = c.project(&p).unwrap();
        assert!((u - 100.0).abs() < 1e-9 && (v - 400.0).abs() < 1e-9);
        assert!((p.z - 0.8).abs() < 1e-12);
        // through a barrel lens: the ray bends outwards, the round trip still holds
        let d = c.with_distortion(LensDistortion::plumb_bob([
            -0.28, 0.07, 0.0008, -0.0005, 0.0,
        ]));
        d.validate().unwrap();
        let q = d.back_project(10.0, 470.0, 0.8);
        let (u, v) = d.project(&q).unwrap();
        assert!((u - 10.0).abs() < 1e-8 && (v - 470.0).abs() < 1e-8);
        assert!(q.x < p.x.min(c.back_project(10.0, 470.0, 0.8).x));
    }

    #[test]
    fn camera_json_keeps_the_distortion_and_omits_none() {
        let c = CameraIntrinsics::centred(64, 48, 60.0);
        let text = serde_json::to_string(&c).unwrap();
        assert!(!text.contains("distortion"), "{text}");
        let d = c.with_distortion(LensDistortion::plumb_bob([0.05, -0.01, 0.0, 0.0, 0.0]));
        let text = serde_json::to_string(&d).unwrap();
        assert!(
            text.contains(r#""distortion":{"model":"plumb_bob","d":[0.05,-0.01,0.0,0.0,0.0]}"#),
            "{text}"
        );
        assert_eq!(serde_json::from_str::<CameraIntrinsics>(&text).unwrap(), d);
    }

    #[test]
    fn rejects_a_lens_that_folds_in_the_image() {
        let c = CameraIntrinsics::centred(640, 480, 320.0)
            .with_distortion(LensDistortion::plumb_bob([-0.5, 0.0, 0.0, 0.0, 0.0]));
        assert!(c.validate().unwrap_err().contains("fold"));
    }

    #[test]
    fn rejects_bad_focal() {
        let mut c = CameraIntrinsics::centred(4, 4, 10.0);
        c.fx = 0.0;
        assert!(c.validate().unwrap_err().contains("fx"));
        c.fx = 10.0;
        c.fy = f64::NAN;
        assert!(c.validate().unwrap_err().contains("fy"));
    }
}
