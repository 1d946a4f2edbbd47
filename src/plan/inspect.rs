//! The closed inspection loop in the simulator (`surfmap simulate inspect`): choose a view by a
//! policy, render it, classify it with the single-view core, fuse it into the surface map, score
//! the map against the structure's true classes, and repeat.
//!
//! Policies: **nbv** takes, among its candidates, the view with the best expected information
//! gain per joint travel ([`super::greedy`]; the gain includes the oblique surfels the rules
//! credit, [`Candidate::oblique`]); its candidates are fresh proposals at the current
//! map's uncertain and unseen surfels — most of them aimed at surfels some known feasible view
//! sees and that are not yet confident, the tail of the inspection
//! ([`CandidateLibrary::propose`]) — plus every feasible view of the sweep's laid-out passes
//! (lawnmower passes at several standoffs and tilts, IK-checked once, [`InspectWorld::library`],
//! optionally with passes at further standoffs, [`InspectWorld::extend_library`]; both
//! configurable in [`InspectOptions`]), less the poses already flown ([`same_view`]: from the
//! same pose the outcomes are not independent of the first time, which the gain assumes); **sweep** flies the coverage sweep of the structure planned from scratch
//! ([`super::coverage`]: boustrophedon passes per face at several standoffs and tilts, chosen by
//! set cover until every surfel a feasible view sees is seen, then again in further layers from
//! other views), starting again when it runs out; **random** takes a feasible view of a
//! uniformly drawn structure surfel from a random distance and direction inside the working range.
//! NBV and random take a view only if the move to it is flown clear of the structure and of the
//! arm itself (routed as below); NBV passes over the others, random draws again.
//!
//! Scoring is over the *inspectable* structure surfels: the prior surfels (a grid of `cell_m` on
//! every face) that at least one feasible view of a large candidate pool or of the sweep's
//! candidate views sees (the sweep's passes are laid out over the faces the pool sees) —
//! the back of the web or the far ends of a 2.5 m channel are out of any view of the arm, and no
//! policy is blamed for them. After each view: accuracy (observed inspectable surfels whose most
//! probable class is the true one / observed), confident coverage (surfels whose most probable
//! class is true with probability ≥ `confident` / inspectable surfels), and mean class entropy in
//! bits (log2 K for an unobserved surfel). The true classes are used only for scoring.
//!
//! Each move between two views is routed as `plan --mcap` routes it ([`super::route`]: a via
//! point when the straight joint-space move takes the camera closer to the structure than the
//! camera body's radius), and its time is the routed legs' at the joints' speed limits
//! ([`TravelCost`]). NBV ranks its candidates by that routed time too, and passes over a view
//! whose move from the current joints finds no clear route ([`select_greedy_with`] with
//! [`route::RoutedMoves`]: only the leaders of its race are routed).

use nalgebra::Isometry3;
use serde::Serialize;

use super::belief::GainKind;
use super::candidates::{
    feasible_candidates, feasible_view, propose_poses, Candidate, CandidateLibrary,
    CandidateOptions, LibraryProposals,
};
use super::coverage::{cover_pass_views, feasible_pass_views, CoverageOptions, CoverageSweep};
use super::from_map::{matching_surfel, update_from_map, update_from_map_calibrated};
use super::greedy::{select_greedy_with, GreedyOptions, MoveTime};
use super::measure::FusedBeliefCounter;
use super::model::ObservationModel;
use super::prior::{occluder_of, prior_from_scene, PriorStructure};
use super::reach::{ArmReach, JointValues, Reachability, Reached};
use super::route::{self, RouteOptions};
use super::sweep::SweepOptions;
use super::travel::TravelCost;
use super::view::Sensor;
use super::visibility::{reached_is_clear, MeshOccluder, VisibilityRules};
use crate::classify::Classifier;
use crate::error::{Error, Result};
use crate::map::{integrate, FrameId, MapConfig, Observation, SurfelMap};
use crate::reflectance::LightSource;
use crate::rng::SplitMix64;
use crate::sim::{render::RenderOptions, Scene};

/// A view-choosing policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Policy {
    /// Next best view by expected information gain.
    Nbv,
    /// The fixed boustrophedon sweep.
    Sweep,
    /// Random feasible views.
    Random,
}

