//! `surfmap train`: train the per-pixel SVM classifier (paper 1, section II.E) on frame folders,
//! or import a plain LIBSVM model; writes `model.json`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use surfmap::classify::{
    self, FeatureScaling, KernelChoice, ParameterSource, PixelClasses, ScalingChoice, SurfaceModel,
    TrainOptions, TrainingSet,
};
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::{Frame, LightSource};

/// Arguments of `surfmap train`.
#[derive(clap::Args)]
pub struct Args {
    /// Feature to classify: kd, rgb or ab.
    #[arg(long)]
    pub features: FeatureKind,
    /// Class names, comma separated (class i = label i in labels.png).
    #[arg(long, value_delimiter = ',', required = true)]
    pub classes: Vec<String>,
    /// Training frame folder, `DIR` (its labels.png gives the classes, 255 ignored) or
    /// `DIR:CLASS` (every pixel with depth is CLASS). Repeat for more frames.
    #[arg(long = "train", value_name = "DIR[:CLASS]")]
    pub train: Vec<String>,
    /// Light position (light.json from `surfmap calibrate`); needed for kd.
    #[arg(long)]
    pub light: Option<PathBuf>,
    /// Use every n-th pixel along rows and columns (paper: 10).
    #[arg(long, default_value_t = 10)]
    pub stride: usize,
    /// Output model file.
    #[arg(long)]
    pub out: PathBuf,
    /// SVM kernel: rbf or linear.
    #[arg(long, default_value = "rbf")]
    pub kernel: KernelChoice,
    /// Soft-margin C (default: cross-validated grid search).
    #[arg(long = "c")]
    pub c: Option<f64>,
    /// RBF γ (default: cross-validated grid search).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Feature scaling before the SVM: none (paper) or min-max.
    #[arg(long, default_value = "none")]
    pub scaling: ScalingChoice,
    /// Most samples the grid search cross-validates on (stratified subset).
    #[arg(long, default_value_t = 1200)]
    pub search_samples: usize,
    /// Import this plain LIBSVM model (svm-train -b 1) instead of training; the i-th smallest
    /// LIBSVM label becomes the i-th class of --classes.
    #[arg(long, conflicts_with_all = ["train", "stride", "kernel", "c", "gamma", "scaling", "search_samples"])]
    pub libsvm_model: Option<PathBuf>,
    /// Also write the SVM as a plain LIBSVM model file.
    #[arg(long)]
    pub export_libsvm: Option<PathBuf>,
}

/// One `--train` argument, resolved.
struct TrainFrame {
    dir: PathBuf,
    class: Option<usize>,
}

