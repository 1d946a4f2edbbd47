//! Measuring the observation model from data: count, per bin of distance and view incidence, how
//! often a surfel of true class `c` came out labelled `j` after one view. The samples come from
//! simulator frames rendered at known poses and classified by the single-view core
//! (`surfmap plan measure-model`), or from any labelled data; the counts become an
//! [`ObservationModelFile`] stored with the command that measured them.

use super::model::ObservationModelFile;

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
        assert!(m.confusion(0.6, 10.0).get(0, 0) > 0.99);
        assert!(m.confusion(0.9, 10.0).get(0, 1) > 0.99);
    }
}
