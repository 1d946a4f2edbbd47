//! Greedy next-best-view selection: pick N views one after another, each time the candidate with
//! the best expected information gain per second of the robot's time from the previous view,
//!
//! `score = gain / (1 + travel / view_time)`,
//!
//! where `gain` is the expected class-entropy reduction (bits, [`super::belief`]) summed over the
//! surfels the candidate sees (within the working range, and the oblique ones it is credited
//! with, [`Candidate::credited`]), through the channel the observation model measured for each
//! surfel's distance and incidence (and, if the model measured them apart, whether the surfel
//! lies at an edge of the structure, [`super::surfels::PlanSurfel::edge`]), `travel` the time of the move from the previous view and
//! `view_time` the fixed time of a view, seconds ([`super::travel`]). After a
//! pick, the surfels it sees carry its expected evidence, so a second view of the same surfels
//! gains less (diminishing returns; a surfel that is certain gains nothing). The picks are the
//! visiting order.
//!
//! The selection is *lazy* (Minoux's accelerated greedy, as in CELF, Leskovec et al. 2007):
//! a pick only lowers the gains of the candidates that share a surfel with it, so their old sums
//! are upper bounds; a candidate's gain is summed again only when it leads the race, and the
//! leader is taken once its gain is current. With a diminishing-returns gain this picks exactly
//! what the plain greedy picks, re-evaluating a few candidates per pick instead of all (the
//! fused observation model's many outcomes made the plain version 5 s for 10 of 500 views).
//!
//! The moves are timed as they will be flown ([`MoveTime`]; in the closed loop and in `surfmap
//! plan`, routed clear of the structure by [`super::route`]). The straight joint-space move's
//! time is a lower bound of any route's (the time is a weighted maximum norm of the joint
//! change, so a via point never shortens a move), so the score with the straight time is an
//! upper bound, and the leader of the race is routed only once its gain is current; its score
//! with the routed time goes back into the race, and a leader whose move cannot be flown clear
//! (no via point found) is passed over for this pick. This picks what the plain greedy would
//! pick with every candidate's move routed, routing one or a few candidates per pick instead of
//! all.

use rayon::prelude::*;

use super::belief::{GainKind, PlannedOutcomes};
use super::candidates::Candidate;
use super::model::ObservationModel;
use super::reach::JointValues;
use super::surfels::PlanSurfel;
use super::travel::TravelCost;

/// Options of the greedy selection.
#[derive(Debug, Clone)]
pub struct GreedyOptions {
    /// Number of views to choose.
    pub views: usize,
    /// Time cost of the moves between views (the default costs nothing).
    pub travel: TravelCost,
    /// Joints of the arm before the first view (travel to the first view counts from here).
    pub start: Option<JointValues>,
    /// Stop early when the best remaining gain is below this, bits.
    pub min_gain_bits: f64,
    /// What the gain measures (default: the expected class-entropy reduction).
    pub gain: GainKind,
}

impl Default for GreedyOptions {
    fn default() -> Self {
        GreedyOptions {
            views: 10,
            travel: TravelCost::default(),
            start: None,
            min_gain_bits: 1e-6,
            gain: GainKind::Entropy,
        }
    }
}

/// One chosen view.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Index into the candidate list.
    pub candidate: usize,
    /// Expected information gain at the time it was chosen, bits.
    pub expected_gain_bits: f64,
    /// Surfels it sees.
    pub visible_surfels: usize,
    /// Time of the move from the previous view (or the start) as it will be flown
    /// ([`MoveTime`]), seconds; 0 for the first view without a start.
    pub travel_s: f64,
    /// Candidates that scored higher but were passed over because their move from the previous
    /// view could not be flown clear ([`MoveTime::move_seconds`] `None`).
    pub moves_refused: usize,
}

/// The time of the move between two views as it will be flown, if it can be flown at all.
pub trait MoveTime {
    /// Seconds of the move `from → to`: never less than the straight joint-space move's
    /// [`TravelCost::seconds`] with the same speed limits (the selection takes that as the bound,
    /// module doc); `None` when no move clear of the structure is found.
    fn move_seconds(&self, from: &JointValues, to: &JointValues) -> Option<f64>;
}

/// Straight joint-space moves, each taken as it is.
impl MoveTime for TravelCost {
    fn move_seconds(&self, from: &JointValues, to: &JointValues) -> Option<f64> {
        Some(self.seconds(from, to))
    }
}

