//! A route through the planned views that keeps the camera clear of the structure on the moves
//! between them, not only at the views.
//!
//! Between waypoints at rest, ros2_control's `joint_trajectory_controller` moves every joint by
//! the same fraction `3s² − 2s³` of its change (cubic spline, zero end velocities), so the arm
//! follows the straight line in joint space ([`super::trajectory`]). Along such a line the
//! camera's optical centre can pass through the structure even when both ends are clear (on the
//! bridge, a move from below the flange to above it). [`line_clearance`] samples the line so that
//! no joint changes by more than `max_step_rad` between samples and returns the least distance
//! of the camera centre from the structure ([`Occluder::clearance`]). A move whose line comes
//! closer than the camera body's radius gets one *via point*: candidates are drawn uniformly
//! within the joint limits and around the move's midpoint (Gaussian, σ = 0.5 rad per joint,
//! clamped to the limits), and of those that are clear themselves and give two clear legs, the
//! one with the least travel time ([`TravelCost`]) is taken; a move with no such candidate is
//! reported as blocked. The arm's links are checked along the line too, when the arm has
//! collision shapes ([`super::arm_body`]): each sample's shapes must keep `arm_clearance_m` from
//! the structure and `self_clearance_m` from each other ([`super::self_collision`]), and a via
//! point must keep both itself. Each move's candidates are drawn from `seed` afresh, so a move is
//! routed the same whichever views come before it: [`RoutedMoves`] times and refuses one move
//! exactly as [`route`] flies it within a whole route (the next-best-view selection asks it,
//! [`super::greedy::select_greedy_with`]).
//! Units: radians (metres for prismatic joints), metres, seconds; the structure in the URDF
//! root frame.

use nalgebra::Point3;

use super::greedy::MoveTime;
use super::reach::{JointValues, Reachability};
use super::travel::TravelCost;
use super::visibility::Occluder;
use crate::rng::SplitMix64;

/// How routes are checked and mended.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteOptions {
    /// Least distance of the camera centre from the structure along a move, metres (the
    /// planner's camera body radius).
    pub clearance_m: f64,
    /// Least distance of the arm's links' collision shapes from the structure along a move,
    /// metres (the planner's `arm_clearance_m`).
    pub arm_clearance_m: f64,
    /// Least distance between the arm's own links along a move, metres (the planner's
    /// `self_clearance_m`).
    pub self_clearance_m: f64,
    /// Largest joint change between two checked samples of a move, radians.
    pub max_step_rad: f64,
    /// Via-point candidates drawn for a move that is not clear.
    pub via_candidates: usize,
    /// Seed of the candidates.
    pub seed: u64,
}

impl Default for RouteOptions {
    fn default() -> Self {
        RouteOptions {
            clearance_m: 0.06,
            arm_clearance_m: 0.02,
            self_clearance_m: 0.01,
            max_step_rad: 0.01,
            via_candidates: 400,
            seed: 1,
        }
    }
}

/// One waypoint of a route.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// The joints, in the arm's order.
    pub joints: JointValues,
    /// The planned view (index) it takes, or `None` for a via point.
    pub view: Option<usize>,
}

/// A route through the views.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The waypoints in order: every view once, via points before the views they lead to.
    pub waypoints: Vec<Waypoint>,
    /// Via points inserted.
    pub vias: usize,
    /// The views whose incoming move is still not clear (no via point found), 0-based.
    pub blocked: Vec<usize>,
    /// Least camera clearance along the route's moves, metres (∞ with no move).
    pub least_clearance_m: f64,
    /// Least clearance of the arm's links along the route's moves, metres (∞ with no move or
    /// no collision shapes).
    pub least_arm_clearance_m: f64,
    /// Least distance between the arm's own links along the route's moves, metres (∞ with no
    /// move or no checked pair).
    pub least_self_clearance_m: f64,
}

impl Route {
    /// Time of the route's moves from `start` (from its first waypoint without one), seconds
    /// ([`TravelCost::seconds`] of each leg; the views' own time not included).
    pub fn seconds(&self, start: Option<&JointValues>, travel: &TravelCost) -> f64 {
        let mut at = start.or(self.waypoints.first().map(|w| &w.joints));
        let mut total = 0.0;
        for w in &self.waypoints {
            if let Some(a) = at {
                total += travel.seconds(a, &w.joints);
            }
            at = Some(&w.joints);
        }
        total
    }
}

