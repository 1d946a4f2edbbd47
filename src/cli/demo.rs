//! `surfmap demo`: the whole offline job on the bundled structure, as a user would run it by hand.
//! Every step is one of the other commands, parsed from the very command line it prints, so the
//! demo doubles as a walkthrough: copy any printed line to rerun that step on its own.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Parser;

use super::{
    calibrate, evaluate, export, fuse, plan, report, simulate_frame, simulate_sweep, train,
};

/// Arguments of `surfmap demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder for everything the demo writes (created if missing; the content of an earlier
    /// demo's folder is replaced, any other existing non-empty folder is refused).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Bundled structure to inspect.
    #[arg(long, default_value = "maps/bridge_channel.json")]
    pub structure: PathBuf,
    /// Robot carrying the camera and light.
    #[arg(long, default_value = "robots/ur5e_camera.urdf")]
    pub robot: PathBuf,
    /// Feature the classifier uses (kd, rgb or ab).
    #[arg(long, default_value = "kd")]
    pub features: String,
}

/// One step's arguments parsed from a command line, exactly as clap parses the real command.
#[derive(Parser)]
#[command(no_binary_name = true)]
struct Step<A: clap::Args> {
    #[command(flatten)]
    args: A,
}

/// Print the command line, parse it as command `name` would be, and run it.
fn step<A: clap::Args>(
    title: &str,
    name: &str,
    argv: &[String],
    run: fn(A) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    println!("\n== {title}\n$ surfmap {name} {}", argv.join(" "));
    let parsed = Step::<A>::try_parse_from(argv).map_err(|e| {
        let line = super::usage::one_line(&e.render().to_string(), &format!("surfmap {name}"));
        anyhow::anyhow!("demo step '{name}': {line}")
    })?;
    let t = Instant::now();
    run(parsed.args).with_context(|| format!("demo step 'surfmap {name}'"))?;
    println!("   ({name}: {:.1} s)", t.elapsed().as_secs_f64());
    Ok(())
}

/// The arm's joints before the demo's planned views (the UR5e's usual home pose, camera above
/// the base, clear of the bridge), so the trajectory's first move is timed and checked too.
const DEMO_START_JOINTS: &str = "shoulder_pan_joint=0,shoulder_lift_joint=-1.57,elbow_joint=1.57,\
                                 wrist_1_joint=-1.57,wrist_2_joint=-1.57,wrist_3_joint=0";

/// The file that marks a folder as the demo's output, which a later demo may clear.
const DEMO_MARKER: &str = ".surfmap-demo";