/// Expected information gain of one candidate given the planned evidence of every surfel.
pub fn candidate_gain(
    candidate: &Candidate,
    surfels: &[PlanSurfel],
    evidence: &[PlannedOutcomes],
    model: &ObservationModel,
) -> f64 {
    candidate
        .credited()
        .map(|v| {
            let c = model.channel(v.distance_m, v.incidence_deg, surfels[v.surfel].edge);
            evidence[v.surfel].gain_of(&surfels[v.surfel].belief, c)
        })
        .sum()
}

/// Per-surfel, per-bin cache of the expected gain of one more observation: a surfel's gain in a
/// view depends only on its planned outcomes and the confusion bin the view puts it in, so it is
/// computed once per (surfel, bin), and again (lazily, when a candidate needs it) after a pick
/// changes the surfel.
struct GainCache {
    bins: usize,
    /// `gain[s * bins + b]`, NaN until needed.
    gain: Vec<f64>,
    /// Which entries some unused candidate needs.
    needed: Vec<bool>,
}

impl GainCache {
    /// Every needed entry, for the surfels' current planned outcomes.
    fn fill(
        &mut self,
        surfels: &[PlanSurfel],
        planned: &[PlannedOutcomes],
        model: &ObservationModel,
        kind: GainKind,
    ) {
        let bins = self.bins;
        self.gain
            .par_chunks_mut(bins)
            .zip(self.needed.par_chunks(bins))
            .enumerate()
            .for_each(|(s, (g, need))| {
                for b in 0..bins {
                    if need[b] {
                        g[b] = planned[s].gain_of_kind(&surfels[s].belief, model.bin(b), kind);
                    }
                }
            });
    }
}

/// Choose up to `options.views` views from `candidates` (see the module doc), the moves between
/// them straight in joint space ([`GreedyOptions::travel`]).
pub fn select_greedy(
    candidates: &[Candidate],
    surfels: &[PlanSurfel],
    model: &ObservationModel,
    options: &GreedyOptions,
) -> Vec<Selection> {
    select_greedy_with(candidates, surfels, model, options, &options.travel)
}