/// One move at a time routed as [`route`] routes it within a whole route: its time through its
/// via point, if it needs one; `None` when it is blocked.
pub struct RoutedMoves<'a> {
    /// The arm.
    pub arm: &'a dyn Reachability,
    /// The structure.
    pub occluder: &'a dyn Occluder,
    /// Joint limits, the arm's order.
    pub limits: &'a [(f64, f64)],
    /// Speed limits of the moves.
    pub travel: &'a TravelCost,
    /// Clearances and via-point search.
    pub options: &'a RouteOptions,
}

impl MoveTime for RoutedMoves<'_> {
    fn move_seconds(&self, from: &JointValues, to: &JointValues) -> Option<f64> {
        let r = route(
            Some(from),
            std::slice::from_ref(to),
            self.arm,
            self.occluder,
            self.limits,
            self.travel,
            self.options,
        );
        r.blocked
            .is_empty()
            .then(|| r.seconds(Some(from), self.travel))
    }
}

/// The least clearances along a move, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveClearance {
    /// Of the camera centre.
    pub camera_m: f64,
    /// Of the arm's links' collision shapes (∞ without shapes).
    pub arm_m: f64,
    /// Between the arm's own links (∞ without checked pairs).
    pub self_m: f64,
}

impl MoveClearance {
    /// Nothing measured yet.
    pub const NONE: MoveClearance = MoveClearance {
        camera_m: f64::INFINITY,
        arm_m: f64::INFINITY,
        self_m: f64::INFINITY,
    };

    /// Every clearance at least what `options` asks.
    pub fn is_clear(&self, options: &RouteOptions) -> bool {
        self.camera_m >= options.clearance_m
            && self.arm_m >= options.arm_clearance_m
            && self.self_m >= options.self_clearance_m
    }

    /// The lesser of each clearance.
    pub fn min(self, other: MoveClearance) -> MoveClearance {
        MoveClearance {
            camera_m: self.camera_m.min(other.camera_m),
            arm_m: self.arm_m.min(other.arm_m),
            self_m: self.self_m.min(other.self_m),
        }
    }
}

/// The camera's and the arm's clearances at one configuration.
pub fn clearance_at(
    q: &JointValues,
    arm: &dyn Reachability,
    occluder: &dyn Occluder,
) -> MoveClearance {
    MoveClearance {
        camera_m: occluder.clearance(&Point3::from(arm.forward(q).translation.vector)),
        arm_m: arm.body_clearance(q, occluder),
        self_m: arm.self_clearance(q),
    }
}

/// Least distance of the camera centre (and of the arm's links) from the structure along the
/// joint-space line `a → b` (ends included), sampled at most `max_step_rad` of any joint apart.
pub fn line_clearance(
    a: &JointValues,
    b: &JointValues,
    arm: &dyn Reachability,
    occluder: &dyn Occluder,
    max_step_rad: f64,
) -> MoveClearance {
    let largest =
        a.0.iter()
            .zip(&b.0)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
    let n = (largest / max_step_rad.max(1e-6)).ceil().max(1.0) as usize;
    let mut q = JointValues(a.0.clone());
    let mut least = MoveClearance::NONE;
    for i in 0..=n {
        let s = i as f64 / n as f64;
        for ((v, x), y) in q.0.iter_mut().zip(&a.0).zip(&b.0) {
            *v = x + s * (y - x);
        }
        least = least.min(clearance_at(&q, arm, occluder));
    }
    least
}

