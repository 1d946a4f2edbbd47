//! Measuring the observation model from data, per bin of distance and view incidence: either
//! how often a surfel of true class `c` came out labelled `j` after one view
//! ([`ConfusionCounter`], a label model), or what the surface map holds for it after that one
//! frame fused alone into an empty map ([`FusedBeliefCounter`], a fused model: the label, the
//! confidence level of the fused posterior and its log-probabilities, or nothing observed). The
//! samples come from simulator frames rendered at known poses, classified by the single-view
//! core and fused by the map (`surfmap simulate inspect --measure-model`), or from any labelled
//! data; the counts become an [`ObservationModelFile`] stored with the command that measured
//! them.

use super::model::{FusedOutcomes, ObservationModelFile};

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
        for (a, b) in self
            .counts
            .iter_mut()
            .flatten()
            .flatten()
            .flatten()
            .zip(other.counts.iter().flatten().flatten().flatten())
        {
            *a += b;
        }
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
            sample: sample.to_string(),
            command: command.to_string(),
        }
    }
}

/// The confidence levels of a fused model: the largest posterior probability after one frame,
/// split at the confident threshold 0.9 and around it.
pub const FUSED_CONFIDENCE_EDGES: [f64; 7] = [0.0, 0.6, 0.8, 0.9, 0.95, 0.98, 1.0];

/// Counts and log-evidence sums of the fused belief after one frame per (distance, incidence)
/// bin (see the module doc and [`FusedOutcomes`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FusedBeliefCounter {
    labels: ConfusionCounter,
    outcomes: FusedOutcomes,
    /// `counts[d][i][c][o]`.
    counts: Vec<Vec<Vec<Vec<u64>>>>,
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
        FusedBeliefCounter {
            labels: ConfusionCounter::new(classes, distance_edges_m, incidence_edges_deg),
            outcomes,
            counts: vec![vec![vec![vec![0; m]; k]; ni]; nd],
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

    /// Count one sample: a surfel of class `truth` seen at `distance_m`, `incidence_deg`, whose
    /// map posterior after the frame is `posterior` (`None`: the map has no surfel for it).
    /// Samples outside the table's edges are counted apart and not used.
    pub fn add(
        &mut self,
        distance_m: f64,
        incidence_deg: f64,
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
        self.samples += 1;
        if let Some(p) = posterior {
            for (s, &x) in self.outcomes.log_evidence_sums[d][i][o].iter_mut().zip(p) {
                *s += x.max(1e-300).ln();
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
        for (a, b) in self
            .counts
            .iter_mut()
            .flatten()
            .flatten()
            .flatten()
            .zip(other.counts.iter().flatten().flatten().flatten())
        {
            *a += b;
        }
        for (a, b) in self
            .outcomes
            .log_evidence_sums
            .iter_mut()
            .flatten()
            .flatten()
            .flatten()
            .zip(
                other
                    .outcomes
                    .log_evidence_sums
                    .iter()
                    .flatten()
                    .flatten()
                    .flatten(),
            )
        {
            *a += b;
        }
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
            sample: sample.to_string(),
            command: command.to_string(),
        }
    }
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
        assert!(m.channel(0.6, 10.0).prob(0, 0) > 0.99);
        assert!(m.channel(0.9, 10.0).prob(0, 1) > 0.99);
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
            c.add(0.6, 10.0, 0, Some(&[0.96, 0.04])); // near: sure and right
            c.add(0.9, 10.0, 0, Some(&[0.7, 0.3])); // far: right, unsure
            c.add(0.9, 10.0, 1, None); // far: not observed
        }
        c.add(1.5, 10.0, 0, Some(&[0.5, 0.5]));
        let mut d = c.clone_empty();
        d.add(0.6, 10.0, 1, Some(&[0.2, 0.8]));
        c.absorb(&d);
        assert_eq!((c.total(), c.outside()), (901, 1));
        assert!((c.accuracy() - 601.0 / 901.0).abs() < 1e-12);
        assert!((c.confident_accuracy() - 300.0 / 901.0).abs() < 1e-12);
        let m = ObservationModel::from_file(&c.into_file("test", "unit test")).unwrap();
        // Near, class a: outcome 1 ("a, sure") with mean belief (0.96, 0.04).
        let near = m.channel(0.6, 10.0);
        assert!(near.confident_alone(0, 0.9) > 0.99);
        assert!(near.confident_alone(1, 0.9) < 0.01);
        let sure = (0..near.outcomes())
            .max_by(|&a, &b| near.prob(0, a).total_cmp(&near.prob(0, b)))
            .unwrap();
        assert!((near.factors(sure)[1] - 0.04 / 0.96).abs() < 1e-9);
        // Far: class a stays unsure (right label, weak), class b is not observed.
        let far = m.channel(0.9, 10.0);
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
}