/// [`select_greedy`] with the moves timed, and refused, by `moves` (e.g. routed clear of the
/// structure, [`super::route::RoutedMoves`]); `moves` must time them no faster than
/// `options.travel` (module doc).
pub fn select_greedy_with(
    candidates: &[Candidate],
    surfels: &[PlanSurfel],
    model: &ObservationModel,
    options: &GreedyOptions,
    moves: &dyn MoveTime,
) -> Vec<Selection> {
    let bins = model.bin_count();
    // (surfel, bin) of everything each candidate sees.
    let seen: Vec<Vec<(u32, u16)>> = candidates
        .par_iter()
        .map(|c| {
            c.credited()
                .map(|v| {
                    (
                        v.surfel as u32,
                        model.bin_index(v.distance_m, v.incidence_deg, surfels[v.surfel].edge)
                            as u16,
                    )
                })
                .collect()
        })
        .collect();
    let mut cache = GainCache {
        bins,
        gain: vec![f64::NAN; surfels.len() * bins],
        needed: vec![false; surfels.len() * bins],
    };
    for list in &seen {
        for &(s, b) in list {
            cache.needed[s as usize * bins + b as usize] = true;
        }
    }
    let mut planned = vec![PlannedOutcomes::none(); surfels.len()];
    cache.fill(surfels, &planned, model, options.gain);
    let sum = |list: &[(u32, u16)], cache: &GainCache| -> f64 {
        list.iter()
            .map(|&(s, b)| cache.gain[s as usize * bins + b as usize])
            .sum()
    };
    let mut gains: Vec<f64> = seen.par_iter().map(|l| sum(l, &cache)).collect();
    let mut used = vec![false; candidates.len()];
    // `stale[i]`: a pick changed a surfel candidate i sees since its gain was summed, so
    // `gains[i]` is an upper bound of its gain (lazy greedy, see the module doc).
    let mut stale = vec![false; candidates.len()];
    let mut changed = vec![false; surfels.len()];
    let mut previous = options.start.clone();
    let mut out = Vec::new();
    // The move to each candidate from the previous view as `moves` times it, once known this
    // pick: `Some(Some(t))` flown in `t` s, `Some(None)` not clear; `None` not asked yet (its
    // straight time is the bound).
    let mut flown: Vec<Option<Option<f64>>> = vec![None; candidates.len()];
    for _ in 0..options.views {
        flown.iter_mut().for_each(|f| *f = None);
        let mut refused = 0;
        let travel = |i: usize, flown: &[Option<Option<f64>>]| match flown[i] {
            Some(Some(t)) => t,
            _ => previous.as_ref().map_or(0.0, |p| {
                options.travel.seconds(p, &candidates[i].reached.joints)
            }),
        };
        let best = loop {
            // The best scores by the (possibly stale) gains and the (possibly not yet routed)
            // moves; the first fresh and routed one is the pick, else the stale ones among the
            // leaders are summed again, or the leader's move is routed, and the race re-run.
            let mut ranked: Vec<(usize, f64, f64)> = (0..candidates.len())
                .filter(|&i| !used[i] && gains[i] > options.min_gain_bits)
                .filter(|&i| flown[i] != Some(None))
                .map(|i| {
                    let t = travel(i, &flown);
                    (i, gains[i] * options.travel.discount(t), t)
                })
                .collect();
            let order = |a: &(usize, f64, f64), b: &(usize, f64, f64)| {
                b.1.total_cmp(&a.1).then(a.0.cmp(&b.0))
            };
            let lead = ranked.len().min(LAZY_BATCH);
            if lead == 0 {
                break None;
            }
            if lead < ranked.len() {
                ranked.select_nth_unstable_by(lead - 1, order);
                ranked.truncate(lead);
            }
            ranked.sort_by(order);
            let leader = ranked[0].0;
            if !stale[leader] {
                match (&previous, flown[leader]) {
                    (None, _) | (_, Some(Some(_))) => break Some(ranked[0]),
                    (Some(p), _) => {
                        let to = &candidates[leader].reached.joints;
                        let t = moves.move_seconds(p, to);
                        if t.is_none() {
                            refused += 1;
                        }
                        // never below the bound the race ranked it by
                        flown[leader] = Some(t.map(|t| t.max(options.travel.seconds(p, to))));
                        continue;
                    }
                }
            }
            let targets: Vec<usize> = ranked.iter().map(|r| r.0).filter(|&i| stale[i]).collect();
            let mut entries: Vec<usize> = targets
                .iter()
                .flat_map(|&i| seen[i].iter())
                .map(|&(s, b)| s as usize * bins + b as usize)
                .filter(|&e| cache.gain[e].is_nan())
                .collect();
            entries.sort_unstable();
            entries.dedup();
            let values: Vec<f64> = entries
                .par_iter()
                .map(|&e| {
                    let (s, b) = (e / bins, e % bins);
                    planned[s].gain_of_kind(&surfels[s].belief, model.bin(b), options.gain)
                })
                .collect();
            for (&e, v) in entries.iter().zip(values) {
                cache.gain[e] = v;
            }
            for &i in &targets {
                gains[i] = sum(&seen[i], &cache);
                stale[i] = false;
            }
        };
        let Some((i, _, t)) = best else { break };
        used[i] = true;
        out.push(Selection {
            candidate: i,
            expected_gain_bits: gains[i],
            visible_surfels: candidates[i].seen.len(),
            travel_s: t,
            moves_refused: refused,
        });
        changed.iter_mut().for_each(|c| *c = false);
        for &(s, b) in &seen[i] {
            let s = s as usize;
            planned[s].add(&surfels[s].belief, model.bin(b as usize));
            if !changed[s] {
                changed[s] = true;
                cache.gain[s * bins..(s + 1) * bins].fill(f64::NAN);
            }
        }
        previous = Some(candidates[i].reached.joints.clone());
        // Only candidates that share a surfel with the pick change their gain; it can only
        // fall, so the old sum stays as an upper bound until the candidate leads the race.
        let changed_ref = &changed;
        stale
            .par_iter_mut()
            .zip(seen.par_iter())
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .for_each(|(_, (st, list))| {
                if list.iter().any(|&(s, _)| changed_ref[s as usize]) {
                    *st = true;
                }
            });
    }
    out
}

