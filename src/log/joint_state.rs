//! `sensor_msgs/msg/JointState`: joint names with positions (rad or m), and optional velocities
//! and efforts (empty arrays when not measured, as ROS allows).

use serde::{Deserialize, Serialize};

use super::header::{Header, Time};
use crate::robot::JointPositions;

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointStateMsg {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, same order as `name`.
    pub position: Vec<f64>,
    /// Velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    pub effort: Vec<f64>,
}

impl JointStateMsg {
    /// The named positions; names and positions must pair up and be finite.
    pub fn positions(&self) -> Result<JointPositions, String> {
        if self.name.len() != self.position.len() {
            return Err(format!(
                "joint state has {} names but {} positions",
                self.name.len(),
                self.position.len()
            ));
        }
        let mut p = JointPositions::new();
        for (n, &v) in self.name.iter().zip(&self.position) {
            if !v.is_finite() {
                return Err(format!("joint state: joint '{n}' has position {v}"));
            }
            if p.get(n).is_some() {
                return Err(format!("joint state names joint '{n}' twice"));
            }
            p.insert(n.clone(), v);
        }
        Ok(p)
    }

    /// A message with positions only.
    pub fn from_positions(positions: &JointPositions, stamp: Time) -> Self {
        JointStateMsg {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            name: positions.names().map(str::to_string).collect(),
            position: positions.iter().map(|(_, v)| v).collect(),
            velocity: Vec::new(),
            effort: Vec::new(),
        }
    }
}
