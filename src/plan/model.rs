//! The observation model of the planner: the classifier's confusion as a function of the viewing
//! geometry, measured from data (never guessed), and the working range the classifier was trained
//! for.
//!
//! The model is a table of confusion matrices `P(label j | true class c)` over bins of the view
//! incidence angle (degrees between the surfel normal and the direction to the camera) and the
//! distance (metres, camera centre to surfel). It is stored as JSON (`datasets/observation_model.json`)
//! together with the command that measured it and the number of samples in every bin; a bin with
//! too few samples falls back to the pooled matrix of its distance row, then of the whole table.
//! Outside the working range ([`WorkingRange`]) a view yields no observation.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::belief::Confusion;
use crate::error::{Error, Result};

/// The viewing conditions the classifier works in (paper 1 trained at 0.5–1.0 m, ≤ 45°).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorkingRange {
    /// Nearest usable distance camera–surfel, metres.
    pub min_distance_m: f64,
    /// Farthest usable distance camera–surfel, metres.
    pub max_distance_m: f64,
    /// Largest angle between the surfel normal and the direction to the camera, degrees.
    pub max_incidence_deg: f64,
    /// Largest angle between the surfel normal and the direction to the light, degrees
    /// (K_d = I r² / cos θ_i, eq. 10, degrades at grazing light).
    pub max_light_incidence_deg: f64,
}

impl Default for WorkingRange {
    fn default() -> Self {
        WorkingRange {
            min_distance_m: 0.5,
            max_distance_m: 1.0,
            max_incidence_deg: 45.0,
            max_light_incidence_deg: 60.0,
        }
    }
}

impl WorkingRange {
    /// Check that the range is usable; the message names the wrong value.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.min_distance_m > 0.0 && self.max_distance_m > self.min_distance_m) {
            return Err(format!(
                "working range {}–{} m must satisfy 0 < min < max",
                self.min_distance_m, self.max_distance_m
            ));
        }
        for (n, v) in [
            ("max incidence", self.max_incidence_deg),
            ("max light incidence", self.max_light_incidence_deg),
        ] {
            if !(v > 0.0 && v < 90.0) {
                return Err(format!("{n} {v}° must be between 0 and 90"));
            }
        }
        Ok(())
    }

    /// True if a surfel seen at `distance_m` and `incidence_deg` is within the range.
    #[inline]
    pub fn contains(&self, distance_m: f64, incidence_deg: f64) -> bool {
        distance_m >= self.min_distance_m
            && distance_m <= self.max_distance_m
            && incidence_deg <= self.max_incidence_deg
    }

    /// The distance in the middle of the range (the standoff of a sweep).
    pub fn mid_distance_m(&self) -> f64 {
        0.5 * (self.min_distance_m + self.max_distance_m)
    }
}

/// The measured model as stored on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationModelFile {
    /// Class names, in the classifier's order.
    pub classes: Vec<String>,
    /// Bin edges of the view incidence angle, degrees, increasing (n + 1 edges for n bins).
    pub incidence_edges_deg: Vec<f64>,
    /// Bin edges of the distance, metres, increasing.
    pub distance_edges_m: Vec<f64>,
    /// Label counts: `counts[d][i][c][j]` = number of samples of true class c labelled j in
    /// distance bin d and incidence bin i.
    pub counts: Vec<Vec<Vec<Vec<u64>>>>,
    /// What one sample is (e.g. "surfel after one frame", "pixel").
    pub sample: String,
    /// The command that measured it.
    pub command: String,
}

/// The confusion per (distance, incidence) bin, ready for planning.
#[derive(Debug, Clone)]
pub struct ObservationModel {
    classes: Vec<String>,
    incidence_edges_deg: Vec<f64>,
    distance_edges_m: Vec<f64>,
    /// `bins[d * n_inc + i]`.
    bins: Vec<Confusion>,
    /// Samples per bin.
    samples: Vec<u64>,
}