/// Candidates whose stale gains are summed again together (in parallel) when the leader of a
/// lazy-greedy race is stale.
const LAZY_BATCH: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::belief::Confusion;
    use crate::plan::reach::Reached;
    use crate::plan::view::SurfelInView;
    use nalgebra::{Isometry3, Point3, Vector3};

    fn surfels(n: usize) -> Vec<PlanSurfel> {
        (0..n)
            .map(|i| PlanSurfel::unobserved(Point3::new(i as f64, 0.0, 0.0), Vector3::z(), 4))
            .collect()
    }

    fn cand(ids: &[usize], joint: f64) -> Candidate {
        Candidate {
            reached: Reached {
                joints: JointValues(vec![joint]),
                camera_to_base: Isometry3::identity(),
            },
            seen: ids
                .iter()
                .map(|&i| SurfelInView {
                    surfel: i,
                    distance_m: 0.7,
                    incidence_deg: 10.0,
                    light_incidence_deg: 10.0,
                })
                .collect(),
            oblique: Vec::new(),
        }
    }

    fn model(acc: f64) -> ObservationModel {
        ObservationModel::uniform(
            ["a", "b", "c", "d"].map(String::from).to_vec(),
            Confusion::symmetric(4, acc),
        )
    }

    #[test]
    fn picks_the_view_that_sees_the_most_new_surfels() {
        let s = surfels(10);
        let cands = vec![
            cand(&[0, 1, 2], 0.0),
            cand(&[0, 1, 2, 3, 4, 5], 0.0),
            cand(&[6, 7], 0.0),
        ];
        let opts = GreedyOptions {
            views: 3,
            ..Default::default()
        };
        let sel = select_greedy(&cands, &s, &model(1.0), &opts);
        // With a perfect classifier the second pick must be the view of new surfels (6, 7); the
        // subset view [0, 1, 2] gains nothing any more and is never picked.
        let order: Vec<usize> = sel.iter().map(|x| x.candidate).collect();
        assert_eq!(order, vec![1, 2]);
        assert!((sel[0].expected_gain_bits - 12.0).abs() < 1e-9);
        assert!((sel[1].expected_gain_bits - 4.0).abs() < 1e-9);
    }

    #[test]
    fn oblique_surfels_count_in_the_gain_but_not_in_the_visible_count() {
        // A perfect classifier: every unobserved surfel is worth 2 bits. View 0 sees surfels
        // 0, 1, 2 in range; view 1 sees 3, 4 in range and 5, 6 obliquely (credited): 4 × 2 bits
        // against 3 × 2 bits, so view 1 goes first, with 2 visible surfels.
        let s = surfels(7);
        let mut oblique = cand(&[3, 4], 0.0);
        oblique.oblique = cand(&[5, 6], 0.0).seen;
        oblique
            .oblique
            .iter_mut()
            .for_each(|v| v.incidence_deg = 55.0);
        let cands = vec![cand(&[0, 1, 2], 0.0), oblique];
        let sel = select_greedy(
            &cands,
            &s,
            &model(1.0),
            &GreedyOptions {
                views: 2,
                ..Default::default()
            },
        );
        assert_eq!(sel[0].candidate, 1);
        assert!((sel[0].expected_gain_bits - 8.0).abs() < 1e-9);
        assert_eq!(sel[0].visible_surfels, 2);
        assert!((sel[1].expected_gain_bits - 6.0).abs() < 1e-9);
        let planned = vec![PlannedOutcomes::none(); 7];
        assert!((candidate_gain(&cands[1], &s, &planned, &model(1.0)) - 8.0).abs() < 1e-9);
    }

    #[test]
    fn repeated_views_have_diminishing_returns() {
        let s = surfels(4);
        let cands: Vec<Candidate> = (0..4).map(|_| cand(&[0, 1, 2, 3], 0.0)).collect();
        let sel = select_greedy(
            &cands,
            &s,
            &model(0.7),
            &GreedyOptions {
                views: 4,
                ..Default::default()
            },
        );
        assert_eq!(sel.len(), 4);
        for w in sel.windows(2) {
            assert!(w[1].expected_gain_bits < w[0].expected_gain_bits);
        }
    }

    #[test]
    fn a_view_gains_nothing_from_a_surfel_hidden_behind_another_surface() {
        use crate::frame::CameraIntrinsics;
        use crate::plan::candidates::feasible_candidates;
        use crate::plan::reach::FreeCamera;
        use crate::plan::view::{look_at, Sensor};
        use crate::plan::visibility::{MeshOccluder, VisibilityRules};
        use crate::reflectance::LightSource;
        // Surfel 0 on the floor under a small plate at z = 0.3 (the plate's own surfel is 1);
        // the camera looks straight down at surfel 0 from 0.8 m.
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        let tris = vec![
            [p(-1.0, -1.0, 0.0), p(1.0, -1.0, 0.0), p(1.0, 1.0, 0.0)],
            [p(-1.0, -1.0, 0.0), p(1.0, 1.0, 0.0), p(-1.0, 1.0, 0.0)],
            [
                p(-0.05, -0.05, 0.3),
                p(0.05, -0.05, 0.3),
                p(0.05, 0.05, 0.3),
            ],
            [
                p(-0.05, -0.05, 0.3),
                p(0.05, 0.05, 0.3),
                p(-0.05, 0.05, 0.3),
            ],
        ];
        let occ = MeshOccluder::from_triangles(&tris).unwrap();
        let hidden = PlanSurfel::unobserved(p(0.0, 0.0, 0.0), Vector3::z(), 4);
        let plate = PlanSurfel::unobserved(p(0.0, 0.0, 0.3), Vector3::z(), 4);
        let sensor = Sensor {
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            light: LightSource::at(0.0, -0.05, 0.0),
            border_px: 4.0,
        };
        let rules = VisibilityRules {
            range: crate::plan::WorkingRange {
                min_distance_m: 0.4,
                ..Default::default()
            },
            ..Default::default()
        };
        let pose = look_at(&p(0.0, 0.0, 0.8), &p(0.0, 0.0, 0.0), &Vector3::y(), 0.0).unwrap();
        let m = model(0.9);
        let gain_with = |surfels: &[PlanSurfel]| {
            let (c, _) = feasible_candidates(&[pose], surfels, &sensor, &occ, &rules, &FreeCamera);
            let ev = vec![PlannedOutcomes::none(); surfels.len()];
            c.first()
                .map_or(0.0, |c| candidate_gain(c, surfels, &ev, &m))
        };
        let only_hidden = gain_with(std::slice::from_ref(&hidden));
        assert_eq!(only_hidden, 0.0);
        let only_plate = gain_with(std::slice::from_ref(&plate));
        assert!(
            only_plate > 0.5,
            "the plate is visible and uncertain: {only_plate}"
        );
        let both = gain_with(&[hidden.clone(), plate.clone()]);
        assert!((both - only_plate).abs() < 1e-12);
        // Without the plate the hidden surfel would have been worth as much as the plate.
        let floor = MeshOccluder::from_triangles(&tris[..2]).unwrap();
        let (c, _) = feasible_candidates(
            &[pose],
            std::slice::from_ref(&hidden),
            &sensor,
            &floor,
            &rules,
            &FreeCamera,
        );
        let ev = vec![PlannedOutcomes::none(); 1];
        assert!(candidate_gain(&c[0], &[hidden], &ev, &m) > 0.5);
    }

    /// 60 views of 80 surfels, each seeing about 15 % of them, at random joints in [−3, 3].
    fn random_candidates(seed: u64) -> Vec<Candidate> {
        let mut rng = crate::rng::SplitMix64::new(seed);
        (0..60)
            .map(|_| {
                let ids: Vec<usize> = (0..80).filter(|_| rng.uniform() < 0.15).collect();
                cand(&ids, rng.range(-3.0, 3.0))
            })
            .collect()
    }

    /// The plain greedy over one-joint candidates from `start`: every candidate's gain summed
    /// again through `candidate_gain` after each pick, its move timed by `time(from, to)` (`None`:
    /// refused) at 1 rad/s and 1 s per view, so the score is g / (1 + t). Per pick: the candidate,
    /// its move time, and how many refused candidates the straight move would have ranked above it.
    fn plain_greedy(
        cands: &[Candidate],
        s: &[PlanSurfel],
        m: &ObservationModel,
        opts: &GreedyOptions,
        time: &dyn Fn(f64, f64) -> Option<f64>,
    ) -> Vec<(usize, f64, usize)> {
        let mut planned = vec![PlannedOutcomes::none(); s.len()];
        let mut used = vec![false; cands.len()];
        let mut at = opts.start.as_ref().unwrap().0[0];
        let mut plain = Vec::new();
        for _ in 0..opts.views {
            let scored: Vec<(usize, f64, f64)> = (0..cands.len())
                .filter(|&i| !used[i])
                .filter_map(|i| {
                    let g = candidate_gain(&cands[i], s, &planned, m);
                    if g <= opts.min_gain_bits {
                        return None;
                    }
                    time(at, cands[i].reached.joints.0[0]).map(|t| (i, g / (1.0 + t), t))
                })
                .collect();
            let Some(&(i, score, t)) = scored
                .iter()
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            else {
                break;
            };
            // refused candidates the straight move would have ranked above the pick
            let refused = (0..cands.len())
                .filter(|&j| !used[j])
                .filter(|&j| {
                    let q = cands[j].reached.joints.0[0];
                    let g = candidate_gain(&cands[j], s, &planned, m);
                    time(at, q).is_none() && g / (1.0 + (q - at).abs()) > score
                })
                .count();
            used[i] = true;
            plain.push((i, t, refused));
            for v in &cands[i].seen {
                planned[v.surfel].add(&s[v.surfel].belief, m.bin(0));
            }
            at = cands[i].reached.joints.0[0];
        }
        plain
    }

    #[test]
    fn lazy_selection_picks_what_the_plain_greedy_picks() {
        // 60 random views of 80 surfels at random joints; the plain greedy re-sums every
        // candidate's gain through `candidate_gain` after each pick.
        let s = surfels(80);
        let cands = random_candidates(7);
        let m = model(0.8);
        let opts = GreedyOptions {
            views: 12,
            start: Some(JointValues(vec![0.0])),
            // 1 rad/s and 1 s per view: the plain score below is g / (1 + |Δq|).
            travel: TravelCost::new(vec![1.0], 1.0),
            ..Default::default()
        };
        let lazy: Vec<usize> = select_greedy(&cands, &s, &m, &opts)
            .iter()
            .map(|x| x.candidate)
            .collect();
        let plain: Vec<usize> = plain_greedy(&cands, &s, &m, &opts, &|a, b| Some((b - a).abs()))
            .iter()
            .map(|p| p.0)
            .collect();
        assert_eq!(lazy, plain);
    }

    /// Moves of one joint past a wall at q = 0: crossing it detours 0.3 s more than the straight
    /// move; a move from below 0.5 into (0.6, 1.5) is refused; every call counted.
    struct WallMoves(std::cell::Cell<usize>);
    impl WallMoves {
        fn time(a: f64, b: f64) -> Option<f64> {
            if a < 0.5 && (0.6..1.5).contains(&b) {
                None
            } else if (a < 0.0) != (b < 0.0) {
                Some((b - a).abs() + 0.3)
            } else {
                Some((b - a).abs())
            }
        }
    }
    impl MoveTime for WallMoves {
        fn move_seconds(&self, from: &JointValues, to: &JointValues) -> Option<f64> {
            self.0.set(self.0.get() + 1);
            Self::time(from.0[0], to.0[0])
        }
    }

    #[test]
    fn routed_selection_picks_what_the_plain_greedy_picks_with_every_move_routed() {
        let s = surfels(80);
        let cands = random_candidates(11);
        let m = model(0.8);
        let opts = GreedyOptions {
            views: 15,
            start: Some(JointValues(vec![-0.5])),
            travel: TravelCost::new(vec![1.0], 1.0),
            ..Default::default()
        };
        let moves = WallMoves(std::cell::Cell::new(0));
        let lazy = select_greedy_with(&cands, &s, &m, &opts, &moves);
        let plain = plain_greedy(&cands, &s, &m, &opts, &WallMoves::time);
        let refused_total: usize = plain.iter().map(|p| p.2).sum();
        let got: Vec<(usize, f64, usize)> = lazy
            .iter()
            .map(|x| (x.candidate, x.travel_s, x.moves_refused))
            .collect();
        assert_eq!(got, plain);
        // the case is one where routing matters: some higher-scored moves were refused, and
        // some picks crossed the wall
        let at_picks: Vec<f64> = plain
            .iter()
            .map(|p| cands[p.0].reached.joints.0[0])
            .collect();
        assert!(refused_total > 0, "{plain:?} {at_picks:?}");
        assert!(plain.windows(2).any(|w| {
            let (a, b) = (
                cands[w[0].0].reached.joints.0[0],
                cands[w[1].0].reached.joints.0[0],
            );
            (a < 0.0) != (b < 0.0)
        }));
        // and only the leaders were routed, not every candidate at every pick
        assert!(
            moves.0.get() < cands.len() * plain.len() / 2,
            "{} routes for {} picks of {} candidates",
            moves.0.get(),
            plain.len(),
            cands.len()
        );
    }

    #[test]
    fn travel_cost_prefers_the_nearer_of_two_equal_views() {
        let s = surfels(4);
        let cands = vec![cand(&[0, 1], 3.0), cand(&[2, 3], 0.2)];
        let opts = GreedyOptions {
            views: 1,
            start: Some(JointValues(vec![0.0])),
            travel: TravelCost::new(vec![2.0], 1.0),
            ..Default::default()
        };
        let sel = select_greedy(&cands, &s, &model(0.9), &opts);
        assert_eq!(sel[0].candidate, 1);
        // 0.2 rad at 2 rad/s.
        assert!((sel[0].travel_s - 0.1).abs() < 1e-12);
    }
}
