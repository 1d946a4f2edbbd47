//! `surfmap simulate stack`: render an image stack of the 42-LED hemisphere over a sample with
//! known, region-wise Ashikhmin–Shirley parameters, plus the truth files (see
//! [`surfmap::sim::stack`]).

use std::path::PathBuf;

use surfmap::brdf::BrdfParams;
use surfmap::sim::stack::{default_materials, render_stack, write_stack, StackSimConfig};

/// Arguments of `surfmap simulate stack`.
#[derive(clap::Args)]
pub struct Args {
    /// Output stack folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Image width, pixels.
    #[arg(long, default_value_t = 96)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 72)]
    pub height: u32,
    /// Number of regions (Voronoi cells; materials repeat after 4).
    #[arg(long, default_value_t = 4)]
    pub regions: usize,
    /// Radius of the spherical sample surface, millimetres; 0 = flat.
    #[arg(long = "curvature-radius-mm", default_value_t = 50.0)]
    pub curvature_radius_mm: f64,
    /// Depth of the sample apex, millimetres.
    #[arg(long = "working-distance-mm", default_value_t = 125.0)]
    pub working_distance_mm: f64,
    /// Field of view at the working distance, millimetres.
    #[arg(long = "fov-mm", default_value_t = 12.0)]
    pub fov_mm: f64,
    /// Light intensity (pixel value of a white Lambertian surface facing the light).
    #[arg(long, default_value_t = 0.5)]
    pub intensity: f64,
    /// Relative Gaussian noise σ.
    #[arg(long = "noise-relative", default_value_t = 0.005)]
    pub noise_relative: f64,
    /// Absolute Gaussian noise σ (full scale 1).
    #[arg(long = "noise-absolute", default_value_t = 0.001)]
    pub noise_absolute: f64,
    /// Bit depth of the PNGs (8 or 16).
    #[arg(long = "bit-depth", default_value_t = 16)]
    pub bit_depth: u8,
    /// Write RGB PNGs (equal channels) instead of grey.
    #[arg(long)]
    pub rgb: bool,
    /// Near-field point LEDs (lights.json gets position_m) instead of collimated light.
    #[arg(long = "near-field")]
    pub near_field: bool,
    /// Render this LED (e.g. led_b3) at 20 % intensity, like the paper's defective module.
    #[arg(long)]
    pub faulty: Option<String>,
    /// A material `R_S,R_D,N_X,N_Y` (R_s, R_d in [0, 1], lobe exponents ≥ 0); repeat for
    /// several, region r gets material r mod their number. Default: four materials (matte,
    /// anisotropic 15/45 and 40/12, semi-gloss).
    #[arg(long = "material", value_name = "R_S,R_D,N_X,N_Y", value_parser = parse_material)]
    pub materials: Vec<BrdfParams>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `R_S,R_D,N_X,N_Y` as a material.
fn parse_material(text: &str) -> Result<BrdfParams, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|f| f.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{text}' is not four numbers R_S,R_D,N_X,N_Y"))?;
    let [rs, rd, nx, ny] = v[..] else {
        return Err(format!("'{text}' is not four numbers R_S,R_D,N_X,N_Y"));
    };
    if !((0.0..=1.0).contains(&rs) && (0.0..=1.0).contains(&rd)) {
        return Err(format!("'{text}': R_s and R_d must be in [0, 1]"));
    }
    if !(nx.is_finite() && ny.is_finite() && nx >= 0.0 && ny >= 0.0) {
        return Err(format!("'{text}': the lobe exponents must be numbers ≥ 0"));
    }
    Ok(BrdfParams { rs, rd, nx, ny })
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, v) in [
        ("--working-distance-mm", args.working_distance_mm),
        ("--fov-mm", args.fov_mm),
        ("--intensity", args.intensity),
    ] {
        if !(v.is_finite() && v > 0.0) {
            anyhow::bail!("{name} {v} must be a positive number");
        }
    }
    for (name, v) in [
        ("--noise-relative", args.noise_relative),
        ("--noise-absolute", args.noise_absolute),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            anyhow::bail!("{name} {v} must be 0 or a positive σ");
        }
    }
    if !(args.curvature_radius_mm.is_finite() && args.curvature_radius_mm >= 0.0) {
        anyhow::bail!("--curvature-radius-mm must be 0 (flat) or positive");
    }
    let cfg = StackSimConfig {
        width: args.width,
        height: args.height,
        field_of_view_m: args.fov_mm * 1e-3,
        working_distance_m: args.working_distance_mm * 1e-3,
        curvature_radius_m: (args.curvature_radius_mm > 0.0)
            .then_some(args.curvature_radius_mm * 1e-3),
        regions: args.regions,
        materials: if args.materials.is_empty() {
            default_materials()
        } else {
            args.materials
        },
        intensity: args.intensity,
        noise_relative: args.noise_relative,
        noise_absolute: args.noise_absolute,
        bit_depth: args.bit_depth,
        rgb: args.rgb,
        near_field: args.near_field,
        faulty: args.faulty.map(|n| (n, 0.2)),
        seed: args.seed,
        ..StackSimConfig::default()
    };
    let stack = render_stack(&cfg)?;
    let folder = super::outputs::OutputFolder::create(&args.out, "--out")?;
    write_stack(&args.out, &cfg, &stack)?;
    folder.keep();
    println!(
        "wrote {} light images ({}x{}, {} regions) and truth to {}",
        stack.images.len(),
        cfg.width,
        cfg.height,
        cfg.regions,
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn materials_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse_material("0.2, 0.3,15,45"),
            Ok(BrdfParams {
                rs: 0.2,
                rd: 0.3,
                nx: 15.0,
                ny: 45.0
            })
        );
        for (text, needle) in [
            ("0.2,0.3,15", "four numbers"),
            ("0.2,0.3,15,45,1", "four numbers"),
            ("0.2,x,15,45", "four numbers"),
            ("1.2,0.3,15,45", "[0, 1]"),
            ("0.2,0.3,-1,45", "≥ 0"),
            ("0.2,0.3,15,inf", "≥ 0"),
        ] {
            let err = parse_material(text).unwrap_err();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
