//! The near-field point light: its position in the camera optical frame (metres), as found by
//! calibration (paper 1, eqs. 5–9) and stored in `light.json` (`{"position_m":[x,y,z], ...}`).

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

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
