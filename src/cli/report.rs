//! `surfmap report --map MAP --out report.html [--views views.json]`: the self-contained HTML
//! inspection report of a map (summary, area per surface type, interactive 3D view, pictures,
//! where to look next, provenance, and the per-surfel reflectance-model fit per surface type) for
//! people who do not run CloudCompare or ROS.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::map::SurfelMap;
use surfmap::report::{self, MapReportOptions};

/// Arguments of `surfmap report`.
#[derive(clap::Args)]
pub struct Args {
    /// The map file.
    #[arg(long)]
    map: PathBuf,
    /// The HTML file to write.
    #[arg(long)]
    out: PathBuf,
    /// Planned next views (`views.json` of `surfmap plan`) to list and draw.
    #[arg(long)]
    views: Option<PathBuf>,
    /// Name of the structure for the title (default: the map file's name).
    #[arg(long)]
    structure: Option<String>,
    /// Surfels whose max posterior is below this count as uncertain (as in `surfmap export`).
    #[arg(long, default_value_t = 0.9)]
    uncertain_below: f64,
    /// At most this many surfels are drawn in the 3D view (a uniform subset; the table uses all).
    #[arg(long, default_value_t = report::DEFAULT_MAX_DISPLAY_POINTS)]
    max_points: usize,
    /// Width of the pictures of the main views, pixels (0: none).
    #[arg(long, default_value_t = 900)]
    picture_width: usize,
    /// The per-surfel BRDF fit (as in `surfmap export`).
    #[command(flatten)]
    brdf: super::export::BrdfArgs,
}

/// This process's command line, with arguments quoted where a shell would need it.
fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.uncertain_below > 0.0 && args.uncertain_below <= 1.0) {
        bail!(
            "--uncertain-below {} must be in (0, 1]",
            args.uncertain_below
        );
    }
    if args.max_points == 0 {
        bail!("--max-points must be at least 1");
    }
    if args.picture_width > 0 {
        surfmap::export::picture::check_width(args.picture_width).context("--picture-width")?;
    }
    super::outputs::check(
        &[("--out", Some(&args.out))],
        &[
            ("--map", Some(&args.map)),
            ("--views", args.views.as_deref()),
            ("--light", args.brdf.light.as_deref()),
        ],
    )?;
    let brdf = args.brdf.settings()?;
    let t = std::time::Instant::now();
    let map = SurfelMap::read(&args.map)?;
    let planned_views = match &args.views {
        Some(p) => report::read_views(p)?,
        None => Vec::new(),
    };
    let structure = args.structure.clone().unwrap_or_else(|| {
        args.map
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "structure".into())
    });
    let opts = MapReportOptions {
        structure,
        uncertain_below: args.uncertain_below,
        max_display_points: args.max_points,
        picture_width: args.picture_width,
        planned_views,
        command_lines: vec![command_line()],
        brdf,
    };
    let data = report::report_from_map(&map, &opts)?;
    report::write_report(&args.out, &data)?;
    let size = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    println!(
        "{}: {} surfels ({} drawn), {:.4} m² observed, {} uncertain regions, {} planned views, {:.1} MB, {:.2} s",
        args.out.display(),
        data.summary.surfel_count,
        data.points.len(),
        data.summary.observed_area_m2,
        data.regions.len(),
        data.planned_views.len(),
        size as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
