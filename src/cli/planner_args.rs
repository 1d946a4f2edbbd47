//! The planner options that `surfmap plan` and `surfmap simulate inspect` share: one clap
//! definition (`#[command(flatten)]` in both), so the two commands spell, default and check
//! every shared flag the same way — working range, observation model, candidate sampling and
//! sources, joint-travel cost, the pass layout NBV may draw views from, the light.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::plan::arm_body::ArmBody;
use surfmap::plan::reach::ArmReach;
use surfmap::plan::self_collision::{ExemptReason, SelfCollision};
use surfmap::plan::sweep::SweepOptions;
use surfmap::plan::{LibraryProposals, VisibilityRules, WorkingRange};
use surfmap::robot::mesh::PackageSearch;
use surfmap::robot::srdf::read_disabled_pairs;
use surfmap::robot::{Chain, RobotModel};
use surfmap::LightSource;

/// Planner options shared by `surfmap plan` and `surfmap simulate inspect`.
#[derive(clap::Args, Debug, Clone)]
pub struct PlannerArgs {
    /// Calibrated light (light.json); default: the URDF's light_link under the camera frame.
    #[arg(long)]
    pub light: Option<PathBuf>,
    /// The measured observation model (what one view does to the map's belief; `simulate inspect
    /// --measure-model` writes one). The default is the repository's file, relative to the working
    /// directory: run from the repository's top folder or give the path.
    #[arg(long, default_value = "datasets/observation_model.json")]
    pub observation_model: PathBuf,
    /// Channels of the surfels at an edge of the structure: `pooled` (one channel per bin for
    /// every surfel) or `split` (the model's own edge and interior channels, if it counted edge
    /// samples apart; measured worse in the closed loop, README "Edges measured apart").
    #[arg(long, default_value = "pooled")]
    pub edge_channels: String,
    /// Candidate views proposed (per planning step).
    #[arg(long, default_value_t = 500)]
    pub candidates: usize,
    /// What candidates are drawn from besides entropy-weighted proposals, comma separated:
    /// `sweep` (every feasible view of coverage passes laid out over the structure at the
    /// --sweep-standoffs and --sweep-tilts), `aimed` (proposals aimed at not yet confident surfels
    /// some known feasible view sees), `none`. Default: `none` for `plan`, `sweep,aimed` for
    /// `simulate inspect`.
    #[arg(long, value_delimiter = ',')]
    pub nbv_candidates: Option<Vec<String>>,
    /// Share of the aimed proposals left to plain entropy-weighted proposals (0–1).
    #[arg(long, default_value_t = 0.2)]
    pub explore_fraction: f64,
    /// Grid of the prior structure's surfels planned over (and, in the simulator, scored), metres.
    #[arg(long, default_value_t = 0.02)]
    pub cell: f64,
    /// Probability of the most probable class at which a surfel counts as confident (aimed
    /// proposals aim below it; the simulator scores with it).
    #[arg(long, default_value_t = 0.9)]
    pub confident: f64,
    /// Fixed time of one view (settling after the move, capture), seconds: a candidate's gain is
    /// divided by its time, this plus the move from the previous view at the URDF's joint
    /// velocity limits, relative to a view without a move.
    #[arg(long, default_value_t = 1.0)]
    pub view_time: f64,
    /// Nearest working distance, metres.
    #[arg(long, default_value_t = 0.5)]
    pub min_distance: f64,
    /// Farthest working distance, metres.
    #[arg(long, default_value_t = 1.0)]
    pub max_distance: f64,
    /// Largest view incidence, degrees.
    #[arg(long, default_value_t = 45.0)]
    pub max_incidence: f64,
    /// Standoffs of the coverage passes, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.6,0.75,0.9")]
    pub sweep_standoffs: Vec<f64>,
    /// Tilts of the coverage passes from the face normal, degrees (each above 0 in 8 directions).
    #[arg(long, value_delimiter = ',', default_value = "0,20,40")]
    pub sweep_tilts: Vec<f64>,
    /// Overlap between neighbouring views of a coverage pass (0–0.9).
    #[arg(long, default_value_t = 0.2)]
    pub overlap: f64,
    /// Seed of candidate sampling (`simulate inspect`: also of the random policy and the sensor
    /// noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Least distance of the arm's links from the structure, metres: the URDF's `<collision>`
    /// shapes of the links the camera chain moves keep this far away at every view and along
    /// the moves between views (0: their distance is measured and reported, not enforced; the
    /// camera is always kept clear).
    #[arg(long, default_value_t = 0.02)]
    pub arm_clearance: f64,
    /// Least distance between the arm's own links, metres: pairs of the URDF's `<collision>`
    /// shapes that can meet (not one rigid body, not joined by one joint, not disabled by
    /// --srdf, not within 1 cm with every joint at 0) keep this far apart at every view and
    /// along the moves (1 cm by default: a margin for the moves between their checked samples,
    /// README "The arm's links checked against each other"). 0: measured and reported, not
    /// enforced.
    #[arg(long, default_value_t = 0.01)]
    pub self_clearance: f64,
    /// The robot's SRDF (MoveIt): its `<disable_collisions>` link pairs are not checked against
    /// each other.
    #[arg(long)]
    pub srdf: Option<PathBuf>,
    /// Folder holding ROS packages, for `package://` collision meshes in the URDF (repeatable;
    /// ROS_PACKAGE_PATH and AMENT_PREFIX_PATH are searched after it).
    #[arg(long)]
    pub package_path: Vec<PathBuf>,
}

