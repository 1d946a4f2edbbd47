//! The whole next-best-view planning step as one call (what `surfmap plan` runs): propose
//! candidate views at the uncertain and unseen surfels (only where the arm can put the camera at
//! all, [`super::reach::Workspace`]), keep the feasible ones (IK, collision,
//! ray-cast visibility), add the ready feasible views of a [`CandidateLibrary`] (e.g. the
//! coverage sweep's pass views, which also steer the proposals towards surfels known to be
//! reachable and not yet confident), choose N greedily by expected information gain with
//! diminishing returns and a joint-travel cost (the moves routed clear of the structure when
//! [`PlanOptions::route`] says how, [`super::route::RoutedMoves`]), and report them as
//! [`PlannedView`]s whose camera pose is the forward kinematics of their joints.

use super::candidates::{
    feasible_candidates, propose_poses, Candidate, CandidateLibrary, CandidateOptions,
    CandidateStats, LibraryProposals,
};
use super::greedy::{select_greedy_with, GreedyOptions};
use super::model::ObservationModel;
use super::output::{PlannedView, PoseJson};
use super::reach::ArmReach;
use super::reach::Reachability;
use super::route::{RouteOptions, RoutedMoves};
use super::surfels::PlanningSurfels;
use super::view::Sensor;
use super::visibility::{Occluder, VisibilityRules};
use crate::error::{Error, Result};

/// Options of one planning call.
#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// Views to return.
    pub views: usize,
    /// Candidate sampling.
    pub candidates: CandidateOptions,
    /// Greedy selection (its `views` is overridden by `views`).
    pub greedy: GreedyOptions,
    /// How a non-empty library steers the proposals ([`CandidateLibrary::propose`]); `None`:
    /// plain entropy-weighted proposals ([`propose_poses`]).
    pub aimed: Option<LibraryProposals>,
    /// How the moves between the views are routed and refused as `plan --mcap` flies them
    /// ([`super::route`]); `None`: straight joint-space moves, none refused.
    pub route: Option<RouteOptions>,
}

/// How the arm gets to one planned view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewMove {
    /// Time of the move from the previous view (or the start; 0 for a first view without one)
    /// as it will be flown, seconds ([`super::greedy::Selection::travel_s`]).
    pub travel_s: f64,
    /// Views that scored higher but were passed over because no clear move reached them.
    pub refused: usize,
}

/// The planned views and how the candidates fared.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The views in visiting order.
    pub views: Vec<PlannedView>,
    /// The move to each view, in the same order.
    pub moves: Vec<ViewMove>,
    /// What happened to the proposed candidates.
    pub stats: CandidateStats,
}

/// Plan `options.views` next views over `surfels` (see the module doc) from fresh proposals only.
pub fn plan_views(
    surfels: &PlanningSurfels,
    occluder: &dyn Occluder,
    sensor: &Sensor,
    rules: &VisibilityRules,
    arm: &ArmReach,
    model: &ObservationModel,
    options: &PlanOptions,
) -> Result<Plan> {
    let library = CandidateLibrary::new(Vec::new(), surfels.len());
    plan_views_with(
        surfels, occluder, sensor, rules, arm, model, options, &library,
    )
}

/// Plan `options.views` next views over `surfels` (see the module doc) from fresh proposals and
/// the ready views of `library` (a library of the same surfels).
#[allow(clippy::too_many_arguments)]
pub fn plan_views_with(
    surfels: &PlanningSurfels,
    occluder: &dyn Occluder,
    sensor: &Sensor,
    rules: &VisibilityRules,
    arm: &ArmReach,
    model: &ObservationModel,
    options: &PlanOptions,
    library: &CandidateLibrary,
) -> Result<Plan> {
    if surfels.is_empty() {
        return Err(Error::InvalidInput(
            "there is no surfel to plan over".into(),
        ));
    }
    if model.classes().len() != surfels.classes() {
        return Err(Error::Model(format!(
            "the observation model has {} classes, the surfels {}",
            model.classes().len(),
            surfels.classes()
        )));
    }
    if library.reachable.len() != surfels.len() {
        return Err(Error::InvalidInput(format!(
            "the candidate library is of {} surfels, the plan of {}",
            library.reachable.len(),
            surfels.len()
        )));
    }
    // proposals only where the arm can put the camera (unless the options say where)
    let proposal = CandidateOptions {
        workspace: options.candidates.workspace.or(arm.workspace()),
        ..options.candidates
    };
    let poses = match &options.aimed {
        Some(steer) => library.propose(&surfels.surfels, rules, &proposal, steer),
        None => propose_poses(&surfels.surfels, rules, &proposal),
    };
    let (fresh, mut stats) =
        feasible_candidates(&poses, &surfels.surfels, sensor, occluder, rules, arm);
    stats.library = library.views.len();
    let cands: Vec<Candidate> = library.views.iter().cloned().chain(fresh).collect();
    let greedy = GreedyOptions {
        views: options.views,
        ..options.greedy.clone()
    };
    let picks = match &options.route {
        Some(route) => {
            let moves = RoutedMoves {
                arm,
                occluder,
                limits: arm.chain().limits(),
                travel: &greedy.travel,
                options: route,
            };
            select_greedy_with(&cands, &surfels.surfels, model, &greedy, &moves)
        }
        None => select_greedy_with(&cands, &surfels.surfels, model, &greedy, &greedy.travel),
    };
    let views = picks
        .iter()
        .map(|s| {
            let c = &cands[s.candidate];
            let camera_to_base = arm.forward(&c.reached.joints);
            PlannedView {
                joint_positions: arm
                    .positions(&c.reached.joints)
                    .iter()
                    .map(|(n, v)| (n.to_string(), v))
                    .collect(),
                camera_pose: PoseJson::from_isometry(&camera_to_base),
                expected_gain: s.expected_gain_bits,
                visible_surfels: s.visible_surfels,
            }
        })
        .collect();
    let moves = picks
        .iter()
        .map(|s| ViewMove {
            travel_s: s.travel_s,
            refused: s.moves_refused,
        })
        .collect();
    Ok(Plan {
        views,
        moves,
        stats,
    })
}
