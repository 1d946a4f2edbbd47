//! Planned views as a joint trajectory the arm's controller can execute
//! (`trajectory_msgs/msg/JointTrajectory`, [`crate::log::joint_trajectory`]), and the views'
//! camera poses as a `geometry_msgs/msg/PoseArray`, written together as a ROS 2 MCAP log.
//!
//! Timing. ros2_control's `joint_trajectory_controller` interpolates between waypoints that carry
//! positions and velocities with cubic splines. Each view is two waypoints at rest (velocity 0):
//! arrival and departure, `view_time` apart (settling and capture, the planner's `--view-time`).
//! A rest-to-rest cubic `q(s) = q_a + Δq (3s² − 2s³)` over `T` seconds peaks at `1.5 Δq / T`
//! half-way, so a move lasts
//!
//! `T = 1.5 · max_j |Δq_j| / (k · v_j)`,
//!
//! with `v_j` the URDF's velocity limit and `k` ∈ (0, 1] the speed scale: no joint then exceeds
//! `k · v_j` (acceleration peaks at `6 Δq / T²` at the ends; not bounded here, as the URDF gives
//! no acceleration limit). The first view is reached from `start` (the arm's joints now) by the
//! same rule, or, without `start`, after `lead_in` seconds: the controller then moves from
//! wherever the arm is, and the user must know that move is clear. Via points of the route
//! ([`super::route`], which keeps the camera clear of the structure along the moves) are
//! waypoints at rest without a dwell. Units: radians (metres for prismatic joints) and seconds;
//! poses in the URDF root frame.

use std::path::Path;

use super::output::PlannedView;
use super::reach::JointValues;
use super::route::Waypoint;
use super::travel::TravelCost;
use crate::error::{Error, Result};
use crate::log::header::{Header, Time};
use crate::log::joint_trajectory::{DurationMsg, JointTrajectoryMsg, JointTrajectoryPointMsg};
use crate::log::pose_array::{PoseArrayMsg, PoseMsg};
use crate::log::{schema, LogWriter, Topics};

/// Topic of the planned joint trajectory.
pub const TRAJECTORY_TOPIC: &str = "/surfmap/planned_trajectory";
/// Topic of the planned views' camera poses.
pub const VIEWS_TOPIC: &str = "/surfmap/planned_views";

/// Timing of the trajectory (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryTiming {
    /// Speed limit per joint (rad/s, m/s), in `joint_names` order; non-positive or infinite:
    /// unlimited.
    pub speed_limits: Vec<f64>,
    /// Fraction of the speed limits the moves may use, (0, 1].
    pub speed_scale: f64,
    /// Dwell at each view, seconds (≥ 0).
    pub view_time_s: f64,
    /// The arm's joints before the first view, if known.
    pub start: Option<JointValues>,
    /// Time to the first view when `start` is not known, seconds (> 0).
    pub lead_in_s: f64,
}

/// The rest-to-rest spline's peak velocity over its mean velocity (cubic: 1.5).
pub const CUBIC_PEAK_FACTOR: f64 = 1.5;

