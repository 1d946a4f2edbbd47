//! `surfmap simulate inspect`: the closed inspection loop in the simulator for the policies nbv,
//! sweep and random — plan, render, classify, fuse, score, repeat — with the per-view table
//! (JSON + CSV) and a PNG plot of accuracy, confident coverage and mean entropy. With
//! `--measure-model OUT` it instead measures the planner's observation model (the classifier's
//! confusion against distance and incidence) from simulator frames.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use surfmap::classify::{Classifier, SurfaceModel};
use surfmap::plan::belief::GainKind;
use surfmap::plan::coverage::{CoverageOptions, CoverageSweep, SweepView};
use surfmap::plan::inspect::{self, InspectOptions, InspectWorld, Policy, StepResult};
use surfmap::plan::measure::{
    unobserved_by_bin, FusedBeliefCounter, UnobservedBin, FUSED_CONFIDENCE_EDGES,
};
use surfmap::plan::plot::{self, Chart, Panel, Series};
use surfmap::plan::tail;
use surfmap::plan::{ObservationModel, Sensor};
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

use super::planner_args::{light_from_urdf, CandidateSources, PlannerArgs};

/// Arguments of `surfmap simulate inspect` (boxed: the options are many, the command enum small).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inner: Box<InspectArgs>,
}

/// The options of `surfmap simulate inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// Policies to run, comma separated: nbv, sweep, random.
    #[arg(long, value_delimiter = ',', default_value = "nbv,sweep,random")]
    pub policy: Vec<String>,
    /// Views per policy.
    #[arg(long, default_value_t = 30)]
    pub views: usize,
    /// The structure (a scene under maps/).
    #[arg(long, default_value = "maps/bridge_channel.json")]
    pub structure: PathBuf,
    /// The arm.
    #[arg(long, default_value = "robots/ur5e_camera.urdf")]
    pub robot: PathBuf,
    /// The camera's optical-frame link in the URDF.
    #[arg(long, default_value = "camera_color_optical_frame")]
    pub camera_frame: String,
    /// Classifier model (model.json of `surfmap train`, K_d); default: train one on the
    /// simulator's plane at 500 mm, 0° (paper 1's protocol; its sensor noise drawn with --seed, so
    /// each seed trains its own model) and save it in --out.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The scene the default classifier is trained on.
    #[arg(long, default_value = "maps/plane.json")]
    pub training_scene: PathBuf,
    /// Measure the observation model into this file instead of running the policies.
    #[arg(long)]
    pub measure_model: Option<PathBuf>,
    /// Frames rendered to measure the observation model (the repository's
    /// datasets/observation_model.json was measured with 200).
    #[arg(long, default_value_t = 40)]
    pub measure_frames: usize,
    /// Output folder for inspect.json, inspect.csv, inspect.png (and model.json when trained).
    #[arg(long, default_value = "inspect_out")]
    pub out: PathBuf,
    /// Coverage target reported (views needed to reach it).
    #[arg(long, default_value_t = 0.95)]
    pub target: f64,
    /// Candidate poses proposed to find the inspectable surfels.
    #[arg(long, default_value_t = 1500)]
    pub pool: usize,
    /// Coverage layers of the sweep (every coverable surfel seen once per layer).
    #[arg(long, default_value_t = 3)]
    pub sweep_layers: usize,
    /// Standoffs (metres) of further coverage passes whose feasible views NBV may choose besides
    /// the sweep's (`--sweep-standoffs`), or `none`. The sweep does not fly them.
    #[arg(long, value_delimiter = ',', default_value = "0.5,1.0")]
    pub nbv_standoffs: Vec<String>,
    /// What NBV's gain measures: `entropy` (expected class-entropy reduction, bits) or
    /// `confident` (expected number of surfels that become confident and correct at --confident).
    #[arg(long, default_value = "entropy")]
    pub gain: String,
    /// NBV's belief of a surfel the map fused from one frame only: `map` (the map's posterior)
    /// or `calibrated` (the share of the observation model's samples with the same outcome in
    /// the same bin that were of each class: no more certain than one view's measured outcomes).
    #[arg(long, default_value = "map")]
    pub single_frame_belief: String,
    /// NBV solves every ready library view's IK again from the arm's current joints before
    /// ranking them (the quicker clear solution; otherwise only the chosen view is reseeded).
    #[arg(long)]
    pub reseed_library: bool,
    /// Diagnose the tail after these views (comma separated): per policy and view, print which
    /// inspectable surfels are not confident and correct and why, and write the per-surfel dump
    /// OUT/tail_POLICY_VIEW.csv (`surfmap::plan::tail`).
    #[arg(long, value_delimiter = ',')]
    pub tail_at: Vec<usize>,
    /// The planner options shared with `surfmap plan`.
    #[command(flatten)]
    pub planner: PlannerArgs,
}

