//! The planner's output file, `views.json` (issue 6's exact interface): a JSON array of views in
//! visiting order,
//! `[{"joint_positions":{name:value}, "camera_pose":{"position":[x,y,z],"quaternion_xyzw":[x,y,z,w]},
//! "expected_gain":f, "visible_surfels":n}, ...]`, where `camera_pose` is the forward kinematics of
//! `joint_positions` in the URDF root frame (metres, radians; the optical frame of the camera
//! link) and `expected_gain` is the expected class-entropy reduction in bits.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A camera pose as JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// Position of the optical centre, metres.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion, x y z w.
    pub quaternion_xyzw: [f64; 4],
}

impl PoseJson {
    /// From a pose.
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let q = p.rotation.quaternion();
        PoseJson {
            position: [t.x, t.y, t.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }

    /// To a pose (the quaternion is normalised); `None` if it is not finite or has zero length.
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let q = Quaternion::new(w, x, y, z);
        if q.norm().partial_cmp(&1e-9) != Some(std::cmp::Ordering::Greater)
            || !self.position.iter().all(|v| v.is_finite())
        {
            return None;
        }
        Some(Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

/// One planned view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedView {
    /// Joint values by name (radians or metres).
    pub joint_positions: BTreeMap<String, f64>,
    /// FK of the joints: the camera optical frame in the URDF root frame.
    pub camera_pose: PoseJson,
    /// Expected class-entropy reduction when chosen, bits.
    pub expected_gain: f64,
    /// Number of surfels the view sees.
    pub visible_surfels: usize,
}

/// Write the views atomically.
pub fn write_views(path: &Path, views: &[PlannedView]) -> Result<()> {
    crate::atomic::write_json(path, &views)
}

/// Read a views file back.
pub fn read_views(path: &Path) -> Result<Vec<PlannedView>> {
    let v: Vec<PlannedView> = crate::atomic::read_json(path)?;
    if v.iter().any(|x| x.camera_pose.to_isometry().is_none()) {
        return Err(Error::invalid_file(
            path,
            "a camera_pose is not a finite pose",
        ));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_round_trip_with_the_exact_keys() {
        let pose = Isometry3::new(
            nalgebra::Vector3::new(0.1, -0.2, 0.3),
            nalgebra::Vector3::new(0.4, 0.5, -0.6),
        );
        let v = PlannedView {
            joint_positions: [("a".to_string(), 0.5), ("b".to_string(), -1.0)].into(),
            camera_pose: PoseJson::from_isometry(&pose),
            expected_gain: 12.5,
            visible_surfels: 42,
        };
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("views.json");
        write_views(&p, std::slice::from_ref(&v)).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let o = json[0].as_object().unwrap();
        let mut keys: Vec<&str> = o.keys().map(|s| s.as_str()).collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "camera_pose",
                "expected_gain",
                "joint_positions",
                "visible_surfels"
            ]
        );
        assert!(json[0]["camera_pose"]["quaternion_xyzw"].is_array());
        let back = read_views(&p).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].joint_positions, v.joint_positions);
        assert_eq!(back[0].visible_surfels, 42);
        assert_eq!(back[0].expected_gain, 12.5);
        let iso = back[0].camera_pose.to_isometry().unwrap();
        assert!((iso.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
    }
}
