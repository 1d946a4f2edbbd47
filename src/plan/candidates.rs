//! Candidate views: camera poses that look at under-observed or uncertain surfels from inside the
//! classifier's working range, kept only if they are feasible — the arm reaches them within its
//! joint limits (IK), the camera body does not collide with the structure, and they see at least
//! one surfel (ray-cast visibility, [`super::visibility`]).
//!
//! Targets are drawn with probability proportional to their class entropy (an unobserved surfel
//! has the largest, log2 K bits); for each target a distance is drawn inside the working range and
//! a viewing direction inside the incidence cone around its normal (uniform over the cone's solid
//! angle), and the camera looks at the target with its image "down" along gravity (−z of the
//! base), rolled by a random quarter turn so that IK has more than one wrist to try.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::reach::{NotReached, Reachability, Reached, Workspace};
use super::surfels::PlanSurfel;
use super::view::{look_at, Sensor, SurfelInView};
use super::visibility::{
    camera_is_clear, reached_is_clear, visible_split, Occluder, VisibilityRules,
};
use crate::rng::SplitMix64;

/// A feasible view and what it sees.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The joints and their FK.
    pub reached: Reached,
    /// The surfels seen from the FK pose within the working range.
    pub seen: Vec<SurfelInView>,
    /// The surfels seen beyond the working range's incidence up to the credited limit
    /// ([`VisibilityRules::credit_max_incidence_deg`]; empty when nothing oblique is credited):
    /// the map fuses them, so they count in the view's expected gain, but nothing else (coverage,
    /// aiming, `visible_surfels`) uses them.
    pub oblique: Vec<SurfelInView>,
}

impl Candidate {
    /// Every surfel credited to the view's gain: the seen ones, then the oblique ones.
    pub fn credited(&self) -> impl Iterator<Item = &SurfelInView> {
        self.seen.iter().chain(&self.oblique)
    }
}

/// Why candidate poses were dropped (counts), for the planner's report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CandidateStats {
    /// Poses proposed.
    pub proposed: usize,
    /// Camera body would hit the structure.
    pub collision: usize,
    /// No IK solution within the joint limits.
    pub unreachable: usize,
    /// Reachable but sees no surfel.
    pub sees_nothing: usize,
    /// Kept.
    pub kept: usize,
    /// Ready feasible views added from a [`CandidateLibrary`] (not counted above).
    pub library: usize,
}

/// How candidates are drawn.
#[derive(Debug, Clone, Copy)]
pub struct CandidateOptions {
    /// Number of poses to propose.
    pub proposals: usize,
    /// Fraction of the incidence cone used for the viewing direction (leaves the target room for
    /// its neighbours), 0–1.
    pub cone_fraction: f64,
    /// Seed of the sampler.
    pub seed: u64,
    /// Where the camera can be at all ([`Reachability::workspace`]): targets no camera in it
    /// sees within the working range get no proposal, and a drawn camera position outside it
    /// is drawn again (within the attempts). `None`: anywhere.
    pub workspace: Option<Workspace>,
}

impl Default for CandidateOptions {
    fn default() -> Self {
        CandidateOptions {
            proposals: 500,
            cone_fraction: 0.8,
            seed: 1,
            workspace: None,
        }
    }
}

/// Draw `options.proposals` camera poses looking at uncertain surfels (see the module doc):
/// targets with probability proportional to their class entropy.
pub fn propose_poses(
    surfels: &[PlanSurfel],
    rules: &VisibilityRules,
    options: &CandidateOptions,
) -> Vec<Isometry3<f64>> {
    let weights: Vec<f64> = surfels.iter().map(|s| s.entropy_bits()).collect();
    propose_poses_weighted(surfels, &weights, rules, options)
}

