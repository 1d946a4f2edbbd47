//! The near-field point light: its position in the camera optical frame (metres), as found by
//! calibration (paper 1, eqs. 5–9), and the calibration record stored in `light.json`
//! (`{"position_m":[x,y,z], "residual":..., "saturated_pixels":..., "diffuse_pixels":..., ...}`).

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The result of a light calibration, as written to `light.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightCalibration {
    /// S: the light position in the camera optical frame, metres.
    pub position_m: [f64; 3],
    /// Fit residual: relative spread `std(u)/mean(u)` of eq. 9 over the diffuse pixels used.
    pub residual: f64,
    /// Pixels in the highlight blob (I ≥ T_s).
    pub saturated_pixels: usize,
    /// Diffuse pixels used in the final fit (after dropping outliers).
    pub diffuse_pixels: usize,
    /// Diffuse candidates before dropping outliers (plane inliers with I_min ≤ I < T_r).
    pub diffuse_candidates: usize,
    /// Centroid pixel (u, v) of the highlight.
    pub highlight_pixel: [f64; 2],
    /// P_p: the highlight's point on the plane, metres.
    pub highlight_point_m: [f64; 3],
    /// r_p: distance from P_p to the light, metres.
    pub light_distance_m: f64,
    /// N_p: unit plane normal, towards the camera.
    pub plane_normal: [f64; 3],
    /// Plane offset d of `N_p · p + d = 0`, metres.
    pub plane_offset_m: f64,
    /// RMS distance of the plane's inliers from it, metres.
    pub plane_rms_m: f64,
    /// Number of plane inliers.
    pub plane_inliers: usize,
    /// Mean u at the solution: the plane's K_d in grey intensity (0–1) · m².
    pub kd_grey: f64,
    /// T_s used.
    pub saturation_threshold: f64,
    /// T_r used.
    pub diffuse_threshold: f64,
}

impl LightCalibration {
    /// The calibrated light.
    pub fn light(&self) -> LightSource {
        let p = self.position_m;
        LightSource::at(p[0], p[1], p[2])
    }

    /// Write as `light.json` (atomically).
    pub fn write(&self, path: &std::path::Path) -> Result<()> {
        crate::atomic::write_json(path, self)
    }
}

/// A point light rigidly mounted near the camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LightSource {
    /// Position in the camera optical frame, metres.
    pub position_m: Vector3<f64>,
}

impl LightSource {
    /// A light at `position_m` (optical frame, metres).
    pub fn at(x: f64, y: f64, z: f64) -> Self {
        LightSource {
            position_m: Vector3::new(x, y, z),
        }
    }

    /// Read the light position from a `light.json` written by `surfmap calibrate` (other keys of
    /// the calibration report are ignored).
    pub fn read(path: &Path) -> Result<Self> {
        let v: serde_json::Value = crate::atomic::read_json(path)?;
        let p = v.get("position_m").ok_or_else(|| {
            Error::invalid_file(
                path,
                "no \"position_m\" key (expected the output of surfmap calibrate)",
            )
        })?;
        let arr: [f64; 3] = serde_json::from_value(p.clone()).map_err(|_| {
            Error::invalid_file(
                path,
                "\"position_m\" must be an array of three numbers (metres)",
            )
        })?;
        if !arr.iter().all(|x| x.is_finite()) {
            return Err(Error::invalid_file(
                path,
                "\"position_m\" has a non-finite value",
            ));
        }
        Ok(LightSource::at(arr[0], arr[1], arr[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_record_round_trips_and_reads_as_light() {
        let rec = LightCalibration {
            position_m: [0.08, -0.01, 0.002],
            residual: 0.012,
            saturated_pixels: 57,
            diffuse_pixels: 250_000,
            diffuse_candidates: 260_000,
            highlight_pixel: [350.5, 231.0],
            highlight_point_m: [0.04, -0.005, 0.5],
            light_distance_m: 0.5,
            plane_normal: [0.0, 0.0, -1.0],
            plane_offset_m: 0.5,
            plane_rms_m: 0.001,
            plane_inliers: 300_000,
            kd_grey: 0.1,
            saturation_threshold: 250.0,
            diffuse_threshold: 240.0,
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("light.json");
        rec.write(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        for key in [
            "position_m",
            "residual",
            "saturated_pixels",
            "diffuse_pixels",
        ] {
            assert!(
                text.contains(&format!("\"{key}\"")),
                "{key} missing in {text}"
            );
        }
        let back: LightCalibration = crate::atomic::read_json(&path).unwrap();
        assert_eq!(back, rec);
        assert_eq!(LightSource::read(&path).unwrap(), rec.light());
    }

    #[test]
    fn bad_light_files_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("light.json");
        std::fs::write(&path, r#"{"position_m":[1,2]}"#).unwrap();
        let e = LightSource::read(&path).unwrap_err().to_string();
        assert!(
            e.contains("light.json") && e.contains("three numbers"),
            "{e}"
        );
        std::fs::write(&path, r#"{"residual":1}"#).unwrap();
        let e = LightSource::read(&path).unwrap_err().to_string();
        assert!(e.contains("position_m"), "{e}");
        let e = LightSource::read(&dir.path().join("none.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.json"), "{e}");
    }
}
