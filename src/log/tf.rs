//! `tf2_msgs/msg/TFMessage` (on `/tf` and `/tf_static`) and a small transform buffer: each
//! `TransformStamped` gives `child_to_parent` (the child frame's pose in the parent frame, metres
//! and a unit quaternion). Static transforms hold at all times; dynamic ones are looked up at the
//! latest stamp not after the query (or the first one). Lookups compose edges through the tree.

use std::collections::HashMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::header::{Header, Time};

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3Msg {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuaternionMsg {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransformMsg {
    /// Translation, metres.
    pub translation: Vector3Msg,
    /// Rotation.
    pub rotation: QuaternionMsg,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStampedMsg {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// `child_to_parent`.
    pub transform: TransformMsg,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStampedMsg>,
}

impl TransformStampedMsg {
    /// From a pose of `child` in `parent`.
    pub fn new(parent: &str, child: &str, child_to_parent: &Isometry3<f64>, stamp: Time) -> Self {
        let t = child_to_parent.translation.vector;
        let q = child_to_parent.rotation.coords;
        TransformStampedMsg {
            header: Header {
                stamp,
                frame_id: parent.to_string(),
            },
            child_frame_id: child.to_string(),
            transform: TransformMsg {
                translation: Vector3Msg {
                    x: t.x,
                    y: t.y,
                    z: t.z,
                },
                rotation: QuaternionMsg {
                    x: q.x,
                    y: q.y,
                    z: q.z,
                    w: q.w,
                },
            },
        }
    }

    /// The pose `child_to_parent` (quaternion renormalised; an invalid one is an error).
    pub fn isometry(&self) -> Result<Isometry3<f64>, String> {
        let (t, r) = (self.transform.translation, self.transform.rotation);
        let q = Quaternion::new(r.w, r.x, r.y, r.z);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-6 && [t.x, t.y, t.z].iter().all(|v| v.is_finite())) {
            return Err(format!(
                "transform {} -> {} is not a valid pose",
                self.header.frame_id, self.child_frame_id
            ));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(t.x, t.y, t.z),
            UnitQuaternion::from_quaternion(q),
        ))
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
struct Edge {
    parent: String,
    /// (stamp ns, child_to_parent), sorted by stamp; static edges have one entry.
    samples: Vec<(i64, Isometry3<f64>)>,
    is_static: bool,
}

/// A frame's name as tf2 compares it: without the leading `/` of ROS 1 names (bags converted
/// from ROS 1 say `/base_link` where ROS 2 says `base_link`).
pub fn frame_name(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// Transforms collected from `/tf` and `/tf_static`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
}

impl TfBuffer {
    /// Add the transforms of one message.
    pub fn add(&mut self, msg: &TfMessage, is_static: bool) -> Result<(), String> {
        for t in &msg.transforms {
            let iso = t.isometry()?;
            let e = self
                .edges
                .entry(frame_name(&t.child_frame_id).to_string())
                .or_default();
            e.parent = frame_name(&t.header.frame_id).to_string();
            e.is_static = is_static;
            if is_static {
                e.samples = vec![(0, iso)];
            } else {
                e.samples.push((t.header.stamp.to_nanos(), iso));
            }
        }
        Ok(())
    }

    /// Sort dynamic samples by stamp (call once after adding everything).
    pub fn finish(&mut self) {
        for e in self.edges.values_mut() {
            e.samples.sort_by_key(|s| s.0);
        }
    }

    /// The latest stamp of a dynamic (`/tf`) transform, ns (None without one).
    pub fn last_dynamic_ns(&self) -> Option<i64> {
        self.edges
            .values()
            .filter(|e| !e.is_static)
            .filter_map(|e| e.samples.iter().map(|s| s.0).max())
            .max()
    }

    /// Number of distinct child frames.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// True when no transform was seen.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    fn edge_at(&self, child: &str, stamp_ns: i64) -> Option<(&str, Isometry3<f64>)> {
        let e = self.edges.get(child)?;
        let i = e.samples.partition_point(|s| s.0 <= stamp_ns);
        let s = if e.is_static || i == 0 {
            e.samples.first()?
        } else {
            &e.samples[i - 1]
        };
        Some((e.parent.as_str(), s.1))
    }

    /// `source_to_target` at `stamp_ns`, if `source` and `target` are connected.
    pub fn lookup(&self, target: &str, source: &str, stamp_ns: i64) -> Option<Isometry3<f64>> {
        // Poses of both frames in the root of their tree.
        let to_root = |start: &str| {
            let mut f = start.to_string();
            let mut acc = Isometry3::identity();
            let mut path = vec![(f.clone(), acc)];
            let mut hops = 0;
            while let Some((parent, iso)) = self.edge_at(&f, stamp_ns) {
                acc = iso * acc;
                f = parent.to_string();
                path.push((f.clone(), acc));
                hops += 1;
                if hops > self.edges.len() {
                    break;
                }
            }
            path
        };
        let s = to_root(frame_name(source));
        let t = to_root(frame_name(target));
        for (sf, s_to) in &s {
            if let Some((_, t_to)) = t.iter().find(|(tf, _)| tf == sf) {
                return Some(t_to.inverse() * s_to);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composes_through_the_tree() {
        let a = Isometry3::translation(1.0, 0.0, 0.0);
        let b = Isometry3::rotation(nalgebra::Vector3::z() * 0.5);
        let mut buf = TfBuffer::default();
        let msg = TfMessage {
            transforms: vec![
                TransformStampedMsg::new("world", "base_link", &a, Time::default()),
                TransformStampedMsg::new("world", "table", &b, Time::default()),
            ],
        };
        buf.add(&msg, true).unwrap();
        buf.finish();
        let got = buf.lookup("table", "base_link", 5).unwrap();
        let want = b.inverse() * a;
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(buf.lookup("world", "nowhere", 0).is_none());
        assert!(buf.lookup("world", "base_link", 0).is_some());
    }

    #[test]
    fn ros1_leading_slashes_name_the_same_frames() {
        let a = Isometry3::translation(0.0, 0.5, 0.0);
        let mut buf = TfBuffer::default();
        let msg = TfMessage {
            transforms: vec![TransformStampedMsg::new(
                "/world",
                "/base_link",
                &a,
                Time::default(),
            )],
        };
        buf.add(&msg, true).unwrap();
        buf.finish();
        for (t, s) in [
            ("world", "base_link"),
            ("/world", "base_link"),
            ("world", "/base_link"),
        ] {
            let got = buf.lookup(t, s, 0).unwrap();
            assert!(
                (got.translation.vector - a.translation.vector).norm() < 1e-15,
                "{t} {s}"
            );
        }
    }
}
