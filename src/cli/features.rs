//! `surfmap features`: one per-pixel feature image of a frame — K_d (needs `--light`), linear
//! RGB, CIE a*b* or the PCA normal — as an H×W×C float32 NumPy `.npy`, NaN where undefined.

use std::path::PathBuf;

use surfmap::features::{self, FeatureParams};
use surfmap::{FeatureKind, Frame, LightSource};

/// Arguments of `surfmap features`.
#[derive(clap::Args)]
pub struct Args {
    /// Frame folder (rgb.png, depth.png, camera.json).
    #[arg(long)]
    pub frame: PathBuf,
    /// Feature: kd (3 channels), rgb (3), ab (2) or normal (3).
    #[arg(long, value_parser = parse_kind)]
    pub kind: FeatureKind,
    /// Light calibration written by `surfmap calibrate` (needed for kd).
    #[arg(long)]
    pub light: Option<PathBuf>,
    /// Output .npy file (float32, H×W×C).
    #[arg(long)]
    pub out: PathBuf,
    /// Half-size of the PCA normal window in pixels (window (2r+1)²).
    #[arg(long = "window-radius", default_value_t = FeatureParams::default().normals.window_radius)]
    pub window_radius: usize,
    /// Smallest cos θ_i at which K_d is trusted.
    #[arg(long = "min-cos-incidence", default_value_t = FeatureParams::default().kd.min_cos_incidence)]
    pub min_cos_incidence: f64,
    /// Smallest signal-to-noise ratio of the colour vector at which K_d is trusted (0 = no limit).
    #[arg(long = "min-snr", default_value_t = FeatureParams::default().kd.min_snr)]
    pub min_snr: f64,
    /// Photo-electrons per DN of the colour sensor (its shot noise; EMVA 1288 data sheet).
    #[arg(long = "electrons-per-dn", default_value_t = FeatureParams::default().kd.noise.electrons_per_dn)]
    pub electrons_per_dn: f64,
    /// Read noise of the colour sensor, DN.
    #[arg(long = "read-noise-dn", default_value_t = FeatureParams::default().kd.noise.read_noise_dn)]
    pub read_noise_dn: f64,
}

fn parse_kind(s: &str) -> Result<FeatureKind, String> {
    s.parse::<FeatureKind>().map_err(|e| e.to_string())
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.window_radius == 0 || args.window_radius > 64 {
        anyhow::bail!(
            "--window-radius {} must be between 1 and 64 pixels",
            args.window_radius
        );
    }
    if !(0.0..1.0).contains(&args.min_cos_incidence) {
        anyhow::bail!(
            "--min-cos-incidence {} must be in [0, 1)",
            args.min_cos_incidence
        );
    }
    if !(args.min_snr.is_finite() && args.min_snr >= 0.0) {
        anyhow::bail!("--min-snr {} must be a number ≥ 0", args.min_snr);
    }
    if !(args.electrons_per_dn.is_finite() && args.electrons_per_dn > 0.0) {
        anyhow::bail!("--electrons-per-dn {} must be > 0", args.electrons_per_dn);
    }
    if !(args.read_noise_dn.is_finite() && args.read_noise_dn >= 0.0) {
        anyhow::bail!("--read-noise-dn {} must be ≥ 0", args.read_noise_dn);
    }
    if args.kind.needs_light() && args.light.is_none() {
        anyhow::bail!(
            "--kind kd needs --light light.json (the light position from `surfmap calibrate`)"
        );
    }
    let frame_files = super::outputs::frame_files(&args.frame);
    let mut inputs: Vec<super::outputs::Named> = frame_files
        .iter()
        .map(|p| ("--frame", Some(p.as_path())))
        .collect();
    inputs.push(("--light", args.light.as_deref()));
    super::outputs::check(&[("--out", Some(&args.out))], &inputs)?;
    let light = match (&args.light, args.kind.needs_light()) {
        (Some(p), true) => Some(LightSource::read(p)?),
        _ => None,
    };
    let frame = Frame::read(&args.frame)?;
    let mut params = FeatureParams::default();
    params.normals.window_radius = args.window_radius;
    params.normals.exact_radius = params.normals.exact_radius.min(args.window_radius);
    params.kd.min_cos_incidence = args.min_cos_incidence;
    params.kd.min_snr = args.min_snr;
    params.kd.noise.electrons_per_dn = args.electrons_per_dn;
    params.kd.noise.read_noise_dn = args.read_noise_dn;
    let image = features::compute(&frame, args.kind, light.as_ref(), &params)?;
    image.write_npy(&args.out)?;
    let defined = (0..image.width * image.height)
        .filter(|&i| image.is_defined(i))
        .count();
    println!(
        "{} {}x{}x{}: {defined} of {} pixels defined; wrote {}",
        args.kind,
        image.height,
        image.width,
        image.channels,
        image.width * image.height,
        args.out.display()
    );
    Ok(())
}
