//! `surfmap calibrate`: locate the near-field light from one frame of a glossy plane (paper 1,
//! eqs. 5–9) and write the calibration record `light.json` (`{"position_m":[x,y,z], "residual":
//! ..., "saturated_pixels": ..., "diffuse_pixels": ..., ...}`), the light in the camera optical
//! frame in metres.

use std::path::PathBuf;

use surfmap::reflectance::{calibrate_light, CalibrationParams};
use surfmap::Frame;

/// Arguments of `surfmap calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Frame folder (rgb.png, depth.png, camera.json) of a glossy plane showing the highlight.
    #[arg(long)]
    pub frame: PathBuf,
    /// Where to write the calibration (light.json).
    #[arg(long)]
    pub out: PathBuf,
    /// T_s: grey level (0–255, mean of R, G, B) at or above which a pixel is in the highlight.
    #[arg(long = "saturation-threshold", default_value_t = CalibrationParams::default().saturation_threshold)]
    pub saturation_threshold: f64,
    /// T_r: grey level below which a plane pixel counts as diffuse.
    #[arg(long = "diffuse-threshold", default_value_t = CalibrationParams::default().diffuse_threshold)]
    pub diffuse_threshold: f64,
    /// Diffuse pixels darker than this grey level are not used.
    #[arg(long = "min-diffuse-level", default_value_t = CalibrationParams::default().min_diffuse_level)]
    pub min_diffuse_level: f64,
    /// RANSAC inlier distance from the plane, millimetres.
    #[arg(long = "plane-threshold-mm", default_value_t = CalibrationParams::default().ransac.inlier_threshold_m * 1e3)]
    pub plane_threshold_mm: f64,
    /// Seed of RANSAC's sampling.
    #[arg(long, default_value_t = CalibrationParams::default().ransac.seed)]
    pub seed: u64,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, v) in [
        ("--saturation-threshold", args.saturation_threshold),
        ("--diffuse-threshold", args.diffuse_threshold),
        ("--min-diffuse-level", args.min_diffuse_level),
    ] {
        if !(0.0..=255.0).contains(&v) {
            anyhow::bail!("{name} {v} must be a grey level between 0 and 255");
        }
    }
    if !(args.plane_threshold_mm.is_finite() && args.plane_threshold_mm > 0.0) {
        anyhow::bail!(
            "--plane-threshold-mm {} must be a positive distance",
            args.plane_threshold_mm
        );
    }
    if args.diffuse_threshold > args.saturation_threshold {
        anyhow::bail!(
            "--diffuse-threshold {} must not be above --saturation-threshold {} (a highlight pixel would count as diffuse)",
            args.diffuse_threshold,
            args.saturation_threshold
        );
    }
    let frame_files = super::outputs::frame_files(&args.frame);
    let inputs: Vec<super::outputs::Named> = frame_files
        .iter()
        .map(|p| ("--frame", Some(p.as_path())))
        .collect();
    super::outputs::check(&[("--out", Some(&args.out))], &inputs)?;
    let mut params = CalibrationParams {
        saturation_threshold: args.saturation_threshold,
        diffuse_threshold: args.diffuse_threshold,
        min_diffuse_level: args.min_diffuse_level,
        ..Default::default()
    };
    params.ransac.inlier_threshold_m = args.plane_threshold_mm * 1e-3;
    params.ransac.seed = args.seed;
    let frame = Frame::read(&args.frame)?;
    let cal = calibrate_light(&frame, &params)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.frame.display()))?;
    cal.write(&args.out)?;
    let p = cal.position_m;
    println!(
        "light at ({:.4}, {:.4}, {:.4}) m in the camera optical frame; residual {:.4}; \
         highlight {} px at ({:.1}, {:.1}); {} diffuse px; plane rms {:.2} mm; wrote {}",
        p[0],
        p[1],
        p[2],
        cal.residual,
        cal.saturated_pixels,
        cal.highlight_pixel[0],
        cal.highlight_pixel[1],
        cal.diffuse_pixels,
        cal.plane_rms_m * 1e3,
        args.out.display()
    );
    Ok(())
}
