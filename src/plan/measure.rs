//! Measuring the observation model from data, per bin of distance and view incidence: either
//! how often a surfel of true class `c` came out labelled `j` after one view
//! ([`ConfusionCounter`], a label model), or what the surface map holds for it after that one
//! frame fused alone into an empty map ([`FusedBeliefCounter`], a fused model: the label, the
//! confidence level of the fused posterior and its log-probabilities, or nothing observed). The
//! samples come from simulator frames rendered at known poses, classified by the single-view
//! core and fused by the map (`surfmap simulate inspect --measure-model`), or from any labelled
//! data; the counts become an [`ObservationModelFile`] stored with the command that measured
//! them. The fused counter also counts apart the samples at an edge of the structure
//! ([`super::edges`], [`EdgeSamples`]), and [`unobserved_by_bin`] compares how often edge and
//! interior samples end with no map surfel.

use super::model::{EdgeSamples, FusedOutcomes, ObservationModelFile};

/// Add table `b` to table `a` element by element (the 4-level count and log-sum tables of the
/// counters: distance × incidence × class × outcome or channel; same shapes).
fn add_tables<T: Copy + std::ops::AddAssign>(a: &mut [Vec<Vec<Vec<T>>>], b: &[Vec<Vec<Vec<T>>>]) {
    for (a, b) in a
        .iter_mut()
        .flatten()
        .flatten()
        .flatten()
        .zip(b.iter().flatten().flatten().flatten())
    {
        *a += *b;
    }
}

/// Label counts per (distance, incidence) bin.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfusionCounter {
    classes: Vec<String>,
    incidence_edges_deg: Vec<f64>,
    distance_edges_m: Vec<f64>,
    counts: Vec<Vec<Vec<Vec<u64>>>>,
    outside: u64,
}

impl ConfusionCounter {
    /// An empty counter with the given classes and bin edges (increasing).
    pub fn new(
        classes: Vec<String>,
        distance_edges_m: Vec<f64>,
        incidence_edges_deg: Vec<f64>,
    ) -> Self {
        let k = classes.len();
        let counts = vec![
            vec![vec![vec![0; k]; k]; incidence_edges_deg.len() - 1];
            distance_edges_m.len() - 1
        ];
        ConfusionCounter {
            classes,
            incidence_edges_deg,
            distance_edges_m,
            counts,
            outside: 0,
        }
    }

    fn bin(edges: &[f64], x: f64) -> Option<usize> {
        if !(x >= edges[0] && x < edges[edges.len() - 1]) {
            return None;
        }
        Some(
            edges
                .windows(2)
                .position(|w| x < w[1])
                .unwrap_or(edges.len() - 2),
        )
    }

    /// An empty counter with the same classes and edges.
    pub fn clone_empty(&self) -> Self {
        ConfusionCounter::new(
            self.classes.clone(),
            self.distance_edges_m.clone(),
            self.incidence_edges_deg.clone(),
        )
    }

    /// Count one sample; samples outside the table's edges are counted apart and not used.
    pub fn add(&mut self, distance_m: f64, incidence_deg: f64, truth: usize, label: usize) {
        let k = self.classes.len();
        match (
            Self::bin(&self.distance_edges_m, distance_m),
            Self::bin(&self.incidence_edges_deg, incidence_deg),
        ) {
            (Some(d), Some(i)) if truth < k && label < k => self.counts[d][i][truth][label] += 1,
            _ => self.outside += 1,
        }
    }

    /// Add the counts of another counter with the same classes and edges.
    pub fn absorb(&mut self, other: &ConfusionCounter) {
        add_tables(&mut self.counts, &other.counts);
        self.outside += other.outside;
    }

