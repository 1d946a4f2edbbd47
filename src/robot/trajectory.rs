//! A dwell-and-move joint trajectory through waypoints, as an inspection sweep drives the arm:
//! the arm rests `dwell_s` at each waypoint (the image is taken in the middle of the rest) and
//! moves to the next with the cubic smoothstep `q(s) = q_a + (3s² − 2s³)(q_b − q_a)`, whose peak
//! joint speed is `1.5 · |Δq| / T`; each move lasts `max(min_move_s, 1.5 · max|Δq| / max_speed)`
//! so no joint exceeds `max_speed` (rad/s or m/s). Times are nanoseconds from the start.

use crate::error::{Error, Result};

/// A trajectory through joint-space waypoints.
#[derive(Debug, Clone, PartialEq)]
pub struct DwellTrajectory {
    waypoints: Vec<Vec<f64>>,
    dwell_ns: i64,
    moves_ns: Vec<i64>,
}

impl DwellTrajectory {
    /// Build from waypoints (each of the same length, at least one).
    pub fn new(
        waypoints: Vec<Vec<f64>>,
        dwell_s: f64,
        min_move_s: f64,
        max_speed: f64,
    ) -> Result<Self> {
        if waypoints.is_empty() {
            return Err(Error::InvalidInput(
                "a trajectory needs at least one waypoint".into(),
            ));
        }
        let n = waypoints[0].len();
        if waypoints.iter().any(|w| w.len() != n) {
            return Err(Error::InvalidInput(
                "trajectory waypoints differ in length".into(),
            ));
        }
        if !(dwell_s > 0.0 && min_move_s >= 0.0 && max_speed > 0.0) {
            return Err(Error::InvalidInput(format!(
                "dwell {dwell_s} s must be positive, move {min_move_s} s non-negative, \
                 speed {max_speed} positive"
            )));
        }
        let moves_ns = waypoints
            .windows(2)
            .map(|w| {
                let dq = w[0]
                    .iter()
                    .zip(&w[1])
                    .map(|(a, b)| (b - a).abs())
                    .fold(0.0, f64::max);
                let t = min_move_s.max(1.5 * dq / max_speed);
                (t * 1e9).ceil() as i64
            })
            .collect();
        Ok(DwellTrajectory {
            waypoints,
            dwell_ns: (dwell_s * 1e9).round() as i64,
            moves_ns,
        })
    }

    /// Start of the dwell at waypoint `i`, ns.
    fn dwell_start(&self, i: usize) -> i64 {
        i as i64 * self.dwell_ns + self.moves_ns[..i].iter().sum::<i64>()
    }

    /// Middle of the dwell at waypoint `i` (when its image is taken), ns.
    pub fn dwell_middle_ns(&self, i: usize) -> i64 {
        self.dwell_start(i) + self.dwell_ns / 2
    }

    /// Total duration, ns.
    pub fn duration_ns(&self) -> i64 {
        self.dwell_start(self.waypoints.len() - 1) + self.dwell_ns
    }

    /// Joint values at time `t_ns` (clamped to the trajectory's span).
    pub fn at(&self, t_ns: i64) -> Vec<f64> {
        let t = t_ns.clamp(0, self.duration_ns());
        let mut start = 0;
        for i in 0..self.waypoints.len() {
            let end_dwell = start + self.dwell_ns;
            if t <= end_dwell || i + 1 == self.waypoints.len() {
                return self.waypoints[i].clone();
            }
            let end_move = end_dwell + self.moves_ns[i];
            if t < end_move {
                let s = (t - end_dwell) as f64 / self.moves_ns[i] as f64;
                let h = s * s * (3.0 - 2.0 * s);
                return self.waypoints[i]
                    .iter()
                    .zip(&self.waypoints[i + 1])
                    .map(|(a, b)| a + h * (b - a))
                    .collect();
            }
            start = end_move;
        }
        self.waypoints.last().expect("non-empty").clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dwells_moves_and_speed_limit() {
        let tr =
            DwellTrajectory::new(vec![vec![0.0, 0.0], vec![1.0, -0.5]], 0.4, 0.5, 1.0).unwrap();
        // Move time: max(0.5, 1.5 · 1.0 / 1.0) = 1.5 s.
        assert_eq!(tr.duration_ns(), 2_300_000_000);
        assert_eq!(tr.at(200_000_000), vec![0.0, 0.0]);
        assert_eq!(tr.dwell_middle_ns(1), 1_900_000_000 + 200_000_000);
        assert_eq!(tr.at(tr.dwell_middle_ns(1)), vec![1.0, -0.5]);
        // Half way through the move: half way in joint space.
        let mid = tr.at(400_000_000 + 750_000_000);
        assert!((mid[0] - 0.5).abs() < 1e-9 && (mid[1] + 0.25).abs() < 1e-9);
        // Finite-difference speed never exceeds the limit.
        let dt = 1_000_000;
        let mut fastest: f64 = 0.0;
        for k in 0..2300 {
            let (a, b) = (tr.at(k * dt), tr.at((k + 1) * dt));
            fastest = fastest.max((b[0] - a[0]).abs() / 1e-3);
        }
        assert!(fastest <= 1.0 + 1e-6 && fastest > 0.99, "{fastest}");
    }
}