impl Policy {
    /// The policy's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Nbv => "nbv",
            Policy::Sweep => "sweep",
            Policy::Random => "random",
        }
    }

    /// Parse `nbv`, `sweep` or `random`.
    pub fn parse(s: &str) -> Option<Policy> {
        match s {
            "nbv" => Some(Policy::Nbv),
            "sweep" => Some(Policy::Sweep),
            "random" => Some(Policy::Random),
            _ => None,
        }
    }
}

/// Everything the loop needs that does not change between views.
pub struct InspectWorld {
    /// The structure (rendering and truth).
    pub scene: Scene,
    /// Its surfels on a grid, with true classes.
    pub prior: PriorStructure,
    /// Its mesh for occlusion and collision.
    pub occluder: MeshOccluder,
    /// The arm.
    pub arm: ArmReach,
    /// Camera and the light as the classifier knows it (calibrated).
    pub sensor: Sensor,
    /// The light as the simulator renders it.
    pub render_light: LightSource,
    /// Visibility rules (working range, camera body).
    pub rules: VisibilityRules,
    /// Which prior surfels some feasible view sees.
    pub inspectable: Vec<bool>,
    /// The coverage sweep, views in visiting order.
    pub sweep: Vec<Reached>,
    /// How the sweep was planned (its views, layers, candidates).
    pub sweep_plan: CoverageSweep,
    /// Every feasible view of the sweep's laid-out passes (not only the chosen ones), as ready
    /// candidates for the next-best-view policy.
    pub library: CandidateLibrary,
}

/// Options of the loop.
#[derive(Debug, Clone)]
pub struct InspectOptions {
    /// Views per policy.
    pub views: usize,
    /// Candidate poses proposed per NBV step.
    pub candidates: usize,
    /// Probability of the most probable class at which a surfel counts as confident.
    pub confident: f64,
    /// Seed of candidate sampling, the random policy and the sensor noise.
    pub seed: u64,
    /// Fixed time of a view, seconds: NBV ranks candidates by gain per second of the robot's
    /// time, this plus the move from the previous view at the URDF's joint speed limits
    /// ([`TravelCost`]).
    pub view_time_s: f64,
    /// NBV also takes the sweep's feasible pass views as candidates ([`InspectWorld::library`]).
    pub sweep_views: bool,
    /// NBV aims most proposals at surfels some known feasible view sees that are not yet
    /// confident ([`CandidateLibrary::propose`]); otherwise all are drawn by entropy over every
    /// surfel ([`propose_poses`]).
    pub aimed_proposals: bool,
    /// Share of the aimed proposals' budget left to plain entropy-weighted proposals (0–1).
    pub explore_fraction: f64,
    /// What NBV's gain measures.
    pub gain: GainKind,
    /// NBV plans with the observation model's calibrated belief for surfels the map fused from
    /// one frame only ([`update_from_map_calibrated`]) instead of the map's posterior.
    pub calibrated_single_frame: bool,
    /// NBV solves every library view's IK again from the arm's current joints before ranking
    /// (keeping the quicker clear solution, [`InspectWorld::reseeded_straight`]), instead of
    /// ranking it by the joints it was first solved with and reseeding only the pick.
    pub reseed_library: bool,
    /// Map settings.
    pub map: MapConfig,
}

impl Default for InspectOptions {
    fn default() -> Self {
        InspectOptions {
            views: 30,
            candidates: 500,
            confident: 0.9,
            seed: 1,
            view_time_s: 1.0,
            sweep_views: true,
            aimed_proposals: true,
            explore_fraction: LibraryProposals::default().explore_fraction,
            gain: GainKind::Entropy,
            calibrated_single_frame: false,
            reseed_library: false,
            map: MapConfig::default(),
        }
    }
}

