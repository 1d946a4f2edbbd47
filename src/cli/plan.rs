//! `surfmap plan`: the next views of an inspection, chosen by expected information gain over a
//! fused map (and the unseen parts of a prior structure, with `--structure`), reachable by the
//! arm, written to `views.json` in visiting order.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::SurfelMap;
use surfmap::plan::coverage::{feasible_pass_views, CoverageOptions};
use surfmap::plan::from_map::{surfels_of_map, update_from_map};
use surfmap::plan::planner::{plan_views_with, PlanOptions};
use surfmap::plan::prior::{occluder_of, prior_from_scene};
use surfmap::plan::reach::ArmReach;
use surfmap::plan::visibility::MeshOccluder;
use surfmap::plan::{
    output, CandidateLibrary, CandidateOptions, GreedyOptions, Sensor, TravelCost,
};
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

use super::planner_args::{light_from_urdf, CandidateSources, PlannerArgs};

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
    /// Camera intrinsics (camera.json); default 640×480, f = 525 px (the simulator's).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// The planner options shared with `simulate inspect`.
    #[command(flatten)]
    pub planner: PlannerArgs,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.views == 0 {
        bail!("--views must be at least 1");
    }
    let p = &args.planner;
    super::outputs::check(
        &[("--out", Some(&args.out))],
        &[
            ("--map", Some(&args.map)),
            ("--robot", Some(&args.robot)),
            ("--structure", args.structure.as_deref()),
            ("--camera", args.camera.as_deref()),
            ("--light", p.light.as_deref()),
            ("--observation-model", Some(&p.observation_model)),
        ],
    )?;
    let rules = p.rules()?;
    let sources = p.candidate_sources(CandidateSources::default())?;
    let layout = p.pass_layout(&rules.range)?;
    let map = SurfelMap::read(&args.map)?;
    let robot = RobotModel::from_file(&args.robot)?;
    let arm = ArmReach::new(robot.chain(&args.camera_frame)?);
    let light = match &p.light {
        Some(path) => LightSource::read(path)?,
        None => light_from_urdf(&robot, &args.camera_frame)?,
    };
    let camera = match &args.camera {
        Some(path) => CameraIntrinsics::read(path)?,
        None => CameraIntrinsics::centred(640, 480, 525.0),
    };
    let model = p.observation_model()?;
    if model.classes() != map.classes() {
        bail!(
            "{}: classes {:?} differ from the map's {:?}",
            p.observation_model.display(),
            model.classes(),
            map.classes()
        );
    }
    // Surfels beyond the working range's incidence count in a view's gain as far as the model
    // measured them and the map fuses them.
    let rules = rules.crediting(
        model.max_incidence_deg(),
        map.config().rule.max_incidence_deg as f64,
    );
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
            let mut prior = prior_from_scene(&scene, p.cell)?.surfels;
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
            eprintln!(
                "{}: {} map surfels, {} at an edge of their surface",
                args.map.display(),
                s.len(),
                s.surfels.iter().filter(|x| x.edge).count()
            );
            let occ = MeshOccluder::from_surfels(&s.surfels, map.config().cell_size_m)?;
            (s, Box::new(occ))
        }
    };
    let sensor = Sensor {
        camera,
        light,
        border_px: 4.0,
    };
    let library = if sources.sweep {
        let pass_views = feasible_pass_views(
            &surfels.surfels,
            None,
            &sensor,
            occluder.as_ref(),
            &rules,
            &arm,
            &layout,
            &CoverageOptions::default().rolls_deg,
        );
        eprintln!(
            "coverage passes: {} faces, {} passes, {} of {} laid-out views feasible",
            pass_views.faces,
            pass_views.passes,
            pass_views.views.len(),
            pass_views.proposed
        );
        CandidateLibrary::new(pass_views.candidates(), surfels.len())
    } else {
        CandidateLibrary::new(Vec::new(), surfels.len())
    };
    let options = PlanOptions {
        views: args.views,
        candidates: CandidateOptions {
            proposals: p.candidates,
            seed: p.seed,
            ..Default::default()
        },
        greedy: GreedyOptions {
            travel: TravelCost::of(&arm, p.view_time),
            ..Default::default()
        },
        aimed: sources.aimed.then(|| p.steer()),
    };
    let plan = plan_views_with(
        &surfels,
        occluder.as_ref(),
        &sensor,
        &rules,
        &arm,
        &model,
        &options,
        &library,
    )?;
    let s = plan.stats;
    eprintln!(
        "candidates: {} proposed, {} kept ({} collide, {} unreachable, {} see nothing), {} from the coverage passes",
        s.proposed, s.kept, s.collision, s.unreachable, s.sees_nothing, s.library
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
