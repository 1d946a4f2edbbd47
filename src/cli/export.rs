//! `surfmap export --map MAP --ply OUT.ply [--report OUT.json]`: the map as a PLY point cloud
//! (binary little-endian, or ASCII with `--ascii`), the per-class area report as JSON and CSV, and
//! pictures of the main views coloured by class and by confidence (`--pictures DIR`).

use std::path::PathBuf;

use anyhow::bail;
use surfmap::export::{picture, ply, surfel_table, AreaReport};
use surfmap::map::SurfelMap;

/// Arguments of `surfmap export`.
#[derive(clap::Args)]
pub struct Args {
    /// The map file.
    #[arg(long)]
    map: PathBuf,
    /// PLY output.
    #[arg(long)]
    ply: Option<PathBuf>,
    /// Write ASCII PLY instead of binary little-endian.
    #[arg(long)]
    ascii: bool,
    /// Area report (JSON); a CSV with the same stem is written beside it unless --csv is given.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Per-class CSV table.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Surfels whose max posterior is below this count as uncertain.
    #[arg(long, default_value_t = 0.9)]
    uncertain_below: f64,
    /// Folder for the PNG pictures (class and confidence, front/top/side views).
    #[arg(long)]
    pictures: Option<PathBuf>,
    /// Width of the pictures, pixels.
    #[arg(long, default_value_t = 1000)]
    picture_width: usize,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.ply.is_none() && args.report.is_none() && args.csv.is_none() && args.pictures.is_none()
    {
        bail!("nothing to export: give --ply, --report, --csv or --pictures");
    }
    if !(args.uncertain_below > 0.0 && args.uncertain_below <= 1.0) {
        bail!(
            "--uncertain-below {} must be in (0, 1]",
            args.uncertain_below
        );
    }
    let map = SurfelMap::read(&args.map)?;
    let rows = surfel_table(&map);
    if let Some(p) = &args.ply {
        let format = if args.ascii {
            ply::PlyFormat::Ascii
        } else {
            ply::PlyFormat::BinaryLittleEndian
        };
        ply::write(p, &rows, map.classes(), format)?;
        println!("{}: {} surfels", p.display(), rows.len());
    }
    let report = AreaReport::new(&map, &rows, args.uncertain_below);
    if let Some(p) = &args.report {
        report.write_json(p)?;
        println!("{}", p.display());
    }
    let csv = args
        .csv
        .clone()
        .or_else(|| args.report.as_ref().map(|p| p.with_extension("csv")));
    if let Some(p) = &csv {
        report.write_csv(p)?;
        println!("{}", p.display());
    }
    if let Some(dir) = &args.pictures {
        let files = picture::write_all(
            dir,
            &rows,
            map.classes(),
            map.config().cell_size_m,
            args.picture_width,
        )?;
        println!("{}: {} pictures", dir.display(), files.len());
    }
    println!(
        "{:<12} {:>10} {:>7} {:>10} {:>14}",
        "class", "area m²", "share", "mean conf", "uncertain m²"
    );
    for c in &report.classes {
        println!(
            "{:<12} {:>10.4} {:>6.1}% {:>10.3} {:>14.4}",
            c.class,
            c.area_m2,
            100.0 * c.share,
            c.mean_confidence,
            c.uncertain_area_m2
        );
    }
    println!(
        "observed {:.4} m² in {} surfels from {} frames; uncertain (max posterior < {}) {:.4} m²",
        report.observed_area_m2,
        report.surfels,
        report.frames,
        report.uncertain_threshold,
        report.uncertain_area_m2
    );
    Ok(())
}