/// The state after one view.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResult {
    /// The policy.
    pub policy: Policy,
    /// Views made so far (1-based).
    pub view: usize,
    /// Observed inspectable surfels with the right most probable class / observed ones.
    pub accuracy: f64,
    /// Confident and correct inspectable surfels / inspectable surfels.
    pub confident_coverage: f64,
    /// Mean class entropy over the inspectable surfels, bits.
    pub mean_entropy_bits: f64,
    /// Observed inspectable surfels / inspectable surfels.
    pub observed: f64,
    /// The planner's expected gain of the view (NBV only), bits.
    pub expected_gain_bits: Option<f64>,
    /// Largest joint change from the previous view, radians (of the straight move).
    pub travel_rad: f64,
    /// Time of the move from the previous view at the joints' speed limits, seconds: of the
    /// route `plan --mcap` would fly ([`super::route`]), with its via point when the straight
    /// joint-space move takes the camera into the structure.
    pub travel_s: f64,
    /// Time of the straight joint-space move from the previous view, seconds (the lower bound
    /// NBV's race starts from before it routes a leader; equal to `travel_s` when the move needs
    /// no via point).
    pub travel_straight_s: f64,
    /// Via points on the move from the previous view (0 or 1).
    pub via_points: usize,
    /// The move from the previous view comes closer to the structure than the camera radius
    /// and no via point was found (its `travel_s` is the straight move's).
    pub move_blocked: bool,
    /// Camera position of the view, base frame, metres.
    pub camera_position: [f64; 3],
    /// Least distance of the arm's links' collision shapes from the structure at the view,
    /// metres (`None` when the arm has none).
    pub arm_clearance_m: Option<f64>,
    /// Least distance of the arm's links from the structure along the routed move from the
    /// previous view, metres (`None` for the first view, or an arm without collision shapes).
    pub move_arm_clearance_m: Option<f64>,
    /// Least distance between the arm's own links that can meet at the view, metres (`None`
    /// when no pair is checked).
    pub self_clearance_m: Option<f64>,
    /// The two links that are nearest each other at the view (`None` when no pair is checked).
    pub self_nearest_links: Option<(String, String)>,
    /// The same along the routed move from the previous view (`None` for the first view, or
    /// no checked pair).
    pub move_self_clearance_m: Option<f64>,
    /// Views passed over because no clear move from the previous view reached them: for NBV
    /// those its race ranked above this one ([`super::greedy::Selection::moves_refused`]), for
    /// random views the feasible draws before this one ([`InspectWorld::random_view`]); `None`
    /// for the sweep, which flies its views in order.
    pub moves_refused: Option<usize>,
}

/// The loop's state after a view (see [`InspectWorld::run_with`]).
pub struct StepState<'a> {
    /// The map after the view.
    pub map: &'a SurfelMap,
    /// Camera poses flown so far, in order (base frame).
    pub flown: &'a [Isometry3<f64>],
    /// The candidate library the policy had (NBV adds what its proposals learn).
    pub library: &'a CandidateLibrary,
}

/// The scores of a map (see the module doc): (accuracy, confident coverage, mean entropy, observed).
pub fn score(world: &InspectWorld, map: &SurfelMap, confident: f64) -> (f64, f64, f64, f64) {
    use rayon::prelude::*;
    let k = map.class_count();
    let log_k = (k as f64).log2();
    let (n, seen, right, sure, entropy) = world
        .prior
        .surfels
        .surfels
        .par_iter()
        .zip(world.prior.truth.par_iter())
        .zip(world.inspectable.par_iter())
        .filter(|(_, &ins)| ins)
        .map(
            |((s, &truth), _)| match matching_surfel(map, &s.position, &s.normal) {
                Some(i) => {
                    let p = map.posterior_vec(i);
                    let (best, pmax) = p
                        .iter()
                        .cloned()
                        .enumerate()
                        .fold((0, f64::MIN), |a, (c, v)| if v > a.1 { (c, v) } else { a });
                    let ok = best == truth as usize;
                    (
                        1u64,
                        1u64,
                        ok as u64,
                        (ok && pmax >= confident) as u64,
                        super::belief::entropy_bits(&p),
                    )
                }
                None => (1, 0, 0, 0, log_k),
            },
        )
        // summed in surfel order (not rayon's tree), so the entropy is the same in every run
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0, 0, 0, 0, 0.0), |a, b| {
            (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3, a.4 + b.4)
        });
    let n = n.max(1) as f64;
    (
        right as f64 / seen.max(1) as f64,
        sure as f64 / n,
        entropy / n,
        seen as f64 / n,
    )
}