    /// Samples counted inside the table.
    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().flatten().flatten().sum()
    }

    /// Samples outside the table's edges.
    pub fn outside(&self) -> u64 {
        self.outside
    }

    /// Fraction of the counted samples labelled correctly.
    pub fn accuracy(&self) -> f64 {
        let mut right = 0u64;
        for m in self.counts.iter().flatten() {
            for (c, row) in m.iter().enumerate() {
                right += row[c];
            }
        }
        right as f64 / self.total().max(1) as f64
    }

    /// The model file, recording what a sample is and the command that measured it.
    pub fn into_file(self, sample: &str, command: &str) -> ObservationModelFile {
        ObservationModelFile {
            classes: self.classes,
            incidence_edges_deg: self.incidence_edges_deg,
            distance_edges_m: self.distance_edges_m,
            counts: self.counts,
            fused: None,
            edge: None,
            sample: sample.to_string(),
            command: command.to_string(),
        }
    }
}

/// The confidence levels of a fused model: the largest posterior probability after one frame,
/// split at the confident threshold 0.9 and around it.
pub const FUSED_CONFIDENCE_EDGES: [f64; 7] = [0.0, 0.6, 0.8, 0.9, 0.95, 0.98, 1.0];

/// The edge rule a fused counter records in its file ([`EdgeSamples::rule`]).
pub const EDGE_RULE: &str = "structure edge: fewer than 8 surfels of its own face within 1.5 grid cells (plan::edges::face_edges; map-only plans: plan::edges::map_edges)";

/// Counts and log-evidence sums of the fused belief after one frame per (distance, incidence)
/// bin (see the module doc and [`FusedOutcomes`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FusedBeliefCounter {
    labels: ConfusionCounter,
    outcomes: FusedOutcomes,
    /// `counts[d][i][c][o]`.
    counts: Vec<Vec<Vec<Vec<u64>>>>,
    /// The part of `counts` and of the log-evidence sums that lay at an edge of the structure.
    edge: EdgeSamples,
    samples: u64,
    right: u64,
    confident_right: u64,
}

impl FusedBeliefCounter {
    /// An empty counter with the given classes, bin edges (increasing) and confidence levels
    /// (increasing from 0 to 1, e.g. [`FUSED_CONFIDENCE_EDGES`]).
    pub fn new(
        classes: Vec<String>,
        distance_edges_m: Vec<f64>,
        incidence_edges_deg: Vec<f64>,
        confidence_edges: Vec<f64>,
    ) -> Self {
        let k = classes.len();
        let (nd, ni) = (distance_edges_m.len() - 1, incidence_edges_deg.len() - 1);
        let outcomes = FusedOutcomes {
            confidence_edges,
            log_evidence_sums: Vec::new(),
        };
        let m = outcomes.outcome_count(k);
        let outcomes = FusedOutcomes {
            log_evidence_sums: vec![vec![vec![vec![0.0; k]; m]; ni]; nd],
            ..outcomes
        };
        let counts = vec![vec![vec![vec![0; m]; k]; ni]; nd];
        FusedBeliefCounter {
            labels: ConfusionCounter::new(classes, distance_edges_m, incidence_edges_deg),
            edge: EdgeSamples {
                rule: EDGE_RULE.to_string(),
                counts: counts.clone(),
                log_evidence_sums: outcomes.log_evidence_sums.clone(),
            },
            outcomes,
            counts,
            samples: 0,
            right: 0,
            confident_right: 0,
        }
    }

    /// An empty counter with the same classes, edges and levels.
    pub fn clone_empty(&self) -> Self {
        FusedBeliefCounter::new(
            self.labels.classes.clone(),
            self.labels.distance_edges_m.clone(),
            self.labels.incidence_edges_deg.clone(),
            self.outcomes.confidence_edges.clone(),
        )
    }

