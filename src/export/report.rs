//! The per-class area report for maintenance planners: per surface type the area (m², from the
//! double-layer-aware surfel areas), its share of the observed area, the area-weighted mean
//! confidence (max posterior) of the surfels labelled with it, and the area still uncertain
//! (labelled with it but max posterior below a threshold), and — when the per-surfel BRDF fit ran
//! ([`super::brdf`]) — per class the distribution of each fitted parameter. Written as JSON (key
//! `brdf`, absent without the fit) and CSV (extra columns per class, see [`AreaReport::write_csv`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::brdf::BrdfReport;
use super::table::SurfelRow;
use crate::error::Result;
use crate::map::SurfelMap;

/// One class's line of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassArea {
    /// Class name.
    pub class: String,
    /// Area labelled with the class, m².
    pub area_m2: f64,
    /// Share of the observed area, 0–1.
    pub share: f64,
    /// Area-weighted mean confidence of those surfels (0 when none).
    pub mean_confidence: f64,
    /// Part of `area_m2` whose confidence is below the threshold, m².
    pub uncertain_area_m2: f64,
    /// Number of surfels labelled with the class.
    pub surfels: usize,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AreaReport {
    /// Per class, in the map's class order.
    pub classes: Vec<ClassArea>,
    /// Total observed area, m².
    pub observed_area_m2: f64,
    /// Confidence below which a surfel counts as uncertain.
    pub uncertain_threshold: f64,
    /// Total uncertain area, m².
    pub uncertain_area_m2: f64,
    /// Number of surfels.
    pub surfels: usize,
    /// Number of frames fused.
    pub frames: usize,
    /// Area-weighted mean confidence over all surfels.
    pub mean_confidence: f64,
    /// Mean entropy over surfels, nats.
    pub mean_entropy_nats: f64,
    /// Voxel edge of the map, metres.
    pub cell_size_m: f64,
    /// The per-surfel BRDF fit per class, when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brdf: Option<BrdfReport>,
}

impl AreaReport {
    /// Compute the report from the surfel table of `map`.
    pub fn new(map: &SurfelMap, rows: &[SurfelRow], uncertain_threshold: f64) -> Self {
        let k = map.class_count();
        let mut area = vec![0.0; k];
        let mut conf = vec![0.0; k];
        let mut unc = vec![0.0; k];
        let mut n = vec![0usize; k];
        let mut ent = 0.0;
        for r in rows {
            let c = r.label as usize;
            area[c] += r.area_m2;
            conf[c] += r.area_m2 * r.confidence;
            n[c] += 1;
            if r.confidence < uncertain_threshold {
                unc[c] += r.area_m2;
            }
            ent += r.entropy;
        }
        let total: f64 = area.iter().sum();
        let classes = (0..k)
            .map(|c| ClassArea {
                class: map.classes()[c].clone(),
                area_m2: area[c],
                share: if total > 0.0 { area[c] / total } else { 0.0 },
                mean_confidence: if area[c] > 0.0 {
                    conf[c] / area[c]
                } else {
                    0.0
                },
                uncertain_area_m2: unc[c],
                surfels: n[c],
            })
            .collect();
        AreaReport {
            classes,
            observed_area_m2: total,
            uncertain_threshold,
            uncertain_area_m2: unc.iter().sum(),
            surfels: rows.len(),
            frames: map.frames().len(),
            mean_confidence: if total > 0.0 {
                conf.iter().sum::<f64>() / total
            } else {
                0.0
            },
            mean_entropy_nats: if rows.is_empty() {
                0.0
            } else {
                ent / rows.len() as f64
            },
            cell_size_m: map.config().cell_size_m,
            brdf: None,
        }
    }

    /// This report with the BRDF section.
    pub fn with_brdf(mut self, brdf: BrdfReport) -> Self {
        self.brdf = Some(brdf);
        self
    }

    /// Write the report as JSON, atomically.
    pub fn write_json(&self, path: &Path) -> Result<()> {
        crate::atomic::write_json(path, self)
    }

    /// Write the per-class table as CSV (`class,area_m2,share,mean_confidence,uncertain_area_m2,
    /// surfels`; with the BRDF fit also `brdf_fitted` and per parameter `rs rd nx ny residual` its
    /// `_median,_q1,_q3`, empty where the class has no fitted surfel), atomically.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        const COLS: [(&str, &str); 5] = [
            ("rs", "R_s"),
            ("rd", "R_d"),
            ("nx", "n_x"),
            ("ny", "n_y"),
            ("residual", "residual"),
        ];
        crate::atomic::write_with(path, |w| {
            write!(
                w,
                "class,area_m2,share,mean_confidence,uncertain_area_m2,surfels"
            )?;
            if self.brdf.is_some() {
                write!(w, ",brdf_fitted")?;
                for (c, _) in COLS {
                    write!(w, ",{c}_median,{c}_q1,{c}_q3")?;
                }
            }
            writeln!(w)?;
            for c in &self.classes {
                write!(
                    w,
                    "{},{:.6},{:.6},{:.6},{:.6},{}",
                    c.class, c.area_m2, c.share, c.mean_confidence, c.uncertain_area_m2, c.surfels
                )?;
                if let Some(b) = &self.brdf {
                    let cb = b.classes.iter().find(|x| x.class == c.class);
                    write!(w, ",{}", cb.map_or(0, |x| x.fitted))?;
                    for (_, name) in COLS {
                        match cb.and_then(|x| x.parameter(name)) {
                            Some(d) => write!(w, ",{:.6},{:.6},{:.6}", d.median, d.q1, d.q3)?,
                            None => write!(w, ",,,")?,
                        }
                    }
                }
                writeln!(w)?;
            }
            Ok(())
        })
    }
}