/// Draw `options.proposals` camera poses looking at targets drawn with probability proportional
/// to `weights` (one per surfel, ≥ 0; none if they sum to 0), each from a distance and direction
/// drawn as the module doc says.
pub fn propose_poses_weighted(
    surfels: &[PlanSurfel],
    weights: &[f64],
    rules: &VisibilityRules,
    options: &CandidateOptions,
) -> Vec<Isometry3<f64>> {
    let range = &rules.range;
    let in_sight = |s: &PlanSurfel| {
        options
            .workspace
            .is_none_or(|w| w.may_see(&s.position, range.max_distance_m))
    };
    if surfels.is_empty() || weights.len() != surfels.len() {
        return Vec::new();
    }
    let mut cumulative = Vec::with_capacity(weights.len());
    let mut acc = 0.0;
    for (w, s) in weights.iter().zip(surfels) {
        if in_sight(s) {
            acc += w;
        }
        cumulative.push(acc);
    }
    let total = acc;
    if total.is_nan() || total <= 0.0 {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(options.seed);
    let cos_max = (range.max_incidence_deg * options.cone_fraction)
        .to_radians()
        .cos();
    let down = -Vector3::z();
    let mut poses = Vec::with_capacity(options.proposals);
    let mut attempts = 0;
    // a workspace turns most draws near the edge of reach away: they cost only the draw
    let max_attempts = options.proposals * if options.workspace.is_some() { 200 } else { 10 };
    while poses.len() < options.proposals && attempts < max_attempts {
        attempts += 1;
        let x = rng.uniform() * total;
        let i = cumulative
            .partition_point(|&c| c <= x)
            .min(surfels.len() - 1);
        let s = &surfels[i];
        // Direction uniform over the spherical cap around the normal.
        let cos_t = rng.range(cos_max, 1.0);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = rng.range(0.0, std::f64::consts::TAU);
        let n = s.normal;
        let a = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = n.cross(&a).normalize();
        let v = n.cross(&u);
        let dir = n * cos_t + (u * phi.cos() + v * phi.sin()) * sin_t;
        let margin = 0.05 * (range.max_distance_m - range.min_distance_m);
        let d = rng.range(range.min_distance_m + margin, range.max_distance_m - margin);
        let eye = s.position + dir * d;
        let roll = rng.below(4) as f64 * std::f64::consts::FRAC_PI_2;
        if options.workspace.is_some_and(|w| !w.contains(&eye)) {
            continue;
        }
        let hint = if dir.z.abs() > 0.95 {
            Vector3::x()
        } else {
            down
        };
        if let Some(p) = look_at(&eye, &s.position, &hint, roll) {
            poses.push(p);
        }
    }
    poses
}

/// Feasible views known before a planning step — e.g. every feasible view of the coverage
/// sweep's passes ([`super::coverage::feasible_pass_views`]: lawnmower passes at several
/// standoffs and tilts, IK-checked) — and the surfels that some known feasible view sees.
///
/// The library's views are offered to the greedy selection as ready candidates next to the
/// freshly proposed ones, and it steers the proposals ([`CandidateLibrary::propose`]): most are
/// aimed at surfels some feasible view is known to see and that are not yet confident (the tail
/// of an inspection: surfels one view left unsure), the rest, `explore_fraction`, at any
/// uncertain surfel as in [`propose_poses`], so that surfels no known view sees are still
/// tried. Whatever feasible views a step finds are learned ([`CandidateLibrary::learn`]).
/// Nothing here looks at a true class: only geometry, kinematics and the current belief.
#[derive(Debug, Clone, Default)]
pub struct CandidateLibrary {
    /// The ready feasible views.
    pub views: Vec<Candidate>,
    /// `reachable[i]`: some known feasible view sees surfel `i`.
    pub reachable: Vec<bool>,
}

/// How a [`CandidateLibrary`] steers the proposals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LibraryProposals {
    /// Share of the proposals aimed at any uncertain surfel (entropy-weighted over all), 0–1.
    pub explore_fraction: f64,
    /// A surfel whose most probable class has at least this probability counts as confident;
    /// the other proposals aim at reachable surfels below it (entropy-weighted; at every
    /// reachable surfel by entropy once all are confident, and like [`propose_poses`] while no
    /// reachable surfel is known).
    pub confident: f64,
}

impl Default for LibraryProposals {
    fn default() -> Self {
        LibraryProposals {
            explore_fraction: 0.2,
            confident: 0.9,
        }
    }
}

impl CandidateLibrary {
    /// A library of `views` over a set of `surfel_count` surfels.
    pub fn new(views: Vec<Candidate>, surfel_count: usize) -> Self {
        let mut lib = CandidateLibrary {
            views: Vec::new(),
            reachable: vec![false; surfel_count],
        };
        lib.learn(&views);
        lib.views = views;
        lib
    }

