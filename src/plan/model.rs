//! The observation model of the planner: what one view does to a surfel as a function of the
//! viewing geometry, measured from data (never guessed), and the working range the classifier was
//! trained for.
//!
//! The model is a table over bins of the view incidence angle (degrees between the surfel normal
//! and the direction to the camera) and the distance (metres, camera centre to surfel). Each bin
//! holds counts of outcomes per true class, from which the planner builds a
//! [`Channel`]. Two kinds of outcome are stored:
//! - **fused** ([`FusedOutcomes`], what `surfmap simulate inspect --measure-model` measures and
//!   the planner uses): a random feasible view is rendered, classified by the single-view core
//!   and fused *alone* into an empty surface map; every structure surfel the planner's ray casts
//!   say it sees is one sample, and its outcome is what the map then holds — the most probable
//!   class, the confidence level of its probability ([`FusedOutcomes::confidence_edges`]), or
//!   nothing (no map surfel). The sums of the map's `ln P_k` per outcome are stored too; their
//!   mean is the belief the outcome leaves, and because the map adds a frame's log-evidence, a
//!   prior belief `b` becomes `b ⊙ exp(mean ln P)`. So the planner predicts the fused belief
//!   after a view, with the map's tempering (range, incidence, correlated pixels) included —
//!   not the label, which is right far more often than it makes a surfel confident.
//! - **label** (no `fused` key): `P(label j | true class c)`, a confusion per bin, updated by
//!   Bayes' rule.
//!
//! It is stored as JSON (`datasets/observation_model.json`) together with the command that
//! measured it and what one sample is; a bin with fewer than [`MIN_SAMPLES_PER_BIN`] samples
//! falls back to the pooled counts of its distance row, then of the whole table. Outside the
//! working range ([`WorkingRange`]) a view yields no observation, except that surfels seen beyond
//! its incidence, up to the map's fusion limit (75°), are *credited* to the view when the model
//! measured bins there (incidence edges beyond the range's 45°): the map fuses those pixels, so
//! the planner predicts what they do the same way
//! ([`super::visibility::VisibilityRules::credit_max_incidence_deg`]).
//!
//! A file may also count apart the samples that lay at an **edge** of the structure
//! ([`EdgeSamples`], [`super::edges`]): the single-view core drops pixels at depth
//! discontinuities, so there the map often makes no surfel although the view sees the point.
//! Such a model holds two tables, interior (the file's counts minus the edge ones) and edge,
//! each with its own fallbacks, and a surfel's channel is looked up by its edge flag
//! ([`super::surfels::PlanSurfel::edge`]); a file without the split is one table for all surfels,
//! as before.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::belief::{Channel, Confusion};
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
    /// Outcome counts: `counts[d][i][c][o]` = number of samples of true class c with outcome o in
    /// distance bin d and incidence bin i. Without `fused` the outcome is the label (K outcomes);
    /// with it, see [`FusedOutcomes`].
    pub counts: Vec<Vec<Vec<Vec<u64>>>>,
    /// The outcomes are what the map holds after one frame (absent: labels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fused: Option<FusedOutcomes>,
    /// The samples among `counts` that lay at an edge of the structure (absent: not split).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<EdgeSamples>,
    /// What one sample is (e.g. "surfel after one frame", "pixel").
    pub sample: String,
    /// The command that measured it.
    pub command: String,
}

/// The part of a model file's samples that lay at an edge of the structure
/// ([`super::edges`]); the interior samples are the file's minus these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdgeSamples {
    /// How an edge surfel was told from an interior one.
    pub rule: String,
    /// `counts[d][i][c][o]` of the edge samples (the shape of the file's `counts`, each entry at
    /// most the file's).
    pub counts: Vec<Vec<Vec<Vec<u64>>>>,
    /// Fused models: `log_evidence_sums[d][i][o][k]` of the edge samples (the shape of the
    /// file's `fused.log_evidence_sums`); empty for a label model.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub log_evidence_sums: Vec<Vec<Vec<Vec<f64>>>>,
}

