//! `geometry_msgs/msg/PoseArray` (and `geometry_msgs/msg/Pose`): poses in one frame, e.g. the
//! camera poses of a map's fused frames or of planned views, as RViz and Foxglove draw them
//! (arrows along each pose's x axis). Positions in metres, orientations as unit quaternions
//! (x, y, z, w), both in `header.frame_id`.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::header::Header;
use super::tf::QuaternionMsg;

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PointMsg {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMsg {
    /// Position.
    pub position: PointMsg,
    /// Orientation.
    pub orientation: QuaternionMsg,
}

impl PoseMsg {
    /// The pose of `iso`.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let q = iso.rotation.quaternion();
        PoseMsg {
            position: PointMsg {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: QuaternionMsg {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }

    /// The isometry (the quaternion normalised), `None` when not finite or zero.
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        let o = self.orientation;
        let q = Quaternion::new(o.w, o.x, o.y, o.z);
        let p = Point3::new(self.position.x, self.position.y, self.position.z);
        let finite = q.coords.iter().chain(p.iter()).all(|v| v.is_finite());
        if !(finite && q.norm() > 0.0) {
            return None;
        }
        Some(Isometry3::from_parts(
            Translation3::from(p.coords),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

/// `geometry_msgs/msg/PoseArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseArrayMsg {
    /// Stamp and frame of the poses.
    pub header: Header,
    /// The poses.
    pub poses: Vec<PoseMsg>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::cdr;
    use nalgebra::Vector3;

    #[test]
    fn pose_round_trips_through_cdr() {
        let iso = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let msg = PoseArrayMsg {
            header: Header::default(),
            poses: vec![PoseMsg::from_isometry(&iso)],
        };
        let back: PoseArrayMsg = cdr::decode(&cdr::encode(&msg).unwrap()).unwrap();
        let got = back.poses[0].to_isometry().unwrap();
        assert!((got.translation.vector - iso.translation.vector).norm() < 1e-15);
        assert!(got.rotation.angle_to(&iso.rotation) < 1e-12);
        let mut bad = back.poses[0];
        bad.orientation = QuaternionMsg {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(bad.to_isometry().is_none());
    }
}
