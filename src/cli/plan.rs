//! `surfmap plan`: the next views of an inspection, chosen by expected information gain over a
//! fused map (and the unseen parts of a prior structure, with `--structure`), reachable by the
//! arm, written to `views.json` in visiting order.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::SurfelMap;
use surfmap::plan::from_map::{surfels_of_map, update_from_map};
use surfmap::plan::planner::{plan_views, PlanOptions};
use surfmap::plan::prior::{occluder_of, prior_from_scene};
use surfmap::plan::reach::ArmReach;
use surfmap::plan::visibility::MeshOccluder;
use surfmap::plan::{
    output, CandidateOptions, GreedyOptions, ObservationModel, Sensor, VisibilityRules,
    WorkingRange,
};
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

/// Arguments of `surfmap plan`.
#[derive(clap::Args)]
pub struct Args {
    /// The fused surface map.
    #[arg(long)]
    pub map: PathBuf,
    /// The arm's URDF.
    #[arg(long)]
    pub robot: PathBuf,
    /// The camera's optical-frame link in the URDF.
    #[arg(long)]
    pub camera_frame: String,
    /// Number of views to plan.
    #[arg(long)]
    pub views: usize,
    /// Output views.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Prior geometry of the structure (a scene under maps/): occlusion, collision, and its
    /// unobserved surfaces as targets.
    #[arg(long)]
    pub structure: Option<PathBuf>,
    /// Calibrated light (light.json); default: the URDF's light_link under the camera frame.
    #[arg(long)]
    pub light: Option<PathBuf>,
    /// Camera intrinsics (camera.json); default 640×480, f = 525 px (the simulator's).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// The measured observation model.
    #[arg(long, default_value = "datasets/observation_model.json")]
    pub observation_model: PathBuf,
    /// Candidate views proposed.
    #[arg(long, default_value_t = 500)]
    pub candidates: usize,
    /// Grid of the prior structure's surfels, metres (with --structure).
    #[arg(long, default_value_t = 0.02)]
    pub cell: f64,
    /// Joint travel (radians) that halves a view's score.
    #[arg(long, default_value_t = 1.0)]
    pub travel_scale: f64,
    /// Nearest working distance, metres.
    #[arg(long, default_value_t = 0.5)]
    pub min_distance: f64,
    /// Farthest working distance, metres.
    #[arg(long, default_value_t = 1.0)]
    pub max_distance: f64,
    /// Largest view incidence, degrees.
    #[arg(long, default_value_t = 45.0)]
    pub max_incidence: f64,
    /// Seed of candidate sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.views == 0 {
        bail!("--views must be at least 1");
    }
    if args.travel_scale.is_nan() || args.travel_scale <= 0.0 {
        bail!("--travel-scale {} must be positive", args.travel_scale);
    }
    let range = WorkingRange {
        min_distance_m: args.min_distance,
        max_distance_m: args.max_distance,
        max_incidence_deg: args.max_incidence,
        ..Default::default()
    };
    range
        .validate()
        .map_err(|m| anyhow::anyhow!("working range: {m}"))?;
    let map = SurfelMap::read(&args.map)?;
    let robot = RobotModel::from_file(&args.robot)?;
    let arm = ArmReach::new(robot.chain(&args.camera_frame)?);
    let light = match &args.light {
        Some(p) => LightSource::read(p)?,
        None => super::simulate_inspect::light_from_urdf(&robot, &args.camera_frame)?,
    };
    let camera = match &args.camera {
        Some(p) => CameraIntrinsics::read(p)?,
        None => CameraIntrinsics::centred(640, 480, 525.0),
    };
    let model = ObservationModel::read(&args.observation_model)?;
    if model.classes() != map.classes() {
        bail!(
            "{}: classes {:?} differ from the map's {:?}",
            args.observation_model.display(),
            model.classes(),
            map.classes()
        );
    }
    let (surfels, occluder): (_, Box<dyn surfmap::plan::Occluder>) = match &args.structure {
        Some(path) => {
            let scene = Scene::load(path)?;
            if scene.class_names() != map.classes() {
                bail!(
                    "{}: classes {:?} differ from the map's {:?}",
                    path.display(),
                    scene.class_names(),
                    map.classes()
                );
            }
            let mut prior = prior_from_scene(&scene, args.cell)?.surfels;
            let seen = update_from_map(&mut prior, &map);
            eprintln!(
                "{}: {} surfels, {seen} observed in the map",
                path.display(),
                prior.len()
            );
            (prior, Box::new(occluder_of(&scene)))
        }
        None => {
            if map.is_empty() {
                bail!(
                    "{}: the map has no surfel; give --structure for a structure not yet observed",
                    args.map.display()
                );
            }
            let s = surfels_of_map(&map);
            let occ = MeshOccluder::from_surfels(&s.surfels, map.config().cell_size_m)?;
            (s, Box::new(occ))
        }
    };
    let sensor = Sensor {
        camera,
        light,
        border_px: 4.0,
    };
    let rules = VisibilityRules {
        range,
        ..Default::default()
    };
    let options = PlanOptions {
        views: args.views,
        candidates: CandidateOptions {
            proposals: args.candidates,
            seed: args.seed,
            ..Default::default()
        },
        greedy: GreedyOptions {
            travel_scale_rad: args.travel_scale,
            ..Default::default()
        },
    };
    let plan = plan_views(
        &surfels,
        occluder.as_ref(),
        &sensor,
        &rules,
        &arm,
        &model,
        &options,
    )?;
    let s = plan.stats;
    eprintln!(
        "candidates: {} proposed, {} kept ({} collide, {} unreachable, {} see nothing)",
        s.proposed, s.kept, s.collision, s.unreachable, s.sees_nothing
    );
    for (i, v) in plan.views.iter().enumerate() {
        println!(
            "view {:2}: expected gain {:8.1} bits, {:5} surfels, camera at ({:.3}, {:.3}, {:.3}) m",
            i + 1,
            v.expected_gain,
            v.visible_surfels,
            v.camera_pose.position[0],
            v.camera_pose.position[1],
            v.camera_pose.position[2]
        );
    }
    if plan.views.len() < args.views {
        eprintln!(
            "only {} of {} views gain anything (the rest of the map is certain or out of reach)",
            plan.views.len(),
            args.views
        );
    }
    output::write_views(&args.out, &plan.views)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!("wrote {} views to {}", plan.views.len(), args.out.display());
    Ok(())
}
