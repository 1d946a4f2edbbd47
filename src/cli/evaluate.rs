//! `surfmap evaluate --map MAP --truth STRUCTURE.json [--json OUT.json]`: point accuracy against
//! the structure's surface types, geometric error (distance to the true surface) and coverage.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::evaluate::{evaluate, EvaluationOptions};
use surfmap::map::SurfelMap;
use surfmap::sim::Scene;

/// Arguments of `surfmap evaluate`.
#[derive(clap::Args)]
pub struct Args {
    /// The map file.
    #[arg(long)]
    map: PathBuf,
    /// The structure description (a scene file under maps/) in the map's frame.
    #[arg(long)]
    truth: PathBuf,
    /// Write the evaluation as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Max posterior from which a correct surfel counts as confidently correct.
    #[arg(long, default_value_t = 0.9)]
    confident: f64,
    /// Grid step of the coverage sampling, metres (default half a map cell).
    #[arg(long)]
    coverage_step_m: Option<f64>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.confident > 0.0 && args.confident <= 1.0) {
        bail!("--confident {} must be in (0, 1]", args.confident);
    }
    if let Some(s) = args.coverage_step_m {
        if !(s.is_finite() && s >= 1e-4) {
            bail!("--coverage-step-m {s} must be at least 0.0001");
        }
    }
    super::outputs::check(
        &[("--json", args.json.as_deref())],
        &[("--map", Some(&args.map)), ("--truth", Some(&args.truth))],
    )?;
    let map = SurfelMap::read(&args.map)?;
    let scene = Scene::load(&args.truth)?;
    let options = EvaluationOptions {
        confident: args.confident,
        coverage_step_m: args.coverage_step_m,
    };
    let e = evaluate(&map, &scene, &options)
        .with_context(|| format!("{} against {}", args.map.display(), args.truth.display()))?;
    println!(
        "{} surfels: point accuracy {:.2} % (area-weighted {:.2} %)",
        e.surfels,
        100.0 * e.point_accuracy,
        100.0 * e.area_accuracy
    );
    println!(
        "geometric error: median {:.2} mm, mean {:.2} mm, 90th percentile {:.2} mm, outliers {:.2} %",
        1e3 * e.median_geometric_error_m,
        1e3 * e.mean_geometric_error_m,
        1e3 * e.p90_geometric_error_m,
        100.0 * e.outlier_share
    );
    println!(
        "coverage of the structure ({:.3} m²): {:.1} %, correct {:.1} %, correct and confident (≥ {}) {:.1} %",
        e.structure_area_m2,
        100.0 * e.coverage,
        100.0 * e.correct_coverage,
        e.confident,
        100.0 * e.confident_correct_coverage
    );
    println!(
        "{:<12} {:>8} {:>9} {:>10} {:>9} {:>9}",
        "class", "surfels", "accuracy", "true m²", "covered", "correct"
    );
    for c in &e.per_class {
        println!(
            "{:<12} {:>8} {:>9} {:>10.3} {:>8.1}% {:>8.1}%",
            c.class,
            c.surfels,
            c.accuracy
                .map_or("-".to_string(), |a| format!("{:.2}%", 100.0 * a)),
            c.true_area_m2,
            100.0 * c.coverage,
            100.0 * c.correct_coverage
        );
    }
    if let Some(p) = &args.json {
        surfmap::atomic::write_json(p, &e)?;
        println!("{}", p.display());
    }
    Ok(())
}
