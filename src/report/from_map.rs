//! The report of a surfel map: [`ReportData`] filled from a [`SurfelMap`] with the export's own
//! functions, so the page shows exactly what `surfmap export` writes — the per-surfel table
//! ([`crate::export::surfel_table`]), the area report ([`crate::export::AreaReport`], the same
//! numbers as `export --report`), the pictures of the main views ([`crate::export::picture`]) and
//! the class colours ([`crate::export::colour`]). Added here: the uncertain regions
//! ([`super::regions`]), the decimated display set ([`super::decimate`]), the K_d and fitted
//! Ashikhmin–Shirley parameter distributions per class ([`super::reflectance`], and the export's
//! [`crate::export::BrdfReport`] when the per-surfel fit runs) and the provenance the runs recorded.

use std::collections::BTreeMap;

use super::data::{
    ClassArea, ClassInfo, DisplayPoint, DisplayPoints, LightInfo, ModelInfo, Picture, PlannedView,
    Provenance, ReportData, Run, Summary,
};
use super::{decimate, reflectance, regions};
use crate::error::{Error, Result};
use crate::export::picture::{self, Colouring, View};
use crate::export::{
    colour, surfel_table, AreaReport, BrdfReport, BrdfSettings, MapBrdf, SurfelRow,
};
use crate::map::SurfelMap;

/// Options of a map's report.
#[derive(Debug, Clone, PartialEq)]
pub struct MapReportOptions {
    /// Name of the structure shown in the title.
    pub structure: String,
    /// A surfel whose max posterior is below this is uncertain (as `export --uncertain-below`).
    pub uncertain_below: f64,
    /// At most this many surfels are drawn in the 3D view.
    pub max_display_points: usize,
    /// Width of the pictures of the main views, pixels (0: no pictures).
    pub picture_width: usize,
    /// Planned next views (from a `views.json`).
    pub planned_views: Vec<PlannedView>,
    /// Command lines to list besides those the runs recorded (e.g. this report's).
    pub command_lines: Vec<String>,
    /// The per-surfel BRDF fit (`None`: not fitted).
    pub brdf: Option<BrdfSettings>,
}

impl Default for MapReportOptions {
    fn default() -> Self {
        MapReportOptions {
            structure: "structure".into(),
            uncertain_below: 0.9,
            max_display_points: decimate::DEFAULT_MAX_DISPLAY_POINTS,
            picture_width: 900,
            planned_views: Vec::new(),
            command_lines: Vec::new(),
            brdf: Some(BrdfSettings::default()),
        }
    }
}

/// Names of the per-surfel reflectance values shown: the mean K_d per colour channel (eq. 10).
pub const KD_NAMES: [&str; 3] = ["K_d R", "K_d G", "K_d B"];

/// Names of the fitted Ashikhmin–Shirley parameters shown after the K_d (paper 2).
pub const BRDF_NAMES: [&str; 4] = ["R_d", "R_s", "n_x", "n_y"];

fn png_bytes(img: &crate::frame::RgbImage) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            &img.data,
            img.width as u32,
            img.height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| Error::InvalidInput(format!("cannot encode a report picture: {e}")))?;
    Ok(out)
}
use image::ImageEncoder as _;

/// All surfels of the table as display points: K_d as the reflectance values where measured,
/// then the fitted R_d, R_s, n_x, n_y when `brdf` is given (NaN where not fitted; 16 bytes more
/// per displayed point).
fn all_points(
    rows: &[SurfelRow],
    class_count: usize,
    brdf: Option<&MapBrdf>,
) -> Result<DisplayPoints> {
    let mut names = KD_NAMES.map(String::from).to_vec();
    if brdf.is_some() {
        names.extend(BRDF_NAMES.map(String::from));
    }
    let mut pts = DisplayPoints::new(class_count, names);
    for (i, r) in rows.iter().enumerate() {
        let mut refl: Vec<f32> = r.kd.map(|v| v as f32).to_vec();
        if let Some(b) = brdf {
            let f = b.fits[i].fit;
            refl.extend(
                f.map_or([f64::NAN; 4], |f| {
                    [f.params.rd, f.params.rs, f.params.nx, f.params.ny]
                })
                .map(|v| v as f32),
            );
        }
        pts.push(&DisplayPoint {
            position_m: r.position.map(|x| x as f32),
            normal: r.normal.map(|x| x as f32),
            class: r.label,
            confidence: r.confidence as f32,
            posteriors: r.probabilities.iter().map(|&p| p as f32).collect(),
            observations: r.observations,
            reflectance: Some(refl),
        })?;
    }
    Ok(pts)
}

/// The first value among `keys` in a run's provenance.
fn lookup<'a>(p: &'a BTreeMap<String, String>, keys: &[&str]) -> Option<&'a str> {
    keys.iter().find_map(|k| p.get(*k).map(String::as_str))
}