impl InspectWorld {
    /// Set up the world: prior surfels at `cell_m`, the occluder, the sweep, and the inspectable
    /// surfels (seen by a feasible view among `pool` proposals or the sweep).
    pub fn new(
        scene: Scene,
        arm: ArmReach,
        sensor: Sensor,
        render_light: LightSource,
        rules: VisibilityRules,
        cell_m: f64,
        pool: usize,
        sweep_options: &CoverageOptions,
        seed: u64,
    ) -> Result<Self> {
        let prior = prior_from_scene(&scene, cell_m)?;
        let occluder = occluder_of(&scene);
        let mut world = InspectWorld {
            scene,
            prior,
            occluder,
            arm,
            sensor,
            render_light,
            rules,
            inspectable: Vec::new(),
            sweep: Vec::new(),
            sweep_plan: CoverageSweep::default(),
            library: CandidateLibrary::default(),
        };
        let surfels = &world.prior.surfels.surfels;
        let mut inspectable = vec![false; surfels.len()];
        let poses = propose_poses(
            surfels,
            &world.rules,
            &CandidateOptions {
                proposals: pool,
                seed: seed ^ 0x9001,
                cone_fraction: 1.0,
                workspace: None,
            },
        );
        let (pool_views, _) = feasible_candidates(
            &poses,
            surfels,
            &world.sensor,
            &world.occluder,
            &world.rules,
            &world.arm,
        );
        for c in &pool_views {
            for v in &c.seen {
                inspectable[v.surfel] = true;
            }
        }
        // The sweep's passes are laid out over the part of the structure the arm can inspect.
        let pass_views = feasible_pass_views(
            surfels,
            Some(&inspectable),
            &world.sensor,
            &world.occluder,
            &world.rules,
            &world.arm,
            &sweep_options.layout,
            &sweep_options.rolls_deg,
        );
        let plan = cover_pass_views(
            &pass_views,
            surfels.len(),
            &world.occluder,
            &world.rules,
            &world.arm,
            None,
            sweep_options,
        );
        world.library = CandidateLibrary::new(pass_views.candidates(), surfels.len());
        for v in &plan.views {
            for &s in &v.seen {
                inspectable[s] = true;
            }
        }
        let sweep: Vec<Reached> = plan.views.iter().map(|v| v.reached.clone()).collect();
        world.inspectable = inspectable;
        world.sweep = sweep;
        world.sweep_plan = plan;
        if !world.inspectable.iter().any(|&x| x) {
            return Err(Error::InvalidInput(
                "no surfel of the structure is visible from any reachable view: is the structure within the arm's reach?"
                    .into(),
            ));
        }
        Ok(world)
    }

    /// Add to the next-best-view library ([`InspectWorld::library`]) the feasible views of
    /// coverage passes laid out by `layout` over the inspectable surfels (e.g. at standoffs the
    /// sweep does not fly); the sweep and the inspectable set are unchanged. Returns the number
    /// of views added.
    pub fn extend_library(&mut self, layout: &SweepOptions, rolls_deg: &[f64]) -> usize {
        let surfels = &self.prior.surfels.surfels;
        let extra = feasible_pass_views(
            surfels,
            Some(&self.inspectable),
            &self.sensor,
            &self.occluder,
            &self.rules,
            &self.arm,
            layout,
            rolls_deg,
        )
        .candidates();
        let n = extra.len();
        self.library.learn(&extra);
        self.library.views.extend(extra);
        n
    }

    /// Number of inspectable surfels.
    pub fn inspectable_count(&self) -> usize {
        self.inspectable.iter().filter(|&&x| x).count()
    }

    /// A feasible candidate at `pose`: clear, reachable, seeing at least one surfel.
    pub fn feasible(&self, pose: &Isometry3<f64>, seed: Option<&JointValues>) -> Option<Candidate> {
        feasible_view(
            pose,
            seed,
            &self.prior.surfels.surfels,
            &self.sensor,
            &self.occluder,
            &self.rules,
            &self.arm,
        )
        .ok()
    }

    /// `reached` solved again by IK from `seed` (the arm's next solution if one is refused) if
    /// that stays clear of the structure and of itself and `moves` flies the move from `seed` in
    /// less than `current_s` seconds (the camera pose is the same within the IK tolerance); else
    /// `reached`.
    pub fn reseeded(
        &self,
        reached: Reached,
        seed: Option<&JointValues>,
        moves: &dyn MoveTime,
        current_s: f64,
    ) -> Reached {
        let Some(q) = seed else { return reached };
        self.reseed_where(reached, q, current_s, &|r| {
            moves
                .move_seconds(q, &r.joints)
                .is_some_and(|t| t < current_s)
        })
    }

    /// `reached` solved again by IK from `seed` if that stays clear of the structure and of
    /// itself and its straight move from `seed` is quicker; else `reached`.
    pub fn reseeded_straight(&self, reached: Reached, seed: &JointValues) -> Reached {
        let current_s = TravelCost::of(&self.arm, 1.0).seconds(seed, &reached.joints);
        self.reseed_where(reached, seed, current_s, &|_| true)
    }