/// The coverage sweep in a few readable lines: what was laid out, then one line per layer
/// (views, surfels seen after it, the spread of new surfels per view, standoffs and tilts used).
fn sweep_summary(sp: &CoverageSweep) -> String {
    let mut out = format!(
        "coverage sweep: {} faces, {} passes, {} of {} laid-out views feasible, seeing {} surfels; {} views in {} layers\n",
        sp.faces,
        sp.passes,
        sp.feasible,
        sp.proposed,
        sp.coverable,
        sp.views.len(),
        sp.layer_views.len()
    );
    for (l, (&n, &covered)) in sp.layer_views.iter().zip(&sp.layer_covered).enumerate() {
        let layer: Vec<_> = sp.views.iter().filter(|v| v.layer == l + 1).collect();
        let mut added: Vec<usize> = layer.iter().map(|v| v.added).collect();
        added.sort_unstable();
        let tally = |key: &dyn Fn(&SweepView) -> String| {
            let mut t: std::collections::BTreeMap<String, usize> = Default::default();
            for v in &layer {
                *t.entry(key(v)).or_default() += 1;
            }
            t.into_iter()
                .map(|(k, c)| format!("{k} ×{c}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        out.push_str(&format!(
            "  layer {}: {n} views, {covered} surfels seen; new surfels per view median {}, {}–{}; standoffs {}; tilts {}\n",
            l + 1,
            added.get(added.len() / 2).copied().unwrap_or(0),
            added.first().copied().unwrap_or(0),
            added.last().copied().unwrap_or(0),
            tally(&|v| format!("{:.2} m", v.standoff_m)),
            tally(&|v| format!("{:.0}°", v.tilt_deg)),
        ));
    }
    out
}

/// The measured not-observed shares of edge and interior samples per bin, then pooled within
/// the working range's incidence (`max_incidence_deg`) and beyond it.
fn unobserved_summary(bins: &[UnobservedBin], max_incidence_deg: f64) -> String {
    let pct = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.1} %", 100.0 * v));
    let mut s = String::from(
        "not observed (no map surfel) after one frame, interior vs structure edge:\n distance m   incidence °   interior n  not obs.   edge n  not obs.\n",
    );
    for b in bins {
        s.push_str(&format!(
            " {:.2}–{:.2}  {:>4.0}–{:<4.0}  {:>11}  {:>8}  {:>7}  {:>8}\n",
            b.distance_m[0],
            b.distance_m[1],
            b.incidence_deg[0],
            b.incidence_deg[1],
            b.interior,
            pct(b.interior_share()),
            b.edge,
            pct(b.edge_share()),
        ));
    }
    for (name, inside) in [
        ("within the working range", true),
        ("beyond its incidence", false),
    ] {
        let sel = bins
            .iter()
            .filter(|b| (b.incidence_deg[1] <= max_incidence_deg + 1e-9) == inside);
        let (mut n, mut nn, mut e, mut en) = (0u64, 0u64, 0u64, 0u64);
        for b in sel {
            n += b.interior;
            nn += b.interior_unobserved;
            e += b.edge;
            en += b.edge_unobserved;
        }
        s.push_str(&format!(
            " {name}: interior {nn} of {n} not observed ({}), edge {en} of {e} ({})\n",
            pct((n > 0).then(|| nn as f64 / n as f64)),
            pct((e > 0).then(|| en as f64 / e as f64)),
        ));
    }
    s
}