/// Bins with fewer samples than this borrow the pooled matrix of their distance row (or of all).
pub const MIN_SAMPLES_PER_BIN: u64 = 200;

impl ObservationModel {
    /// Build the model from counts (Laplace-smoothed by one count per cell, so that no label is
    /// ever impossible). The message of the error says what is inconsistent.
    pub fn from_file(f: &ObservationModelFile) -> std::result::Result<Self, String> {
        let k = f.classes.len();
        if k < 2 {
            return Err("the model needs at least two classes".into());
        }
        let inc = &f.incidence_edges_deg;
        let dist = &f.distance_edges_m;
        for (name, e) in [("incidence_edges_deg", inc), ("distance_edges_m", dist)] {
            if e.len() < 2 || e.windows(2).any(|w| w[1] <= w[0]) || e.iter().any(|x| !x.is_finite())
            {
                return Err(format!(
                    "{name} must be at least two increasing finite numbers"
                ));
            }
        }
        let (nd, ni) = (dist.len() - 1, inc.len() - 1);
        if f.counts.len() != nd
            || f.counts.iter().any(|r| {
                r.len() != ni
                    || r.iter()
                        .any(|m| m.len() != k || m.iter().any(|row| row.len() != k))
            })
        {
            return Err(format!(
                "counts must be {nd} distance bins × {ni} incidence bins × {k} × {k} classes"
            ));
        }
        let add = |acc: &mut Vec<Vec<f64>>, m: &Vec<Vec<u64>>| {
            for (a, r) in acc.iter_mut().zip(m) {
                for (x, &n) in a.iter_mut().zip(r) {
                    *x += n as f64;
                }
            }
        };
        let total_of = |m: &Vec<Vec<u64>>| m.iter().flatten().sum::<u64>();
        let zero = || vec![vec![0.0; k]; k];
        let mut pooled = zero();
        let mut row_pooled = vec![zero(); nd];
        let mut row_total = vec![0u64; nd];
        for (d, r) in f.counts.iter().enumerate() {
            for m in r {
                add(&mut pooled, m);
                add(&mut row_pooled[d], m);
                row_total[d] += total_of(m);
            }
        }
        let smooth = |m: &Vec<Vec<f64>>| {
            let rows: Vec<Vec<f64>> = m
                .iter()
                .map(|r| r.iter().map(|x| x + 1.0).collect())
                .collect();
            Confusion::from_rows(&rows).expect("non-negative square counts")
        };
        let mut bins = Vec::with_capacity(nd * ni);
        let mut samples = Vec::with_capacity(nd * ni);
        for (d, r) in f.counts.iter().enumerate() {
            for m in r {
                let n = total_of(m);
                samples.push(n);
                let src = if n >= MIN_SAMPLES_PER_BIN {
                    m.iter()
                        .map(|row| row.iter().map(|&x| x as f64).collect())
                        .collect()
                } else if row_total[d] >= MIN_SAMPLES_PER_BIN {
                    row_pooled[d].clone()
                } else {
                    pooled.clone()
                };
                bins.push(smooth(&src));
            }
        }
        Ok(ObservationModel {
            classes: f.classes.clone(),
            incidence_edges_deg: inc.clone(),
            distance_edges_m: dist.clone(),
            bins,
            samples,
        })
    }

    /// Read a model written by `surfmap plan measure-model` (or any file of the same format).
    pub fn read(path: &Path) -> Result<Self> {
        let f: ObservationModelFile = crate::atomic::read_json(path)?;
        ObservationModel::from_file(&f).map_err(|m| Error::invalid_file(path, m))
    }

    /// A model with one confusion for every geometry (analytic tests only).
    pub fn uniform(classes: Vec<String>, confusion: Confusion) -> Self {
        ObservationModel {
            classes,
            incidence_edges_deg: vec![0.0, 90.0],
            distance_edges_m: vec![0.0, 100.0],
            bins: vec![confusion],
            samples: vec![0],
        }
    }

