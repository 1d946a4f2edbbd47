//! The cost of moving the arm between views, in the robot's time.
//!
//! A move from joints `a` to `b` takes `t = max_j |b_j − a_j| / v_j` seconds when every joint
//! moves at once and the slowest one (relative to its speed limit `v_j`, the URDF's `velocity`)
//! sets the pace; acceleration is not modelled, so short moves are underestimated. Each view
//! also costs a fixed `view_time` (settling after the move, capture; an assumption about the
//! inspection procedure, configurable, not measured here). The greedy planner divides a view's
//! gain by the time it costs relative to a view without travel,
//!
//! `score = gain / (1 + t / view_time) = view_time · gain / (view_time + t)`,
//!
//! i.e. it ranks views by gain per second of the robot's time. (Before, the score halved at a
//! fixed 1 rad of the largest joint change, which for the UR5e — π rad/s on its three large
//! joints, 2π rad/s on the wrist — meant a 0.3 s move cost as much as a whole view.)
//! The coverage sweep orders its views by the same travel time, and a view's IK is solved again
//! from the previous joints when that makes the move shorter in time.
//! Units: radians (metres for prismatic joints) and seconds.

use super::reach::{JointValues, Reachability};

/// Time cost of the moves between views (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct TravelCost {
    /// Speed limit per joint, in [`JointValues`] order, rad/s (m/s); a joint without an entry,
    /// or with an infinite one, moves in no time.
    speeds: Vec<f64>,
    /// Fixed time of a view, seconds.
    view_time_s: f64,
}

impl Default for TravelCost {
    /// No travel cost: no joint has a speed limit.
    fn default() -> Self {
        TravelCost {
            speeds: Vec::new(),
            view_time_s: 1.0,
        }
    }
}

impl TravelCost {
    /// Joints moving at `speeds` (rad/s or m/s, [`JointValues`] order) and `view_time_s` seconds
    /// per view (must be positive; non-positive speeds count as unlimited).
    pub fn new(speeds: Vec<f64>, view_time_s: f64) -> Self {
        debug_assert!(view_time_s > 0.0);
        TravelCost {
            speeds: speeds
                .into_iter()
                .map(|v| if v > 0.0 { v } else { f64::INFINITY })
                .collect(),
            view_time_s,
        }
    }

    /// The speed limits of an arm ([`Reachability::speed_limits`]; for a URDF chain its
    /// joints' `velocity`, [`crate::robot::Chain::speed_limits`]).
    pub fn of(arm: &dyn Reachability, view_time_s: f64) -> Self {
        Self::new(arm.speed_limits(), view_time_s)
    }

    /// Fixed time of a view, seconds.
    pub fn view_time_s(&self) -> f64 {
        self.view_time_s
    }

    /// Time of the move from `from` to `to`, seconds.
    pub fn seconds(&self, from: &JointValues, to: &JointValues) -> f64 {
        from.0
            .iter()
            .zip(&to.0)
            .zip(&self.speeds)
            .map(|((a, b), v)| (a - b).abs() / v)
            .fold(0.0, f64::max)
    }

    /// The factor a view's gain is multiplied by after a move of `travel_s` seconds.
    #[inline]
    pub fn discount(&self, travel_s: f64) -> f64 {
        1.0 / (1.0 + travel_s / self.view_time_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slowest_joint_relative_to_its_speed_sets_the_time() {
        // UR5e-like: large joints π rad/s, wrist 2π rad/s.
        let pi = std::f64::consts::PI;
        let c = TravelCost::new(vec![pi, pi, 2.0 * pi], 1.0);
        let a = JointValues(vec![0.0, 0.0, 0.0]);
        // 1 rad on a large joint: 1/π s; 3 rad on the wrist: 3/(2π) s, the longer.
        let b = JointValues(vec![1.0, -0.5, 3.0]);
        assert!((c.seconds(&a, &b) - 3.0 / (2.0 * pi)).abs() < 1e-15);
        assert_eq!(c.seconds(&b, &a), c.seconds(&a, &b));
        assert_eq!(c.seconds(&a, &a), 0.0);
    }

    #[test]
    fn the_score_is_gain_per_second_of_robot_time() {
        let c = TravelCost::new(vec![1.0], 2.0);
        // A 2 s move doubles the time of a 2 s view: half the score.
        assert!((c.discount(2.0) - 0.5).abs() < 1e-15);
        assert_eq!(c.discount(0.0), 1.0);
        // Gain 10 after a 1 s move scores 10 · 2/3 ≈ 6.67, below gain 8 with no move.
        assert!(10.0 * c.discount(1.0) < 8.0 * c.discount(0.0));
    }

    #[test]
    fn unlimited_joints_cost_no_time() {
        let c = TravelCost::new(vec![0.0, f64::INFINITY], 1.0);
        let a = JointValues(vec![0.0, 0.0]);
        let b = JointValues(vec![5.0, 5.0]);
        assert_eq!(c.seconds(&a, &b), 0.0);
        assert_eq!(TravelCost::default().seconds(&a, &b), 0.0);
    }

    #[test]
    #[allow(clippy::approx_constant)] // the URDF's own rounded values of π and 2π
    fn the_ur5e_urdf_gives_its_speed_limits() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let arm =
            super::super::reach::ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
        let c = TravelCost::of(&arm, 1.0);
        let a = JointValues(vec![0.0; 6]);
        let mut b = a.clone();
        b.0[0] = std::f64::consts::PI; // the base, velocity="3.14159"
        assert!((c.seconds(&a, &b) - std::f64::consts::PI / 3.14159).abs() < 1e-12);
        let mut w = a.clone();
        w.0[5] = std::f64::consts::PI; // the last wrist joint, velocity="6.28319"
        assert!((c.seconds(&a, &w) - std::f64::consts::PI / 6.28319).abs() < 1e-12);
    }
}
