//! `surfmap plan`: the next views of an inspection, chosen by expected information gain over a
//! fused map (and the unseen parts of a prior structure, with `--structure`), reachable by the
//! arm, written to `views.json` in visiting order (and, with `--mcap`, as a joint trajectory and
//! camera poses in a ROS 2 log).

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::SurfelMap;
use surfmap::plan::coverage::{feasible_pass_views, CoverageOptions};
use surfmap::plan::from_map::{surfels_of_map, update_from_map};
use surfmap::plan::planner::{plan_views_with, PlanOptions};
use surfmap::plan::prior::{occluder_of, prior_from_scene};
use surfmap::plan::reach::{ArmReach, JointValues, Reachability};
use surfmap::plan::route::{self, RouteOptions};
use surfmap::plan::trajectory::{self, TrajectoryTiming};
use surfmap::plan::visibility::MeshOccluder;
use surfmap::plan::{
    output, CandidateLibrary, CandidateOptions, GreedyOptions, Sensor, TravelCost,
};
use surfmap::robot::{JointPositions, RobotModel};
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
    /// Also write the views as a ROS 2 log (MCAP) for the arm's controller and for viewers: a
    /// trajectory_msgs/JointTrajectory on /surfmap/planned_trajectory (each view two waypoints
    /// at rest, --view-time apart; moves timed so that joint_trajectory_controller's cubic
    /// spline peaks at --speed-scale × the URDF's velocity limits) and the camera poses as a
    /// geometry_msgs/PoseArray on /surfmap/planned_views, in the URDF root frame.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Fraction of the URDF's joint velocity limits the trajectory's moves may reach, (0, 1].
    #[arg(long, default_value_t = 0.5, requires = "mcap")]
    pub speed_scale: f64,
    /// The arm's joints before the first view, NAME=VALUE,... (radians or metres): the first
    /// move is then timed like the others.
    #[arg(long, allow_hyphen_values = true, requires = "mcap")]
    pub start_joints: Option<String>,
    /// Write the --mcap trajectory even when no move keeping the camera and the arm's links
    /// clear of the structure (and the links --self-clearance from each other) was found for
    /// some view (with a warning naming it).
    #[arg(long, requires = "mcap")]
    pub allow_blocked_moves: bool,
    /// Without --start-joints: seconds the controller is given to reach the first view from
    /// wherever the arm is (make sure that move is clear).
    #[arg(
        long,
        default_value_t = 5.0,
        requires = "mcap",
        allow_negative_numbers = true
    )]
    pub lead_in_s: f64,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.views == 0 {
        bail!("--views must be at least 1");
    }
    let p = &args.planner;
    if !(args.speed_scale > 0.0 && args.speed_scale <= 1.0) {
        bail!("--speed-scale {} must be in (0, 1]", args.speed_scale);
    }
    if !(args.lead_in_s > 0.0 && args.lead_in_s.is_finite()) {
        bail!(
            "--lead-in-s {} must be a positive number of seconds",
            args.lead_in_s
        );
    }
    super::outputs::check(
        &[("--out", Some(&args.out)), ("--mcap", args.mcap.as_deref())],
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
    if let Some(why) = map.frame_conflict(&robot.root) {
        bail!(
            "{}: the views are planned in {}'s root frame '{}', but {why}",
            args.map.display(),
            args.robot.display(),
            robot.root
        );
    }
    let arm = p.arm(&robot, &args.robot, robot.chain(&args.camera_frame)?)?;
    let start = match &args.start_joints {
        Some(text) => {
            let q = JointPositions::parse(text).context("--start-joints")?;
            Some(JointValues(
                arm.chain()
                    .variable_vector(&q)
                    .with_context(|| format!("{} --start-joints", args.robot.display()))?
                    .to_vec(),
            ))
        }
        None => None,
    };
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
    let route_options = RouteOptions {
        clearance_m: rules.camera_radius_m,
        arm_clearance_m: rules.arm_clearance_m,
        self_clearance_m: rules.self_clearance_m,
        seed: p.seed,
        ..RouteOptions::default()
    };
    if let Some(q) = &start {
        check_start(q, &arm, occluder.as_ref(), &route_options)?;
    }
    let options = PlanOptions {
        views: args.views,
        candidates: CandidateOptions {
            proposals: p.candidates,
            seed: p.seed,
            ..Default::default()
        },
        greedy: GreedyOptions {
            travel: TravelCost::of(&arm, p.view_time),
            start: start.clone(),
            ..Default::default()
        },
        aimed: sources.aimed.then(|| p.steer()),
        // the views are chosen with their moves routed as `--mcap` flies them: a view no clear
        // move reaches from the previous one is passed over
        route: Some(route_options.clone()),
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
    let view_joints = trajectory::view_joints(&plan.views, &arm.joint_names())?;
    for (i, ((v, q), m)) in plan
        .views
        .iter()
        .zip(&view_joints)
        .zip(&plan.moves)
        .enumerate()
    {
        let links = arm.body_clearance(q, occluder.as_ref());
        let own = arm.self_collision().map(|s| s.clearance(arm.chain(), &q.0));
        println!(
            "view {:2}: expected gain {:8.1} bits, {:5} surfels, camera at ({:.3}, {:.3}, {:.3}) m{}{}{}",
            i + 1,
            v.expected_gain,
            v.visible_surfels,
            v.camera_pose.position[0],
            v.camera_pose.position[1],
            v.camera_pose.position[2],
            if i > 0 || start.is_some() {
                format!(", move {:.2} s at the speed limits", m.travel_s)
            } else {
                String::new()
            },
            if links.is_finite() {
                format!(", arm links {links:.4} m clear")
            } else {
                String::new()
            },
            match own.as_ref().and_then(|c| c.links.as_ref().map(|l| (c.distance_m, l))) {
                Some((d, (a, b))) => format!(", {d:.4} m from each other ({a}–{b})"),
                None => String::new(),
            }
        );
        if let Some((d, (a, b))) = own.and_then(|c| c.links.map(|l| (c.distance_m, l))) {
            if d < SELF_WARNING_M && rules.self_clearance_m < SELF_WARNING_M {
                eprintln!(
                    "warning: view {}: links '{a}' and '{b}' are {d:.4} m apart (not enforced: --self-clearance {} m; --self-clearance {SELF_WARNING_M} keeps every view and move that far apart)",
                    i + 1,
                    rules.self_clearance_m
                );
            }
        }
    }
    let refused: usize = plan.moves.iter().map(|m| m.refused).sum();
    if refused > 0 {
        eprintln!(
            "note: {refused} better-scoring views passed over: no move reaches them with the camera {:.3} m and the links {:.3} m clear of the structure and {:.3} m apart",
            route_options.clearance_m,
            route_options.arm_clearance_m,
            route_options.self_clearance_m
        );
    }
    if plan.views.len() < args.views {
        eprintln!(
            "only {} of {} views gain anything (the rest of the map is certain or out of reach)",
            plan.views.len(),
            args.views
        );
    }
    // the trajectory is made (and may fail) before anything is written
    let ros = match &args.mcap {
        Some(path) => Some((
            path,
            ros_outputs(
                &args,
                path,
                &plan.views,
                &arm,
                occluder.as_ref(),
                &route_options,
                start,
            )?,
        )),
        None => None,
    };
    output::write_views(&args.out, &plan.views)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!("wrote {} views to {}", plan.views.len(), args.out.display());
    if let Some((path, (trajectory, poses, route, from_start))) = ros {
        let seconds = trajectory::write_log(path, &trajectory, &poses)?;
        println!(
            "wrote {}: {} waypoints ({} via point{}) on {} ({:.1} s at {:.0} % of the joint speed limits), {} camera poses on {}; the camera keeps {:.3} m from the structure along the moves, {}{}",
            path.display(),
            trajectory.points.len(),
            route.vias,
            if route.vias == 1 { "" } else { "s" },
            trajectory::TRAJECTORY_TOPIC,
            seconds,
            100.0 * args.speed_scale,
            poses.poses.len(),
            trajectory::VIEWS_TOPIC,
            route.least_clearance_m,
            if arm.body().is_some() {
                format!(
                    "the arm's links {:.3} m{}",
                    route.least_arm_clearance_m,
                    if route.least_self_clearance_m.is_finite() {
                        format!(" and {:.3} m from each other", route.least_self_clearance_m)
                    } else {
                        String::new()
                    }
                )
            } else {
                "the arm's links are not checked (no collision shapes)".to_string()
            },
            if !from_start { " (the move to the first view is not checked: give --start-joints)" } else { "" }
        );
        if route.least_self_clearance_m < SELF_WARNING_M && rules.self_clearance_m < SELF_WARNING_M
        {
            eprintln!(
                "warning: {}: the moves bring the arm's links within {:.4} m of each other (not enforced: --self-clearance {} m)",
                path.display(),
                route.least_self_clearance_m,
                rules.self_clearance_m
            );
        }
    }
    Ok(())
}

/// A view whose links come nearer each other than this while `--self-clearance` asks less is
/// warned about (metres).
const SELF_WARNING_M: f64 = 0.01;

/// The joint trajectory through the views (with via points where a move would take the camera
/// into the structure), the views' camera poses, the route, and whether the start was known.
fn ros_outputs(
    args: &Args,
    path: &std::path::Path,
    plan: &[output::PlannedView],
    arm: &ArmReach,
    occluder: &dyn surfmap::plan::Occluder,
    options: &RouteOptions,
    start: Option<JointValues>,
) -> anyhow::Result<(
    surfmap::log::joint_trajectory::JointTrajectoryMsg,
    surfmap::log::pose_array::PoseArrayMsg,
    route::Route,
    bool,
)> {
    let p = &args.planner;
    let timing = TrajectoryTiming {
        speed_limits: arm.speed_limits(),
        speed_scale: args.speed_scale,
        view_time_s: p.view_time,
        start,
        lead_in_s: args.lead_in_s,
    };
    let names = arm.joint_names();
    let joints = trajectory::view_joints(plan, &names)?;
    let route = route::route(
        timing.start.as_ref(),
        &joints,
        arm,
        occluder,
        arm.chain().limits(),
        &TravelCost::of(arm, p.view_time),
        options,
    );
    if !route.blocked.is_empty() && !args.allow_blocked_moves {
        let which: Vec<String> = route
            .blocked
            .iter()
            .map(|k| format!("view {}", k + 1))
            .collect();
        bail!(
            "{}: no move found that keeps the camera {:.3} m and the arm's links {:.3} m clear of the structure and the links {:.3} m from each other on the way to {} (straight in joint space or through one via point); nothing written (--allow-blocked-moves writes the trajectory anyway)",
            path.display(),
            options.clearance_m,
            options.arm_clearance_m,
            options.self_clearance_m,
            which.join(", ")
        );
    }
    for k in &route.blocked {
        eprintln!(
            "warning: the move to view {} takes the camera within {:.3} m or the arm's links within {:.3} m of the structure or {:.3} m of each other: check that path before running the trajectory",
            k + 1,
            options.clearance_m,
            options.arm_clearance_m,
            options.self_clearance_m
        );
    }
    let trajectory = trajectory::joint_trajectory(&route.waypoints, &names, &timing)?;
    let poses = trajectory::view_poses(plan, arm.chain().base())?;
    Ok((trajectory, poses, route, timing.start.is_some()))
}

/// `--start-joints` must be clear of the structure and of the arm itself as the moves are kept:
/// every move from it would be refused otherwise.
fn check_start(
    q: &JointValues,
    arm: &ArmReach,
    occluder: &dyn surfmap::plan::Occluder,
    options: &RouteOptions,
) -> anyhow::Result<()> {
    let at = route::clearance_at(q, arm, occluder);
    if !at.is_clear(options) {
        bail!(
            "--start-joints: there the camera is {:.3} m and the arm's links {:.3} m from the structure and {} from each other (at least {:.3} m, {:.3} m and {:.3} m are kept): start from a clear configuration",
            at.camera_m,
            at.arm_m,
            match arm.self_collision().map(|s| s.clearance(arm.chain(), &q.0)) {
                Some(c) => match c.links {
                    Some((a, b)) => format!("{:.3} m ({a}–{b})", c.distance_m),
                    None => format!("{:.3} m", c.distance_m),
                },
                None => "not checked".to_string(),
            },
            options.clearance_m,
            options.arm_clearance_m,
            options.self_clearance_m
        );
    }
    Ok(())
}
