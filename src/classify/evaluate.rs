//! Accuracy of per-pixel classifications against ground-truth labels: overall accuracy,
//! per-class accuracy (recall of each true class) and the confusion matrix with rows = truth and
//! columns = prediction, as in paper 1's Tables I–III. Pixels whose truth is ignored (255) are
//! skipped; pixels with a truth but no prediction (no depth, grazing light) are counted apart.

use serde::Serialize;

use super::posterior::PosteriorImage;
use crate::frame::{LabelImage, IGNORE_LABEL};

/// A K×K confusion matrix, rows = true class, columns = predicted class.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Confusion {
    /// Number of classes.
    pub classes: usize,
    /// Row-major counts.
    pub counts: Vec<u64>,
    /// Labelled pixels that got no prediction.
    pub unclassified: u64,
}

impl Confusion {
    /// An all-zero matrix.
    pub fn new(classes: usize) -> Self {
        Confusion {
            classes,
            counts: vec![0; classes * classes],
            unclassified: 0,
        }
    }
    /// Count one pixel.
    pub fn add(&mut self, truth: usize, predicted: usize) {
        self.counts[truth * self.classes + predicted] += 1;
    }
    /// Add another matrix of the same size.
    pub fn merge(&mut self, other: &Confusion) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.unclassified += other.unclassified;
    }
    /// Count `truth` pixels against the most probable class of `posteriors`.
    pub fn from_images(posteriors: &PosteriorImage, truth: &LabelImage) -> Self {
        let k = posteriors.classes;
        let mut c = Confusion::new(k);
        for (i, &t) in truth.data.iter().enumerate() {
            if t == IGNORE_LABEL || t as usize >= k {
                continue;
            }
            match posteriors.argmax(i) {
                Some((p, _)) => c.add(t as usize, p),
                None => c.unclassified += 1,
            }
        }
        c
    }
    /// Count at (truth, predicted).
    pub fn get(&self, truth: usize, predicted: usize) -> u64 {
        self.counts[truth * self.classes + predicted]
    }
    /// Classified pixels.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }
    /// Fraction of classified pixels on the diagonal (`None` with no pixels).
    pub fn accuracy(&self) -> Option<f64> {
        let t = self.total();
        (t > 0).then(|| (0..self.classes).map(|i| self.get(i, i)).sum::<u64>() as f64 / t as f64)
    }
    /// Per true class, the fraction predicted correctly (`None` for a class with no pixels).
    pub fn per_class(&self) -> Vec<Option<f64>> {
        (0..self.classes)
            .map(|i| {
                let row: u64 = (0..self.classes).map(|j| self.get(i, j)).sum();
                (row > 0).then(|| self.get(i, i) as f64 / row as f64)
            })
            .collect()
    }
    /// Rows as nested vectors (for JSON).
    pub fn rows(&self) -> Vec<Vec<u64>> {
        self.counts
            .chunks(self.classes)
            .map(|r| r.to_vec())
            .collect()
    }
}

/// The `report.json` of `surfmap classify`.
#[derive(Debug, Clone, Serialize)]
pub struct ClassificationReport {
    /// Class names.
    pub classes: Vec<String>,
    /// Overall accuracy over classified labelled pixels (null if none).
    pub accuracy: Option<f64>,
    /// Per-class accuracy (null for a class absent from the truth).
    pub per_class: Vec<Option<f64>>,
    /// Confusion matrix, rows = truth.
    pub confusion: Vec<Vec<u64>>,
    /// Labelled pixels left unclassified.
    pub unclassified: u64,
}

impl ClassificationReport {
    /// The report of a confusion matrix.
    pub fn new(classes: &[String], c: &Confusion) -> Self {
        ClassificationReport {
            classes: classes.to_vec(),
            accuracy: c.accuracy(),
            per_class: c.per_class(),
            confusion: c.rows(),
            unclassified: c.unclassified,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_worked_matrix() {
        let mut c = Confusion::new(3);
        // truth 0: 3 right, 1 as class 2; truth 1: 2 right; truth 2: none
        for _ in 0..3 {
            c.add(0, 0);
        }
        c.add(0, 2);
        c.add(1, 1);
        c.add(1, 1);
        assert_eq!(c.total(), 6);
        assert!((c.accuracy().unwrap() - 5.0 / 6.0).abs() < 1e-12);
        assert_eq!(c.per_class(), vec![Some(0.75), Some(1.0), None]);
        assert_eq!(c.rows(), vec![vec![3, 0, 1], vec![0, 2, 0], vec![0, 0, 0]]);
    }

    #[test]
    fn from_images_skips_ignored_and_counts_unclassified() {
        let mut post = PosteriorImage::unclassified(3, 1, 2);
        post.data[0..2].copy_from_slice(&[0.9, 0.1]);
        post.data[2..4].copy_from_slice(&[0.2, 0.8]);
        let truth = LabelImage {
            width: 3,
            height: 1,
            data: vec![0, IGNORE_LABEL, 1],
        };
        let c = Confusion::from_images(&post, &truth);
        assert_eq!(c.get(0, 0), 1);
        assert_eq!(c.total(), 1);
        assert_eq!(c.unclassified, 1);
    }
}
