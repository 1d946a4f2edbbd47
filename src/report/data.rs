//! The plain data model of the inspection report: everything the HTML page shows, as numbers and
//! strings already computed from the map (areas in m², positions in metres in the map's frame, the
//! URDF root link, ROS optical conventions). [`ReportData`] knows nothing of the map's file format,
//! so the page can be built and tested from synthetic data, and any source of surfels can feed it.

use std::collections::BTreeMap;

use crate::error::{Error, Result};

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    /// The summary at the top of the page.
    pub summary: Summary,
    /// The surface types, in class-index order (index = the `class` of a [`DisplayPoint`]).
    pub classes: Vec<ClassInfo>,
    /// One row per surface type, in the order shown (exact values, as `export --report` wrote them).
    pub area_rows: Vec<ClassArea>,
    /// The surfels shown in the 3D view (already decimated for display when the map is large).
    pub points: DisplayPoints,
    /// Pictures of the main views (PNG files as bytes).
    pub pictures: Vec<Picture>,
    /// Uncertain regions ranked by area, largest first.
    pub regions: Vec<UncertainRegion>,
    /// The planned next views, when a `views.json` was given (empty otherwise).
    pub planned_views: Vec<PlannedView>,
    /// Distribution of the fitted reflectance parameters per class, over all surfels (may be empty;
    /// see [`crate::report::reflectance`]).
    pub reflectance_summary: Vec<ReflectanceStats>,
    /// The per-surfel Ashikhmin–Shirley fit per class, as `surfmap export --report` writes it
    /// (`None` when the fit was switched off).
    pub brdf: Option<crate::export::BrdfReport>,
    /// Where the map came from.
    pub provenance: Provenance,
}

/// The summary: what was mapped, from which runs, and how much of it was seen.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Summary {
    /// Name of the structure (from the map, or the map file's name).
    pub structure: String,
    /// The runs (logs) fused into the map.
    pub runs: Vec<Run>,
    /// Number of surfels in the whole map (not only the displayed ones).
    pub surfel_count: u64,
    /// Total observed area, m² (sum over all surfels).
    pub observed_area_m2: f64,
    /// Surfel cell size of the map, metres.
    pub cell_size_m: f64,
    /// A surfel whose maximum posterior is below this is "uncertain".
    pub uncertain_threshold: f64,
}

impl Summary {
    /// Frames used, summed over all runs.
    pub fn frames_used(&self) -> u64 {
        self.runs.iter().map(|r| r.frames_used).sum()
    }
    /// Frames dropped, summed over all runs.
    pub fn frames_dropped(&self) -> u64 {
        self.runs.iter().map(|r| r.frames_dropped).sum()
    }
}

/// One fused run (one log or frame folder set).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Run {
    /// The log file (or source) name.
    pub log: String,
    /// Date of the run as recorded (ISO 8601 text), if known.
    pub date: Option<String>,
    /// Frames integrated into the map.
    pub frames_used: u64,
    /// Frames rejected (no depth, no pose, bad image, ...).
    pub frames_dropped: u64,
}

/// A surface type and its display colour.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassInfo {
    /// Class name, e.g. `painted`.
    pub name: String,
    /// sRGB display colour.
    pub colour: [u8; 3],
}

/// The area report row of one surface type.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassArea {
    /// Class name.
    pub class: String,
    /// Area of the surfels whose most probable class is this one, m².
    pub area_m2: f64,
    /// Share of the observed area, in [0, 1].
    pub share: f64,
    /// Mean confidence (max posterior) of those surfels, in [0, 1].
    pub mean_confidence: f64,
    /// Area of those surfels whose confidence is below the uncertainty threshold, m².
    pub uncertain_area_m2: f64,
}

/// One surfel as shown in the 3D view.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayPoint {
    /// Position, metres, map frame.
    pub position_m: [f32; 3],
    /// Unit normal, map frame.
    pub normal: [f32; 3],
    /// Most probable class (index into [`ReportData::classes`]).
    pub class: u8,
    /// Confidence = maximum posterior, in [0, 1].
    pub confidence: f32,
    /// Posterior of every class (sums to 1).
    pub posteriors: Vec<f32>,
    /// Number of observations fused into the surfel.
    pub observations: u32,
    /// Fitted reflectance parameters (in the order of [`DisplayPoints::reflectance_names`]), if any.
    pub reflectance: Option<Vec<f32>>,
}