    /// The arm's IK solution of `reached`'s pose nearest `seed` (the next one if one is
    /// refused) whose straight move from `seed` takes less than `current_s`, that is clear of the
    /// structure and of itself and that `also` admits; else `reached`.
    fn reseed_where(
        &self,
        reached: Reached,
        seed: &JointValues,
        current_s: f64,
        also: &dyn Fn(&Reached) -> bool,
    ) -> Reached {
        // the straight move bounds the routed one from below: the cheap tests first
        let straight = TravelCost::of(&self.arm, 1.0);
        let quicker = |r: &Reached| {
            straight.seconds(seed, &r.joints) < current_s
                && reached_is_clear(r, &self.arm, &self.occluder, &self.rules)
                && also(r)
        };
        self.arm
            .reach_where(&reached.camera_to_base, Some(seed), &quicker)
            .unwrap_or(reached)
    }

    /// A random feasible view: a uniformly drawn inspectable surfel seen from a random distance
    /// and direction in the working range (up to 100 tries).
    ///
    /// With `seed` (the arm's current joints) and `moves`, a view whose move from `seed` finds no
    /// clear route is drawn again, as NBV passes over one; the second value counts those
    /// feasible views passed over.
    pub fn random_view(
        &self,
        rng: &mut SplitMix64,
        seed: Option<&JointValues>,
        moves: Option<&dyn MoveTime>,
    ) -> Option<(Candidate, usize)> {
        let ids: Vec<usize> = (0..self.inspectable.len())
            .filter(|&i| self.inspectable[i])
            .collect();
        let mut refused = 0;
        for _ in 0..100 {
            let i = ids[rng.below(ids.len())];
            let one = std::slice::from_ref(&self.prior.surfels.surfels[i]);
            let poses = propose_poses(
                one,
                &self.rules,
                &CandidateOptions {
                    proposals: 1,
                    seed: rng.next_u64(),
                    cone_fraction: 1.0,
                    workspace: None,
                },
            );
            if let Some(c) = poses.first().and_then(|p| self.feasible(p, seed)) {
                let flown = match (seed, moves) {
                    (Some(q), Some(m)) => m.move_seconds(q, &c.reached.joints).is_some(),
                    _ => true,
                };
                if flown {
                    return Some((c, refused));
                }
                refused += 1;
            }
        }
        None
    }

    /// Render the view from `camera_to_base`, classify it and fuse it into `map`.
    pub fn observe_into(
        &self,
        map: &mut SurfelMap,
        classifier: &Classifier,
        camera_to_base: &Isometry3<f64>,
        id: FrameId,
        noise_seed: u64,
    ) -> Result<()> {
        let options = RenderOptions::default().with_seed(noise_seed);
        let out = crate::sim::render(
            &self.scene,
            &self.sensor.camera,
            camera_to_base,
            &self.render_light,
            &options,
        );
        let view = crate::single_view::analyse(&out.frame, Some(&self.sensor.light), classifier)?;
        let obs = Observation {
            id: &id,
            camera_to_base: *camera_to_base,
            points: &view.samples.cloud.points,
            normals: &view.samples.normals.normals,
            posteriors: &view.posteriors,
            kd: view.samples.kd.as_ref(),
            rgb: &out.frame.rgb,
            light: self.sensor.light,
            pixel_quality: None,
        };
        let config = *map.config();
        let record = integrate(&obs, config.cell_size_m, map.class_count(), &config.rule)?;
        map.add_frame(record)
    }

    /// Measure the observation model: `frames` random feasible views, each fused alone into an
    /// empty map; every inspectable surfel the view sees (by the planner's ray casts, including
    /// the oblique ones the rules credit, [`Candidate::oblique`]) is one sample (distance, incidence, whether it lies at an edge of its face
    /// ([`super::surfels::PlanSurfel::edge`]), true class, and the map's posterior for it after that one
    /// frame, or none if the map has no surfel there).
    pub fn measure_model(
        &self,
        classifier: &Classifier,
        counter: &mut FusedBeliefCounter,
        frames: usize,
        options: &InspectOptions,
        progress: &mut dyn FnMut(&str),
    ) -> Result<()> {
        let mut rng = SplitMix64::new(options.seed ^ 0x0b5e_7e11);
        for f in 0..frames {
            let Some((c, _)) = self.random_view(&mut rng, None, None) else {
                return Err(Error::InvalidInput("no feasible view found".into()));
            };
            let mut map = SurfelMap::new(options.map, self.scene.class_names().to_vec())?;
            self.observe_into(
                &mut map,
                classifier,
                &c.reached.camera_to_base,
                FrameId::new("measure", f as i64),
                options.seed.wrapping_mul(1000) + f as u64,
            )?;
            let mut local = counter.clone_empty();
            for v in c.credited() {
                if !self.inspectable[v.surfel] {
                    continue;
                }
                let s = &self.prior.surfels.surfels[v.surfel];
                let posterior =
                    matching_surfel(&map, &s.position, &s.normal).map(|i| map.posterior_vec(i));
                local.add(
                    v.distance_m,
                    v.incidence_deg,
                    s.edge,
                    self.prior.truth[v.surfel] as usize,
                    posterior.as_deref(),
                );
            }
            counter.absorb(&local);
            progress(&format!(
                "frame {}/{frames}: {} samples; so far correct {:.1} %, confident and correct {:.1} %",
                f + 1,
                local.total(),
                counter.accuracy() * 100.0,
                counter.confident_accuracy() * 100.0
            ));
        }
        Ok(())
    }