/// The outcomes of a *fused* model: one frame fused alone into an empty map leaves a surfel with
/// a posterior `P`; its outcome is (most probable class j, confidence level q of `max P`), index
/// `j · Q + q`, or — index `K · Q` — no map surfel at all (the view did not observe it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FusedOutcomes {
    /// Edges of the confidence levels (the largest posterior probability), increasing, from 0 to
    /// 1 (Q + 1 edges for Q levels).
    pub confidence_edges: Vec<f64>,
    /// `log_evidence_sums[d][i][o][k]` = sum of `ln P_k` over the samples of bin (d, i) with
    /// outcome o (all true classes); the mean is what outcome o does to a belief.
    pub log_evidence_sums: Vec<Vec<Vec<Vec<f64>>>>,
}

impl FusedOutcomes {
    /// Number of outcomes for `k` classes: K · Q labelled ones and "not observed".
    pub fn outcome_count(&self, k: usize) -> usize {
        k * self.levels() + 1
    }

    /// Number of confidence levels Q.
    pub fn levels(&self) -> usize {
        self.confidence_edges.len().saturating_sub(1)
    }

    /// The outcome of a posterior `p` over `k` classes after one frame (`None`: not observed).
    pub fn outcome_of(&self, k: usize, p: Option<&[f64]>) -> usize {
        let Some(p) = p else {
            return k * self.levels();
        };
        let (j, pmax) = p
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |a, (c, v)| if v > a.1 { (c, v) } else { a },
            );
        let q = self.confidence_edges[1..self.levels()]
            .iter()
            .position(|&e| pmax < e)
            .unwrap_or(self.levels() - 1);
        j * self.levels() + q
    }
}

/// The observation channel per (distance, incidence) bin, ready for planning.
#[derive(Debug, Clone)]
pub struct ObservationModel {
    classes: Vec<String>,
    incidence_edges_deg: Vec<f64>,
    distance_edges_m: Vec<f64>,
    /// 1 (one table) or 2 (interior, then edge: [`EdgeSamples`]).
    sites: usize,
    /// `bins[site * n_dist * n_inc + d * n_inc + i]`.
    bins: Vec<Channel>,
    /// Samples per bin.
    samples: Vec<u64>,
    /// True when the outcomes are the fused belief after one frame.
    fused: bool,
    /// Fused models: the confidence levels of the outcomes.
    confidence_edges: Option<Vec<f64>>,
    /// Fused models: `calibration[bin][o]` = `P(true class | outcome o)` in the bin, from the
    /// counts (with the channel's pseudo-count): what one frame's outcome says about the class.
    calibration: Vec<Vec<Vec<f64>>>,
}

/// Outcomes of a fused bin that no class returns this often are dropped (the rows renormalised):
/// most of the K·Q + 1 outcomes are nearly impossible in a given bin, and each costs planning time.
pub const MIN_OUTCOME_PROB: f64 = 1e-3;

/// Bins with fewer samples than this borrow the pooled counts of their distance row (or of all).
pub const MIN_SAMPLES_PER_BIN: u64 = 200;

