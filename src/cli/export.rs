//! `surfmap export --map MAP --ply OUT.ply [--report OUT.json]`: the map as a PLY point cloud
//! (binary little-endian, or ASCII with `--ascii`), the per-class area report as JSON and CSV, and
//! pictures of the main views coloured by class and by confidence (`--pictures DIR`), and a ROS 2
//! MCAP log of the surfel cloud and the fused camera poses (`--mcap OUT.mcap`). By default
//! every surfel's Ashikhmin–Shirley parameters are fitted from its reflectance samples (paper 2;
//! rule, tangent frames and light units in `surfmap::brdf::surfel`) and written as extra PLY
//! properties and per-class distributions in the report; `--no-brdf` skips the fit.

use std::path::PathBuf;

use anyhow::{bail, Context};
use surfmap::brdf::surfel::{LightScale, SurfelFitOptions};
use surfmap::export::{
    picture, ply, ros_log, surfel_table, AreaReport, BrdfReport, BrdfSettings, MapBrdf,
};
use surfmap::map::SurfelMap;

/// Options of the per-surfel BRDF fit (shared by `export` and `report`).
#[derive(clap::Args, Debug, Clone)]
pub struct BrdfArgs {
    /// Do not fit the per-surfel BRDF (faster; `export`: no brdf_* PLY properties and no `brdf`
    /// key in the area report; `report`: no reflectance section and no fitted parameters in a
    /// surfel's details).
    #[arg(long, conflicts_with_all = ["light_intensity", "light", "light_albedo", "tangent_axis", "brdf_min_samples", "brdf_min_spread_deg"])]
    pub no_brdf: bool,
    /// Light intensity at 1 m for the fit: the 0-1 pixel value of a white Lambertian surface
    /// facing the light at 1 m (K_d units). Default: from --light and --light-albedo, else 1
    /// (R_d and R_s then come out in K_d units, intensity·m²).
    #[arg(long, conflicts_with_all = ["light", "light_albedo"])]
    pub light_intensity: Option<f64>,
    /// The light calibration (light.json of `surfmap calibrate`): its kd_grey / --light-albedo is
    /// the light intensity.
    #[arg(long, requires = "light_albedo")]
    pub light: Option<PathBuf>,
    /// Diffuse albedo (mean of linear R, G, B) of the plane the light was calibrated on.
    #[arg(long, requires = "light")]
    pub light_albedo: Option<f64>,
    /// Reference direction of the lobe's s_x axis, root frame, as X,Y,Z (default: the map's
    /// principal axis, e.g. along a beam).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub tangent_axis: Option<Vec<f64>>,
    /// Least usable reflectance samples of a fitted surfel.
    #[arg(long, default_value_t = 8)]
    pub brdf_min_samples: usize,
    /// Least spread of the samples' half-vectors of a fitted surfel, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub brdf_min_spread_deg: f64,
}

impl BrdfArgs {
    /// The fit settings, `None` with `--no-brdf`.
    pub fn settings(&self) -> anyhow::Result<Option<BrdfSettings>> {
        if self.no_brdf {
            return Ok(None);
        }
        let scale = match (self.light_intensity, &self.light, self.light_albedo) {
            (Some(x), _, _) => LightScale::given(x)?,
            (None, Some(p), Some(a)) => LightScale::from_calibration(p, a)?,
            _ => LightScale::unit(),
        };
        let tangent_axis = match &self.tangent_axis {
            Some(v) => {
                if v.len() != 3 {
                    bail!("--tangent-axis needs three numbers X,Y,Z, got {}", v.len());
                }
                let a = [v[0], v[1], v[2]];
                let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !(n.is_finite() && n > 0.0) {
                    bail!("--tangent-axis {v:?} must be a non-zero direction X,Y,Z");
                }
                Some(a)
            }
            None => None,
        };
        if self.brdf_min_samples < 4 {
            bail!(
                "--brdf-min-samples {} must be at least 4 (the model has four parameters)",
                self.brdf_min_samples
            );
        }
        if !(self.brdf_min_spread_deg.is_finite()
            && (0.0..=180.0).contains(&self.brdf_min_spread_deg))
        {
            bail!(
                "--brdf-min-spread-deg {} must be in [0, 180]",
                self.brdf_min_spread_deg
            );
        }
        let mut options = SurfelFitOptions::default();
        options.fit.min_samples = self.brdf_min_samples;
        options.min_spread_deg = self.brdf_min_spread_deg;
        Ok(Some(BrdfSettings {
            scale,
            tangent_axis,
            options,
        }))
    }
}