/// The displayed surfels, stored column-wise (as the page decodes them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DisplayPoints {
    /// Number of classes (posteriors per point).
    pub class_count: usize,
    /// Names of the fitted reflectance parameters (e.g. `R_s`, `R_d`, `n_x`, `n_y`); may be empty.
    pub reflectance_names: Vec<String>,
    /// Positions, metres, map frame.
    pub positions_m: Vec<[f32; 3]>,
    /// Unit normals, map frame.
    pub normals: Vec<[f32; 3]>,
    /// Most probable class per point.
    pub class: Vec<u8>,
    /// Confidence (max posterior) per point.
    pub confidence: Vec<f32>,
    /// Posteriors, `len() × class_count`, point-major.
    pub posteriors: Vec<f32>,
    /// Observation count per point.
    pub observations: Vec<u32>,
    /// Reflectance parameters, `len() × reflectance_names.len()`, NaN where not fitted.
    pub reflectance: Vec<f32>,
}

impl DisplayPoints {
    /// An empty set for `class_count` classes and the given reflectance parameter names.
    pub fn new(class_count: usize, reflectance_names: Vec<String>) -> Self {
        DisplayPoints {
            class_count,
            reflectance_names,
            ..Default::default()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions_m.len()
    }

    /// Whether there is no point.
    pub fn is_empty(&self) -> bool {
        self.positions_m.is_empty()
    }

    /// Append one point; its posteriors and reflectance parameters must have the set's sizes.
    pub fn push(&mut self, p: &DisplayPoint) -> Result<()> {
        if p.posteriors.len() != self.class_count {
            return Err(Error::InvalidInput(format!(
                "report point has {} posteriors, expected {} (one per class)",
                p.posteriors.len(),
                self.class_count
            )));
        }
        let m = self.reflectance_names.len();
        match &p.reflectance {
            Some(r) if r.len() != m => {
                return Err(Error::InvalidInput(format!(
                    "report point has {} reflectance parameters, expected {m}",
                    r.len()
                )))
            }
            Some(r) => self.reflectance.extend_from_slice(r),
            None => self.reflectance.extend(std::iter::repeat_n(f32::NAN, m)),
        }
        self.positions_m.push(p.position_m);
        self.normals.push(p.normal);
        self.class.push(p.class);
        self.confidence.push(p.confidence);
        self.posteriors.extend_from_slice(&p.posteriors);
        self.observations.push(p.observations);
        Ok(())
    }

    /// Point `i` as a [`DisplayPoint`].
    pub fn get(&self, i: usize) -> DisplayPoint {
        let k = self.class_count;
        let m = self.reflectance_names.len();
        let refl = &self.reflectance[i * m..(i + 1) * m];
        DisplayPoint {
            position_m: self.positions_m[i],
            normal: self.normals[i],
            class: self.class[i],
            confidence: self.confidence[i],
            posteriors: self.posteriors[i * k..(i + 1) * k].to_vec(),
            observations: self.observations[i],
            reflectance: if m > 0 && refl.iter().all(|v| v.is_finite()) {
                Some(refl.to_vec())
            } else {
                None
            },
        }
    }

    /// Check that every column has the length the point count implies.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        let ok = self.normals.len() == n
            && self.class.len() == n
            && self.confidence.len() == n
            && self.observations.len() == n
            && self.posteriors.len() == n * self.class_count
            && self.reflectance.len() == n * self.reflectance_names.len();
        if !ok {
            return Err(Error::InvalidInput(
                "report points: columns of different lengths".into(),
            ));
        }
        if let Some(&c) = self.class.iter().find(|&&c| c as usize >= self.class_count) {
            return Err(Error::InvalidInput(format!(
                "report points: class index {c} but only {} classes",
                self.class_count
            )));
        }
        Ok(())
    }

    /// The subset at the given (increasing) indices.
    pub fn select(&self, indices: &[usize]) -> DisplayPoints {
        let k = self.class_count;
        let m = self.reflectance_names.len();
        let mut out = DisplayPoints::new(k, self.reflectance_names.clone());
        out.positions_m = indices.iter().map(|&i| self.positions_m[i]).collect();
        out.normals = indices.iter().map(|&i| self.normals[i]).collect();
        out.class = indices.iter().map(|&i| self.class[i]).collect();
        out.confidence = indices.iter().map(|&i| self.confidence[i]).collect();
        out.observations = indices.iter().map(|&i| self.observations[i]).collect();
        out.posteriors = indices
            .iter()
            .flat_map(|&i| self.posteriors[i * k..(i + 1) * k].iter().copied())
            .collect();
        out.reflectance = indices
            .iter()
            .flat_map(|&i| self.reflectance[i * m..(i + 1) * m].iter().copied())
            .collect();
        out
    }
}

