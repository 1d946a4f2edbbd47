//! `surfmap roughness`: ISO 25178-2 parameters of a height map (`.npy` float32/float64 or CSV)
//! after least-squares plane levelling and optional ISO 16610-61 Gaussian S-/L-filtering: the
//! height parameters (Sa, Sq, Sp, Sv, Sz, Ssk, Sku), the texture direction Std, the spatial
//! parameters Sal and Str and the hybrid parameters Sdq and Sdr (`surfmap::roughness::analyse`),
//! and with `--brdf-params` the fitted lobe's direction over the same pixels beside Std (key
//! `lobe`, `surfmap::roughness::lobe`); prints the JSON, optionally writes it and the angular
//! spectrum (CSV) to files.

use std::path::PathBuf;

use anyhow::Context;

use serde::Serialize;

use surfmap::roughness::lobe::{lobe_direction, LobeDirection, LobeExponents};
use surfmap::roughness::{analyse, AngularSpectrum, Filters, HeightMap, Parameters};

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
    /// S-filter: Gaussian low-pass (ISO 16610-61) of this nesting index λs, micrometres; removes
    /// wavelengths shorter than it. Borders mirrored (surfalize's choice), nothing cropped.
    #[arg(long = "s-filter-um")]
    pub s_filter_um: Option<f64>,
    /// L-filter: Gaussian high-pass (ISO 16610-61) of this nesting index λc, micrometres; removes
    /// wavelengths longer than it (after the S-filter; λs < λc). The parameters are computed on
    /// the resulting SL-surface.
    #[arg(long = "l-filter-um")]
    pub l_filter_um: Option<f64>,
    /// Write the parameters as JSON here as well as printing them.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the angular spectrum here as CSV: `angle_deg,relative_power,relative_amplitude`, one
    /// line per 0.5°, angles counter-clockwise from +x (columns) with y up the map (row 0 at the
    /// top), the direction in which the heights vary; each column divided by its maximum. Std is
    /// the angle of the amplitude's maximum. Needs a map without NaN.
    #[arg(long)]
    pub spectrum: Option<PathBuf>,
    /// `params.npy` of `surfmap brdf` on the same pixel grid as the height map (rows × cols × 4:
    /// R_s, R_d, n_x, n_y; NaN where not fitted): print the fitted lobe's direction beside Std
    /// under the key `lobe` (medians of n_x, n_y and of n_diff = n_y − n_x clamped ±200, the
    /// fraction of pixels fitted, the lobe's axis in Std's convention — 0° when n_x < n_y, the
    /// light scattering widely along the columns, 90° when n_x > n_y — and its angle to Std).
    #[arg(long = "brdf-params")]
    pub brdf_params: Option<PathBuf>,
}

/// The printed JSON: the parameters, then the lobe when asked for.
#[derive(Serialize)]
struct Output<'a> {
    #[serde(flatten)]
    parameters: &'a Parameters,
    #[serde(skip_serializing_if = "Option::is_none")]
    lobe: Option<LobeDirection>,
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
        &[
            ("--out", args.out.as_deref()),
            ("--spectrum", args.spectrum.as_deref()),
        ],
        &[
            ("--height", Some(&args.height)),
            ("--brdf-params", args.brdf_params.as_deref()),
        ],
    )?;
    let map = HeightMap::read(&args.height, args.height_unit.to_um())?;
    let exponents = match &args.brdf_params {
        Some(path) => Some(LobeExponents::read(path, map.rows, map.cols)?),
        None => None,
    };
    let filters = Filters {
        s_filter_um: args.s_filter_um,
        l_filter_um: args.l_filter_um,
    };
    let analysis = analyse(&map, args.spacing_um, &filters)
        .with_context(|| format!("{}", args.height.display()))?;
    let spectrum_csv = match (&args.spectrum, &analysis.spectrum) {
        (None, _) => None,
        (Some(path), Some(sp)) => Some((path, spectrum_csv(sp))),
        (Some(_), None) => anyhow::bail!(
            "{}: --spectrum needs a height map without unmeasured (NaN) points",
            args.height.display()
        ),
    };
    let lobe = match &exponents {
        Some(e) => Some(lobe_direction(e, &map, analysis.parameters.std_deg)?),
        None => None,
    };
    let output = Output {
        parameters: &analysis.parameters,
        lobe,
    };
    if let Some(out) = &args.out {
        surfmap::atomic::write_json(out, &output)?;
    }
    if let Some((path, csv)) = spectrum_csv {
        surfmap::atomic::write_bytes(path, csv.as_bytes())?;
    }
    println!("{}", serde_json::to_string_pretty(&output)?);
    Ok(())
}

/// The spectrum as CSV text, each column relative to its maximum.
fn spectrum_csv(sp: &AngularSpectrum) -> String {
    let power = AngularSpectrum::relative(&sp.power);
    let amplitude = AngularSpectrum::relative(&sp.amplitude);
    let mut csv = String::from("angle_deg,relative_power,relative_amplitude\n");
    for ((a, p), m) in sp.angles_deg.iter().zip(&power).zip(&amplitude) {
        csv.push_str(&format!("{a},{p},{m}\n"));
    }
    csv
}
