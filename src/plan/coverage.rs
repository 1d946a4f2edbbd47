//! The coverage sweep: a fixed inspection sweep of a known structure planned from scratch (issue
//! 6, item 4) the way a careful operator would plan it, and the baseline the next-best-view
//! planner is measured against. It never looks at the class belief.
//!
//! 1. Lay out candidate passes over every face ([`super::sweep::plan_passes`]): boustrophedon
//!    grids at each standoff of the working range and each tilt direction.
//! 2. Keep the feasible views of the passes ([`super::candidates::feasible_view`]: camera body
//!    clear of the structure, IK within the joint limits, ray-cast visibility with occlusion and
//!    shadow); a view is tried at each roll of `rolls_deg` about its optical axis (the light moves
//!    with the roll) and the first feasible one is kept.
//! 3. Choose views by greedy set cover in *layers*: layer 1 adds, one at a time, the view that
//!    sees the most surfels not yet seen, until every surfel that some feasible view sees is
//!    covered (or the best view adds fewer than `min_new_surfels`); layer `L` does the same for
//!    surfels seen fewer than `L` times, from views not yet flown (a second look from another
//!    standoff or tilt, not the same picture again). After each layer, views whose every surfel
//!    is seen more than `L` times without them are dropped (redundancy pruning).
//! 4. Fly each layer pass by pass: the chosen views of one pass in its boustrophedon order, the
//!    passes in nearest-neighbour order of travel time (the slowest joint relative to its URDF
//!    speed limit, [`super::travel`]; each pass entered from its nearer end), the path then
//!    shortened by 2-opt, and solve IK along the way seeded with the previous view's joints when
//!    that makes the move shorter.
//!
//! Positions in metres in the frame of the surfels, which is the frame the [`Reachability`]
//! takes poses in (the robot base frame for planning).

use rayon::prelude::*;

use super::candidates::{feasible_view, Candidate};
use super::reach::{JointValues, Reachability, Reached};
use super::surfels::PlanSurfel;
use super::sweep::{plan_passes, SweepOptions};
use super::travel::TravelCost;
use super::view::{look_at, Sensor};
use super::visibility::{reached_is_clear, Occluder, VisibilityRules};

/// Options of the coverage sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageOptions {
    /// How faces are found and passes laid out.
    pub layout: SweepOptions,
    /// Number of coverage layers (1 = every coverable surfel seen once).
    pub layers: usize,
    /// A view is added only if it sees at least this many surfels still short of the layer.
    pub min_new_surfels: usize,
    /// Rolls about the optical axis tried for each view, degrees, in order.
    pub rolls_deg: Vec<f64>,
}

impl Default for CoverageOptions {
    fn default() -> Self {
        CoverageOptions {
            layout: SweepOptions::default(),
            layers: 3,
            min_new_surfels: 10,
            rolls_deg: vec![0.0, 180.0],
        }
    }
}

/// One view of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepView {
    /// Joints and their FK (the camera pose).
    pub reached: Reached,
    /// Indices of the surfels it sees.
    pub seen: Vec<usize>,
    /// Index of its pass.
    pub pass: usize,
    /// Position in the pass's boustrophedon order.
    pub slot: usize,
    /// Coverage layer (1-based).
    pub layer: usize,
    /// Surfels it added to its layer's coverage when the set cover chose it.
    pub added: usize,
    /// Standoff of the pass, metres.
    pub standoff_m: f64,
    /// Tilt of the pass from the face normal, degrees.
    pub tilt_deg: f64,
    /// The surface point the view is aimed at, metres.
    pub target: nalgebra::Point3<f64>,
}

/// The sweep and how it was found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoverageSweep {
    /// The views in visiting order (layer 1 first).
    pub views: Vec<SweepView>,
    /// Views in each layer.
    pub layer_views: Vec<usize>,
    /// Surfels seen at least once after each layer.
    pub layer_covered: Vec<usize>,
    /// Faces found.
    pub faces: usize,
    /// Candidate passes laid out.
    pub passes: usize,
    /// Candidate views laid out.
    pub proposed: usize,
    /// Candidate views that are feasible.
    pub feasible: usize,
    /// Surfels that some feasible candidate view sees.
    pub coverable: usize,
}