    /// Mark the surfels the feasible views `found` see as reachable (the views are not added).
    pub fn learn(&mut self, found: &[Candidate]) {
        for c in found {
            for v in &c.seen {
                if let Some(r) = self.reachable.get_mut(v.surfel) {
                    *r = true;
                }
            }
        }
    }

    /// Number of surfels some known feasible view sees.
    pub fn reachable_count(&self) -> usize {
        self.reachable.iter().filter(|&&r| r).count()
    }

    /// Draw `options.proposals` poses (see the type doc): `explore_fraction` of them as
    /// [`propose_poses`] does, the rest at reachable, not yet confident surfels by entropy. The
    /// two parts use different seeds derived from `options.seed`.
    pub fn propose(
        &self,
        surfels: &[PlanSurfel],
        rules: &VisibilityRules,
        options: &CandidateOptions,
        steer: &LibraryProposals,
    ) -> Vec<Isometry3<f64>> {
        let explore = ((options.proposals as f64 * steer.explore_fraction.clamp(0.0, 1.0)).round()
            as usize)
            .min(options.proposals);
        let mut poses = propose_poses(
            surfels,
            rules,
            &CandidateOptions {
                proposals: explore,
                ..*options
            },
        );
        let aimed = CandidateOptions {
            proposals: options.proposals - explore,
            seed: options.seed ^ 0x7a11_5eed,
            ..*options
        };
        let reachable = |i: usize| self.reachable.get(i).copied().unwrap_or(false);
        let mut weights: Vec<f64> = surfels
            .iter()
            .enumerate()
            .map(|(i, s)| {
                if reachable(i) && s.confidence() < steer.confident {
                    s.entropy_bits()
                } else {
                    0.0
                }
            })
            .collect();
        if !weights.iter().any(|&w| w > 0.0) {
            weights = surfels
                .iter()
                .enumerate()
                .map(|(i, s)| if reachable(i) { s.entropy_bits() } else { 0.0 })
                .collect();
        }
        if !weights.iter().any(|&w| w > 0.0) {
            // Nothing reachable is known yet: aim as the plain proposals do.
            weights = surfels.iter().map(|s| s.entropy_bits()).collect();
        }
        poses.extend(propose_poses_weighted(surfels, &weights, rules, &aimed));
        poses
    }
}

/// Why a pose is not a feasible view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Infeasible {
    /// The camera body, or a link of the arm, would hit the structure.
    Collision,
    /// No IK solution within the joint limits.
    Unreachable,
    /// Reachable but sees no surfel.
    SeesNothing,
}

/// The view at `pose` if it is feasible: the camera body clear of the structure (at the pose and
/// at the FK of the IK answer, and the arm's links at the IK answer, clear of the structure and
/// of each other), reachable (IK from `seed`; when that answer's links are not clear, the other
/// IK solutions are tried, [`Reachability::reach_where`]), seeing at least one surfel.
pub fn feasible_view(
    pose: &Isometry3<f64>,
    seed: Option<&super::reach::JointValues>,
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
) -> Result<Candidate, Infeasible> {
    if !camera_is_clear(pose, occ, rules) {
        return Err(Infeasible::Collision);
    }
    let reached = robot
        .reach_where(pose, seed, &|r| reached_is_clear(r, robot, occ, rules))
        .map_err(|e| match e {
            NotReached::Unreachable => Infeasible::Unreachable,
            NotReached::Refused => Infeasible::Collision,
        })?;
    let visible = visible_split(&reached.camera_to_base, surfels, sensor, occ, rules);
    if visible.seen.is_empty() {
        return Err(Infeasible::SeesNothing);
    }
    Ok(Candidate {
        reached,
        seen: visible.seen,
        oblique: visible.oblique,
    })
}

/// Keep the feasible poses: clear of the structure, reachable, seeing at least one surfel.
/// Parallel over poses (rayon); the order of the input is kept.
pub fn feasible_candidates(
    poses: &[Isometry3<f64>],
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
) -> (Vec<Candidate>, CandidateStats) {
    let results: Vec<Result<Candidate, Infeasible>> = poses
        .par_iter()
        .map(|pose| feasible_view(pose, None, surfels, sensor, occ, rules, robot))
        .collect();
    let mut stats = CandidateStats {
        proposed: poses.len(),
        ..Default::default()
    };
    let mut kept = Vec::new();
    for r in results {
        match r {
            Ok(c) => kept.push(c),
            Err(Infeasible::Collision) => stats.collision += 1,
            Err(Infeasible::Unreachable) => stats.unreachable += 1,
            Err(Infeasible::SeesNothing) => stats.sees_nothing += 1,
        }
    }
    stats.kept = kept.len();
    (kept, stats)
}

