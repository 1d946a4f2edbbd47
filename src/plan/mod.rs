//! Next-best-view and inspection-sweep planning over the surface map (issue 6; paper 1's future
//! work: choose the observations that make the surface-type belief confident with as few views as
//! possible).
//!
//! The pipeline: [`candidates`] proposes camera poses that look at uncertain surfels from the
//! classifier's working range ([`model::WorkingRange`]) and keeps those the arm reaches
//! ([`reach`]) without the camera or the arm's links ([`arm_body`]) hitting the structure and
//! that see something
//! ([`visibility`]: ray casts for occlusion and shadow), next to ready feasible views of a
//! [`CandidateLibrary`] (the coverage passes' views) that also aims proposals at reachable, not
//! yet confident surfels; [`greedy`] picks N of them by expected
//! information gain ([`belief`]) through an observation model measured from data ([`model`]),
//! with diminishing returns and a cost for the arm's travel time ([`travel`]); [`coverage`] plans a fixed inspection sweep
//! of a structure from scratch (boustrophedon passes laid out by [`sweep`], chosen by set cover);
//! [`tail`] diagnoses, after a closed-loop run, which surfels are not yet confident and correct
//! and why. Views are aimed within the working range; the surfels a view sees beyond its
//! incidence, which the map still fuses, are credited to its gain as the model measured them
//! ([`visibility::VisibilityRules::credit_max_incidence_deg`]); surfels at an edge of the
//! structure ([`edges`]), where the map often makes no surfel, have their own measured channels
//! when the model splits them. Positions in metres in the robot base (URDF root) frame; camera
//! poses are the ROS optical frame (x right, y down, z forward) in that frame.

pub mod arm_body;
pub mod belief;
pub mod candidates;
pub mod coverage;
pub mod edges;
pub mod from_map;
pub mod greedy;
pub mod inspect;
pub mod measure;
pub mod model;
pub mod output;
pub mod planner;
pub mod plot;
pub mod prior;
pub mod reach;
pub mod route;
pub mod self_collision;
pub mod surfels;
pub mod sweep;
pub mod tail;
pub mod trajectory;
pub mod travel;
pub mod view;
pub mod visibility;

pub use belief::{Confusion, PlannedOutcomes};
pub use candidates::{
    Candidate, CandidateLibrary, CandidateOptions, CandidateStats, LibraryProposals,
};
pub use greedy::{GreedyOptions, Selection};
pub use model::{ObservationModel, WorkingRange};
pub use reach::{JointValues, Reachability, Reached};
pub use surfels::{PlanSurfel, PlanningSurfels};
pub use travel::TravelCost;
pub use view::Sensor;
pub use visibility::{MeshOccluder, Occluder, VisibilityRules};