/// A feasible view of a laid-out pass: what it sees, and where in the layout it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct PassCandidate {
    /// The view (joints, FK pose, the surfels it sees with their distance and incidence).
    pub candidate: Candidate,
    /// Index of its pass.
    pub pass: usize,
    /// Position in the pass's boustrophedon order.
    pub slot: usize,
    /// Standoff of the pass, metres.
    pub standoff_m: f64,
    /// Tilt of the pass from the face normal, degrees.
    pub tilt_deg: f64,
    /// The surface point the view is aimed at, metres.
    pub target: nalgebra::Point3<f64>,
}

/// Every feasible view of the passes laid out over a structure (steps 1 and 2 of the module
/// doc), before any is chosen. The next-best-view planner draws on these as ready, IK-checked
/// candidates ([`super::candidates::CandidateLibrary`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PassCandidates {
    /// The feasible views, in pass order.
    pub views: Vec<PassCandidate>,
    /// Faces found.
    pub faces: usize,
    /// Passes laid out.
    pub passes: usize,
    /// Views laid out (feasible or not).
    pub proposed: usize,
}

impl PassCandidates {
    /// The views as plain candidates (for the next-best-view planner).
    pub fn candidates(&self) -> Vec<Candidate> {
        self.views.iter().map(|v| v.candidate.clone()).collect()
    }
}

struct Job {
    pass: usize,
    slot: usize,
    standoff_m: f64,
    tilt_deg: f64,
}

/// Lay out the passes over the surfels with `layout_over[i]` true (all when `None`) and keep the
/// feasible views (steps 1 and 2 of the module doc); each view is tried at each roll of
/// `rolls_deg` (none: 0°) and the first feasible one is kept. Visibility counts every surfel.
/// Parallel over views (rayon).
#[allow(clippy::too_many_arguments)]
pub fn feasible_pass_views(
    surfels: &[PlanSurfel],
    layout_over: Option<&[bool]>,
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
    layout: &SweepOptions,
    rolls_deg: &[f64],
) -> PassCandidates {
    let layout_surfels: Vec<PlanSurfel> = match layout_over {
        Some(mask) => surfels
            .iter()
            .zip(mask)
            .filter(|(_, &m)| m)
            .map(|(s, _)| s.clone())
            .collect(),
        None => surfels.to_vec(),
    };
    let (faces, passes) = plan_passes(&layout_surfels, sensor, layout);
    let mut jobs = Vec::new();
    let mut eyes = Vec::new();
    for (pi, p) in passes.iter().enumerate() {
        for (slot, v) in p.views.iter().enumerate() {
            jobs.push(Job {
                pass: pi,
                slot,
                standoff_m: p.standoff_m,
                tilt_deg: p.tilt_deg,
            });
            eyes.push(*v);
        }
    }
    let rolls: &[f64] = if rolls_deg.is_empty() {
        &[0.0]
    } else {
        rolls_deg
    };
    let feasible: Vec<Option<PassCandidate>> = jobs
        .par_iter()
        .zip(eyes.par_iter())
        .map(|(job, v)| {
            rolls.iter().find_map(|roll| {
                let pose = look_at(&v.eye, &v.target, &v.down, roll.to_radians())?;
                let candidate =
                    feasible_view(&pose, None, surfels, sensor, occ, rules, robot).ok()?;
                Some(PassCandidate {
                    candidate,
                    pass: job.pass,
                    slot: job.slot,
                    standoff_m: job.standoff_m,
                    tilt_deg: job.tilt_deg,
                    target: v.target,
                })
            })
        })
        .collect();
    PassCandidates {
        views: feasible.into_iter().flatten().collect(),
        faces: faces.len(),
        passes: passes.len(),
        proposed: jobs.len(),
    }
}

