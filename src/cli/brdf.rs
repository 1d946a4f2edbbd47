//! `surfmap brdf`: photometric-stereo normals, per-pixel Ashikhmin–Shirley fit, K-means classes
//! and the n_y − n_x map of an image stack (paper 2, section 3.2); writes the output folder of
//! [`surfmap::brdf::outputs`].

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use surfmap::brdf::classes::classify;
use surfmap::brdf::kmeans::KMeansOptions;
use surfmap::brdf::outputs::{write_outputs, BrdfReport};
use surfmap::brdf::stack::Channel;
use surfmap::brdf::truth::{compare, read_truth};
use surfmap::brdf::{
    fit_stack_with_progress, read_stack, FitOptions, PointOptions, StackFitOptions, StackOptions,
    ViewModel,
};

/// View-vector model.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum View {
    /// Pinhole rays from camera.json.
    Pinhole,
    /// Parallel to the optical axis.
    Orthographic,
}

/// Image channel.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ChannelArg {
    /// Rec. 709 luminance of RGB images.
    Luminance,
    /// Red.
    Red,
    /// Green.
    Green,
    /// Blue.
    Blue,
}

/// Arguments of `surfmap brdf`.
#[derive(clap::Args)]
pub struct Args {
    /// Stack folder (camera.json, lights.json, images).
    #[arg(long)]
    pub stack: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of K-means classes.
    #[arg(long, default_value_t = 4)]
    pub classes: usize,
    /// Leave out these light images (faulty LEDs), in addition to lights.json's "exclude".
    #[arg(long)]
    pub exclude: Vec<String>,
    /// View vectors.
    #[arg(long, value_enum, default_value = "pinhole")]
    pub view: View,
    /// Fit every n-th pixel in x and y.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Starting points of the fit per pixel.
    #[arg(long, default_value_t = 3)]
    pub starts: usize,
    /// Image channel of RGB images.
    #[arg(long, value_enum, default_value = "luminance")]
    pub channel: ChannelArg,
    /// Samples at or below this value (full scale 1, dark subtracted) are shadowed.
    #[arg(long = "shadow-threshold", default_value_t = 0.005)]
    pub shadow_threshold: f64,
    /// Illuminated-pixel mask threshold on all_on − dark (full scale 1).
    #[arg(long = "mask-threshold", default_value_t = 0.02)]
    pub mask_threshold: f64,
    /// Depth of the surface for near-field lights, metres (overrides lights.json).
    #[arg(long = "working-distance-m")]
    pub working_distance_m: Option<f64>,
    /// Keep the plain photometric-stereo normal (no joint refinement with the BRDF).
    #[arg(long = "no-normal-refinement")]
    pub no_normal_refinement: bool,
    /// Seed of the random starts and of K-means.
    #[arg(long, default_value_t = 0x5EED)]
    pub seed: u64,
    /// Folder with simulator truth (truth_params.npy, truth_normals.npy, truth_regions.png):
    /// adds the accuracy, the adjusted and plain Rand index of the classes and the largest
    /// class's share to report.json (the adjusted index is null, with a reason, when the truth
    /// has a single region).
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.classes == 0 || args.classes > 254 {
        anyhow::bail!("--classes {} must be 1–254", args.classes);
    }
    if args.starts == 0 || args.starts > 16 {
        anyhow::bail!("--starts {} must be 1–16", args.starts);
    }
    if let Some(w) = args.working_distance_m {
        if !(w.is_finite() && w > 0.0) {
            anyhow::bail!("--working-distance-m {w} must be a positive number");
        }
    }
    for (name, v) in [
        ("--shadow-threshold", args.shadow_threshold),
        ("--mask-threshold", args.mask_threshold),
    ] {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            anyhow::bail!("{name} {v} must be in [0, 1) (full scale 1)");
        }
    }
    if args.out.is_file() {
        anyhow::bail!(
            "{}: cannot write --out: it is a file, not a folder",
            args.out.display()
        );
    }
    let channel = match args.channel {
        ChannelArg::Luminance => Channel::Luminance,
        ChannelArg::Red => Channel::Red,
        ChannelArg::Green => Channel::Green,
        ChannelArg::Blue => Channel::Blue,
    };
    let stack = read_stack(
        &args.stack,
        &StackOptions {
            channel,
            exclude: args.exclude.clone(),
            mask_threshold: Some(args.mask_threshold),
        },
    )?;
    let truth = match &args.truth {
        Some(dir) => Some(read_truth(dir)?),
        None => None,
    };
    let opts = StackFitOptions {
        point: PointOptions {
            fit: FitOptions {
                starts: args.starts,
                seed: args.seed,
                ..FitOptions::default()
            },
            refine_normal: !args.no_normal_refinement,
            ..PointOptions::default()
        },
        view: match args.view {
            View::Pinhole => ViewModel::Pinhole,
            View::Orthographic => ViewModel::Orthographic,
        },
        every: args.every,
        shadow_threshold: args.shadow_threshold,
        working_distance_m: args.working_distance_m,
    };
    let started = Instant::now();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} pixels fitted {elapsed_precise} eta {eta}",
        )
        .expect("valid template"),
    );
    let fit = fit_stack_with_progress(&stack, &opts, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let fit = fit?;
    let seconds = started.elapsed().as_secs_f64();
    let classes = classify(
        &fit,
        &KMeansOptions {
            k: args.classes,
            seed: args.seed,
            ..KMeansOptions::default()
        },
    )?;
    let comparison = match &truth {
        Some(t) => Some(
            compare(&fit, Some(&classes), t)
                .with_context(|| format!("{}", args.truth.as_ref().unwrap().display()))?,
        ),
        None => None,
    };
    let report = BrdfReport::new(&stack, &fit, &opts, &classes, seconds, comparison);
    let folder = super::outputs::OutputFolder::create(&args.out, "--out")?;
    write_outputs(&args.out, &fit, &classes, &report)?;
    folder.keep();
    println!(
        "fitted {} of {} selected pixels ({} lights) in {:.2} s; median RMS error {:.2e}, \
         repeatability {:.2}; wrote {}",
        report.pixels_fitted,
        report.pixels_selected,
        report.lights_used,
        seconds,
        report.residual_rms.median,
        report.repeatability_mean,
        args.out.display()
    );
    if let Some(t) = &report.truth {
        let ari = match (t.adjusted_rand_index, &t.adjusted_rand_index_reason) {
            (Some(a), _) => format!("{a:.4}"),
            (None, Some(why)) => format!("not given ({why})"),
            (None, None) => "not given".to_string(),
        };
        let split = match (t.rand_index, t.largest_class_fraction) {
            (Some(ri), Some(f)) => format!(
                "; Rand index {ri:.4}, largest class {:.1} % of the classified pixels",
                100.0 * f
            ),
            _ => String::new(),
        };
        println!(
            "truth: normal error median {:.3}°, adjusted Rand index {ari}{split}",
            t.normal_error_deg.median
        );
    }
    Ok(())
}
