//! Per-pixel feature images and the feature kinds a classifier can be trained on: diffuse
//! reflectance K_d (paper 1, eqs. 10–12, 3 channels), linear RGB (3), CIE a*b* (eqs. 13–16, 2)
//! and the surface normal in the camera optical frame (3). Undefined pixels are NaN.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Which per-pixel feature a model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeatureKind {
    /// Diffuse reflectance per colour channel, `K_d = I r² / cos θ_i` (paper 1, eq. 10).
    Kd,
    /// Linear RGB in [0, 1].
    Rgb,
    /// CIE a*, b* from linear sRGB primaries with the D65 white (paper 1, eqs. 13–16).
    Ab,
    /// Unit surface normal (x, y, z) in the camera optical frame.
    Normal,
}

impl FeatureKind {
    /// Number of channels of this feature.
    pub fn channels(self) -> usize {
        match self {
            FeatureKind::Kd | FeatureKind::Rgb | FeatureKind::Normal => 3,
            FeatureKind::Ab => 2,
        }
    }
    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            FeatureKind::Kd => "kd",
            FeatureKind::Rgb => "rgb",
            FeatureKind::Ab => "ab",
            FeatureKind::Normal => "normal",
        }
    }
    /// Whether this feature needs the light position.
    pub fn needs_light(self) -> bool {
        self == FeatureKind::Kd
    }
}

impl std::fmt::Display for FeatureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FeatureKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "kd" => Ok(FeatureKind::Kd),
            "rgb" => Ok(FeatureKind::Rgb),
            "ab" => Ok(FeatureKind::Ab),
            "normal" => Ok(FeatureKind::Normal),
            _ => Err(Error::InvalidInput(format!(
                "unknown feature kind '{s}' (expected kd, rgb, ab or normal)"
            ))),
        }
    }
}

/// An H×W×C float image, row-major, channels interleaved; NaN where undefined.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Channels per pixel.
    pub channels: usize,
    /// `width × height × channels` values.
    pub data: Vec<f32>,
}

impl FeatureImage {
    /// An image with every value NaN.
    pub fn nan(width: usize, height: usize, channels: usize) -> Self {
        FeatureImage {
            width,
            height,
            channels,
            data: vec![f32::NAN; width * height * channels],
        }
    }
    /// The channels of pixel index `i` (= v × width + u).
    #[inline]
    pub fn pixel(&self, i: usize) -> &[f32] {
        &self.data[i * self.channels..(i + 1) * self.channels]
    }
    /// Whether every channel of pixel `i` is finite.
    #[inline]
    pub fn is_defined(&self, i: usize) -> bool {
        self.pixel(i).iter().all(|v| v.is_finite())
    }
    /// Write as an H×W×C float32 `.npy` file, atomically.
    pub fn write_npy(&self, path: &std::path::Path) -> Result<()> {
        crate::npy::write_f32(path, &[self.height, self.width, self.channels], &self.data)
    }
}