/// The route from `start` (if known; else the first view is where the route begins) through
/// `views` in order, with via points where a straight move is not clear (module doc).
pub fn route(
    start: Option<&JointValues>,
    views: &[JointValues],
    arm: &dyn Reachability,
    occluder: &dyn Occluder,
    limits: &[(f64, f64)],
    travel: &TravelCost,
    options: &RouteOptions,
) -> Route {
    let clear = |a: &JointValues, b: &JointValues| {
        line_clearance(a, b, arm, occluder, options.max_step_rad)
    };
    let mut out = Route {
        waypoints: Vec::with_capacity(views.len()),
        vias: 0,
        blocked: Vec::new(),
        least_clearance_m: f64::INFINITY,
        least_arm_clearance_m: f64::INFINITY,
        least_self_clearance_m: f64::INFINITY,
    };
    let mut least = MoveClearance::NONE;
    let mut from = start.cloned();
    for (k, to) in views.iter().enumerate() {
        if let Some(a) = &from {
            let direct = clear(a, to);
            if direct.is_clear(options) {
                least = least.min(direct);
            } else {
                let mut rng = SplitMix64::new(options.seed);
                match via_point(a, to, arm, occluder, limits, travel, options, &mut rng) {
                    Some((via, legs)) => {
                        least = least.min(legs);
                        out.waypoints.push(Waypoint {
                            joints: via,
                            view: None,
                        });
                        out.vias += 1;
                    }
                    None => {
                        least = least.min(direct);
                        out.blocked.push(k);
                    }
                }
            }
        }
        out.waypoints.push(Waypoint {
            joints: to.clone(),
            view: Some(k),
        });
        from = Some(to.clone());
    }
    out.least_clearance_m = least.camera_m;
    out.least_arm_clearance_m = least.arm_m;
    out.least_self_clearance_m = least.self_m;
    out
}