    /// Run one policy for `options.views` views; `progress` gets each step.
    pub fn run(
        &self,
        policy: Policy,
        classifier: &Classifier,
        model: &ObservationModel,
        options: &InspectOptions,
        progress: &mut dyn FnMut(&StepResult),
    ) -> Result<Vec<StepResult>> {
        self.run_with(policy, classifier, model, options, &mut |r, _| progress(r))
    }

    /// [`InspectWorld::run`], with the loop's state after each view handed to `progress` too
    /// (the map, the views flown so far, the candidate library; e.g. for [`super::tail`]).
    pub fn run_with(
        &self,
        policy: Policy,
        classifier: &Classifier,
        model: &ObservationModel,
        options: &InspectOptions,
        progress: &mut dyn FnMut(&StepResult, &StepState<'_>),
    ) -> Result<Vec<StepResult>> {
        let mut map = SurfelMap::new(options.map, self.scene.class_names().to_vec())?;
        let mut rng = SplitMix64::new(options.seed ^ 0x5a17);
        let mut planning = self.prior.surfels.clone();
        let mut previous: Option<JointValues> = None;
        let travel = TravelCost::of(&self.arm, options.view_time_s);
        let mut library = if options.sweep_views {
            self.library.clone()
        } else {
            CandidateLibrary::new(Vec::new(), planning.len())
        };
        let steer = LibraryProposals {
            explore_fraction: options.explore_fraction,
            confident: options.confident,
        };
        // NBV and random views are only taken where the move to them is flown clear
        let route_options = self.route_options(options.seed);
        let moves = route::RoutedMoves {
            arm: &self.arm,
            occluder: &self.occluder,
            limits: self.arm.chain().limits(),
            travel: &travel,
            options: &route_options,
        };
        let mut out = Vec::new();
        let mut flown: Vec<Isometry3<f64>> = Vec::new();
        for step in 0..options.views {
            let mut refused = None;
            let (chosen, gain) = match policy {
                Policy::Sweep => {
                    if self.sweep.is_empty() {
                        break;
                    }
                    (self.sweep[step % self.sweep.len()].clone(), None)
                }
                Policy::Random => match self.random_view(&mut rng, previous.as_ref(), Some(&moves))
                {
                    Some((c, passed)) => {
                        refused = Some(passed);
                        (c.reached, None)
                    }
                    None => break,
                },
                Policy::Nbv => {
                    if options.calibrated_single_frame {
                        update_from_map_calibrated(&mut planning, &map, model);
                    } else {
                        update_from_map(&mut planning, &map);
                    }
                    let proposal = CandidateOptions {
                        proposals: options.candidates,
                        seed: rng.next_u64(),
                        workspace: self.arm.workspace(),
                        ..Default::default()
                    };
                    let poses = if options.aimed_proposals {
                        library.propose(&planning.surfels, &self.rules, &proposal, &steer)
                    } else {
                        propose_poses(&planning.surfels, &self.rules, &proposal)
                    };
                    let fresh: Vec<Candidate> = {
                        use rayon::prelude::*;
                        poses
                            .par_iter()
                            .filter_map(|p| self.feasible(p, previous.as_ref()))
                            .collect()
                    };
                    library.learn(&fresh);
                    // A view already made is not offered again: from the same pose the labels
                    // are not independent of the first time (same patch, light, highlight and
                    // shadow), which the gain assumes; measured, re-flown poses gained nothing.
                    let new = |c: &Candidate| {
                        !flown
                            .iter()
                            .any(|f| same_view(f, &c.reached.camera_to_base))
                    };
                    let library_views: Vec<Candidate> = match previous.as_ref() {
                        Some(q) if options.reseed_library => {
                            use rayon::prelude::*;
                            library
                                .views
                                .par_iter()
                                .filter(|c| new(c))
                                .map(|c| Candidate {
                                    reached: self.reseeded_straight(c.reached.clone(), q),
                                    ..c.clone()
                                })
                                .collect()
                        }
                        _ => library.views.iter().filter(|c| new(c)).cloned().collect(),
                    };
                    let ready = library_views.len();
                    let cands: Vec<Candidate> = library_views
                        .into_iter()
                        .chain(fresh.into_iter().filter(|c| new(c)))
                        .collect();
                    let sel = select_greedy_with(
                        &cands,
                        &planning.surfels,
                        model,
                        &GreedyOptions {
                            views: 1,
                            travel: travel.clone(),
                            start: previous.clone(),
                            gain: options.gain,
                            ..Default::default()
                        },
                        &moves,
                    );
                    match sel.first() {
                        Some(s) => {
                            let mut reached = cands[s.candidate].reached.clone();
                            if s.candidate < ready {
                                // A library view's IK was solved without a seed: solve it again
                                // from the current joints and keep that if it moves the arm less.
                                reached =
                                    self.reseeded(reached, previous.as_ref(), &moves, s.travel_s);
                            }
                            refused = Some(s.moves_refused);
                            (reached, Some(s.expected_gain_bits))
                        }
                        None => break,
                    }
                }
            };
            self.observe_into(
                &mut map,
                classifier,
                &chosen.camera_to_base,
                FrameId::new(format!("inspect-{}", policy.name()), step as i64),
                options.seed.wrapping_mul(7919) + step as u64,
            )?;
            let moved = previous
                .as_ref()
                .map(|p| self.routed_move(p, &chosen.joints, &travel, options.seed));
            flown.push(chosen.camera_to_base);
            let own = self
                .arm
                .self_collision()
                .map(|s| s.clearance(self.arm.chain(), &chosen.joints.0));
            let (accuracy, coverage, entropy, observed) = score(self, &map, options.confident);
            let t = chosen.camera_to_base.translation.vector;
            let r = StepResult {
                policy,
                view: step + 1,
                accuracy,
                confident_coverage: coverage,
                mean_entropy_bits: entropy,
                observed,
                expected_gain_bits: gain,
                travel_rad: moved.as_ref().map_or(0.0, |m| m.travel_rad),
                travel_s: moved.as_ref().map_or(0.0, |m| m.travel_s),
                travel_straight_s: moved.as_ref().map_or(0.0, |m| m.travel_straight_s),
                via_points: moved.as_ref().map_or(0, |m| m.via_points),
                move_blocked: moved.as_ref().is_some_and(|m| m.blocked),
                camera_position: [t.x, t.y, t.z],
                arm_clearance_m: Some(self.arm.body_clearance(&chosen.joints, &self.occluder))
                    .filter(|d| d.is_finite()),
                move_arm_clearance_m: moved
                    .as_ref()
                    .map(|m| m.arm_clearance_m)
                    .filter(|d| d.is_finite()),
                self_clearance_m: own.as_ref().map(|c| c.distance_m),
                self_nearest_links: own.and_then(|c| c.links),
                move_self_clearance_m: moved
                    .as_ref()
                    .map(|m| m.self_clearance_m)
                    .filter(|d| d.is_finite()),
                moves_refused: refused,
            };
            progress(
                &r,
                &StepState {
                    map: &map,
                    flown: &flown,
                    library: &library,
                },
            );
            out.push(r);
            previous = Some(chosen.joints);
        }
        Ok(out)
    }
}

/// The move between two views of the loop, routed as `plan --mcap` routes it.
struct RoutedMove {
    travel_rad: f64,
    travel_s: f64,
    travel_straight_s: f64,
    via_points: usize,
    blocked: bool,
    arm_clearance_m: f64,
    self_clearance_m: f64,
}

impl InspectWorld {
    /// How the loop routes its moves: the camera body's radius, the arm's clearances, `seed`.
    fn route_options(&self, seed: u64) -> RouteOptions {
        RouteOptions {
            clearance_m: self.rules.camera_radius_m,
            arm_clearance_m: self.rules.arm_clearance_m,
            self_clearance_m: self.rules.self_clearance_m,
            seed,
            ..RouteOptions::default()
        }
    }