fn write_table(
    out: &std::path::Path,
    steps: &[StepResult],
    summary: &serde_json::Value,
) -> anyhow::Result<()> {
    let json = serde_json::json!({ "summary": summary, "steps": steps });
    surfmap::atomic::write_json(&out.join("inspect.json"), &json)?;
    let mut csv = String::from(
        "policy,view,accuracy,confident_coverage,mean_entropy_bits,observed,expected_gain_bits,travel_rad,camera_x,camera_y,camera_z,travel_s,travel_straight_s,via_points,move_blocked,arm_clearance_m,move_arm_clearance_m,self_clearance_m,move_self_clearance_m,moves_refused\n",
    );
    for s in steps {
        csv.push_str(&format!(
            "{},{},{:.5},{:.5},{:.5},{:.5},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{},{},{}\n",
            s.policy.name(),
            s.view,
            s.accuracy,
            s.confident_coverage,
            s.mean_entropy_bits,
            s.observed,
            s.expected_gain_bits
                .map_or(String::new(), |g| format!("{g:.2}")),
            s.travel_rad,
            s.camera_position[0],
            s.camera_position[1],
            s.camera_position[2],
            s.travel_s,
            s.travel_straight_s,
            s.via_points,
            s.move_blocked,
            s.arm_clearance_m
                .map_or(String::new(), |d| format!("{d:.4}")),
            s.move_arm_clearance_m
                .map_or(String::new(), |d| format!("{d:.4}")),
            s.self_clearance_m
                .map_or(String::new(), |d| format!("{d:.4}")),
            s.move_self_clearance_m
                .map_or(String::new(), |d| format!("{d:.4}")),
            s.moves_refused.map_or(String::new(), |n| n.to_string())
        ));
    }
    surfmap::atomic::write_bytes(&out.join("inspect.csv"), csv.as_bytes())?;
    Ok(())
}

