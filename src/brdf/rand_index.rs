//! Agreement of two partitions of the same points — here K-means classes against simulated
//! regions — by counting pairs of points (Rand 1971; Hubert & Arabie 1985, "Comparing
//! partitions", J. Classification 2, 193–218). With `n_ij` points in class `i` and region `j`,
//! `a_i`, `b_j` the class and region sizes and `N = C(n, 2)` pairs, the Rand index is the
//! fraction of pairs on which the two agree (together in both or apart in both), and the adjusted
//! Rand index is `ARI = (Σ C(n_ij,2) − E) / (½(Σ C(a_i,2) + Σ C(b_j,2)) − E)` with
//! `E = Σ C(a_i,2) · Σ C(b_j,2) / N`: 1 for identical partitions up to renaming, 0 in expectation
//! for independent random ones, −0.5 at worst. It is computed as scikit-learn's
//! `adjusted_rand_score` does, from the pair counts in exact integers,
//! `ARI = 2(tp·tn − fn·fp) / ((tp+fn)(fn+tn) + (tp+fp)(fp+tn))` (the same quotient), and like it
//! is 1 when no pair is split differently (`fn = fp = 0`: identical partitions, fewer than two
//! points), the only case where the denominator can be 0 (both partitions one cluster, or both
//! all singletons). **Degenerate but defined**: when exactly one partition is a single cluster
//! `E = Σ C(n_ij,2)`, so the ARI is exactly 0 whatever the other partition is — the correct value
//! of the formula (scikit-learn gives 0.0 too) but one that says nothing about how the other
//! partition is split; [`crate::brdf::truth`] withholds it for a single-region truth and reports
//! the Rand index and the largest class's share beside it. Dimensionless; no units.

use std::collections::HashMap;

/// The pair counts of two labellings `a` (classes) and `b` (regions) of the same points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairCounts {
    /// Points.
    pub points: u64,
    /// Distinct labels in `a`.
    pub clusters_a: usize,
    /// Distinct labels in `b`.
    pub clusters_b: usize,
    /// Points in the largest cluster of `a`.
    pub largest_a: u64,
    /// Pairs together in `a` and in `b` (`Σ C(n_ij, 2)`, tp).
    pub together_both: u128,
    /// Pairs together in `a` (`Σ C(a_i, 2)`, tp + fp).
    pub together_a: u128,
    /// Pairs together in `b` (`Σ C(b_j, 2)`, tp + fn).
    pub together_b: u128,
}

fn pairs(n: u64) -> u128 {
    let n = n as u128;
    n * n.saturating_sub(1) / 2
}

impl PairCounts {
    /// Count the pairs of two labellings of the same points. Panics if the lengths differ.
    pub fn new(a: &[usize], b: &[usize]) -> Self {
        assert_eq!(a.len(), b.len(), "labellings of different length");
        let mut table: HashMap<(usize, usize), u64> = HashMap::new();
        let mut size_a: HashMap<usize, u64> = HashMap::new();
        let mut size_b: HashMap<usize, u64> = HashMap::new();
        for (&x, &y) in a.iter().zip(b) {
            *table.entry((x, y)).or_default() += 1;
            *size_a.entry(x).or_default() += 1;
            *size_b.entry(y).or_default() += 1;
        }
        PairCounts {
            points: a.len() as u64,
            clusters_a: size_a.len(),
            clusters_b: size_b.len(),
            largest_a: size_a.values().copied().max().unwrap_or(0),
            together_both: table.values().map(|&n| pairs(n)).sum(),
            together_a: size_a.values().map(|&n| pairs(n)).sum(),
            together_b: size_b.values().map(|&n| pairs(n)).sum(),
        }
    }

    /// All pairs, `C(n, 2)`.
    pub fn total(&self) -> u128 {
        pairs(self.points)
    }

    /// `(tp, fp, fn, tn)`: pairs together in both, together in `a` only, together in `b` only,
    /// apart in both.
    pub fn confusion(&self) -> (u128, u128, u128, u128) {
        let tp = self.together_both;
        let fp = self.together_a - tp;
        let fn_ = self.together_b - tp;
        let tn = self.total() + tp - self.together_a - self.together_b;
        (tp, fp, fn_, tn)
    }