    /// Class names.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// The confusion for a surfel seen at `distance_m` and `incidence_deg` (values outside the
    /// table use its nearest bin; the working range decides whether there is an observation).
    pub fn confusion(&self, distance_m: f64, incidence_deg: f64) -> &Confusion {
        let d = bin_of(&self.distance_edges_m, distance_m);
        let i = bin_of(&self.incidence_edges_deg, incidence_deg);
        &self.bins[d * (self.incidence_edges_deg.len() - 1) + i]
    }

    /// Index of the bin for (`distance_m`, `incidence_deg`), for callers that cache per bin.
    pub fn bin_index(&self, distance_m: f64, incidence_deg: f64) -> usize {
        let d = bin_of(&self.distance_edges_m, distance_m);
        let i = bin_of(&self.incidence_edges_deg, incidence_deg);
        d * (self.incidence_edges_deg.len() - 1) + i
    }

    /// The confusion of bin `index` (see [`ObservationModel::bin_index`]).
    pub fn bin(&self, index: usize) -> &Confusion {
        &self.bins[index]
    }

    /// Number of bins.
    pub fn bin_count(&self) -> usize {
        self.bins.len()
    }

    /// Samples that measured bin `index`.
    pub fn samples(&self, index: usize) -> u64 {
        self.samples[index]
    }
}

/// Index of the bin of `x` for increasing `edges`, clamped to the first and last bin.
fn bin_of(edges: &[f64], x: f64) -> usize {
    let n = edges.len() - 1;
    match edges[1..n].iter().position(|&e| x < e) {
        Some(i) => i,
        None => n - 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> ObservationModelFile {
        // 1 distance bin × 2 incidence bins, 2 classes.
        ObservationModelFile {
            classes: vec!["a".into(), "b".into()],
            incidence_edges_deg: vec![0.0, 30.0, 60.0],
            distance_edges_m: vec![0.4, 1.1],
            counts: vec![vec![
                vec![vec![898, 100], vec![100, 898]],
                vec![vec![10, 10], vec![10, 10]],
            ]],
            sample: "test".into(),
            command: "hand-made".into(),
        }
    }

    #[test]
    fn well_sampled_bin_uses_its_counts_smoothed() {
        let m = ObservationModel::from_file(&file()).unwrap();
        let c = m.confusion(0.7, 10.0);
        assert!((c.get(0, 0) - 899.0 / 1000.0).abs() < 1e-12);
    }

    #[test]
    fn sparse_bin_borrows_its_row() {
        let m = ObservationModel::from_file(&file()).unwrap();
        let c = m.confusion(0.7, 50.0);
        // pooled row: [[908, 110], ...] + 1 → 909 / 1020
        assert!((c.get(0, 0) - 909.0 / 1020.0).abs() < 1e-12);
        assert_eq!(m.samples(1), 40);
    }

    #[test]
    fn bins_clamp_at_the_ends() {
        assert_eq!(bin_of(&[0.0, 1.0, 2.0], -5.0), 0);
        assert_eq!(bin_of(&[0.0, 1.0, 2.0], 1.0), 1);
        assert_eq!(bin_of(&[0.0, 1.0, 2.0], 9.0), 1);
    }

    #[test]
    fn inconsistent_counts_are_rejected() {
        let mut f = file();
        f.counts[0].pop();
        assert!(ObservationModel::from_file(&f)
            .unwrap_err()
            .contains("incidence bins"));
        let mut f = file();
        f.distance_edges_m = vec![1.0, 0.5];
        assert!(ObservationModel::from_file(&f)
            .unwrap_err()
            .contains("distance_edges_m"));
    }

    #[test]
    fn working_range_limits() {
        let w = WorkingRange::default();
        assert!(w.contains(0.75, 30.0));
        assert!(!w.contains(0.45, 30.0));
        assert!(!w.contains(0.75, 46.0));
        assert!(w.validate().is_ok());
        let bad = WorkingRange {
            max_distance_m: 0.2,
            ..w
        };
        assert!(bad.validate().is_err());
    }
}