impl ObservationModel {
    /// Build the model from counts. Label model: Laplace-smoothed by one count per cell, so that
    /// no label is ever impossible. Fused model: each class row gets one pseudo-count spread
    /// like the whole table's outcomes of that class; an outcome's log-evidence is its mean in
    /// the bin's source (bin, row or table), or in the table when the source never saw it.
    /// The message of the error says what is inconsistent.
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
        let m = match &f.fused {
            None => k,
            Some(fo) => {
                let q = &fo.confidence_edges;
                if q.len() < 2
                    || q.windows(2).any(|w| w[1] <= w[0])
                    || q[0] != 0.0
                    || q[q.len() - 1] != 1.0
                {
                    return Err(
                        "fused.confidence_edges must increase from 0 to 1 (at least two)".into(),
                    );
                }
                fo.outcome_count(k)
            }
        };
        if f.counts.len() != nd
            || f.counts.iter().any(|r| {
                r.len() != ni
                    || r.iter()
                        .any(|mm| mm.len() != k || mm.iter().any(|row| row.len() != m))
            })
        {
            return Err(format!(
                "counts must be {nd} distance bins × {ni} incidence bins × {k} classes × {m} outcomes"
            ));
        }
        if let Some(fo) = &f.fused {
            let s = &fo.log_evidence_sums;
            if s.len() != nd
                || s.iter().any(|r| {
                    r.len() != ni
                        || r.iter().any(|mm| {
                            mm.len() != m
                                || mm
                                    .iter()
                                    .any(|u| u.len() != k || u.iter().any(|x| !x.is_finite()))
                        })
                })
            {
                return Err(format!(
                    "fused.log_evidence_sums must be {nd} × {ni} × {m} outcomes × {k} finite numbers"
                ));
            }
        }
        if let Some(e) = &f.edge {
            let shape_ok = e.counts.len() == nd
                && e.counts.iter().zip(&f.counts).all(|(er, r)| {
                    er.len() == ni
                        && er.iter().zip(r).all(|(em, mm)| {
                            em.len() == k
                                && em.iter().zip(mm).all(|(erow, row)| {
                                    erow.len() == m && erow.iter().zip(row).all(|(a, b)| a <= b)
                                })
                        })
                });
            if !shape_ok {
                return Err(format!(
                    "edge.counts must be {nd} × {ni} × {k} × {m} counts, each at most the one in counts"
                ));
            }
            let sums_ok = match &f.fused {
                None => e.log_evidence_sums.is_empty(),
                Some(_) => {
                    e.log_evidence_sums.len() == nd
                        && e.log_evidence_sums.iter().all(|r| {
                            r.len() == ni
                                && r.iter().all(|mm| {
                                    mm.len() == m
                                        && mm.iter().all(|u| {
                                            u.len() == k && u.iter().all(|x| x.is_finite())
                                        })
                                })
                        })
                }
            };
            if !sums_ok {
                return Err(format!(
                    "edge.log_evidence_sums must be {nd} × {ni} × {m} outcomes × {k} finite numbers for a fused model, absent for a label model"
                ));
            }
        }
        let sites = if f.edge.is_some() { 2 } else { 1 };
        // Counts (and log-evidence sums) of a bin, of its distance row and of the whole table,
        // per site: site 0 = all samples (no split) or the interior ones, site 1 = the edge ones.
        #[derive(Clone)]
        struct Pool {
            n: Vec<f64>,
            u: Vec<f64>,
            total: u64,
        }
        let zero = || Pool {
            n: vec![0.0; k * m],
            u: vec![0.0; m * k],
            total: 0,
        };
        let bin_pool = |site: usize, d: usize, i: usize| {
            let mut p = zero();
            for c in 0..k {
                for o in 0..m {
                    let all = f.counts[d][i][c][o];
                    let x = match (&f.edge, site) {
                        (None, _) => all,
                        (Some(e), 0) => all - e.counts[d][i][c][o],
                        (Some(e), _) => e.counts[d][i][c][o],
                    };
                    p.n[c * m + o] = x as f64;
                    p.total += x;
                }
            }
            if let Some(fo) = &f.fused {
                for o in 0..m {
                    for kk in 0..k {
                        let all = fo.log_evidence_sums[d][i][o][kk];
                        p.u[o * k + kk] = match (&f.edge, site) {
                            (None, _) => all,
                            (Some(e), 0) => all - e.log_evidence_sums[d][i][o][kk],
                            (Some(e), _) => e.log_evidence_sums[d][i][o][kk],
                        };
                    }
                }
            }
            p
        };
        let add = |a: &mut Pool, b: &Pool| {
            a.n.iter_mut().zip(&b.n).for_each(|(x, y)| *x += y);
            a.u.iter_mut().zip(&b.u).for_each(|(x, y)| *x += y);
            a.total += b.total;
        };
        let outcome_n = |p: &Pool, o: usize| (0..k).map(|c| p.n[c * m + o]).sum::<f64>();
        let channel = |src: &Pool, all: &Pool| -> (Channel, Vec<Vec<f64>>) {
            match &f.fused {
                None => {
                    let rows: Vec<Vec<f64>> = (0..k)
                        .map(|c| (0..m).map(|o| src.n[c * m + o] + 1.0).collect())
                        .collect();
                    let ch =
                        Channel::bayes(&Confusion::from_rows(&rows).expect("non-negative counts"));
                    (ch, Vec::new())
                }
                Some(_) => {
                    let evidence: Vec<Vec<f64>> = (0..m)
                        .map(|o| {
                            let (p, n) = if outcome_n(src, o) > 0.0 {
                                (src, outcome_n(src, o))
                            } else {
                                (all, outcome_n(all, o))
                            };
                            if n > 0.0 {
                                (0..k).map(|kk| p.u[o * k + kk] / n).collect()
                            } else {
                                vec![0.0; k] // never seen: leaves the belief as it is
                            }
                        })
                        .collect();
                    let prob: Vec<Vec<f64>> = (0..k)
                        .map(|c| {
                            let global: f64 = (0..m).map(|o| all.n[c * m + o]).sum();
                            (0..m)
                                .map(|o| {
                                    let prior = if global > 0.0 {
                                        all.n[c * m + o] / global
                                    } else {
                                        1.0 / m as f64
                                    };
                                    src.n[c * m + o] + prior
                                })
                                .collect()
                        })
                        .collect();
                    // P(c | o) ∝ n(c, o): the same counts and pseudo-counts, by column.
                    let calib = (0..m)
                        .map(|o| {
                            let mut col: Vec<f64> = (0..k).map(|c| prob[c][o]).collect();
                            super::belief::normalise(&mut col);
                            col
                        })
                        .collect();
                    let ch = Channel::fused(&prob, &evidence)
                        .expect("finite measured channel")
                        .compact(MIN_OUTCOME_PROB);
                    (ch, calib)
                }
            }
        };
        let mut bins = Vec::with_capacity(sites * nd * ni);
        let mut calibration = Vec::with_capacity(sites * nd * ni);
        let mut samples = Vec::with_capacity(sites * nd * ni);
        for site in 0..sites {
            let mut all = zero();
            let mut rows = vec![zero(); nd];
            for (d, row) in rows.iter_mut().enumerate() {
                for i in 0..ni {
                    let p = bin_pool(site, d, i);
                    add(row, &p);
                    add(&mut all, &p);
                }
            }
            for (d, row) in rows.iter().enumerate() {
                for i in 0..ni {
                    let p = bin_pool(site, d, i);
                    samples.push(p.total);
                    let src = if p.total >= MIN_SAMPLES_PER_BIN {
                        &p
                    } else if row.total >= MIN_SAMPLES_PER_BIN {
                        row
                    } else {
                        &all
                    };
                    let (ch, calib) = channel(src, &all);
                    bins.push(ch);
                    calibration.push(calib);
                }
            }
        }
        Ok(ObservationModel {
            classes: f.classes.clone(),
            incidence_edges_deg: inc.clone(),
            distance_edges_m: dist.clone(),
            sites,
            bins,
            samples,
            fused: f.fused.is_some(),
            confidence_edges: f.fused.as_ref().map(|fo| fo.confidence_edges.clone()),
            calibration,
        })
    }

    /// Read a model written by `surfmap simulate inspect --measure-model` (or any file of the
    /// same format), with its edge split if it has one.
    pub fn read(path: &Path) -> Result<Self> {
        ObservationModel::read_with(path, true)
    }

    /// [`ObservationModel::read`]; unless `split_edges`, the file's edge split is checked and
    /// then dropped: one table of all samples, the edge flag of a lookup ignored (as for a file
    /// without the split).
    pub fn read_with(path: &Path, split_edges: bool) -> Result<Self> {
        let mut f: ObservationModelFile = crate::atomic::read_json(path)?;
        let model = ObservationModel::from_file(&f).map_err(|m| Error::invalid_file(path, m))?;
        if split_edges || f.edge.is_none() {
            return Ok(model);
        }
        f.edge = None;
        ObservationModel::from_file(&f).map_err(|m| Error::invalid_file(path, m))
    }

    /// A model with one channel for every geometry (analytic tests only).
    pub fn uniform(classes: Vec<String>, channel: impl Into<Channel>) -> Self {
        ObservationModel {
            classes,
            incidence_edges_deg: vec![0.0, 90.0],
            distance_edges_m: vec![0.0, 100.0],
            sites: 1,
            bins: vec![channel.into()],
            samples: vec![0],
            fused: false,
            confidence_edges: None,
            calibration: Vec::new(),
        }
    }

    /// What one frame's outcome says about the class, measured (fused models only): for a
    /// surfel the map fused from exactly one frame, seen at `distance_m` and `incidence_deg`
    /// (`edge`: at an edge of the structure, see [`ObservationModel::bin_index`]),
    /// with the map posterior `posterior`, the share of the model's samples of the same bin and
    /// the same outcome (most probable class, confidence level) that were of each true class,
    /// `P(c | o) ∝ n(c, o)` (with the channel's pseudo-count). Unlike the map's posterior it is no
    /// more certain than the measured outcomes justify: a confident outcome that was wrong in 5 %
    /// of the samples leaves 0.95 at most. `None` for a label model or a posterior of another
    /// length.
    pub fn calibrated_belief(
        &self,
        distance_m: f64,
        incidence_deg: f64,
        edge: bool,
        posterior: &[f64],
    ) -> Option<&[f64]> {
        let edges = self.confidence_edges.as_ref()?;
        let k = self.classes.len();
        if posterior.len() != k {
            return None;
        }
        let fo = FusedOutcomes {
            confidence_edges: edges.clone(),
            log_evidence_sums: Vec::new(),
        };
        let o = fo.outcome_of(k, Some(posterior));
        let b = self.bin_index(distance_m, incidence_deg, edge);
        self.calibration.get(b)?.get(o).map(Vec::as_slice)
    }

    /// True when the outcomes are the fused belief after one frame ([`FusedOutcomes`]), false
    /// for a label confusion.
    pub fn is_fused(&self) -> bool {
        self.fused
    }

    /// True when the model measured edge and interior surfels apart ([`EdgeSamples`]); else the
    /// edge flag of a lookup is ignored.
    pub fn splits_edges(&self) -> bool {
        self.sites == 2
    }

    /// The largest view incidence the table measured, degrees: the upper edge of the last
    /// incidence column such that it and every column before it hold at least
    /// [`MIN_SAMPLES_PER_BIN`] samples (over all distances, edge and interior together); a column with fewer would be filled
    /// by its rows' pooled counts, i.e. by the other incidences. The first edge when even the
    /// first column is that sparse (an analytic model of one bin: its last edge).
    pub fn max_incidence_deg(&self) -> f64 {
        let ni = self.incidence_edges_deg.len() - 1;
        let nd = self.distance_edges_m.len() - 1;
        if self.samples.iter().all(|&n| n == 0) {
            return self.incidence_edges_deg[ni];
        }
        let measured = (0..ni)
            .take_while(|&i| {
                (0..self.sites * nd)
                    .map(|sd| self.samples[sd * ni + i])
                    .sum::<u64>()
                    >= MIN_SAMPLES_PER_BIN
            })
            .count();
        self.incidence_edges_deg[measured]
    }

    /// Class names.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// The channel for a surfel seen at `distance_m` and `incidence_deg`, at an edge of the
    /// structure or not (`edge`, used when the model [splits edges](Self::splits_edges)); values
    /// outside the table use its nearest bin; the working range decides whether there is an
    /// observation.
    pub fn channel(&self, distance_m: f64, incidence_deg: f64, edge: bool) -> &Channel {
        &self.bins[self.bin_index(distance_m, incidence_deg, edge)]
    }

    /// Index of the bin for (`distance_m`, `incidence_deg`, `edge`), for callers that cache per
    /// bin.
    pub fn bin_index(&self, distance_m: f64, incidence_deg: f64, edge: bool) -> usize {
        let d = bin_of(&self.distance_edges_m, distance_m);
        let i = bin_of(&self.incidence_edges_deg, incidence_deg);
        let (nd, ni) = (
            self.distance_edges_m.len() - 1,
            self.incidence_edges_deg.len() - 1,
        );
        let site = usize::from(edge && self.sites == 2);
        site * nd * ni + d * ni + i
    }

    /// The channel of bin `index` (see [`ObservationModel::bin_index`]).
    pub fn bin(&self, index: usize) -> &Channel {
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
            fused: None,
            edge: None,
            sample: "test".into(),
            command: "hand-made".into(),
        }
    }

    #[test]
    fn well_sampled_bin_uses_its_counts_smoothed() {
        let m = ObservationModel::from_file(&file()).unwrap();
        let c = m.channel(0.7, 10.0, false);
        assert!((c.prob(0, 0) - 899.0 / 1000.0).abs() < 1e-12);
    }

    #[test]
    fn sparse_bin_borrows_its_row() {
        let m = ObservationModel::from_file(&file()).unwrap();
        let c = m.channel(0.7, 50.0, false);
        // pooled row: [[908, 110], ...] + 1 → 909 / 1020
        assert!((c.prob(0, 0) - 909.0 / 1020.0).abs() < 1e-12);
        assert_eq!(m.samples(1), 40);
    }

    /// 1 distance bin × 2 incidence bins, 2 classes, confidence levels [0, 0.9) and [0.9, 1]:
    /// outcomes 0 = "a, unsure", 1 = "a, sure", 2 = "b, unsure", 3 = "b, sure", 4 = not observed.
    fn fused_file() -> ObservationModelFile {
        let (sure_a, unsure_b) = ([0.95f64.ln(), 0.05f64.ln()], [0.3f64.ln(), 0.7f64.ln()]);
        let mut sums = vec![vec![vec![vec![0.0; 2]; 5]; 2]; 1];
        // bin 0: 300 samples "a, sure" (class a: 280, class b: 20), 100 "b, unsure" (class b)
        sums[0][0][1] = sure_a.iter().map(|x| x * 300.0).collect();
        sums[0][0][2] = unsure_b.iter().map(|x| x * 100.0).collect();
        // bin 1: 10 samples, all "a, sure" from class a
        sums[0][1][1] = sure_a.iter().map(|x| x * 10.0).collect();
        ObservationModelFile {
            classes: vec!["a".into(), "b".into()],
            incidence_edges_deg: vec![0.0, 30.0, 60.0],
            distance_edges_m: vec![0.4, 1.1],
            counts: vec![vec![
                vec![vec![0, 280, 0, 0, 0], vec![0, 20, 100, 0, 0]],
                vec![vec![0, 10, 0, 0, 0], vec![0, 0, 0, 0, 0]],
            ]],
            fused: Some(FusedOutcomes {
                confidence_edges: vec![0.0, 0.9, 1.0],
                log_evidence_sums: sums,
            }),
            edge: None,
            sample: "test".into(),
            command: "hand-made".into(),
        }
    }

    #[test]
    fn fused_bins_carry_the_mean_belief_and_a_spread_pseudo_count() {
        let m = ObservationModel::from_file(&fused_file()).unwrap();
        assert!(m.is_fused());
        let c = m.channel(0.7, 10.0, false);
        // Only "a, sure" and "b, unsure" were ever seen; the other outcomes are dropped.
        assert_eq!(c.outcomes(), 2);
        // Outcome "a, sure" leaves (0.95, 0.05): factors (1, 0.05/0.95).
        assert!((c.factors(0)[1] - 0.05 / 0.95).abs() < 1e-12);
        // Class a's row: 280 of 280 samples, plus one pseudo-count spread like the table's
        // class-a outcomes (290 of 290 "a, sure") → 281 / 281; class b: (20 + 1·20/120) / 121.
        assert!((c.prob(0, 0) - 1.0).abs() < 1e-12);
        assert!((c.prob(1, 0) - (20.0 + 20.0 / 120.0) / 121.0).abs() < 1e-12);
        // The sparse bin borrows its (pooled) row, 410 samples.
        let c1 = m.channel(0.7, 50.0, false);
        assert!((c1.prob(1, 1) - (100.0 + 100.0 / 120.0) / 121.0).abs() < 1e-12);
        assert_eq!(m.samples(1), 10);
        let mut bad = fused_file();
        bad.fused.as_mut().unwrap().log_evidence_sums[0][0].pop();
        assert!(ObservationModel::from_file(&bad)
            .unwrap_err()
            .contains("log_evidence_sums"));
        let mut bad = fused_file();
        bad.fused.as_mut().unwrap().confidence_edges = vec![0.0, 0.95];
        assert!(ObservationModel::from_file(&bad)
            .unwrap_err()
            .contains("confidence_edges"));
        // The file round-trips through JSON; a label model keeps its old form.
        let f = fused_file();
        let back: ObservationModelFile =
            serde_json::from_str(&serde_json::to_string(&f).unwrap()).unwrap();
        assert_eq!(back, f);
        assert!(!serde_json::to_string(&file()).unwrap().contains("fused"));
    }

    #[test]
    fn calibrated_belief_of_one_frame_by_hand() {
        let m = ObservationModel::from_file(&fused_file()).unwrap();
        // Bin 0, outcome "a, sure" (map posterior 0.95, 0.05): class a 280 samples + pseudo-count
        // 1 (all of a's table outcomes are "a, sure"), class b 20 + 20/120 → P(a) = 281 / 301.17.
        let b = m
            .calibrated_belief(0.7, 10.0, false, &[0.95, 0.05])
            .unwrap();
        let pa = 281.0 / (281.0 + 20.0 + 20.0 / 120.0);
        assert!((b[0] - pa).abs() < 1e-12, "{b:?}");
        assert!((b[0] + b[1] - 1.0).abs() < 1e-12);
        // Outcome "b, unsure" (0.3, 0.7): only class b returned it: b gets 100 + 100/120 of
        // 100 + 100/120 + 0 (class a's pseudo-count never went there).
        let b = m.calibrated_belief(0.7, 10.0, false, &[0.3, 0.7]).unwrap();
        assert!((b[1] - 1.0).abs() < 1e-12, "{b:?}");
        // A label model has no calibration; a posterior of the wrong length neither.
        assert!(ObservationModel::from_file(&file())
            .unwrap()
            .calibrated_belief(0.7, 10.0, false, &[0.95, 0.05])
            .is_none());
        assert!(m.calibrated_belief(0.7, 10.0, false, &[1.0]).is_none());
    }

    /// One bin, 2 classes, levels [0, 0.9) and [0.9, 1] (outcomes a-unsure, a-sure, b-unsure,
    /// b-sure, not observed). All samples: class a 300 "a, sure" + 100 not observed, class b
    /// 300 "b, sure" + 100 not observed; of them at an edge: a 50 "a, sure" + 100 not observed,
    /// b 50 "b, sure" + 100 not observed (so every not-observed sample was at an edge).
    fn edge_file() -> ObservationModelFile {
        let (la, lb) = ([0.95f64.ln(), 0.05f64.ln()], [0.05f64.ln(), 0.95f64.ln()]);
        let sums = |na: f64, nb: f64| {
            let mut u = vec![vec![vec![vec![0.0; 2]; 5]; 1]; 1];
            u[0][0][1] = la.iter().map(|x| x * na).collect();
            u[0][0][3] = lb.iter().map(|x| x * nb).collect();
            u
        };
        ObservationModelFile {
            classes: vec!["a".into(), "b".into()],
            incidence_edges_deg: vec![0.0, 90.0],
            distance_edges_m: vec![0.4, 1.1],
            counts: vec![vec![vec![vec![0, 300, 0, 0, 100], vec![0, 0, 0, 300, 100]]]],
            fused: Some(FusedOutcomes {
                confidence_edges: vec![0.0, 0.9, 1.0],
                log_evidence_sums: sums(300.0, 300.0),
            }),
            edge: Some(EdgeSamples {
                rule: "hand-made".into(),
                counts: vec![vec![vec![vec![0, 50, 0, 0, 100], vec![0, 0, 0, 50, 100]]]],
                log_evidence_sums: sums(50.0, 50.0),
            }),
            sample: "test".into(),
            command: "hand-made".into(),
        }
    }

    #[test]
    fn edge_and_interior_samples_make_their_own_channels() {
        let m = ObservationModel::from_file(&edge_file()).unwrap();
        assert!(m.splits_edges());
        assert_eq!(m.bin_count(), 2);
        assert_eq!((m.samples(0), m.samples(1)), (500, 300));
        // Interior: class a 250 "a, sure" of 250, never unobserved: one view settles it.
        let inner = m.channel(0.7, 10.0, false);
        assert!((inner.confident_alone(0, 0.9) - 1.0).abs() < 1e-12);
        // Edge: class a 50 "a, sure" + 100 not observed, pseudo-count 1 spread the same way:
        // (50 + 50/150) / 151 = 1/3 confident, 2/3 not observed.
        let edge = m.channel(0.7, 10.0, true);
        assert!((edge.confident_alone(0, 0.9) - 1.0 / 3.0).abs() < 1e-12);
        assert!((edge.confident_alone(1, 0.9) - 1.0 / 3.0).abs() < 1e-12);
        // Expected gain from a uniform belief: interior 1 − H(0.95, 0.05), edge a third of it.
        let h = crate::plan::belief::entropy_bits(&[0.95, 0.05]);
        let g = |c: &Channel| crate::plan::belief::expected_information_gain(&[0.5, 0.5], c);
        assert!((g(inner) - (1.0 - h)).abs() < 1e-9, "{}", g(inner));
        assert!((g(edge) - (1.0 - h) / 3.0).abs() < 1e-9, "{}", g(edge));
        // The same file without the split is one table, whatever the flag: (300 + 300/400) / 401.
        let mut old = edge_file();
        old.edge = None;
        let json = serde_json::to_string(&old).unwrap();
        assert!(!json.contains("\"edge\""));
        let m = ObservationModel::from_file(&serde_json::from_str(&json).unwrap()).unwrap();
        assert!(!m.splits_edges());
        assert_eq!(m.bin_count(), 1);
        for e in [false, true] {
            assert_eq!(m.bin_index(0.7, 10.0, e), 0);
            assert!((m.channel(0.7, 10.0, e).confident_alone(0, 0.9) - 0.75).abs() < 1e-12);
        }
        // A file with the split round-trips; edge counts above the totals are refused.
        let f = edge_file();
        let back: ObservationModelFile =
            serde_json::from_str(&serde_json::to_string(&f).unwrap()).unwrap();
        assert_eq!(back, f);
        let mut bad = edge_file();
        bad.edge.as_mut().unwrap().counts[0][0][0][4] = 101;
        assert!(ObservationModel::from_file(&bad)
            .unwrap_err()
            .contains("edge.counts"));
        let mut bad = edge_file();
        bad.edge.as_mut().unwrap().log_evidence_sums.clear();
        assert!(ObservationModel::from_file(&bad)
            .unwrap_err()
            .contains("edge.log_evidence_sums"));
    }

    #[test]
    fn outcome_index_of_a_posterior() {
        let fo = fused_file().fused.unwrap();
        assert_eq!(fo.outcome_count(2), 5);
        assert_eq!(fo.outcome_of(2, Some(&[0.95, 0.05])), 1);
        assert_eq!(fo.outcome_of(2, Some(&[0.3, 0.7])), 2);
        assert_eq!(fo.outcome_of(2, Some(&[0.02, 0.98])), 3);
        assert_eq!(fo.outcome_of(2, None), 4);
    }

    #[test]
    fn measured_incidence_ends_at_the_first_sparse_column() {
        // file(): column 0–30° holds 1996 samples, 30–60° only 40 (< 200): measured to 30°.
        let m = ObservationModel::from_file(&file()).unwrap();
        assert_eq!(m.max_incidence_deg(), 30.0);
        let mut f = file();
        f.counts[0][1] = vec![vec![100, 10], vec![10, 100]];
        let m = ObservationModel::from_file(&f).unwrap();
        assert_eq!(m.max_incidence_deg(), 60.0);
        let u =
            ObservationModel::uniform(vec!["a".into(), "b".into()], Confusion::symmetric(2, 0.9));
        assert_eq!(u.max_incidence_deg(), 90.0);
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