/// Plan the coverage sweep of `surfels` (see the module doc). Faces are laid out over the
/// surfels with `layout_over[i]` true (all when `None`: restrict it to the part of the structure
/// the arm can reach to save IK calls); coverage counts every surfel. `start`: the joints before
/// the first view.
#[allow(clippy::too_many_arguments)]
pub fn plan_coverage_sweep(
    surfels: &[PlanSurfel],
    layout_over: Option<&[bool]>,
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
    start: Option<&JointValues>,
    options: &CoverageOptions,
) -> CoverageSweep {
    let pass_views = feasible_pass_views(
        surfels,
        layout_over,
        sensor,
        occ,
        rules,
        robot,
        &options.layout,
        &options.rolls_deg,
    );
    cover_pass_views(
        &pass_views,
        surfels.len(),
        occ,
        rules,
        robot,
        start,
        options,
    )
}

/// Steps 3 and 4 of the module doc over the feasible pass views of
/// [`feasible_pass_views`] of a set of `surfel_count` surfels.
pub fn cover_pass_views(
    pass_views: &PassCandidates,
    surfel_count: usize,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
    start: Option<&JointValues>,
    options: &CoverageOptions,
) -> CoverageSweep {
    let mut cands: Vec<SweepView> = pass_views
        .views
        .iter()
        .map(|v| SweepView {
            reached: v.candidate.reached.clone(),
            seen: v.candidate.seen.iter().map(|s| s.surfel).collect(),
            pass: v.pass,
            slot: v.slot,
            layer: 0,
            added: 0,
            standoff_m: v.standoff_m,
            tilt_deg: v.tilt_deg,
            target: v.target,
        })
        .collect();
    let mut coverable = vec![false; surfel_count];
    for c in &cands {
        for &s in &c.seen {
            coverable[s] = true;
        }
    }
    let mut counts = vec![0u32; surfel_count];
    let mut used = vec![false; cands.len()];
    let mut views: Vec<SweepView> = Vec::new();
    let mut layer_views = Vec::new();
    let mut layer_covered = Vec::new();
    let mut here: Option<JointValues> = start.cloned();
    // Only the move times matter for the order, not the view time.
    let travel = TravelCost::of(robot, 1.0);
    for layer in 1..=options.layers.max(1) {
        let chosen = cover_layer(&mut cands, &mut used, &mut counts, layer as u32, options);
        if chosen.is_empty() {
            break;
        }
        let ordered = order_layer(&cands, &chosen, here.as_ref(), &travel);
        layer_views.push(ordered.len());
        layer_covered.push(counts.iter().filter(|&&c| c > 0).count());
        for i in ordered {
            let mut v = cands[i].clone();
            v.layer = layer;
            here = Some(v.reached.joints.clone());
            views.push(v);
        }
    }
    reseed_ik(&mut views, start, occ, rules, robot, &travel);
    CoverageSweep {
        views,
        layer_views,
        layer_covered,
        faces: pass_views.faces,
        passes: pass_views.passes,
        proposed: pass_views.proposed,
        feasible: cands.len(),
        coverable: coverable.iter().filter(|&&c| c).count(),
    }
}

/// Greedy set cover of one layer, then redundancy pruning; returns the chosen candidates.
fn cover_layer(
    cands: &mut [SweepView],
    used: &mut [bool],
    counts: &mut [u32],
    layer: u32,
    options: &CoverageOptions,
) -> Vec<usize> {
    let mut chosen = Vec::new();
    loop {
        let best = cands
            .par_iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, c)| {
                let gain = c.seen.iter().filter(|&&s| counts[s] < layer).count();
                (gain, std::cmp::Reverse(i))
            })
            .max();
        match best {
            Some((gain, std::cmp::Reverse(i))) if gain >= options.min_new_surfels.max(1) => {
                used[i] = true;
                cands[i].added = gain;
                for &s in &cands[i].seen {
                    counts[s] += 1;
                }
                chosen.push(i);
            }
            _ => break,
        }
    }
    // Drop views that every surfel of theirs could spare (latest, smallest additions first).
    let mut kept = Vec::with_capacity(chosen.len());
    for &i in chosen.iter().rev() {
        if cands[i].seen.iter().all(|&s| counts[s] > layer) {
            for &s in &cands[i].seen {
                counts[s] -= 1;
            }
        } else {
            kept.push(i);
        }
    }
    kept.reverse();
    kept
}