    /// The Rand index: the fraction of pairs together in both or apart in both (1 for fewer than
    /// two points).
    pub fn rand_index(&self) -> f64 {
        let (tp, _, _, tn) = self.confusion();
        let total = self.total();
        if total == 0 {
            return 1.0;
        }
        (tp + tn) as f64 / total as f64
    }

    /// The adjusted Rand index (module doc): 1 when no pair is split differently, otherwise the
    /// quotient, which is exactly 0 when one partition is a single cluster and the other is not.
    pub fn adjusted_rand_index(&self) -> f64 {
        let (tp, fp, fn_, tn) = self.confusion();
        if fp == 0 && fn_ == 0 {
            return 1.0;
        }
        let (tp, fp, fn_, tn) = (tp as i128, fp as i128, fn_ as i128, tn as i128);
        let num = 2 * (tp * tn - fn_ * fp);
        let den = (tp + fn_) * (fn_ + tn) + (tp + fp) * (fp + tn);
        num as f64 / den as f64
    }
}

/// The adjusted Rand index of two labellings of the same points (1 = identical up to renaming,
/// ≈ 0 = chance, exactly 0 when one is a single cluster and the other not; module doc). Panics
/// if the lengths differ.
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> f64 {
    PairCounts::new(a, b).adjusted_rand_index()
}

