//! `trajectory_msgs/msg/JointTrajectory`: an ordered list of joint-space waypoints with times
//! from the start, the message ros2_control's `joint_trajectory_controller` (e.g. the UR
//! driver's `scaled_joint_trajectory_controller`) executes. Positions in radians (metres for
//! prismatic joints) in the order of `joint_names`; velocities rad/s; `time_from_start` is a
//! `builtin_interfaces/Duration`.

use serde::{Deserialize, Serialize};

use super::header::Header;

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DurationMsg {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, 0 ≤ nanosec < 1e9.
    pub nanosec: u32,
}

impl DurationMsg {
    /// The duration of `seconds` (≥ 0), rounded to the nanosecond.
    pub fn from_seconds(seconds: f64) -> Self {
        let ns = (seconds.max(0.0) * 1e9).round() as i64;
        DurationMsg {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// In seconds.
    pub fn seconds(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// `trajectory_msgs/msg/JointTrajectoryPoint`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectoryPointMsg {
    /// Positions, in the order of the trajectory's `joint_names`.
    pub positions: Vec<f64>,
    /// Velocities (empty or one per joint).
    pub velocities: Vec<f64>,
    /// Accelerations (empty or one per joint).
    pub accelerations: Vec<f64>,
    /// Efforts (empty).
    pub effort: Vec<f64>,
    /// When the point is to be reached, from the trajectory's start.
    pub time_from_start: DurationMsg,
}

/// `trajectory_msgs/msg/JointTrajectory`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectoryMsg {
    /// Stamp (0: start on receipt) and frame (unused by controllers).
    pub header: Header,
    /// The joints, in the order of each point's values.
    pub joint_names: Vec<String>,
    /// The waypoints, in time order.
    pub points: Vec<JointTrajectoryPointMsg>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::cdr;

    #[test]
    fn duration_splits_seconds_and_nanoseconds() {
        let d = DurationMsg::from_seconds(2.75);
        assert_eq!(
            d,
            DurationMsg {
                sec: 2,
                nanosec: 750_000_000
            }
        );
        assert_eq!(d.seconds(), 2.75);
        assert_eq!(DurationMsg::from_seconds(-1.0), DurationMsg::default());
    }

    #[test]
    fn trajectory_round_trips_through_cdr() {
        let msg = JointTrajectoryMsg {
            header: Header::default(),
            joint_names: vec!["a".into(), "b".into()],
            points: vec![JointTrajectoryPointMsg {
                positions: vec![0.5, -1.0],
                velocities: vec![0.0, 0.0],
                time_from_start: DurationMsg::from_seconds(1.25),
                ..Default::default()
            }],
        };
        let back: JointTrajectoryMsg = cdr::decode(&cdr::encode(&msg).unwrap()).unwrap();
        assert_eq!(back, msg);
    }
}