    /// The move `from → to` through [`route::route`] with the camera body's radius and the
    /// arm's clearance as the clearances: its time is the sum of its legs' ([`TravelCost::seconds`]).
    fn routed_move(
        &self,
        from: &JointValues,
        to: &JointValues,
        travel: &TravelCost,
        seed: u64,
    ) -> RoutedMove {
        let r = route::route(
            Some(from),
            std::slice::from_ref(to),
            &self.arm,
            &self.occluder,
            self.arm.chain().limits(),
            travel,
            &self.route_options(seed),
        );
        let travel_s = r.seconds(Some(from), travel);
        RoutedMove {
            travel_rad: from.travel_to(to),
            travel_s,
            travel_straight_s: travel.seconds(from, to),
            via_points: r.vias,
            blocked: !r.blocked.is_empty(),
            arm_clearance_m: r.least_arm_clearance_m,
            self_clearance_m: r.least_self_clearance_m,
        }
    }
}

/// Camera poses closer than this are the same view (metres).
pub const SAME_VIEW_M: f64 = 0.02;
/// Camera orientations closer than this are the same view (degrees).
pub const SAME_VIEW_DEG: f64 = 3.0;

/// True if `a` and `b` are the same view (within [`SAME_VIEW_M`] and [`SAME_VIEW_DEG`]).
pub fn same_view(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    (a.translation.vector - b.translation.vector).norm() < SAME_VIEW_M
        && a.rotation.angle_to(&b.rotation).to_degrees() < SAME_VIEW_DEG
}

/// Views a run needed to reach `coverage` confident-and-correct coverage, if it did.
pub fn views_to_reach(steps: &[StepResult], coverage: f64) -> Option<usize> {
    steps
        .iter()
        .find(|s| s.confident_coverage >= coverage)
        .map(|s| s.view)
}

/// Train the K_d classifier the closed loop uses when no model is given, the way paper 1 (and
/// `surfmap experiment`, Experiment 1) trains it: one single-surface frame per class of the plane
/// scene `plane` at 500 mm and 0° incidence, every `stride`-th pixel, RBF SVM with cross-validated
/// C and γ.
pub fn train_reference_classifier(
    plane: &std::path::Path,
    classes: &[String],
    camera: &crate::frame::CameraIntrinsics,
    light: &LightSource,
    stride: usize,
    seed: u64,
) -> Result<crate::classify::SurfaceModel> {
    use crate::classify::{train, PixelClasses, TrainOptions, TrainingSet};
    use crate::features::{FeatureKind, FeatureParams};
    let kind = FeatureKind::Kd;
    let mut set = TrainingSet::new(kind.channels());
    for c in 0..classes.len() {
        let mut scene = Scene::load(plane)?;
        if scene.class_names() != classes {
            return Err(Error::invalid_file(
                plane,
                format!(
                    "classes {:?} differ from the structure's {classes:?}",
                    scene.class_names()
                ),
            ));
        }
        scene.set_single_class(c as u8)?;
        let pose = crate::sim::camera_at_view(scene.view(), 0.5, 0.0)?;
        let options = RenderOptions::default().with_seed(seed + c as u64);
        let frame = crate::sim::render(&scene, camera, &pose, light, &options).frame;
        let obs =
            crate::single_view::observe(&frame, Some(light), kind, &FeatureParams::default())?;
        set.add_frame(&obs.features, PixelClasses::All(c), classes.len(), stride);
    }
    let opts = TrainOptions {
        stride,
        frames: classes
            .iter()
            .map(|c| format!("sim:{}:{c}:500mm:0deg", plane.display()))
            .collect(),
        ..Default::default()
    };
    let mut model = train(&set, kind, classes, &opts)?;
    model.image_size = Some([camera.width, camera.height]);
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn same_view_within_two_centimetres_and_three_degrees() {
        let a = Isometry3::from_parts(
            Translation3::new(0.5, 0.1, 0.4),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let turn = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
        let moved = |dx: f64, deg: f64| {
            Isometry3::from_parts(
                Translation3::new(0.5 + dx, 0.1, 0.4),
                turn(deg) * a.rotation,
            )
        };
        assert!(same_view(&a, &a));
        assert!(same_view(&a, &moved(0.015, 2.0)));
        assert!(!same_view(&a, &moved(0.025, 0.0)));
        assert!(!same_view(&a, &moved(0.0, 4.0)));
    }
}