/// The trajectory through `route`'s waypoints (views dwell `view_time`, via points do not) for
/// the joints `joint_names` (the waypoints' order).
pub fn joint_trajectory(
    route: &[Waypoint],
    joint_names: &[String],
    timing: &TrajectoryTiming,
) -> Result<JointTrajectoryMsg> {
    if !(timing.speed_scale > 0.0 && timing.speed_scale <= 1.0) {
        return Err(Error::InvalidInput(format!(
            "speed scale {} must be in (0, 1]",
            timing.speed_scale
        )));
    }
    if !(timing.view_time_s >= 0.0 && timing.view_time_s.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "view time {} s must be finite and ≥ 0",
            timing.view_time_s
        )));
    }
    if !(timing.lead_in_s > 0.0 && timing.lead_in_s.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "lead-in {} s must be finite and > 0",
            timing.lead_in_s
        )));
    }
    if timing.speed_limits.len() != joint_names.len() {
        return Err(Error::InvalidInput(format!(
            "{} speed limits for {} joints",
            timing.speed_limits.len(),
            joint_names.len()
        )));
    }
    let scaled = timing
        .speed_limits
        .iter()
        .map(|v| v * timing.speed_scale)
        .collect();
    // view_time only matters to the planner's discount; here any positive value will do
    let travel = TravelCost::new(scaled, 1.0);
    let n = joint_names.len();
    if let Some(bad) = timing
        .start
        .iter()
        .chain(route.iter().map(|w| &w.joints))
        .find(|q| q.0.len() != n)
    {
        return Err(Error::InvalidInput(format!(
            "a waypoint has {} joint values for {n} joints",
            bad.0.len()
        )));
    }
    let rest = vec![0.0; joint_names.len()];
    let point = |q: &JointValues, t: f64| JointTrajectoryPointMsg {
        positions: q.0.clone(),
        velocities: rest.clone(),
        time_from_start: DurationMsg::from_seconds(t),
        ..Default::default()
    };
    let mut points = Vec::with_capacity(2 * route.len());
    let mut t = 0.0;
    for (k, w) in route.iter().enumerate() {
        let q = &w.joints;
        let from = if k == 0 {
            timing.start.as_ref()
        } else {
            Some(&route[k - 1].joints)
        };
        let mv = match from {
            Some(a) => CUBIC_PEAK_FACTOR * travel.seconds(a, q),
            None => timing.lead_in_s,
        };
        // two waypoints at the same joints still need distinct, increasing times
        t += mv.max(if points.is_empty() { 0.0 } else { 1e-3 });
        points.push(point(q, t));
        if w.view.is_some() && timing.view_time_s > 0.0 {
            t += timing.view_time_s;
            points.push(point(q, t));
        }
    }
    Ok(JointTrajectoryMsg {
        header: Header::default(),
        joint_names: joint_names.to_vec(),
        points,
    })
}

/// The joints of each view in `joint_names` order; an error names a view that lacks one.
pub fn view_joints(views: &[PlannedView], joint_names: &[String]) -> Result<Vec<JointValues>> {
    views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            joint_names
                .iter()
                .map(|n| {
                    v.joint_positions.get(n).copied().ok_or_else(|| {
                        Error::InvalidInput(format!("view {} has no value for joint '{n}'", k + 1))
                    })
                })
                .collect::<Result<Vec<f64>>>()
                .map(JointValues)
        })
        .collect()
}

/// The views' camera poses, in `frame_id`.
pub fn view_poses(views: &[PlannedView], frame_id: &str) -> Result<PoseArrayMsg> {
    let poses = views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            v.camera_pose
                .to_isometry()
                .map(|p| PoseMsg::from_isometry(&p))
                .ok_or_else(|| {
                    Error::InvalidInput(format!("view {}: camera_pose is not a pose", k + 1))
                })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(PoseArrayMsg {
        header: Header {
            stamp: Time::default(),
            frame_id: frame_id.to_string(),
        },
        poses,
    })
}