    /// Count one sample: a surfel of class `truth` seen at `distance_m`, `incidence_deg`, at an
    /// edge of the structure or not (`edge`), whose map posterior after the frame is `posterior`
    /// (`None`: the map has no surfel for it). Samples outside the table's edges are counted
    /// apart and not used.
    pub fn add(
        &mut self,
        distance_m: f64,
        incidence_deg: f64,
        edge: bool,
        truth: usize,
        posterior: Option<&[f64]>,
    ) {
        let k = self.labels.classes.len();
        let d = ConfusionCounter::bin(&self.labels.distance_edges_m, distance_m);
        let i = ConfusionCounter::bin(&self.labels.incidence_edges_deg, incidence_deg);
        let (Some(d), Some(i)) = (d, i) else {
            self.labels.outside += 1;
            return;
        };
        if truth >= k || posterior.is_some_and(|p| p.len() != k) {
            self.labels.outside += 1;
            return;
        }
        let o = self.outcomes.outcome_of(k, posterior);
        self.counts[d][i][truth][o] += 1;
        if edge {
            self.edge.counts[d][i][truth][o] += 1;
        }
        self.samples += 1;
        if let Some(p) = posterior {
            for (kk, &x) in p.iter().enumerate() {
                let l = x.max(1e-300).ln();
                self.outcomes.log_evidence_sums[d][i][o][kk] += l;
                if edge {
                    self.edge.log_evidence_sums[d][i][o][kk] += l;
                }
            }
            let best = crate::classify::argmax(p);
            if best == truth {
                self.right += 1;
                if p[truth] >= 0.9 {
                    self.confident_right += 1;
                }
            }
        }
    }

    /// Add the counts of another counter with the same classes, edges and levels.
    pub fn absorb(&mut self, other: &FusedBeliefCounter) {
        add_tables(&mut self.counts, &other.counts);
        add_tables(
            &mut self.outcomes.log_evidence_sums,
            &other.outcomes.log_evidence_sums,
        );
        add_tables(&mut self.edge.counts, &other.edge.counts);
        add_tables(
            &mut self.edge.log_evidence_sums,
            &other.edge.log_evidence_sums,
        );
        self.samples += other.samples;
        self.right += other.right;
        self.confident_right += other.confident_right;
        self.labels.outside += other.labels.outside;
    }

    /// Samples counted inside the table.
    pub fn total(&self) -> u64 {
        self.samples
    }

    /// Samples outside the table's edges.
    pub fn outside(&self) -> u64 {
        self.labels.outside
    }

    /// Fraction of the samples whose most probable class after the frame is the true one
    /// (unobserved samples count as wrong).
    pub fn accuracy(&self) -> f64 {
        self.right as f64 / self.samples.max(1) as f64
    }

    /// Fraction of the samples the frame alone left confident (p ≥ 0.9) and correct.
    pub fn confident_accuracy(&self) -> f64 {
        self.confident_right as f64 / self.samples.max(1) as f64
    }

    /// The model file, recording what a sample is and the command that measured it.
    pub fn into_file(self, sample: &str, command: &str) -> ObservationModelFile {
        ObservationModelFile {
            classes: self.labels.classes,
            incidence_edges_deg: self.labels.incidence_edges_deg,
            distance_edges_m: self.labels.distance_edges_m,
            counts: self.counts,
            fused: Some(self.outcomes),
            edge: Some(self.edge),
            sample: sample.to_string(),
            command: command.to_string(),
        }
    }
}

/// How often the samples of one (distance, incidence) bin ended with no map surfel, at an edge
/// of the structure and inside it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct UnobservedBin {
    /// Distance bin, metres (lower, upper edge).
    pub distance_m: [f64; 2],
    /// Incidence bin, degrees (lower, upper edge).
    pub incidence_deg: [f64; 2],
    /// Interior samples.
    pub interior: u64,
    /// Interior samples with no map surfel.
    pub interior_unobserved: u64,
    /// Edge samples.
    pub edge: u64,
    /// Edge samples with no map surfel.
    pub edge_unobserved: u64,
}