fn chart(runs: &[(Policy, Vec<StepResult>)], views: usize, target: f64, log_k: f64) -> Chart {
    let colour = |p: Policy| match p {
        Policy::Nbv => [214, 39, 40],
        Policy::Sweep => [31, 119, 180],
        Policy::Random => [44, 160, 44],
    };
    let series = |f: &dyn Fn(&StepResult) -> f64| -> Vec<Series> {
        runs.iter()
            .map(|(p, steps)| Series {
                name: p.name().to_string(),
                colour: colour(*p),
                points: std::iter::once((
                    0.0,
                    f(&StepResult {
                        policy: *p,
                        view: 0,
                        accuracy: f64::NAN,
                        confident_coverage: 0.0,
                        mean_entropy_bits: log_k,
                        observed: 0.0,
                        expected_gain_bits: None,
                        travel_rad: 0.0,
                        travel_s: 0.0,
                        travel_straight_s: 0.0,
                        via_points: 0,
                        move_blocked: false,
                        camera_position: [0.0; 3],
                        arm_clearance_m: None,
                        move_arm_clearance_m: None,
                        self_clearance_m: None,
                        self_nearest_links: None,
                        move_self_clearance_m: None,
                        moves_refused: None,
                    }),
                ))
                .filter(|(_, y)| y.is_finite())
                .chain(steps.iter().map(|s| (s.view as f64, f(s))))
                .collect(),
            })
            .collect()
    };
    Chart {
        x_label: "views".into(),
        x_range: (0.0, views.max(1) as f64),
        panels: vec![
            Panel {
                title: "confident and correct coverage (%)".into(),
                y_range: (0.0, 100.0),
                series: series(&|s| s.confident_coverage * 100.0),
                references: vec![(target * 100.0, format!("{:.0} %", target * 100.0))],
            },
            Panel {
                title: "accuracy of observed surfels (%)".into(),
                y_range: (0.0, 100.0),
                series: series(&|s| s.accuracy * 100.0),
                references: vec![],
            },
            Panel {
                title: "mean class entropy (bits)".into(),
                y_range: (0.0, log_k),
                series: series(&|s| s.mean_entropy_bits),
                references: vec![],
            },
        ],
    }
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let args = *args.inner;
    let t0 = Instant::now();
    let policies: Vec<Policy> = args
        .policy
        .iter()
        .map(|p| {
            Policy::parse(p.trim())
                .with_context(|| format!("--policy '{p}' is not one of nbv, sweep, random"))
        })
        .collect::<anyhow::Result<_>>()?;
    if args.views == 0 {
        bail!("--views must be at least 1");
    }
    if !(args.target > 0.0 && args.target <= 1.0) {
        bail!(
            "--target {} must be a coverage share in (0, 1]",
            args.target
        );
    }
    if args.pool == 0 {
        bail!("--pool must be at least 1");
    }
    if args.sweep_layers == 0 {
        bail!("--sweep-layers must be at least 1");
    }
    if args.measure_model.is_some() && args.measure_frames == 0 {
        bail!("--measure-frames must be at least 1");
    }
    if let Some(v) = args.tail_at.iter().find(|&&v| v == 0 || v > args.views) {
        bail!(
            "--tail-at {v}: the views are numbered 1–{} (--views)",
            args.views
        );
    }
    if args.out.is_file() {
        bail!(
            "{}: cannot write --out: it is a file, not a folder",
            args.out.display()
        );
    }
    let planner = &args.planner;
    super::outputs::check(
        &[("--measure-model", args.measure_model.as_deref())],
        &[
            ("--structure", Some(&args.structure)),
            ("--robot", Some(&args.robot)),
            ("--model", args.model.as_deref()),
            ("--training-scene", Some(&args.training_scene)),
            ("--light", planner.light.as_deref()),
        ],
    )?;
    planner.split_edges()?;
    // The map fuses pixels up to its fusion limit (75°): the measurement samples the surfels a
    // view sees beyond the working range's incidence up to it, and the planner credits them as
    // far as its observation model measured.
    let fusion_limit = surfmap::map::MapConfig::default().rule.max_incidence_deg as f64;
    let obs_model = match &args.measure_model {
        Some(_) => None,
        None => Some(planner.observation_model().with_context(|| {
            "the planner needs a measured observation model: run `surfmap simulate inspect --measure-model datasets/observation_model.json`"
        })?),
    };
    let rules = match &obs_model {
        Some(m) => planner
            .rules()?
            .crediting(m.max_incidence_deg(), fusion_limit),
        None => planner.rules()?.crediting(fusion_limit, fusion_limit),
    };
    let (arm_rule_m, self_rule_m) = (rules.arm_clearance_m, rules.self_clearance_m);
    let layout = planner.pass_layout(&rules.range)?;
    let sources = planner.candidate_sources(CandidateSources {
        sweep: true,
        aimed: true,
    })?;
    let nbv_standoffs: Vec<f64> = args
        .nbv_standoffs
        .iter()
        .filter(|s| s.trim() != "none")
        .map(|s| {
            s.trim()
                .parse()
                .with_context(|| format!("--nbv-standoffs '{s}' is not a number or none"))
        })
        .collect::<anyhow::Result<_>>()?;
    let nbv_layout = planner
        .pass_layout_at(&nbv_standoffs, &rules.range)
        .context("--nbv-standoffs")?;
    let gain = match args.gain.as_str() {
        "entropy" => GainKind::Entropy,
        "confident" => GainKind::Confident {
            confident: planner.confident,
        },
        other => bail!("--gain '{other}' is not one of entropy, confident"),
    };
    let calibrated_single_frame = match args.single_frame_belief.as_str() {
        "map" => false,
        "calibrated" => true,
        other => bail!("--single-frame-belief '{other}' is not one of map, calibrated"),
    };
    let scene = Scene::load(&args.structure)?;
    let robot = RobotModel::from_file(&args.robot)?;
    let chain = robot.chain(&args.camera_frame)?;
    let render_light =
        light_from_urdf(&robot, &args.camera_frame).or_else(|e| match &planner.light {
            Some(p) => Ok(LightSource::read(p)?),
            None => Err(e),
        })?;
    let light = match &planner.light {
        Some(p) => LightSource::read(p)?,
        None => render_light,
    };
    let camera = CameraIntrinsics::centred(640, 480, 525.0);
    let sensor = Sensor {
        camera,
        light,
        border_px: 4.0,
    };
    let classes = scene.class_names().to_vec();
    let model_file = args.model.as_deref().map(SurfaceModel::read).transpose()?;
    if let (Some(m), Some(p)) = (&model_file, &args.model) {
        m.check_frame_size(camera.width as usize, camera.height as usize)
            .with_context(|| p.display().to_string())?;
    }
    let folder = super::outputs::OutputFolder::create(&args.out, "--out")?;
    let model = match model_file {
        Some(m) => m,
        None => {
            eprintln!(
                "training the K_d classifier on {} (500 mm, 0°) ...",
                args.training_scene.display()
            );
            let m = inspect::train_reference_classifier(
                &args.training_scene,
                &classes,
                &camera,
                &light,
                10,
                planner.seed,
            )?;
            let path = args.out.join("model.json");
            m.write(&path)?;
            eprintln!(
                "  wrote {} ({:.1} s)",
                path.display(),
                t0.elapsed().as_secs_f64()
            );
            m
        }
    };
    if model.classes != classes {
        bail!(
            "the model's classes {:?} differ from the structure's {:?}",
            model.classes,
            classes
        );
    }
    let classifier = Classifier::new(model);
    let sweep_options = CoverageOptions {
        layout,
        layers: args.sweep_layers,
        ..Default::default()
    };
    let mut world = InspectWorld::new(
        scene,
        planner.arm(&robot, &args.robot, chain)?,
        sensor,
        render_light,
        rules,
        planner.cell,
        args.pool,
        &sweep_options,
        planner.seed,
    )?;
    eprintln!(
        "{}: {} surfels on a {} m grid ({} at an edge of their face), {} inspectable [{:.1} s]",
        args.structure.display(),
        world.prior.surfels.len(),
        planner.cell,
        world
            .prior
            .surfels
            .surfels
            .iter()
            .filter(|s| s.edge)
            .count(),
        world.inspectable_count(),
        t0.elapsed().as_secs_f64()
    );
    eprint!("{}", sweep_summary(&world.sweep_plan));
    let extra = match (&nbv_layout, sources.sweep) {
        (Some(layout), true) => world.extend_library(layout, &sweep_options.rolls_deg),
        _ => 0,
    };
    let options = InspectOptions {
        views: args.views,
        candidates: planner.candidates,
        confident: planner.confident,
        seed: planner.seed,
        view_time_s: planner.view_time,
        sweep_views: sources.sweep,
        aimed_proposals: sources.aimed,
        explore_fraction: planner.explore_fraction,
        gain,
        calibrated_single_frame,
        reseed_library: args.reseed_library,
        ..Default::default()
    };
    if policies.contains(&Policy::Nbv) && args.measure_model.is_none() {
        eprintln!(
            "nbv candidates: {} fresh proposals per view{}{}",
            options.candidates,
            if sources.aimed {
                format!(
                    " ({:.0} % aimed at reachable surfels below p = {})",
                    (1.0 - options.explore_fraction) * 100.0,
                    options.confident
                )
            } else {
                String::new()
            },
            if sources.sweep {
                format!(
                    " + {} feasible coverage-pass views ({extra} of them at --nbv-standoffs)",
                    world.library.views.len()
                )
            } else {
                String::new()
            }
        );
    }
    if let Some(path) = &args.measure_model {
        // 5 cm distance bins: one frame's evidence falls off fast beyond 0.6 m (the map's
        // range factor (0.6 / z)², `map::belief`).
        let distance_edges: Vec<f64> = (0..=10).map(|i| 0.5 + 0.05 * i as f64).collect();
        // 10° bins, then the oblique ones the map still fuses beyond the working range.
        let mut incidence_edges = vec![0.0, 10.0, 20.0, 30.0, 40.0, 45.0];
        while incidence_edges[incidence_edges.len() - 1] + 10.0 <= rules.credit_max_incidence_deg {
            incidence_edges.push(incidence_edges[incidence_edges.len() - 1] + 10.0);
        }
        let mut counter = FusedBeliefCounter::new(
            classes.clone(),
            distance_edges,
            incidence_edges,
            FUSED_CONFIDENCE_EDGES.to_vec(),
        );
        world.measure_model(
            &classifier,
            &mut counter,
            args.measure_frames,
            &options,
            &mut |l| eprintln!("[{:6.1} s] {l}", t0.elapsed().as_secs_f64()),
        )?;
        let command = format!(
            "surfmap simulate inspect --structure {} --robot {} --measure-model {} --measure-frames {} --cell {} --seed {}{}",
            args.structure.display(),
            args.robot.display(),
            path.display(),
            args.measure_frames,
            planner.cell,
            planner.seed,
            args.model.as_ref().map_or(String::new(), |m| format!(" --model {}", m.display()))
        );
        let accuracy = counter.accuracy();
        let confident = counter.confident_accuracy();
        let total = counter.total();
        let file = counter.into_file(
            "a structure surfel (grid of --cell) a feasible view sees (ray casts) after that one frame fused into an empty map: its map posterior (most probable class, confidence level, mean log-probabilities), or not observed; the samples of surfels at an edge of their face are also counted apart (edge)",
            &command,
        );
        ObservationModel::from_file(&file).map_err(|m| anyhow::anyhow!("measured model: {m}"))?;
        surfmap::atomic::write_json(path, &file)?;
        if let Some(bins) = unobserved_by_bin(&file) {
            print!(
                "{}",
                unobserved_summary(&bins, rules.range.max_incidence_deg)
            );
        }
        println!(
            "observation model: {total} samples, correct {:.2} %, confident (p ≥ 0.9) and correct {:.2} %, written to {}",
            accuracy * 100.0,
            confident * 100.0,
            path.display()
        );
        folder.keep();
        return Ok(());
    }
    let obs_model = obs_model.expect("read above unless measuring");
    let mut runs = Vec::new();
    println!(
        "policy view accuracy  coverage  entropy  observed  exp. gain  travel  travel   time\n{:>6} {:>4} {:>8}  {:>8}  {:>7}  {:>8}  {:>9}  {:>6}  {:>6}",
        "", "", "%", "%", "bits", "%", "bits", "rad", "s"
    );
    let mut tails: Vec<(Policy, usize, String)> = Vec::new();
    let mut tail_error: Option<anyhow::Error> = None;
    for &policy in &policies {
        let steps = world.run_with(
            policy,
            &classifier,
            &obs_model,
            &options,
            &mut |s, state| {
                if args.tail_at.contains(&s.view) {
                    let diag = tail::diagnose(
                        &world,
                        state.map,
                        state.flown,
                        state.library,
                        &obs_model,
                        options.confident,
                        fusion_limit,
                    );
                    let path = args
                        .out
                        .join(format!("tail_{}_{}.csv", policy.name(), s.view));
                    if let Err(e) =
                        surfmap::atomic::write_bytes(&path, tail::to_csv(&world, &diag).as_bytes())
                    {
                        tail_error.get_or_insert(e.into());
                    }
                    let split = tail::gain_split(
                        &world,
                        state.map,
                        &diag,
                        state.flown,
                        state.library,
                        &obs_model,
                        10,
                    );
                    tails.push((
                        policy,
                        s.view,
                        format!(
                            "{}{}\n",
                            tail::format_summary(&tail::summarise(&diag)),
                            split.line()
                        ),
                    ));
                }
                println!(
                    "{:6} {:4} {:8.2}  {:8.2}  {:7.3}  {:8.2}  {:>9}  {:6.2}  {:6.2}  {:4.0} s{}",
                    s.policy.name(),
                    s.view,
                    s.accuracy * 100.0,
                    s.confident_coverage * 100.0,
                    s.mean_entropy_bits,
                    s.observed * 100.0,
                    s.expected_gain_bits
                        .map_or("-".to_string(), |g| format!("{g:.1}")),
                    s.travel_rad,
                    s.travel_s,
                    t0.elapsed().as_secs_f64(),
                    if s.move_blocked {
                        blocked_reason(s, arm_rule_m, self_rule_m)
                    } else if s.via_points > 0 {
                        "  via point (the straight move passes through the structure)"
                    } else {
                        ""
                    }
                );
            },
        )?;
        runs.push((policy, steps));
    }
    if let Some(e) = tail_error {
        return Err(e.context("cannot write the tail dump"));
    }
    for (policy, view, table) in &tails {
        println!(
            "tail of {} after {view} views (OUT/tail_{}_{view}.csv):\n{table}",
            policy.name(),
            policy.name()
        );
    }
    let mut summary = serde_json::Map::new();
    summary.insert(
        "structure".into(),
        args.structure.display().to_string().into(),
    );
    summary.insert(
        "inspectable_surfels".into(),
        world.inspectable_count().into(),
    );
    summary.insert("sweep_views".into(), world.sweep.len().into());
    summary.insert(
        "sweep_layer_views".into(),
        world.sweep_plan.layer_views.clone().into(),
    );
    summary.insert(
        "sweep_layer_covered".into(),
        world.sweep_plan.layer_covered.clone().into(),
    );
    summary.insert("confident".into(), planner.confident.into());
    summary.insert("target".into(), args.target.into());
    for (p, steps) in &runs {
        let n = inspect::views_to_reach(steps, args.target);
        summary.insert(format!("{}_views_to_target", p.name()), n.into());
        // robot time up to the target view (all views when not reached): views × view time
        // plus the routed moves
        let flown = &steps[..n.unwrap_or(steps.len())];
        let robot_s =
            flown.len() as f64 * planner.view_time + flown.iter().map(|s| s.travel_s).sum::<f64>();
        let vias: usize = flown.iter().map(|s| s.via_points).sum();
        let blocked = flown.iter().filter(|s| s.move_blocked).count();
        summary.insert(
            format!("{}_robot_time_to_target_s", p.name()),
            robot_s.into(),
        );
        summary.insert(format!("{}_via_points_to_target", p.name()), vias.into());
        summary.insert(
            format!("{}_blocked_moves_to_target", p.name()),
            blocked.into(),
        );
        println!(
            "{}: {} to reach {:.0} % confident coverage (final {:.2} % after {} views); robot time {robot_s:.1} s{}, {vias} of {} moves through a via point{}",
            p.name(),
            n.map_or("not enough views".to_string(), |n| format!("{n} views")),
            args.target * 100.0,
            steps.last().map_or(0.0, |s| s.confident_coverage * 100.0),
            steps.len(),
            if n.is_some() { " to it" } else { "" },
            flown.len().saturating_sub(1),
            if blocked > 0 { format!(", {blocked} blocked (no clear via point)") } else { String::new() }
        );
    }
    let all: Vec<StepResult> = runs.iter().flat_map(|(_, s)| s.iter().cloned()).collect();
    write_table(&args.out, &all, &serde_json::Value::Object(summary))?;
    let log_k = (classes.len() as f64).log2();
    plot::write_png(
        &chart(&runs, args.views, args.target, log_k),
        900,
        900,
        &args.out.join("inspect.png"),
    )?;
    println!(
        "wrote {0}/inspect.json, {0}/inspect.csv, {0}/inspect.png [{1:.1} s]",
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    folder.keep();
    Ok(())
}

/// Why a move with no clear via point is blocked, from what was measured along its straight
/// line: the links against each other or against the structure, else the camera.
fn blocked_reason(s: &StepResult, arm_rule_m: f64, self_rule_m: f64) -> &'static str {
    if s.move_self_clearance_m.is_some_and(|d| d < self_rule_m) {
        "  move blocked: the arm's links pass closer to each other than --self-clearance"
    } else if s.move_arm_clearance_m.is_some_and(|d| d < arm_rule_m) {
        "  move blocked: the arm's links pass the structure closer than --arm-clearance"
    } else {
        "  move blocked: the camera passes the structure closer than its radius"
    }
}