/// Model, light and command lines from the runs' free-form provenance (known keys), everything
/// else listed as it is.
fn provenance(map: &SurfelMap, opts: &MapReportOptions) -> Provenance {
    let mut prov = Provenance {
        surfmap_version: env!("CARGO_PKG_VERSION").into(),
        ..Default::default()
    };
    for run in map.runs() {
        let p = &run.provenance;
        if prov.model.is_none() {
            let feature = lookup(p, &["model_feature", "feature", "feature_kind"]);
            let accuracy = lookup(p, &["training_accuracy", "model_training_accuracy"])
                .and_then(|s| s.trim_end_matches('%').trim().parse::<f64>().ok())
                .map(|a| if a > 1.0 { a / 100.0 } else { a });
            if feature.is_some() || accuracy.is_some() || p.contains_key("model") {
                prov.model = Some(ModelInfo {
                    feature_kind: feature.unwrap_or("not recorded").to_string(),
                    classes: map.classes().to_vec(),
                    training_accuracy: accuracy,
                });
            }
        }
        if prov.light.is_none() {
            if let Some(text) = lookup(p, &["light_position_m", "light"]) {
                let nums: Vec<f64> = text
                    .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
                    .filter_map(|t| t.parse().ok())
                    .collect();
                if nums.len() == 3 {
                    prov.light = Some(LightInfo {
                        position_m: [nums[0], nums[1], nums[2]],
                        note: lookup(p, &["light_file", "light_note"]).map(String::from),
                    });
                }
            }
        }
        if let Some(c) = lookup(p, &["command", "command_line"]) {
            prov.command_lines.push(c.to_string());
        }
        for (k, v) in p {
            prov.extra
                .push((format!("{} · {k}", run.source), v.clone()));
        }
    }
    let cfg = map.config();
    prov.extra
        .push(("map cell size".into(), format!("{} m", cfg.cell_size_m)));
    prov.extra
        .push(("map frames".into(), map.frames().len().to_string()));
    prov.command_lines
        .extend(opts.command_lines.iter().cloned());
    prov
}

/// The runs fused into the map: its run records, or (when it has none) its frames grouped by
/// source.
fn runs(map: &SurfelMap) -> Vec<Run> {
    if !map.runs().is_empty() {
        return map
            .runs()
            .iter()
            .map(|r| Run {
                log: r.source.clone(),
                date: lookup(&r.provenance, &["date", "started", "start_time", "stamp"])
                    .map(String::from),
                frames_used: r.frames_used as u64,
                frames_dropped: r.frames_dropped.values().map(|&n| n as u64).sum(),
            })
            .collect();
    }
    let mut by_source: BTreeMap<&str, u64> = BTreeMap::new();
    for f in map.frames() {
        *by_source.entry(f.id.source.as_str()).or_insert(0) += 1;
    }
    by_source
        .into_iter()
        .map(|(s, n)| Run {
            log: s.to_string(),
            date: None,
            frames_used: n,
            frames_dropped: 0,
        })
        .collect()
}

/// The report of `map`. The area table is [`AreaReport::new`] over every surfel, exactly as
/// `surfmap export --report` computes it with the same threshold.
pub fn report_from_map(map: &SurfelMap, opts: &MapReportOptions) -> Result<ReportData> {
    if !(opts.uncertain_below > 0.0 && opts.uncertain_below <= 1.0) {
        return Err(Error::InvalidInput(format!(
            "uncertainty threshold {} must be in (0, 1]",
            opts.uncertain_below
        )));
    }
    let rows = surfel_table(map);
    let area = AreaReport::new(map, &rows, opts.uncertain_below);
    let cell = map.config().cell_size_m;
    let classes: Vec<ClassInfo> = map
        .classes()
        .iter()
        .enumerate()
        .map(|(i, n)| ClassInfo {
            name: n.clone(),
            colour: colour::class_colour(map.classes(), i),
        })
        .collect();
    let brdf = opts.brdf.as_ref().map(|s| MapBrdf::fit(map, s));
    // the 3D view carries the fitted parameters only when there are some (file size)
    let shown = brdf.as_ref().filter(|b| b.fitted() > 0);
    let all = all_points(&rows, map.class_count(), shown)?;
    let region_input: Vec<regions::RegionSurfel> = rows
        .iter()
        .map(|r| regions::RegionSurfel {
            position_m: r.position,
            area_m2: r.area_m2,
            class: r.label,
            confidence: r.confidence,
        })
        .collect();
    let mut pictures = Vec::new();
    if opts.picture_width > 0 {
        picture::check_width(opts.picture_width)?;
    }
    if opts.picture_width > 0 && !rows.is_empty() {
        for colouring in [Colouring::Class, Colouring::Confidence] {
            for view in View::ALL {
                let img = picture::render(
                    &rows,
                    map.classes(),
                    cell,
                    view,
                    colouring,
                    opts.picture_width,
                );
                pictures.push(Picture {
                    title: format!("{} — by {}", view.name(), colouring.name()),
                    png: png_bytes(&img)?,
                });
            }
        }
    }
    let order = decimate::display_order(all.len(), opts.max_display_points);
    Ok(ReportData {
        summary: Summary {
            structure: opts.structure.clone(),
            runs: runs(map),
            surfel_count: rows.len() as u64,
            observed_area_m2: area.observed_area_m2,
            cell_size_m: cell,
            uncertain_threshold: area.uncertain_threshold,
        },
        area_rows: area
            .classes
            .iter()
            .map(|c| ClassArea {
                class: c.class.clone(),
                area_m2: c.area_m2,
                share: c.share,
                mean_confidence: c.mean_confidence,
                uncertain_area_m2: c.uncertain_area_m2,
            })
            .collect(),
        reflectance_summary: reflectance::reflectance_summary(&all, map.classes()),
        brdf: brdf
            .as_ref()
            .map(|b| BrdfReport::new(b, &rows, map.classes())),
        regions: regions::uncertain_regions(&region_input, cell, area.uncertain_threshold),
        points: all.select(&order),
        classes,
        pictures,
        planned_views: opts.planned_views.clone(),
        provenance: provenance(map, opts),
    })
}