impl UnobservedBin {
    /// Share of the interior samples with no map surfel (`None` without samples).
    pub fn interior_share(&self) -> Option<f64> {
        (self.interior > 0).then(|| self.interior_unobserved as f64 / self.interior as f64)
    }

    /// Share of the edge samples with no map surfel (`None` without samples).
    pub fn edge_share(&self) -> Option<f64> {
        (self.edge > 0).then(|| self.edge_unobserved as f64 / self.edge as f64)
    }
}

/// Per bin (distance-major), the not-observed counts of edge and interior samples of a fused
/// model file that splits edges; `None` for a label model or a file without the split.
pub fn unobserved_by_bin(file: &ObservationModelFile) -> Option<Vec<UnobservedBin>> {
    let fo = file.fused.as_ref()?;
    let e = file.edge.as_ref()?;
    let none = fo.outcome_count(file.classes.len()) - 1;
    let mut out = Vec::new();
    for (d, dw) in file.distance_edges_m.windows(2).enumerate() {
        for (i, iw) in file.incidence_edges_deg.windows(2).enumerate() {
            let sum = |t: &[Vec<Vec<Vec<u64>>>], only_none: bool| -> u64 {
                t[d][i]
                    .iter()
                    .map(|row| {
                        if only_none {
                            row[none]
                        } else {
                            row.iter().sum()
                        }
                    })
                    .sum()
            };
            let (all, all_none) = (sum(&file.counts, false), sum(&file.counts, true));
            let (edge, edge_none) = (sum(&e.counts, false), sum(&e.counts, true));
            out.push(UnobservedBin {
                distance_m: [dw[0], dw[1]],
                incidence_deg: [iw[0], iw[1]],
                interior: all - edge,
                interior_unobserved: all_none - edge_none,
                edge,
                edge_unobserved: edge_none,
            });
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::model::ObservationModel;

    #[test]
    fn counts_land_in_their_bins_and_build_a_model() {
        let mut c = ConfusionCounter::new(
            vec!["a".into(), "b".into()],
            vec![0.5, 0.75, 1.0],
            vec![0.0, 45.0],
        );
        for _ in 0..300 {
            c.add(0.6, 10.0, 0, 0);
            c.add(0.6, 10.0, 1, 1);
            c.add(0.9, 10.0, 0, 1);
            c.add(0.9, 10.0, 1, 1);
        }
        c.add(1.5, 10.0, 0, 0);
        c.add(0.6, 50.0, 0, 0);
        assert_eq!(c.total(), 1200);
        assert_eq!(c.outside(), 2);
        assert!((c.accuracy() - 0.75).abs() < 1e-12);
        let m = ObservationModel::from_file(&c.into_file("test", "unit test")).unwrap();
        assert!(m.channel(0.6, 10.0, false).prob(0, 0) > 0.99);
        assert!(m.channel(0.9, 10.0, false).prob(0, 1) > 0.99);
    }

    #[test]
    fn fused_samples_land_in_their_outcomes_and_build_a_model() {
        let mut c = FusedBeliefCounter::new(
            vec!["a".into(), "b".into()],
            vec![0.5, 0.75, 1.0],
            vec![0.0, 45.0],
            vec![0.0, 0.9, 1.0],
        );
        for _ in 0..300 {
            c.add(0.6, 10.0, false, 0, Some(&[0.96, 0.04])); // near: sure and right
            c.add(0.9, 10.0, false, 0, Some(&[0.7, 0.3])); // far: right, unsure
            c.add(0.9, 10.0, false, 1, None); // far: not observed
        }
        c.add(1.5, 10.0, false, 0, Some(&[0.5, 0.5]));
        let mut d = c.clone_empty();
        d.add(0.6, 10.0, false, 1, Some(&[0.2, 0.8]));
        c.absorb(&d);
        assert_eq!((c.total(), c.outside()), (901, 1));
        assert!((c.accuracy() - 601.0 / 901.0).abs() < 1e-12);
        assert!((c.confident_accuracy() - 300.0 / 901.0).abs() < 1e-12);
        let m = ObservationModel::from_file(&c.into_file("test", "unit test")).unwrap();
        // Near, class a: outcome 1 ("a, sure") with mean belief (0.96, 0.04).
        let near = m.channel(0.6, 10.0, false);
        assert!(near.confident_alone(0, 0.9) > 0.99);
        assert!(near.confident_alone(1, 0.9) < 0.01);
        let sure = (0..near.outcomes())
            .max_by(|&a, &b| near.prob(0, a).total_cmp(&near.prob(0, b)))
            .unwrap();
        assert!((near.factors(sure)[1] - 0.04 / 0.96).abs() < 1e-9);
        // Far: class a stays unsure (right label, weak), class b is not observed.
        let far = m.channel(0.9, 10.0, false);
        assert!(far.confident_alone(0, 0.9) < 0.01);
        let mut post = [0.0; 2];
        let likely = |c: usize| {
            (0..far.outcomes())
                .max_by(|&a, &b| far.prob(c, a).total_cmp(&far.prob(c, b)))
                .unwrap()
        };
        far.posterior_into(&[0.5, 0.5], likely(0), &mut post);
        assert!((post[0] - 0.7).abs() < 1e-9, "{post:?}");
        far.posterior_into(&[0.5, 0.5], likely(1), &mut post);
        assert!((post[0] - 0.5).abs() < 1e-12, "not observed: {post:?}");
    }

    #[test]
    fn edge_samples_are_counted_apart_and_compared() {
        let mut c = FusedBeliefCounter::new(
            vec!["a".into(), "b".into()],
            vec![0.5, 1.0],
            vec![0.0, 45.0],
            vec![0.0, 0.9, 1.0],
        );
        // Interior: 300 samples of class a left sure and right, 30 not observed.
        for _ in 0..300 {
            c.add(0.6, 10.0, false, 0, Some(&[0.96, 0.04]));
        }
        for _ in 0..30 {
            c.add(0.6, 10.0, false, 0, None);
        }
        // Edge (counted in another counter and absorbed): class b, 100 sure, 150 not observed.
        let mut d = c.clone_empty();
        for _ in 0..100 {
            d.add(0.6, 10.0, true, 1, Some(&[0.04, 0.96]));
        }
        for _ in 0..150 {
            d.add(0.6, 10.0, true, 1, None);
        }
        c.absorb(&d);
        let f = c.into_file("test", "unit test");
        assert_eq!(f.edge.as_ref().unwrap().rule, EDGE_RULE);
        let u = unobserved_by_bin(&f).unwrap();
        assert_eq!(u.len(), 1);
        let b = &u[0];
        assert_eq!(
            (b.interior, b.interior_unobserved, b.edge, b.edge_unobserved),
            (330, 30, 250, 150)
        );
        assert!((b.edge_share().unwrap() - 0.6).abs() < 1e-12);
        assert!((b.interior_share().unwrap() - 30.0 / 330.0).abs() < 1e-12);
        let m = ObservationModel::from_file(&f).unwrap();
        assert!(m.splits_edges());
        // Edge, class b: (100 + 100/250) / 251 = 0.4 left confident; interior, class a:
        // (300 + 300/330) / 331.
        let edge = m.channel(0.6, 10.0, true);
        assert!((edge.confident_alone(1, 0.9) - 0.4).abs() < 1e-12);
        let inner = m.channel(0.6, 10.0, false);
        let want = (300.0 + 300.0 / 330.0) / 331.0;
        assert!((inner.confident_alone(0, 0.9) - want).abs() < 1e-12);
        // A label counter's file has no split to compare.
        let labels = ConfusionCounter::new(
            vec!["a".into(), "b".into()],
            vec![0.5, 1.0],
            vec![0.0, 45.0],
        );
        assert!(unobserved_by_bin(&labels.into_file("test", "unit test")).is_none());
    }
}