impl PlannerArgs {
    /// True for `--edge-channels split`, false for `pooled`.
    pub fn split_edges(&self) -> anyhow::Result<bool> {
        match self.edge_channels.as_str() {
            "pooled" => Ok(false),
            "split" => Ok(true),
            other => bail!("--edge-channels '{other}' is not one of pooled, split"),
        }
    }

    /// The observation model of `--observation-model`, with its edge split used only for
    /// `--edge-channels split`.
    pub fn observation_model(&self) -> anyhow::Result<surfmap::plan::ObservationModel> {
        let split = self.split_edges()?;
        Ok(surfmap::plan::ObservationModel::read_with(
            &self.observation_model,
            split,
        )?)
    }
}

/// Where candidate views come from besides the entropy-weighted proposals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CandidateSources {
    /// The feasible views of the coverage passes.
    pub sweep: bool,
    /// Proposals aimed at reachable, not yet confident surfels.
    pub aimed: bool,
}

impl PlannerArgs {
    /// The working range, checked.
    pub fn working_range(&self) -> anyhow::Result<WorkingRange> {
        let range = WorkingRange {
            min_distance_m: self.min_distance,
            max_distance_m: self.max_distance,
            max_incidence_deg: self.max_incidence,
            ..Default::default()
        };
        range
            .validate()
            .map_err(|m| anyhow::anyhow!("working range: {m}"))?;
        Ok(range)
    }

    /// The visibility rules of the working range, and the other shared numbers checked.
    pub fn rules(&self) -> anyhow::Result<VisibilityRules> {
        if !(self.view_time.is_finite() && self.view_time > 0.0) {
            bail!(
                "--view-time {} must be a positive number of seconds",
                self.view_time
            );
        }
        if !(0.0..=1.0).contains(&self.explore_fraction) {
            bail!(
                "--explore-fraction {} must be within 0–1",
                self.explore_fraction
            );
        }
        if !(self.confident > 0.0 && self.confident < 1.0) {
            bail!("--confident {} must be between 0 and 1", self.confident);
        }
        if self.candidates == 0 {
            bail!("--candidates must be at least 1");
        }
        if !(self.arm_clearance.is_finite() && self.arm_clearance >= 0.0) {
            bail!(
                "--arm-clearance {} must be a non-negative number of metres",
                self.arm_clearance
            );
        }
        if !(self.self_clearance.is_finite() && self.self_clearance >= 0.0) {
            bail!(
                "--self-clearance {} must be a non-negative number of metres",
                self.self_clearance
            );
        }
        Ok(VisibilityRules {
            range: self.working_range()?,
            arm_clearance_m: self.arm_clearance,
            self_clearance_m: self.self_clearance,
            ..Default::default()
        })
    }