fn parse_train(arg: &str, classes: &[String]) -> anyhow::Result<TrainFrame> {
    if Path::new(arg).is_dir() {
        return Ok(TrainFrame {
            dir: arg.into(),
            class: None,
        });
    }
    match arg.rsplit_once(':') {
        Some((dir, name)) if !name.is_empty() && !name.contains('/') => {
            let class = classes.iter().position(|c| c == name).with_context(|| {
                format!(
                    "--train {arg}: class '{name}' is not one of --classes ({})",
                    classes.join(",")
                )
            })?;
            Ok(TrainFrame {
                dir: dir.into(),
                class: Some(class),
            })
        }
        _ => Ok(TrainFrame {
            dir: arg.into(),
            class: None,
        }),
    }
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let classes: Vec<String> = args.classes.iter().map(|c| c.trim().to_string()).collect();
    if classes.len() < 2 || classes.iter().any(|c| c.is_empty()) {
        bail!(
            "--classes needs at least two non-empty names, got '{}'",
            args.classes.join(",")
        );
    }
    for (i, c) in classes.iter().enumerate() {
        if classes[..i].contains(c) {
            bail!("--classes names '{c}' twice");
        }
    }
    if args.stride == 0 {
        bail!("--stride must be at least 1");
    }
    if matches!(args.features, FeatureKind::Normal) {
        bail!("--features normal is not a surface-type feature; use kd, rgb or ab");
    }
    check_paths(&args)?;
    let model = match &args.libsvm_model {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let svm = SurfaceModel::parse_libsvm_text(&text, path)?;
            let m = SurfaceModel::from_libsvm(
                svm,
                args.features,
                classes.clone(),
                FeatureScaling::None,
                path,
            )?;
            println!(
                "imported {} ({} support vectors, {} classes)",
                path.display(),
                m.svm.sv.len(),
                m.classes.len()
            );
            m
        }
        None => train_from_frames(&args, &classes)?,
    };
    model.write(&args.out)?;
    if let Some(path) = &args.export_libsvm {
        surfmap::atomic::write_bytes(path, model.libsvm_text()?.as_bytes())?;
        println!("wrote LIBSVM model {}", path.display());
    }
    println!(
        "wrote {} in {:.1} s",
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The outputs must be new files, none of them an input (a frame's file, the light, the LIBSVM
/// model), and their folders must exist: checked before any training.
fn check_paths(args: &Args) -> anyhow::Result<()> {
    let dirs: Vec<PathBuf> = args
        .train
        .iter()
        .map(|a| match a.rsplit_once(':') {
            Some((dir, name)) if !Path::new(a).is_dir() && !name.contains('/') => dir.into(),
            _ => PathBuf::from(a),
        })
        .collect();
    let files: Vec<PathBuf> = dirs
        .iter()
        .flat_map(|d| super::outputs::frame_files(d))
        .collect();
    let mut inputs: Vec<super::outputs::Named> = files
        .iter()
        .map(|p| ("--train", Some(p.as_path())))
        .collect();
    inputs.push(("--light", args.light.as_deref()));
    inputs.push(("--libsvm-model", args.libsvm_model.as_deref()));
    super::outputs::check(
        &[
            ("--out", Some(&args.out)),
            ("--export-libsvm", args.export_libsvm.as_deref()),
        ],
        &inputs,
    )
}

fn train_from_frames(args: &Args, classes: &[String]) -> anyhow::Result<SurfaceModel> {
    if args.train.is_empty() {
        bail!("no training frames: give --train DIR[:CLASS] (or --libsvm-model FILE)");
    }
    let frames: Vec<TrainFrame> = args
        .train
        .iter()
        .map(|a| parse_train(a, classes))
        .collect::<anyhow::Result<_>>()?;
    let light = args.light.as_deref().map(LightSource::read).transpose()?;
    let mut set = TrainingSet::new(args.features.channels());
    let mut size: Option<[u32; 2]> = None;
    let params = FeatureParams::default();
    for tf in &frames {
        let frame = Frame::read(&tf.dir)?;
        let this = [frame.camera.width, frame.camera.height];
        match size {
            Some(s) if s != this && args.features == FeatureKind::Kd => bail!(
                "{}: frame is {}x{} but the first training frame is {}x{}; kd training frames must come from one camera",
                tf.dir.display(), this[0], this[1], s[0], s[1]
            ),
            None => size = Some(this),
            _ => {}
        }
        let obs = surfmap::single_view::observe(&frame, light.as_ref(), args.features, &params)
            .with_context(|| format!("{}", tf.dir.display()))?;
        let pixel_classes = match tf.class {
            Some(c) => PixelClasses::All(c),
            None => match &frame.labels {
                Some(l) => {
                    check_labels(l, classes, &tf.dir)?;
                    PixelClasses::Labels(l)
                }
                None => bail!(
                    "{}: no labels.png; give the class as --train {}:CLASS",
                    tf.dir.display(),
                    tf.dir.display()
                ),
            },
        };
        let n = set.add_frame(&obs.features, pixel_classes, classes.len(), args.stride);
        println!("{}: {n} training pixels", tf.dir.display());
    }
    let options = TrainOptions {
        kernel: args.kernel,
        c: args.c,
        gamma: args.gamma,
        scaling: args.scaling,
        search_samples: args.search_samples,
        stride: args.stride,
        frames: args.train.clone(),
        ..Default::default()
    };
    let mut model = classify::train(&set, args.features, classes, &options)?;
    model.image_size = size;
    if let ParameterSource::GridSearch {
        cv_accuracy,
        folds,
        samples,
    } = model.hyper.source
    {
        println!(
            "grid search: C = {}, gamma = {:.4} ({folds}-fold CV accuracy {:.2} % on {samples} samples)",
            model.hyper.c,
            model.hyper.gamma,
            cv_accuracy * 100.0
        );
    }
    println!(
        "trained {} SVM on {} pixels {:?}: {} support vectors, resubstitution accuracy {:.2} %",
        args.features,
        set.len(),
        set.counts(classes.len()),
        model.svm.sv.len(),
        model.training.resubstitution_accuracy.unwrap_or(f64::NAN) * 100.0
    );
    Ok(model)
}

/// Every label of a training frame's labels.png must be a class index of `--classes` or 255
/// (ignored): a label beyond the list would otherwise be dropped without a word.
fn check_labels(
    labels: &surfmap::frame::LabelImage,
    classes: &[String],
    dir: &std::path::Path,
) -> anyhow::Result<()> {
    let mut beyond = std::collections::BTreeMap::<u8, usize>::new();
    for &l in &labels.data {
        if l != surfmap::frame::IGNORE_LABEL && l as usize >= classes.len() {
            *beyond.entry(l).or_default() += 1;
        }
    }
    if let Some((&l, &n)) = beyond.iter().next() {
        bail!(
            "{}: label {l} ({n} pixels{}) is not a class index of --classes ({} classes, 0–{}; 255 marks ignored pixels)",
            dir.join("labels.png").display(),
            if beyond.len() > 1 {
                format!(", and {} other labels", beyond.len() - 1)
            } else {
                String::new()
            },
            classes.len(),
            classes.len() - 1
        );
    }
    Ok(())
}