/// The chosen views of a layer in flying order: pass by pass (boustrophedon order inside a pass,
/// entered from its nearer end), passes in nearest-neighbour order of travel time from `from`.
fn order_layer(
    cands: &[SweepView],
    chosen: &[usize],
    from: Option<&JointValues>,
    travel: &TravelCost,
) -> Vec<usize> {
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for &i in chosen {
        groups.entry(cands[i].pass).or_default().push(i);
    }
    let mut groups: Vec<Vec<usize>> = groups
        .into_values()
        .map(|mut g| {
            g.sort_by_key(|&i| cands[i].slot);
            g
        })
        .collect();
    let joints = |i: usize| &cands[i].reached.joints;
    let mut out = Vec::with_capacity(chosen.len());
    let mut here = from.cloned();
    while !groups.is_empty() {
        let (gi, reverse) = match &here {
            None => (0, false),
            Some(q) => {
                let mut best = (0, false, f64::INFINITY);
                for (gi, g) in groups.iter().enumerate() {
                    let last = *g.last().expect("groups are not empty");
                    let d_first = travel.seconds(q, joints(g[0]));
                    let d_last = travel.seconds(q, joints(last));
                    if d_first < best.2 {
                        best = (gi, false, d_first);
                    }
                    if d_last < best.2 {
                        best = (gi, true, d_last);
                    }
                }
                (best.0, best.1)
            }
        };
        let mut g = groups.swap_remove(gi);
        if reverse {
            g.reverse();
        }
        here = Some(joints(*g.last().expect("groups are not empty")).clone());
        out.extend(g);
    }
    two_opt(&mut out, &|a, b| travel.seconds(joints(a), joints(b)));
    out
}

/// Shorten the open path `order` by 2-opt moves, keeping its first view (the one nearest the
/// start): reverse a stretch whenever that lowers the summed `cost` of consecutive pairs, until
/// none does (at most 100 rounds).
fn two_opt(order: &mut [usize], cost: &dyn Fn(usize, usize) -> f64) {
    let n = order.len();
    if n < 3 {
        return;
    }
    let mut improved = true;
    let mut rounds = 0;
    while improved && rounds < 100 {
        improved = false;
        rounds += 1;
        // Reverse order[i..=j]: edges (i-1, i) and (j, j+1) become (i-1, j) and (i, j+1).
        for i in 1..n - 1 {
            for j in i + 1..n {
                let before = cost(order[i - 1], order[i])
                    + if j + 1 < n {
                        cost(order[j], order[j + 1])
                    } else {
                        0.0
                    };
                let after = cost(order[i - 1], order[j])
                    + if j + 1 < n {
                        cost(order[i], order[j + 1])
                    } else {
                        0.0
                    };
                if after + 1e-9 < before {
                    order[i..=j].reverse();
                    improved = true;
                }
            }
        }
    }
}