/// Write the trajectory and the view poses to the MCAP log `path`, atomically (both latched,
/// at log time 0). Returns the trajectory's duration, seconds.
pub fn write_log(
    path: &Path,
    trajectory: &JointTrajectoryMsg,
    poses: &PoseArrayMsg,
) -> Result<f64> {
    let mut w = LogWriter::create(path, &Topics::default())?;
    w.latch(TRAJECTORY_TOPIC);
    w.latch(VIEWS_TOPIC);
    w.write_message(TRAJECTORY_TOPIC, schema::JOINT_TRAJECTORY, 0, trajectory)?;
    w.write_message(VIEWS_TOPIC, schema::POSE_ARRAY, 0, poses)?;
    w.finish()?;
    Ok(trajectory
        .points
        .last()
        .map_or(0.0, |p| p.time_from_start.seconds()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::output::PoseJson;
    use nalgebra::Isometry3;
    use std::collections::BTreeMap;

    fn view(a: f64, b: f64) -> PlannedView {
        PlannedView {
            joint_positions: BTreeMap::from([("a".to_string(), a), ("b".to_string(), b)]),
            camera_pose: PoseJson::from_isometry(&Isometry3::identity()),
            expected_gain: 1.0,
            visible_surfels: 1,
        }
    }

    fn waypoints(views: &[PlannedView], names: &[String]) -> Vec<Waypoint> {
        view_joints(views, names)
            .unwrap()
            .into_iter()
            .enumerate()
            .map(|(k, joints)| Waypoint {
                joints,
                view: Some(k),
            })
            .collect()
    }

    fn timing(start: Option<Vec<f64>>) -> TrajectoryTiming {
        TrajectoryTiming {
            speed_limits: vec![1.0, 2.0],
            speed_scale: 0.5,
            view_time_s: 1.0,
            start: start.map(JointValues),
            lead_in_s: 5.0,
        }
    }

    #[test]
    fn moves_are_timed_so_the_cubic_peaks_at_the_scaled_limit() {
        let names = vec!["a".to_string(), "b".to_string()];
        let views = [view(0.0, 0.0), view(0.3, -1.0), view(0.3, -1.0)];
        let route = waypoints(&views, &names);
        let t = joint_trajectory(&route, &names, &timing(None)).unwrap();
        let times: Vec<f64> = t
            .points
            .iter()
            .map(|p| p.time_from_start.seconds())
            .collect();
        // lead-in 5 s, dwell 1 s; move 2: max(0.3 / 0.5, 1.0 / 1.0) = 1 s → 1.5 s; move 3: none
        // (same joints) → 1 ms
        let want = [5.0, 6.0, 7.5, 8.5, 8.501, 9.501];
        assert_eq!(times.len(), want.len());
        for (g, w) in times.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{times:?}");
        }
        assert_eq!(t.points[2].positions, vec![0.3, -1.0]);
        assert!(t.points.iter().all(|p| p.velocities == vec![0.0, 0.0]));
        // the peak speed of each move's cubic, 1.5 Δq / T, is at most k · v for every joint
        for w in t.points.windows(2) {
            let dt = w[1].time_from_start.seconds() - w[0].time_from_start.seconds();
            for (j, lim) in [0.5, 1.0].iter().enumerate() {
                let dq = (w[1].positions[j] - w[0].positions[j]).abs();
                assert!(1.5 * dq / dt <= lim + 1e-9);
            }
        }
        // from a known start: the first move is timed like the others
        let t = joint_trajectory(&route[..1], &names, &timing(Some(vec![0.5, 0.0]))).unwrap();
        assert!((t.points[0].time_from_start.seconds() - 1.5).abs() < 1e-9);
        // a via point is passed at rest without a dwell
        let via = Waypoint {
            joints: JointValues(vec![0.15, -0.5]),
            view: None,
        };
        let with_via = [route[0].clone(), via, route[1].clone()];
        let t = joint_trajectory(&with_via, &names, &timing(None)).unwrap();
        let times: Vec<f64> = t
            .points
            .iter()
            .map(|p| p.time_from_start.seconds())
            .collect();
        // 5, 6 (dwell), via after 1.5 · 0.5 = 0.75 s, view 2 after another 0.75 s, 1 s dwell
        let want = [5.0, 6.0, 6.75, 7.5, 8.5];
        assert_eq!(times.len(), want.len(), "{times:?}");
        for (g, w) in times.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{times:?}");
        }
    }

    #[test]
    fn bad_settings_and_missing_joints_are_errors() {
        let names = vec!["a".to_string(), "b".to_string()];
        let views = [view(0.0, 0.0)];
        let mut bad = timing(None);
        bad.speed_scale = 1.5;
        assert!(joint_trajectory(&waypoints(&views, &names), &names, &bad).is_err());
        let names3 = vec!["a".to_string(), "b".to_string(), "c".to_string()];
        let e = view_joints(&views, &names3).unwrap_err();
        assert!(e.to_string().contains("joint 'c'"), "{e}");
        let mut t3 = timing(None);
        t3.speed_limits = vec![1.0; 3];
        assert!(joint_trajectory(&waypoints(&views, &names), &names3, &t3).is_err());
    }
}
