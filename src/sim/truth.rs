//! `truth.json`, the ground truth written beside a simulated frame folder: the scene description
//! the frame was rendered from (surfaces, patches, materials), the camera pose in the scene's world
//! frame, the light in the optical frame and in the world frame (metres), the exposure, the noise
//! switches and the seed, and the number of pixels of each class.

use std::path::Path;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::render::RenderTruth;
use super::scene::{Scene, SceneFile};
use crate::error::Result;
use crate::frame::Frame;

/// A rigid pose as written in JSON: translation (metres) and unit quaternion (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// Translation, metres.
    pub position: [f64; 3],
    /// Rotation as a unit quaternion, `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
}

impl PoseJson {
    /// From an isometry.
    pub fn from_isometry(p: &nalgebra::Isometry3<f64>) -> Self {
        let q = p.rotation.into_inner();
        let t = p.translation.vector;
        PoseJson {
            position: [t.x, t.y, t.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }

    /// Back to an isometry (the quaternion is renormalised).
    pub fn to_isometry(&self) -> nalgebra::Isometry3<f64> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(self.position)),
            q,
        )
    }
}

/// The content of `truth.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Exposure, DN·m².
    pub exposure: f64,
    /// Colour noise on.
    pub rgb_noise: bool,
    /// Depth noise on.
    pub depth_noise: bool,
    /// Depth holes on.
    pub depth_holes: bool,
    /// Shadow rays on.
    pub shadows: bool,
    /// Camera pose in the scene's world frame (camera optical frame → world).
    pub camera_to_world: PoseJson,
    /// Light position in the camera optical frame, metres.
    pub light_position_m: [f64; 3],
    /// Light position in the world frame, metres.
    pub light_position_world_m: [f64; 3],
    /// Class names (index = label value).
    pub classes: Vec<String>,
    /// Pixels of each class in labels.png.
    pub pixels_per_class: Vec<u64>,
    /// Scene area per class, m².
    pub class_areas_m2: Vec<f64>,
    /// The scene description (surfaces, patches, material overrides).
    pub scene: SceneFile,
}

impl FrameTruth {
    /// The truth of a render of `scene`.
    pub fn new(scene: &Scene, frame: &Frame, truth: &RenderTruth) -> Self {
        let lw = truth.camera_to_world * Point3::from(truth.light.position_m);
        let mut counts = vec![0u64; scene.class_names().len()];
        if let Some(l) = &frame.labels {
            for &c in &l.data {
                if let Some(n) = counts.get_mut(c as usize) {
                    *n += 1;
                }
            }
        }
        let o = &truth.options;
        FrameTruth {
            seed: o.seed,
            exposure: o.exposure,
            rgb_noise: o.rgb_noise,
            depth_noise: o.depth_noise,
            depth_holes: o.depth_holes,
            shadows: o.shadows,
            camera_to_world: PoseJson::from_isometry(&truth.camera_to_world),
            light_position_m: truth.light.position_m.into(),
            light_position_world_m: [lw.x, lw.y, lw.z],
            classes: scene.class_names().to_vec(),
            pixels_per_class: counts,
            class_areas_m2: scene.class_areas().to_vec(),
            scene: scene.description().clone(),
        }
    }

    /// Write as JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::atomic::write_json(path, self)
    }

    /// Read a `truth.json`.
    pub fn read(path: &Path) -> Result<Self> {
        crate::atomic::read_json(path)
    }
}