/// Solve each view's IK again from the previous view's joints and keep the answer if that is a
/// shorter move in time (the camera pose is the same within the IK tolerance): the solution
/// nearest the previous joints among those that are clear and quicker (the arm's next solution
/// when one is refused, [`Reachability::reach_where`]).
fn reseed_ik(
    views: &mut [SweepView],
    start: Option<&JointValues>,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    robot: &dyn Reachability,
    travel: &TravelCost,
) {
    let mut previous = start.cloned();
    for v in views.iter_mut() {
        if let Some(prev) = &previous {
            let current = travel.seconds(prev, &v.reached.joints);
            let quicker = |r: &Reached| {
                travel.seconds(prev, &r.joints) < current && reached_is_clear(r, robot, occ, rules)
            };
            if let Ok(r) = robot.reach_where(&v.reached.camera_to_base, Some(prev), &quicker) {
                v.reached = r;
            }
        }
        previous = Some(v.reached.joints.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::reach::FreeCamera;
    use crate::plan::visibility::{MeshOccluder, NoOcclusion};
    use nalgebra::{Point3, Vector3};

    fn sensor() -> Sensor {
        Sensor::test_640x480(0.05)
    }

    /// A 2 m × 0.5 m plate facing +z at 2 cm.
    fn plate() -> Vec<PlanSurfel> {
        let mut s = Vec::new();
        for i in 0..100 {
            for j in 0..25 {
                s.push(PlanSurfel::unobserved(
                    Point3::new(0.01 + i as f64 * 0.02, 0.01 + j as f64 * 0.02, 0.0),
                    Vector3::z(),
                    4,
                ));
            }
        }
        s
    }

    fn options(layers: usize) -> CoverageOptions {
        CoverageOptions {
            layers,
            ..Default::default()
        }
    }

    #[test]
    fn one_layer_sees_every_surfel_with_few_views() {
        let s = plate();
        let sweep = plan_coverage_sweep(
            &s,
            None,
            &sensor(),
            &NoOcclusion,
            &VisibilityRules::default(),
            &FreeCamera,
            None,
            &options(1),
        );
        assert_eq!(sweep.coverable, s.len());
        assert_eq!(sweep.layer_covered, vec![s.len()]);
        let mut seen = vec![false; s.len()];
        for v in &sweep.views {
            for &i in &v.seen {
                seen[i] = true;
            }
        }
        assert!(seen.iter().all(|&x| x));
        // The head-on footprint at 0.9 m is 1.08 m × 0.81 m: a 2 m × 0.5 m plate takes at
        // least 2 views; greedy cover over 0.6–0.9 m and 0–40° tilts needs no more than 3.
        assert!(
            (2..=3).contains(&sweep.views.len()),
            "{}",
            sweep.views.len()
        );
        // No chosen view is redundant: each sees a surfel no other chosen view sees.
        for (k, v) in sweep.views.iter().enumerate() {
            let alone = v.seen.iter().any(|&i| {
                sweep
                    .views
                    .iter()
                    .enumerate()
                    .all(|(m, w)| m == k || !w.seen.contains(&i))
            });
            assert!(alone, "view {k} is redundant");
        }
    }

    #[test]
    fn later_layers_see_every_surfel_again_from_other_views() {
        let s = plate();
        let sweep = plan_coverage_sweep(
            &s,
            None,
            &sensor(),
            &NoOcclusion,
            &VisibilityRules::default(),
            &FreeCamera,
            None,
            &options(2),
        );
        assert_eq!(sweep.layer_views.len(), 2);
        let mut counts = vec![0; s.len()];
        for v in &sweep.views {
            for &i in &v.seen {
                counts[i] += 1;
            }
        }
        assert!(counts.iter().all(|&c| c >= 2));
        // Layer 1 first, and no pose is flown twice.
        let first_two = sweep.views.iter().position(|v| v.layer == 2).unwrap();
        assert_eq!(first_two, sweep.layer_views[0]);
        for (a, va) in sweep.views.iter().enumerate() {
            for vb in &sweep.views[a + 1..] {
                let d = (va.reached.camera_to_base.translation.vector
                    - vb.reached.camera_to_base.translation.vector)
                    .norm();
                let r = va
                    .reached
                    .camera_to_base
                    .rotation
                    .angle_to(&vb.reached.camera_to_base.rotation);
                assert!(d > 1e-6 || r > 1e-6);
            }
        }
    }

    #[test]
    fn a_surfel_hidden_from_every_view_is_not_coverable() {
        // A roof 2 cm above the plate's first 10 cm: its surfels are hidden from every view.
        let s = plate();
        let mut tris = Vec::new();
        let p = |x: f64, y: f64| Point3::new(x, y, 0.02);
        tris.push([p(-0.5, -0.5), p(0.1, -0.5), p(0.1, 1.0)]);
        tris.push([p(-0.5, -0.5), p(0.1, 1.0), p(-0.5, 1.0)]);
        let occ = MeshOccluder::from_triangles(&tris).unwrap();
        let rules = VisibilityRules {
            check_shadow: false,
            ..Default::default()
        };
        let sweep = plan_coverage_sweep(
            &s,
            None,
            &sensor(),
            &occ,
            &rules,
            &FreeCamera,
            None,
            &options(1),
        );
        // A surfel 3 cm or more inside the roof's edge would need a ray below 34° elevation,
        // outside the 45° incidence cone.
        let hidden = s.iter().filter(|x| x.position.x < 0.08).count();
        assert_eq!(hidden, 100);
        assert!(sweep.coverable <= s.len() - hidden);
        assert!(sweep.coverable >= s.len() - 125);
        for v in &sweep.views {
            assert!(v.seen.iter().all(|&i| s[i].position.x > 0.08));
        }
    }
}