/// Whether `dir` may be cleared by the demo: empty, marked as its output, or an output of a
/// demo from before the marker (its log and map are there).
fn is_demo_folder(dir: &Path) -> bool {
    if !dir.is_dir() {
        return false;
    }
    let empty = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none());
    empty
        || dir.join(DEMO_MARKER).is_file()
        || ["sweep.mcap", "bridge.surfmap", "light.json"]
            .iter()
            .all(|f| dir.join(f).is_file())
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    for input in [&args.structure, &args.robot] {
        if !input.is_file() {
            anyhow::bail!(
                "{}: not found (run the demo from the surfmap checkout, or pass --structure/--robot)",
                input.display()
            );
        }
    }
    args.features
        .parse::<surfmap::features::FeatureKind>()
        .ok()
        .filter(|k| *k != surfmap::features::FeatureKind::Normal)
        .with_context(|| {
            format!(
                "--features '{}' is not a surface-type feature (kd, rgb or ab)",
                args.features
            )
        })?;
    let out = &args.out;
    if out.exists() {
        if !is_demo_folder(out) {
            anyhow::bail!(
                "{}: --out exists and is not an earlier demo's output (no {DEMO_MARKER}); give a new or empty folder, the demo replaces its content",
                out.display()
            );
        }
        std::fs::remove_dir_all(out).with_context(|| format!("{}: cannot clear", out.display()))?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    surfmap::atomic::write_bytes(
        &out.join(DEMO_MARKER),
        b"written by `surfmap demo`, which replaces this folder's content when run again\n",
    )?;
    let total = Instant::now();
    let classes = "painted,timber,rusted,blasted";
    let light = out.join("light.json");
    let model = out.join("model.json");
    let log = out.join("sweep.mcap");
    let map = out.join("bridge.surfmap");
    let views = out.join("views.json");

    // 1. Light calibration from a glossy plane at 500 mm (paper 1, eqs. 5–9).
    let calib = out.join("calibration");
    step::<simulate_frame::Args>(
        "Render a calibration frame: glossy painted plane at 500 mm",
        "simulate frame",
        &argv(&[
            "--scene",
            "maps/calibration_plane.json",
            "--out",
            &s(&calib),
            "--distance-mm",
            "500",
        ]),
        simulate_frame::run,
    )?;
    step::<calibrate::Args>(
        "Locate the light (eqs. 5-9)",
        "calibrate",
        &argv(&["--frame", &s(&calib), "--out", &s(&light)]),
        calibrate::run,
    )?;

    // 2. Training: one single-surface frame per class at 500 mm, 0° (paper 1, Experiment 1).
    let mut train_args = argv(&[
        "--features",
        &args.features,
        "--classes",
        classes,
        "--light",
        &s(&light),
        "--out",
        &s(&model),
    ]);
    for (seed, class) in classes.split(',').enumerate() {
        let dir = out.join("train").join(class);
        step::<simulate_frame::Args>(
            &format!("Render a training frame of {class} at 500 mm, 0 deg"),
            "simulate frame",
            &argv(&[
                "--scene",
                "maps/plane.json",
                "--material",
                class,
                "--out",
                &s(&dir),
                "--distance-mm",
                "500",
                "--seed",
                &(seed + 1).to_string(),
            ]),
            simulate_frame::run,
        )?;
        train_args.push("--train".into());
        train_args.push(format!("{}:{class}", s(&dir)));
    }
    step::<train::Args>(
        "Train the per-pixel SVM (LIBSVM -b 1 posteriors)",
        "train",
        &train_args,
        train::run,
    )?;

    // 3. An inspection sweep of the structure, logged as ROS 2 MCAP: the coverage sweep the
    //    planner plans from scratch, every surface the arm can see seen twice from different views.
    step::<simulate_sweep::Args>(
        "Simulate a coverage sweep of the structure into a ROS 2 MCAP log",
        "simulate sweep",
        &argv(&[
            "--robot",
            &s(&args.robot),
            "--structure",
            &s(&args.structure),
            "--layout",
            "coverage",
            "--coverage-layers",
            "2",
            "--out",
            &s(&log),
        ]),
        simulate_sweep::run,
    )?;

    // The calibration plane's diffuse albedo (mean of linear R, G, B), as a user knows the
    // reflectance of their calibration target: it turns the calibration's K_d into the light
    // intensity of the per-surfel BRDF fit.
    let target_albedo = {
        let scene = surfmap::sim::Scene::load(Path::new("maps/calibration_plane.json"))?;
        let id = scene
            .class_id("painted")
            .context("maps/calibration_plane.json: no painted class")?;
        let a = scene.material(id).albedo;
        format!("{:.5}", (a[0] + a[1] + a[2]) / 3.0)
    };

    // 4. Fuse, export, evaluate, plan, report.
    step::<fuse::Args>(
        "Fuse the logged sweep into the surface-type map",
        "fuse",
        &argv(&[
            "--log",
            &s(&log),
            "--robot",
            &s(&args.robot),
            "--camera-frame",
            "camera_color_optical_frame",
            "--model",
            &s(&model),
            "--light",
            &s(&light),
            "--out",
            &s(&map),
            "--stats",
            &s(&out.join("fuse.json")),
            "--reproducible",
        ]),
        fuse::run,
    )?;
    step::<export::Args>(
        "Export the map: PLY, per-class area report, pictures",
        "export",
        &argv(&[
            "--map",
            &s(&map),
            "--ply",
            &s(&out.join("bridge.ply")),
            "--report",
            &s(&out.join("areas.json")),
            "--pictures",
            &s(&out.join("pictures")),
            "--mcap",
            &s(&out.join("bridge_map.mcap")),
            "--light",
            &s(&light),
            "--light-albedo",
            &target_albedo,
        ]),
        export::run,
    )?;
    step::<evaluate::Args>(
        "Evaluate the map against the known structure",
        "evaluate",
        &argv(&[
            "--map",
            &s(&map),
            "--truth",
            &s(&args.structure),
            "--json",
            &s(&out.join("evaluation.json")),
        ]),
        evaluate::run,
    )?;
    step::<plan::Args>(
        "Plan the next views",
        "plan",
        &argv(&[
            "--map",
            &s(&map),
            "--robot",
            &s(&args.robot),
            "--camera-frame",
            "camera_color_optical_frame",
            "--views",
            "5",
            "--structure",
            &s(&args.structure),
            "--light",
            &s(&light),
            "--out",
            &s(&views),
            "--mcap",
            &s(&out.join("views.mcap")),
            "--start-joints",
            DEMO_START_JOINTS,
        ]),
        plan::run,
    )?;
    step::<report::Args>(
        "Write the inspection report for maintenance planners",
        "report",
        &argv(&[
            "--map",
            &s(&map),
            "--out",
            &s(&out.join("report.html")),
            "--views",
            &s(&views),
            "--light",
            &s(&light),
            "--light-albedo",
            &target_albedo,
        ]),
        report::run,
    )?;

    print_accuracy(out)?;
    println!(
        "\ndemo finished in {:.0} s; everything is in {} (open {} in a browser)",
        total.elapsed().as_secs_f64(),
        out.display(),
        out.join("report.html").display()
    );
    Ok(())
}

/// The accuracy figures of this run side by side, read back from the files the steps wrote:
/// the map per surfel against the structure (`evaluation.json`), and the single view against the
/// map on the same labelled pixels (`fuse.json`, key `same_pixel`).
fn print_accuracy(out: &Path) -> anyhow::Result<()> {
    let evaluation: serde_json::Value = surfmap::atomic::read_json(&out.join("evaluation.json"))?;
    let fuse: serde_json::Value = surfmap::atomic::read_json(&out.join("fuse.json"))?;
    let pct = |v: &serde_json::Value| {
        v.as_f64()
            .map_or("-".into(), |a| format!("{:.2} %", 100.0 * a))
    };
    let sp = &fuse["same_pixel"];
    println!("\n== Accuracy of this run");
    println!(
        "   per surfel vs the true surface (evaluation.json): fused {}; mean single-view per frame (fuse.json): {}",
        pct(&evaluation["point_accuracy"]),
        pct(&fuse["mean_single_view_accuracy"])
    );
    println!(
        "   same {} labelled pixels the single view classified (fuse.json same_pixel): single-view {}, fused map {}",
        sp["counts"]["classified"],
        pct(&sp["single_view_accuracy"]),
        pct(&sp["fused_accuracy"])
    );
    println!(
        "   all {} labelled pixels with depth: single-view {} (unclassified = wrong), fused map {} (no surfel = wrong)",
        sp["counts"]["labelled"],
        pct(&sp["single_view_accuracy_all"]),
        pct(&sp["fused_accuracy_all"])
    );
    Ok(())
}

fn argv(parts: &[&str]) -> Vec<String> {
    parts.iter().map(|p| p.to_string()).collect()
}