/// The Rand index of two labellings of the same points: the fraction of pairs they agree on.
/// Panics if the lengths differ.
pub fn rand_index(a: &[usize], b: &[usize]) -> f64 {
    PairCounts::new(a, b).rand_index()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(x: f64, want: f64) {
        assert!((x - want).abs() < 1e-12, "{x} vs {want}");
    }

    #[test]
    fn both_a_single_cluster_is_one() {
        // No pair is split differently (fn = fp = 0); the quotient would be 0/0.
        let p = PairCounts::new(&[3, 3, 3, 3], &[0, 0, 0, 0]);
        assert_eq!(p.confusion(), (6, 0, 0, 0));
        assert_eq!(p.adjusted_rand_index(), 1.0);
        assert_eq!(p.rand_index(), 1.0);
        // Both all singletons: 0/0 as well, identical partitions.
        assert_eq!(adjusted_rand_index(&[0, 1, 2], &[2, 0, 1]), 1.0);
        // No pairs at all.
        assert_eq!(adjusted_rand_index(&[0], &[5]), 1.0);
        assert_eq!(adjusted_rand_index(&[], &[]), 1.0);
        assert_eq!(rand_index(&[], &[]), 1.0);
    }

    #[test]
    fn truth_single_prediction_split_is_exactly_zero() {
        // a = {0,0,0,1}, b = one region: 6 pairs, together in a: C(3,2) = 3, all together in b.
        // tp = 3, fp = 0, fn = 3, tn = 0 → ARI = 2(3·0 − 3·0)/(6·3 + 3·0) = 0 (not 0/0).
        // Hubert–Arabie: Σ C(n_ij,2) = 3, E = 3·6/6 = 3, max = 4.5 → (3 − 3)/1.5 = 0.
        let p = PairCounts::new(&[0, 0, 0, 1], &[0, 0, 0, 0]);
        assert_eq!(p.confusion(), (3, 0, 3, 0));
        assert_eq!((p.clusters_a, p.clusters_b, p.largest_a), (2, 1, 3));
        assert_eq!(p.adjusted_rand_index(), 0.0);
        close(p.rand_index(), 3.0 / 6.0);
        // Whatever the split, and symmetric: a single-cluster prediction of split regions.
        assert_eq!(adjusted_rand_index(&[0, 1, 2, 3], &[7; 4]), 0.0);
        assert_eq!(adjusted_rand_index(&[0, 0, 1, 1], &[7; 4]), 0.0);
        assert_eq!(adjusted_rand_index(&[7; 4], &[0, 0, 0, 1]), 0.0);
        close(rand_index(&[0, 1, 2, 3], &[7; 4]), 0.0);
        close(rand_index(&[0, 0, 1, 1], &[7; 4]), 2.0 / 6.0);
    }

    #[test]
    fn identical_partitions_with_permuted_labels_are_one() {
        assert_eq!(adjusted_rand_index(&[0, 0, 1, 1], &[1, 1, 0, 0]), 1.0);
        let a = [0, 0, 1, 1, 2, 2, 2, 5];
        let b = [9, 9, 4, 4, 0, 0, 0, 1];
        assert_eq!(adjusted_rand_index(&a, &b), 1.0);
        assert_eq!(rand_index(&a, &b), 1.0);
    }

    #[test]
    fn textbook_examples() {
        // scikit-learn's user guide: adjusted_rand_score([0,0,1,2], [0,0,1,1]) = 0.57,
        // rand_score = 0.83. By hand: Σ C(n_ij,2) = 1, Σ C(a_i,2) = 1, Σ C(b_j,2) = 2, N = 6,
        // E = 1/3, max = 3/2 → ARI = (2/3)/(7/6) = 4/7; tp 1, fp 0, fn 1, tn 4 → RI = 5/6.
        close(adjusted_rand_index(&[0, 0, 1, 2], &[0, 0, 1, 1]), 4.0 / 7.0);
        close(adjusted_rand_index(&[0, 0, 1, 1], &[0, 0, 1, 2]), 4.0 / 7.0);
        close(rand_index(&[0, 0, 1, 2], &[0, 0, 1, 1]), 5.0 / 6.0);
        // and adjusted_rand_score([0,0,1,1], [0,1,0,1]) = −0.5: Σ C(n_ij,2) = 0, E = 2·2/6,
        // max = 2 → (−2/3)/(4/3).
        close(adjusted_rand_index(&[0, 0, 1, 1], &[0, 1, 0, 1]), -0.5);
        // a = {0,0,0,1,1,1}, b = {0,0,1,1,2,2}: Σ C(n_ij,2) = 2, rows 6, cols 3, E = 6·3/15 =
        // 1.2, max = 4.5 → ARI = 0.8/3.3.
        close(
            adjusted_rand_index(&[0, 0, 0, 1, 1, 1], &[0, 0, 1, 1, 2, 2]),
            0.8 / 3.3,
        );
        // Contingency table [[1,1,0],[1,2,1],[0,0,4]] (n = 10): Σ C(n_ij,2) = 1 + 6 = 7,
        // rows 2,4,4 → 13, cols 2,3,5 → 14, N = 45, E = 182/45, max = 13.5 →
        // ARI = (133/45)/(425.5/45) = 266/851; pairs tp 7, fp 6, fn 7, tn 25 → RI = 32/45.
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (i, row) in [[1, 1, 0], [1, 2, 1], [0, 0, 4]].iter().enumerate() {
            for (j, &n) in row.iter().enumerate() {
                a.extend(std::iter::repeat_n(i, n));
                b.extend(std::iter::repeat_n(j, n));
            }
        }
        let p = PairCounts::new(&a, &b);
        assert_eq!(p.confusion(), (7, 6, 7, 25));
        close(p.adjusted_rand_index(), 266.0 / 851.0);
        close(p.rand_index(), 32.0 / 45.0);
    }

    /// Hubert & Arabie's quotient in floating point, for pairs that do not hit its 0/0.
    fn hubert_arabie(a: &[usize], b: &[usize]) -> Option<f64> {
        let p = PairCounts::new(a, b);
        let (ij, ra, rb, n) = (
            p.together_both as f64,
            p.together_a as f64,
            p.together_b as f64,
            p.total() as f64,
        );
        let e = ra * rb / n;
        let den = 0.5 * (ra + rb) - e;
        (den.abs() > 1e-9).then(|| (ij - e) / den)
    }

    proptest! {
        #[test]
        fn agrees_with_hubert_arabie_symmetric_and_bounded(
            ab in proptest::collection::vec((0usize..4, 0usize..3), 2..60),
            shift in 1usize..5,
        ) {
            let (a, b): (Vec<usize>, Vec<usize>) = ab.into_iter().unzip();
            let ari = adjusted_rand_index(&a, &b);
            prop_assert!((-0.5 - 1e-12..=1.0).contains(&ari), "{}", ari);
            prop_assert_eq!(ari, adjusted_rand_index(&b, &a));
            // Renaming labels changes nothing.
            let renamed: Vec<usize> = a.iter().map(|&x| (x + shift) % 4 + 10 * shift).collect();
            prop_assert_eq!(ari, adjusted_rand_index(&renamed, &b));
            if let Some(h) = hubert_arabie(&a, &b) {
                prop_assert!((ari - h).abs() < 1e-9, "{} vs {}", ari, h);
            }
            let ri = rand_index(&a, &b);
            prop_assert!((0.0..=1.0).contains(&ri));
        }
    }
}