/// Angle between two rotations, degrees (for reachability checks).
pub fn rotation_angle_deg(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b).to_degrees()
}

/// Distance between two points, metres.
pub fn position_error_m(a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    (a - b).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::CameraIntrinsics;
    use crate::plan::reach::FreeCamera;
    use crate::plan::view::surfel_in_view;
    use crate::plan::visibility::NoOcclusion;
    use crate::reflectance::LightSource;

    fn plate(n: usize, step: f64) -> Vec<PlanSurfel> {
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                v.push(PlanSurfel::unobserved(
                    Point3::new(i as f64 * step, j as f64 * step, 0.0),
                    Vector3::z(),
                    4,
                ));
            }
        }
        v
    }

    #[test]
    fn proposed_poses_look_at_their_target_from_the_working_range() {
        let surfels = plate(10, 0.05);
        let rules = VisibilityRules::default();
        let sensor = Sensor {
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            light: LightSource::at(0.0, -0.05, 0.0),
            border_px: 4.0,
        };
        let poses = propose_poses(
            &surfels,
            &rules,
            &CandidateOptions {
                proposals: 200,
                ..Default::default()
            },
        );
        assert_eq!(poses.len(), 200);
        for p in &poses {
            // The optical axis hits the plate inside the working range and cone.
            let z = p.rotation * Vector3::z();
            let eye = p.translation.vector;
            let t = -eye.z / z.z;
            let hit = Point3::from(eye + z * t);
            let s = PlanSurfel::unobserved(hit, Vector3::z(), 4);
            let v = surfel_in_view(p, &sensor, &rules.range, 0, &s).expect("target in view");
            assert!(v.distance_m >= 0.5 && v.distance_m <= 1.0);
            assert!(v.incidence_deg <= 45.0 * 0.8 + 1e-6);
        }
        let (cands, stats) =
            feasible_candidates(&poses, &surfels, &sensor, &NoOcclusion, &rules, &FreeCamera);
        assert_eq!(stats.kept, 200);
        assert!(cands.iter().all(|c| !c.seen.is_empty()));
    }

    #[test]
    fn a_workspace_keeps_every_camera_inside_and_aims_only_at_surfels_it_may_see() {
        // a plate at z = 0 (x, y from 0 to 1.8 m), a ball 0.7 m above one corner
        let surfels = plate(10, 0.2);
        let rules = VisibilityRules::default();
        let ball = Workspace {
            centre: Point3::new(0.0, 0.0, 0.7),
            radius_m: 0.35,
        };
        let options = CandidateOptions {
            proposals: 300,
            workspace: Some(ball),
            ..Default::default()
        };
        let poses = propose_poses(&surfels, &rules, &options);
        assert_eq!(poses.len(), 300);
        let far = |p: &Point3<f64>| !ball.may_see(p, rules.range.max_distance_m);
        assert!(
            surfels.iter().any(|s| far(&s.position)),
            "the test needs far surfels"
        );
        for p in &poses {
            assert!(ball.contains(&Point3::from(p.translation.vector)), "{p:?}");
            // the optical axis meets the plate at a surfel the ball may see
            let z = p.rotation * Vector3::z();
            let eye = p.translation.vector;
            let hit = Point3::from(eye + z * (-eye.z / z.z));
            assert!(!far(&hit), "aimed at {hit:?}");
        }
        // a ball holding everything changes nothing: the same draws, the same poses
        let everywhere = CandidateOptions {
            workspace: Some(Workspace {
                centre: Point3::origin(),
                radius_m: 100.0,
            }),
            ..options
        };
        let plain = CandidateOptions {
            workspace: None,
            ..options
        };
        assert_eq!(
            propose_poses(&surfels, &rules, &everywhere),
            propose_poses(&surfels, &rules, &plain)
        );
    }

    #[test]
    fn certain_surfels_attract_no_candidates() {
        let mut surfels = plate(4, 0.05);
        for s in &mut surfels {
            s.belief = vec![1.0, 0.0, 0.0, 0.0];
            s.observed = true;
        }
        let p = propose_poses(
            &surfels,
            &VisibilityRules::default(),
            &CandidateOptions::default(),
        );
        assert!(p.is_empty());
    }

    /// The plate surfel nearest to where the optical axis of `pose` meets the plate (z = 0).
    fn aimed_at(pose: &Isometry3<f64>, surfels: &[PlanSurfel]) -> usize {
        let z = pose.rotation * Vector3::z();
        let eye = pose.translation.vector;
        let hit = Point3::from(eye + z * (-eye.z / z.z));
        (0..surfels.len())
            .min_by(|&a, &b| {
                (surfels[a].position - hit)
                    .norm()
                    .total_cmp(&(surfels[b].position - hit).norm())
            })
            .unwrap()
    }

    #[test]
    fn aimed_proposals_look_at_reachable_surfels_that_are_not_yet_confident() {
        let mut surfels = plate(10, 0.05);
        // Row i < 5 is reachable (a known view sees it); of those, columns j < 5 are confident.
        let mut reachable = vec![false; surfels.len()];
        for (k, s) in surfels.iter_mut().enumerate() {
            let (i, j) = (k / 10, k % 10);
            reachable[k] = i < 5;
            if j < 5 {
                s.belief = vec![0.97, 0.01, 0.01, 0.01];
                s.observed = true;
            }
        }
        let lib = CandidateLibrary {
            views: Vec::new(),
            reachable,
        };
        let steer = LibraryProposals {
            explore_fraction: 0.0,
            confident: 0.9,
        };
        let options = CandidateOptions {
            proposals: 100,
            ..Default::default()
        };
        let rules = VisibilityRules::default();
        let poses = lib.propose(&surfels, &rules, &options, &steer);
        assert_eq!(poses.len(), 100);
        for p in &poses {
            let k = aimed_at(p, &surfels);
            assert!(k / 10 < 5 && k % 10 >= 5, "aimed at surfel {k}");
        }
        // Once every reachable surfel is confident, they aim at the reachable ones by entropy.
        for (k, s) in surfels.iter_mut().enumerate() {
            if k / 10 < 5 {
                s.belief = vec![0.97, 0.01, 0.01, 0.01];
            }
        }
        for p in &lib.propose(&surfels, &rules, &options, &steer) {
            assert!(aimed_at(p, &surfels) / 10 < 5);
        }
        // With everything left to exploration they are exactly the plain proposals.
        let explore = LibraryProposals {
            explore_fraction: 1.0,
            ..steer
        };
        assert_eq!(
            lib.propose(&surfels, &rules, &options, &explore),
            propose_poses(&surfels, &rules, &options)
        );
    }

    #[test]
    fn a_library_learns_what_its_views_see_and_aims_plainly_while_it_knows_nothing() {
        let surfels = plate(6, 0.05);
        let sensor = Sensor::test_640x480(0.05);
        let rules = VisibilityRules::default();
        let mut lib = CandidateLibrary::new(Vec::new(), surfels.len());
        assert_eq!(lib.reachable_count(), 0);
        let options = CandidateOptions {
            proposals: 20,
            ..Default::default()
        };
        // Nothing known to be reachable: the aimed share falls back to entropy over all.
        let poses = lib.propose(&surfels, &rules, &options, &LibraryProposals::default());
        assert_eq!(poses.len(), 20);
        // A view from 0.7 m above the plate's corner sees part of it.
        let pose = look_at(
            &Point3::new(0.0, 0.0, 0.7),
            &Point3::new(0.0, 0.0, 0.0),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let c = feasible_view(
            &pose,
            None,
            &surfels,
            &sensor,
            &NoOcclusion,
            &rules,
            &FreeCamera,
        )
        .unwrap();
        lib.learn(std::slice::from_ref(&c));
        assert_eq!(lib.reachable_count(), c.seen.len());
        assert!(c.seen.iter().all(|v| lib.reachable[v.surfel]));
        let with = CandidateLibrary::new(vec![c.clone()], surfels.len());
        assert_eq!(with.reachable, lib.reachable);
        assert_eq!(with.views, vec![c]);
    }
}