/// The distribution of one reflectance parameter over the surfels of one class.
#[derive(Debug, Clone, PartialEq)]
pub struct ReflectanceStats {
    /// Class name.
    pub class: String,
    /// Parameter name.
    pub parameter: String,
    /// Number of surfels of the class with a fitted value.
    pub fitted: usize,
    /// Median.
    pub median: f64,
    /// 10th percentile.
    pub p10: f64,
    /// 90th percentile.
    pub p90: f64,
}

/// A picture of the map from one of the structure's main views.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Caption, e.g. `front — by class`.
    pub title: String,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
}

/// A connected region of uncertain surfels (see [`crate::report::regions`]).
#[derive(Debug, Clone, PartialEq)]
pub struct UncertainRegion {
    /// Area, m² (sum of its surfels' areas).
    pub area_m2: f64,
    /// Number of surfels.
    pub surfel_count: usize,
    /// Area-weighted centroid, metres, map frame.
    pub centroid_m: [f64; 3],
    /// Axis-aligned bounding box, lower corner, metres.
    pub bbox_min_m: [f64; 3],
    /// Axis-aligned bounding box, upper corner, metres.
    pub bbox_max_m: [f64; 3],
    /// Most frequent most-probable class in the region (class index).
    pub dominant_class: u8,
    /// Mean confidence of its surfels.
    pub mean_confidence: f64,
}

/// A planned next view, as read from a `views.json` of `surfmap plan`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedView {
    /// Joint positions of the arm (radians or metres by joint type), by joint name.
    pub joint_positions: BTreeMap<String, f64>,
    /// Camera position, metres, map frame.
    pub camera_position_m: [f64; 3],
    /// Camera orientation (optical frame in the map frame), quaternion x, y, z, w.
    pub camera_quaternion_xyzw: [f64; 4],
    /// Expected information gain of the view (class-entropy reduction, bits).
    pub expected_gain: f64,
    /// Number of surfels the view is predicted to see.
    pub visible_surfels: u64,
}

/// Where the map came from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    /// Version of surfmap that wrote the report.
    pub surfmap_version: String,
    /// The classifier model, if known.
    pub model: Option<ModelInfo>,
    /// The light calibration, if known.
    pub light: Option<LightInfo>,
    /// Command lines that produced the map and the report, oldest first.
    pub command_lines: Vec<String>,
    /// Further facts as name/value pairs (map file, format version, ...).
    pub extra: Vec<(String, String)>,
}

/// The classifier model behind the map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelInfo {
    /// Feature kind (`kd`, `rgb`, `ab`, `normal`).
    pub feature_kind: String,
    /// Class names, in class-index order.
    pub classes: Vec<String>,
    /// Accuracy on its training (or held-out) data, in [0, 1], if recorded.
    pub training_accuracy: Option<f64>,
}

/// The light calibration behind the map's K_d values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LightInfo {
    /// Light position in the camera optical frame, metres.
    pub position_m: [f64; 3],
    /// Calibration residual or other quality figure, as text, if recorded.
    pub note: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(c: u8, refl: Option<Vec<f32>>) -> DisplayPoint {
        DisplayPoint {
            position_m: [c as f32, 0.0, 1.0],
            normal: [0.0, 0.0, -1.0],
            class: c,
            confidence: 0.7,
            posteriors: vec![0.7, 0.3],
            observations: 3,
            reflectance: refl,
        }
    }

    #[test]
    fn push_get_round_trip_and_select() {
        let mut pts = DisplayPoints::new(2, vec!["R_s".into()]);
        pts.push(&point(0, Some(vec![0.25]))).unwrap();
        pts.push(&point(1, None)).unwrap();
        pts.validate().unwrap();
        assert_eq!(pts.get(0), point(0, Some(vec![0.25])));
        assert_eq!(pts.get(1), point(1, None));
        let s = pts.select(&[1]);
        assert_eq!(s.len(), 1);
        assert_eq!(s.get(0), point(1, None));
    }

    #[test]
    fn push_rejects_wrong_sizes() {
        let mut pts = DisplayPoints::new(3, vec![]);
        assert!(pts.push(&point(0, None)).is_err());
        let mut pts = DisplayPoints::new(2, vec![]);
        assert!(pts.push(&point(0, Some(vec![1.0]))).is_err());
        assert!(pts.is_empty());
    }

    #[test]
    fn validate_rejects_class_out_of_range() {
        let mut pts = DisplayPoints::new(2, vec![]);
        pts.push(&point(1, None)).unwrap();
        pts.class[0] = 5;
        assert!(pts.validate().is_err());
    }
}
