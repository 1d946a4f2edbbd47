//! `surfmap roughness`: ISO 25178-2 height parameters (Sa, Sq, Sp, Sv, Sz, Ssk, Sku) of a height
//! map (`.npy` float32/float64 or CSV) after least-squares plane levelling; prints the JSON and
//! optionally writes it to a file.

use std::path::PathBuf;

use anyhow::Context;

use surfmap::roughness::{roughness, HeightMap};

/// Unit of the stored heights.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum HeightUnit {
    /// Nanometres.
    Nm,
    /// Micrometres (the default).
    Um,
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

impl HeightUnit {
    fn to_um(self) -> f64 {
        match self {
            HeightUnit::Nm => 1e-3,
            HeightUnit::Um => 1.0,
            HeightUnit::Mm => 1e3,
            HeightUnit::M => 1e6,
        }
    }
}

/// Arguments of `surfmap roughness`.
#[derive(clap::Args)]
pub struct Args {
    /// Height map: a 2-D .npy (float32/float64, rows × cols) or a .csv (one row per line); NaN =
    /// not measured.
    #[arg(long)]
    pub height: PathBuf,
    /// Sampling distance between neighbouring points, micrometres (same in x and y).
    #[arg(long = "spacing-um")]
    pub spacing_um: f64,
    /// Unit of the stored heights.
    #[arg(long = "height-unit", value_enum, default_value = "um")]
    pub height_unit: HeightUnit,
    /// Write the parameters as JSON here as well as printing them.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.spacing_um.is_finite() && args.spacing_um > 0.0) {
        anyhow::bail!(
            "--spacing-um {} must be a positive number of micrometres",
            args.spacing_um
        );
    }
    super::outputs::check(
        &[("--out", args.out.as_deref())],
        &[("--height", Some(&args.height))],
    )?;
    let map = HeightMap::read(&args.height, args.height_unit.to_um())?;
    let r =
        roughness(&map, args.spacing_um).with_context(|| format!("{}", args.height.display()))?;
    if let Some(out) = &args.out {
        surfmap::atomic::write_json(out, &r)?;
    }
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}
