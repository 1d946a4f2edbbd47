//! `surfmap classify`: per-pixel surface types of one frame folder through the single-view core;
//! writes labels.png (255 = unclassified), classes.png (paper colours), posterior.npy (H×W×K
//! float32) and, when the frame has labels.png, report.json (accuracy, per-class accuracy,
//! confusion matrix with rows = truth).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use surfmap::classify::{
    palette, ClassificationReport, Classifier, Confusion, PredictionMode, SurfaceModel,
};
use surfmap::features::FeatureParams;
use surfmap::{Frame, LightSource};

/// Arguments of `surfmap classify`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file from `surfmap train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Light position (light.json); needed for kd models.
    #[arg(long)]
    pub light: Option<PathBuf>,
    /// Frame folder.
    #[arg(long)]
    pub frame: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Expected feature kind (kd, rgb, ab); an error if the model is for another.
    #[arg(long)]
    pub features: Option<surfmap::FeatureKind>,
    /// Evaluate every pixel through the full SVM instead of the lookup grid.
    #[arg(long)]
    pub exact: bool,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let written =
        ["labels.png", "classes.png", "posterior.npy", "report.json"].map(|f| args.out.join(f));
    let frame_files = super::outputs::frame_files(&args.frame);
    let mut inputs: Vec<super::outputs::Named> = frame_files
        .iter()
        .map(|p| ("--frame", Some(p.as_path())))
        .collect();
    inputs.push(("--model", Some(&args.model)));
    inputs.push(("--light", args.light.as_deref()));
    if args.out.is_file() {
        anyhow::bail!(
            "{}: cannot write --out: it is a file, not a folder",
            args.out.display()
        );
    }
    let outputs: Vec<super::outputs::Named> = written
        .iter()
        .map(|p| ("--out", Some(p.as_path())))
        .collect();
    if args.out.is_dir() {
        super::outputs::check(&outputs, &inputs)?;
    }
    let model = SurfaceModel::read(&args.model)?;
    if let Some(kind) = args.features {
        anyhow::ensure!(
            kind == model.feature,
            "{}: the model is for feature '{}' but --features {kind} was asked for",
            args.model.display(),
            model.feature
        );
    }
    let light = args.light.as_deref().map(LightSource::read).transpose()?;
    let frame = Frame::read(&args.frame)?;
    let classes = model.classes.clone();
    let classifier = Classifier::new(model);
    let mode = if args.exact {
        PredictionMode::Exact
    } else {
        PredictionMode::Lookup
    };
    let t0 = Instant::now();
    let (view, stats) = surfmap::single_view::analyse_with(
        &frame,
        light.as_ref(),
        &classifier,
        &FeatureParams::default(),
        mode,
    )
    .with_context(|| format!("{} with {}", args.frame.display(), args.model.display()))?;
    let elapsed = t0.elapsed().as_secs_f64() * 1e3;
    let labels = palette::label_image(&view.posteriors);
    let picture = palette::class_picture(&labels, &palette::class_colours(&classes));
    let folder = super::outputs::OutputFolder::create(&args.out, "--out")?;
    labels.write_png(&args.out.join("labels.png"))?;
    picture.write_png(&args.out.join("classes.png"))?;
    let p = &view.posteriors;
    surfmap::npy::write_f32(
        &args.out.join("posterior.npy"),
        &[p.height, p.width, p.classes],
        &p.data,
    )?;
    let classified = (0..p.width * p.height)
        .filter(|&i| p.get(i).is_some())
        .count();
    print!(
        "classified {classified} of {} pixels of {} in {elapsed:.0} ms",
        p.width * p.height,
        args.frame.display()
    );
    if let Some(s) = stats {
        print!(" ({} interpolated, {} exact)", s.interpolated, s.exact);
    }
    println!();
    if let Some(truth) = &frame.labels {
        let confusion = Confusion::from_images(p, truth);
        let report = ClassificationReport::new(&classes, &confusion);
        surfmap::atomic::write_json(&args.out.join("report.json"), &report)?;
        match report.accuracy {
            Some(a) => println!(
                "accuracy {:.2} % on {} labelled pixels",
                a * 100.0,
                confusion.total()
            ),
            None => println!("no labelled pixel was classified"),
        }
    } else if written[3].is_file() {
        // an earlier run's accuracy report would read as this frame's
        std::fs::remove_file(&written[3]).with_context(|| {
            format!("{}: cannot remove the earlier report", written[3].display())
        })?;
    }
    folder.keep();
    Ok(())
}
