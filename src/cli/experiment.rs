//! `surfmap experiment`: paper 1's Experiments 1 and 2 on the simulator; prints the Table I–III
//! analogues and writes them (JSON + Markdown) and the per-sample observation model to `--out`.

use std::path::PathBuf;
use std::time::Instant;

use surfmap::classify::experiment::{self, ExperimentOptions};

/// Arguments of `surfmap experiment`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder with plane.json and multi_planes.json.
    #[arg(long, default_value = "maps")]
    pub maps: PathBuf,
    /// Output folder (created) for experiment.json, experiment.md (the tables) and
    /// observation_model.json (per feature and Experiment 1 sample: distance, incidence, accuracy,
    /// coverage; not the planner's model of the same name). Without it the tables are only printed.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Image width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Training pixel stride (paper: 10).
    #[arg(long, default_value_t = 10)]
    pub stride: usize,
    /// Base seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fixed C for all classifiers (default: grid search).
    #[arg(long = "c")]
    pub c: Option<f64>,
    /// Fixed γ for all classifiers (default: grid search).
    #[arg(long)]
    pub gamma: Option<f64>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    anyhow::ensure!(args.stride > 0, "--stride must be at least 1");
    anyhow::ensure!(
        (1..=16384).contains(&args.width) && (1..=16384).contains(&args.height),
        "--width/--height {}x{} must be 1–16384 pixels a side",
        args.width,
        args.height
    );
    for (name, v) in [("--c", args.c), ("--gamma", args.gamma)] {
        if let Some(v) = v {
            anyhow::ensure!(v.is_finite() && v > 0.0, "{name} {v} must be positive");
        }
    }
    if let Some(out) = args.out.as_ref().filter(|o| o.is_file()) {
        anyhow::bail!(
            "{}: cannot write --out: it is a file, not a folder",
            out.display()
        );
    }
    let options = ExperimentOptions {
        width: args.width,
        height: args.height,
        stride: args.stride,
        seed: args.seed,
        c: args.c,
        gamma: args.gamma,
        ..Default::default()
    };
    let results = experiment::run(&args.maps, &options, &mut |line| {
        eprintln!("[{:6.1} s] {line}", t0.elapsed().as_secs_f64())
    })?;
    let md = experiment::markdown(&results);
    println!("{md}");
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).map_err(|e| surfmap::Error::io(out, e))?;
        surfmap::atomic::write_json(&out.join("experiment.json"), &results)?;
        surfmap::atomic::write_bytes(&out.join("experiment.md"), md.as_bytes())?;
        // accuracy per test sample against distance and incidence, per feature
        let observation: Vec<serde_json::Value> = results
            .experiment1
            .iter()
            .flat_map(|r| {
                experiment::FEATURES
                    .iter()
                    .enumerate()
                    .map(move |(f, kind)| {
                        serde_json::json!({
                            "feature": kind,
                            "class": r.class,
                            "sample": r.sample,
                            "distance_mm": r.distance_mm,
                            "incidence_deg": r.incidence_deg,
                            "pixels": r.pixels,
                            "accuracy": r.accuracy[f],
                            "coverage": r.coverage[f],
                        })
                    })
            })
            .collect();
        surfmap::atomic::write_json(&out.join("observation_model.json"), &observation)?;
        println!(
            "wrote {}, experiment.md, observation_model.json",
            out.join("experiment.json").display()
        );
    }
    println!("experiment took {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