/// Arguments of `surfmap export`.
#[derive(clap::Args)]
pub struct Args {
    /// The map file.
    #[arg(long)]
    map: PathBuf,
    /// PLY output, one vertex per surfel: x y z (m), nx ny nz, red green blue (class colour),
    /// label, confidence, prob_<class> per class, entropy, observations, pixels, area, kd_r kd_g
    /// kd_b, incidence, and the brdf_* fit unless --no-brdf.
    #[arg(long)]
    ply: Option<PathBuf>,
    /// Write ASCII PLY instead of binary little-endian.
    #[arg(long)]
    ascii: bool,
    /// Area report (JSON): per class the area in m², its share of the observed area, the mean
    /// confidence and the area still uncertain; a CSV with the same stem is written beside it
    /// unless --csv is given.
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
    /// ROS 2 log (MCAP, rosbag2 profile) for RViz and Foxglove: the surfels as a
    /// sensor_msgs/PointCloud2 on /surfmap/surfels (the PLY's values as fields, rgb = class
    /// colour) and the fused frames' camera poses as a geometry_msgs/PoseArray on
    /// /surfmap/frame_poses, both latched, in the map's frame.
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Frame of the --mcap messages (default: the frame the map was fused in, which `fuse`
    /// records; needed for maps fused before it did).
    #[arg(long, requires = "mcap")]
    frame_id: Option<String>,
    /// The per-surfel BRDF fit.
    #[command(flatten)]
    brdf: BrdfArgs,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.ply.is_none()
        && args.report.is_none()
        && args.csv.is_none()
        && args.pictures.is_none()
        && args.mcap.is_none()
    {
        bail!("nothing to export: give --ply, --report, --csv, --pictures or --mcap");
    }
    if !(args.uncertain_below > 0.0 && args.uncertain_below <= 1.0) {
        bail!(
            "--uncertain-below {} must be in (0, 1]",
            args.uncertain_below
        );
    }
    let csv = args
        .csv
        .clone()
        .or_else(|| args.report.as_ref().map(|p| p.with_extension("csv")));
    if args.pictures.is_some() {
        picture::check_width(args.picture_width).context("--picture-width")?;
    }
    let pictures: Vec<PathBuf> = match &args.pictures {
        Some(dir) if dir.is_file() => bail!(
            "{}: cannot write --pictures: it is a file, not a folder",
            dir.display()
        ),
        Some(dir) => picture::file_names().iter().map(|f| dir.join(f)).collect(),
        None => Vec::new(),
    };
    let mut outputs = vec![
        ("--ply", args.ply.as_deref()),
        ("--mcap", args.mcap.as_deref()),
        ("--report", args.report.as_deref()),
        (
            if args.csv.is_some() {
                "--csv"
            } else {
                "--report's CSV"
            },
            csv.as_deref(),
        ),
    ];
    if args.pictures.as_ref().is_some_and(|d| d.is_dir()) {
        outputs.extend(pictures.iter().map(|p| ("--pictures", Some(p.as_path()))));
    }
    super::outputs::check(
        &outputs,
        &[
            ("--map", Some(&args.map)),
            ("--light", args.brdf.light.as_deref()),
        ],
    )?;
    let settings = args.brdf.settings()?;
    let map = SurfelMap::read(&args.map)?;
    let frame_id = match (&args.mcap, &args.frame_id) {
        (Some(_), Some(f)) if f.trim().is_empty() => bail!("--frame-id must not be empty"),
        (Some(_), Some(f)) => Some(f.clone()),
        (Some(_), None) => Some(
            ros_log::map_frame(&map).map_err(|e| anyhow::anyhow!("{}: {e}", args.map.display()))?,
        ),
        (None, _) => None,
    };
    let rows = surfel_table(&map);
    let brdf = settings.map(|s| {
        let t = std::time::Instant::now();
        let b = MapBrdf::fit(&map, &s);
        println!(
            "BRDF fit: {} of {} surfels fitted in {:.2} s (light intensity {:.4}: {})",
            b.fitted(),
            rows.len(),
            t.elapsed().as_secs_f64(),
            b.scale.intensity,
            b.scale.source
        );
        b
    });
    if let Some(p) = &args.ply {
        let format = if args.ascii {
            ply::PlyFormat::Ascii
        } else {
            ply::PlyFormat::BinaryLittleEndian
        };
        ply::write_with_brdf(p, &rows, map.classes(), format, brdf.as_ref())?;
        println!("{}: {} surfels", p.display(), rows.len());
    }
    if let (Some(p), Some(frame_id)) = (&args.mcap, &frame_id) {
        let s = ros_log::write(p, &map, &rows, brdf.as_ref(), frame_id)?;
        println!(
            "{}: {} surfels on {} ({} bytes a point), {} camera poses on {}, frame '{}'",
            p.display(),
            s.points,
            ros_log::SURFELS_TOPIC,
            s.point_step,
            s.frame_poses,
            ros_log::FRAME_POSES_TOPIC,
            s.frame_id
        );
    }
    let mut report = AreaReport::new(&map, &rows, args.uncertain_below);
    if let Some(b) = &brdf {
        report = report.with_brdf(BrdfReport::new(b, &rows, map.classes()));
    }
    if let Some(p) = &args.report {
        report.write_json(p)?;
        println!("{}", p.display());
    }
    if let Some(p) = &csv {
        report.write_csv(p)?;
        println!("{}", p.display());
    }
    if let Some(dir) = &args.pictures {
        let folder = super::outputs::OutputFolder::create(dir, "--pictures")?;
        let files = picture::write_all(
            dir,
            &rows,
            map.classes(),
            map.config().cell_size_m,
            args.picture_width,
        )?;
        folder.keep();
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
    if let Some(b) = &report.brdf {
        println!(
            "{:<12} {:>8} {:>6} {:>22} {:>22} {:>22} {:>22}",
            "class",
            "fitted",
            "lobe",
            "R_d median (q1-q3)",
            "R_s median (q1-q3)",
            "n_x median (q1-q3)",
            "n_y median (q1-q3)"
        );
        for c in &b.classes {
            let cell = |name: &str| {
                c.parameter(name).map_or("-".to_string(), |d| {
                    format!("{:.3} ({:.3}-{:.3})", d.median, d.q1, d.q3)
                })
            };
            println!(
                "{:<12} {:>8} {:>6} {:>22} {:>22} {:>22} {:>22}",
                c.class,
                c.fitted,
                c.lobes,
                cell("R_d"),
                cell("R_s"),
                cell("n_x"),
                cell("n_y")
            );
        }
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