/// The quickest clear via point for the move `a → b` among the drawn candidates, with the least
/// clearance of its two legs.
#[allow(clippy::too_many_arguments)]
fn via_point(
    a: &JointValues,
    b: &JointValues,
    arm: &dyn Reachability,
    occluder: &dyn Occluder,
    limits: &[(f64, f64)],
    travel: &TravelCost,
    options: &RouteOptions,
    rng: &mut SplitMix64,
) -> Option<(JointValues, MoveClearance)> {
    let mut candidates: Vec<(f64, JointValues)> = (0..options.via_candidates)
        .map(|i| {
            let q = JointValues(
                limits
                    .iter()
                    .zip(a.0.iter().zip(&b.0))
                    .map(|(&(lo, hi), (x, y))| {
                        let v = if i % 2 == 0 {
                            rng.range(lo, hi)
                        } else {
                            0.5 * (x + y) + 0.5 * rng.normal()
                        };
                        v.clamp(lo, hi)
                    })
                    .collect(),
            );
            (travel.seconds(a, &q) + travel.seconds(&q, b), q)
        })
        .filter(|(_, q)| clearance_at(q, arm, occluder).is_clear(options))
        .collect();
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    candidates.into_iter().find_map(|(_, q)| {
        let first = line_clearance(a, &q, arm, occluder, options.max_step_rad);
        if !first.is_clear(options) {
            return None;
        }
        let second = line_clearance(&q, b, arm, occluder, options.max_step_rad);
        second.is_clear(options).then(|| (q, first.min(second)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::reach::FreeCamera;
    use nalgebra::Vector3;

    /// A wall: the slab |x| ≤ 0.05 for z < 1 (clearance = distance to the slab).
    struct Wall;
    impl Occluder for Wall {
        fn first_hit(&self, _: &Point3<f64>, _: &Vector3<f64>, _: f64) -> Option<f64> {
            None
        }
        fn clearance(&self, p: &Point3<f64>) -> f64 {
            let dx = (p.x.abs() - 0.05).max(0.0);
            let dz = (p.z - 1.0).max(0.0);
            (dx * dx + dz * dz).sqrt()
        }
        fn shape_clearance(
            &self,
            _: &nalgebra::Isometry3<f64>,
            _: &dyn parry3d::shape::Shape,
        ) -> f64 {
            unreachable!("a free camera has no links")
        }
    }

    /// The free camera's joint limits: x and y within ±1 m, z within [0, `z_max`], no rotation.
    fn free_limits(z_max: f64) -> Vec<(f64, f64)> {
        vec![
            (-1.0, 1.0),
            (-1.0, 1.0),
            (0.0, z_max),
            (0.0, 0.0),
            (0.0, 0.0),
            (0.0, 0.0),
        ]
    }

    /// A free camera at (x, 0, z) with no rotation.
    fn at(x: f64, z: f64) -> JointValues {
        JointValues(vec![x, 0.0, z, 0.0, 0.0, 0.0])
    }

    #[test]
    fn line_clearance_is_the_least_along_the_line() {
        let arm = FreeCamera;
        // from x = −0.5 to x = 0.5 at z = 0.5 the camera crosses the wall
        assert_eq!(
            line_clearance(&at(-0.5, 0.5), &at(0.5, 0.5), &arm, &Wall, 0.01).camera_m,
            0.0
        );
        // on one side it keeps 0.15 m at its nearest end
        let c = line_clearance(&at(-0.5, 0.5), &at(-0.2, 0.5), &arm, &Wall, 0.01);
        assert!((c.camera_m - 0.15).abs() < 1e-12, "{c:?}");
        assert_eq!(c.arm_m, f64::INFINITY);
    }

    #[test]
    fn a_blocked_move_gets_a_clear_via_point_over_the_wall() {
        let arm = FreeCamera;
        let limits = free_limits(2.0);
        let travel = TravelCost::new(vec![1.0; 6], 1.0);
        let views = [at(-0.5, 0.5), at(0.5, 0.5), at(0.6, 0.5)];
        let r = route(
            None,
            &views,
            &arm,
            &Wall,
            &limits,
            &travel,
            &RouteOptions::default(),
        );
        assert_eq!(r.vias, 1);
        assert!(r.blocked.is_empty());
        let kinds: Vec<Option<usize>> = r.waypoints.iter().map(|w| w.view).collect();
        assert_eq!(kinds, vec![Some(0), None, Some(1), Some(2)]);
        // the via point goes over the wall's top (z ≥ 1 + clearance) and both legs are clear
        let via = &r.waypoints[1].joints;
        assert!(via.0[2] >= 1.0, "{via:?}");
        assert!(line_clearance(&views[0], via, &arm, &Wall, 0.01).camera_m >= 0.06);
        assert!(line_clearance(via, &views[1], &arm, &Wall, 0.01).camera_m >= 0.06);
        assert!(r.least_clearance_m >= 0.06);
        // with the top out of reach (z ≤ 0.9) no via point exists: the move is blocked
        let low = free_limits(0.9);
        let r = route(
            None,
            &views,
            &arm,
            &Wall,
            &low,
            &travel,
            &RouteOptions::default(),
        );
        assert_eq!((r.vias, r.blocked.clone()), (0, vec![1]));
        assert_eq!(r.least_clearance_m, 0.0);
    }

    #[test]
    fn one_move_is_routed_and_timed_as_within_the_whole_route() {
        let arm = FreeCamera;
        let limits = free_limits(2.0);
        let travel = TravelCost::new(vec![1.0; 6], 1.0);
        let options = RouteOptions::default();
        // over the wall and back: the second move's via point is drawn after the first's
        let views = [at(-0.5, 0.5), at(0.5, 0.5), at(-0.5, 0.4)];
        let whole = route(None, &views, &arm, &Wall, &limits, &travel, &options);
        assert_eq!((whole.vias, whole.blocked.len()), (2, 0));
        let moves = RoutedMoves {
            arm: &arm,
            occluder: &Wall,
            limits: &limits,
            travel: &travel,
            options: &options,
        };
        let legs = |k: usize| {
            let via = &whole.waypoints[2 * k - 1].joints;
            assert_eq!(whole.waypoints[2 * k - 1].view, None);
            travel.seconds(&views[k - 1], via) + travel.seconds(via, &views[k])
        };
        for k in 1..3 {
            let one = moves.move_seconds(&views[k - 1], &views[k]).unwrap();
            assert_eq!(one, legs(k), "move {k}");
            // a via point never makes a move quicker than the straight line (the greedy's bound)
            assert!(one >= travel.seconds(&views[k - 1], &views[k]));
        }
        assert_eq!(whole.seconds(None, &travel), legs(1) + legs(2));
        // a clear move is the straight one
        let near = at(-0.6, 0.5);
        assert_eq!(
            moves.move_seconds(&views[0], &near),
            Some(travel.seconds(&views[0], &near))
        );
        // with the wall's top out of reach the move is refused
        let low = free_limits(0.9);
        let refused = RoutedMoves {
            limits: &low,
            ..moves
        };
        assert_eq!(refused.move_seconds(&views[1], &views[2]), None);
    }
}