    /// The arm of `chain` with the collision shapes of `robot` (read from `robot_path`) that
    /// the chain moves, checked against the structure and against each other (with `--srdf`'s
    /// exemptions); links left out are named on stderr, and so are link pairs exempt because
    /// they are already within 1 cm (or `--self-clearance`, if more) with every joint at 0.
    pub fn arm(
        &self,
        robot: &RobotModel,
        robot_path: &std::path::Path,
        chain: Chain,
    ) -> anyhow::Result<ArmReach> {
        let arm = ArmReach::new(chain);
        let body = ArmBody::of(
            robot,
            arm.chain(),
            &PackageSearch::from_env(&self.package_path),
        )?;
        warn_unchecked(&body, robot_path);
        if body.is_empty() {
            eprintln!(
                "note: {} gives no usable collision shape for the links the camera chain moves: \
                 only the camera is kept clear of the structure",
                robot_path.display()
            );
        }
        let disabled = match &self.srdf {
            Some(path) => read_disabled_pairs(path, robot)?,
            None => Vec::new(),
        };
        let own = SelfCollision::new(&body, arm.chain(), &disabled, self.self_clearance);
        for e in own.exempt() {
            if let ExemptReason::AtReference(_) = e.reason {
                eprintln!(
                    "note: {}: {}links '{}' and '{}' not checked against each other: {}",
                    robot_path.display(),
                    if e.shape_pairs < e.of_shape_pairs {
                        format!(
                            "{} of the {} shape pairs of ",
                            e.shape_pairs, e.of_shape_pairs
                        )
                    } else {
                        String::new()
                    },
                    e.link1,
                    e.link2,
                    e.reason
                );
            }
        }
        Ok(arm.with_body(body).with_self_collision(own))
    }

    /// The coverage-pass layout, checked against the working range `range`.
    pub fn pass_layout(&self, range: &WorkingRange) -> anyhow::Result<SweepOptions> {
        for &d in &self.sweep_standoffs {
            if !(d >= range.min_distance_m && d <= range.max_distance_m) {
                bail!(
                    "--sweep-standoffs: {d} m is outside the working range {}–{} m",
                    range.min_distance_m,
                    range.max_distance_m
                );
            }
        }
        for &t in &self.sweep_tilts {
            if !(0.0..=range.max_incidence_deg).contains(&t) {
                bail!(
                    "--sweep-tilts: {t}° is outside 0–{}°",
                    range.max_incidence_deg
                );
            }
        }
        if !(0.0..=0.9).contains(&self.overlap) {
            bail!("--overlap {} must be within 0–0.9", self.overlap);
        }
        Ok(SweepOptions {
            standoffs_m: self.sweep_standoffs.clone(),
            tilts_deg: self.sweep_tilts.clone(),
            overlap: self.overlap,
            ..Default::default()
        })
    }

    /// The pass layout of `--sweep-tilts` and `--overlap` at other `standoffs_m` (checked against
    /// `range`), `None` when there are none.
    pub fn pass_layout_at(
        &self,
        standoffs_m: &[f64],
        range: &WorkingRange,
    ) -> anyhow::Result<Option<SweepOptions>> {
        if standoffs_m.is_empty() {
            return Ok(None);
        }
        let mut layout = self.pass_layout(range)?;
        for &d in standoffs_m {
            if !(d >= range.min_distance_m && d <= range.max_distance_m) {
                bail!(
                    "standoff {d} m is outside the working range {}–{} m",
                    range.min_distance_m,
                    range.max_distance_m
                );
            }
        }
        layout.standoffs_m = standoffs_m.to_vec();
        Ok(Some(layout))
    }

    /// The candidate sources of --nbv-candidates, `default` when it is not given.
    pub fn candidate_sources(&self, default: CandidateSources) -> anyhow::Result<CandidateSources> {
        let Some(list) = &self.nbv_candidates else {
            return Ok(default);
        };
        let mut s = CandidateSources::default();
        for c in list {
            match c.trim() {
                "sweep" => s.sweep = true,
                "aimed" => s.aimed = true,
                "none" => {}
                other => bail!("--nbv-candidates '{other}' is not one of sweep, aimed, none"),
            }
        }
        Ok(s)
    }

    /// How aimed proposals are steered.
    pub fn steer(&self) -> LibraryProposals {
        LibraryProposals {
            explore_fraction: self.explore_fraction,
            confident: self.confident,
        }
    }
}

/// Name on stderr the links of `body` (read from `robot_path`) whose collision shapes are not
/// checked, and why.
pub fn warn_unchecked(body: &ArmBody, robot_path: &std::path::Path) {
    for u in body.unchecked() {
        eprintln!(
            "warning: {}: link '{}' is not checked for collisions: {}",
            robot_path.display(),
            u.link,
            u.reason
        );
    }
}

/// The light in the optical frame from the URDF's `light_link`, if the mount has one.
pub fn light_from_urdf(robot: &RobotModel, camera_frame: &str) -> anyhow::Result<LightSource> {
    let chain = robot
        .chain_between(camera_frame, "light_link")
        .with_context(|| {
            format!("the URDF has no light_link under {camera_frame}; give --light light.json")
        })?;
    let t = chain.forward_vec(&[]).translation.vector;
    Ok(LightSource::at(t.x, t.y, t.z))
}
