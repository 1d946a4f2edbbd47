//! Class beliefs and the expected information gain of one more observation of a surfel.
//!
//! A surfel's class belief `b` (probabilities over K classes) is observed through a classifier
//! whose confusion `C[c][j] = P(label j | true class c)` depends on the view (see
//! [`super::model`]). One observation with label `j` updates the belief by Bayes' rule,
//! `b'_k ∝ b_k C[k][j]`. The expected information gain of an observation is the mutual
//! information between the class and the label, `H(b) − Σ_j P(j) H(b | j)` with
//! `P(j) = Σ_c b_c C[c][j]` — the expected reduction of class entropy (bits). This is the
//! quantity paper 1's future work asks the views to maximise.
//!
//! Observations already *planned* but not yet made (greedy selection of several views) are
//! carried exactly as a [`PlannedOutcomes`]: the distribution of the surfel's future belief over
//! the labels those views may return — a list of weighted branches, one per distinct posterior
//! (views of the same confusion give the same posterior for the same label counts, so branches
//! merge; at most [`MAX_BRANCHES`] are kept, the lightest pruned). The gain of one more view is
//! then the conditional mutual information `I(class; new label | planned labels) =
//! Σ_branches w · I_post(class; label)`. Labels of different views are independent given the
//! class, so this gain is never negative and never grows when a view is added (the entropy
//! reduction is submodular, Krause & Guestrin 2005): diminishing returns, and a surfel that is
//! already certain gains nothing.

/// Smallest probability used inside a logarithm (keeps `ln 0` out of the sums).
pub const PROB_FLOOR: f64 = 1e-9;

/// Shannon entropy of a probability vector, in bits. Zero entries contribute nothing.
pub fn entropy_bits(p: &[f64]) -> f64 {
    p.iter().filter(|&&x| x > 0.0).map(|&x| -x * x.log2()).sum()
}

/// Normalise `p` in place so that it sums to one; a vector with no mass becomes uniform.
pub fn normalise(p: &mut [f64]) {
    let s: f64 = p.iter().sum();
    if s > 0.0 && s.is_finite() {
        p.iter_mut().for_each(|x| *x /= s);
    } else {
        let u = 1.0 / p.len() as f64;
        p.iter_mut().for_each(|x| *x = u);
    }
}

/// A K×K confusion matrix, row `c` = true class, column `j` = label: `P(label j | class c)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Confusion {
    k: usize,
    /// Row-major K×K probabilities, every row sums to one.
    p: Vec<f64>,
}

impl Confusion {
    /// A confusion matrix from its rows (each is normalised; a row with no mass becomes uniform).
    /// Returns `None` if the rows are not square or contain a negative or non-finite value.
    pub fn from_rows(rows: &[Vec<f64>]) -> Option<Self> {
        let k = rows.len();
        if k == 0 || rows.iter().any(|r| r.len() != k) {
            return None;
        }
        if rows.iter().flatten().any(|x| !x.is_finite() || *x < 0.0) {
            return None;
        }
        let mut p = Vec::with_capacity(k * k);
        for r in rows {
            let mut r = r.clone();
            normalise(&mut r);
            p.extend(r);
        }
        Some(Confusion { k, p })
    }

    /// A classifier that is right with probability `accuracy` and otherwise picks one of the
    /// other classes uniformly (useful for tests and analytic checks).
    pub fn symmetric(k: usize, accuracy: f64) -> Self {
        let off = if k > 1 {
            (1.0 - accuracy) / (k - 1) as f64
        } else {
            0.0
        };
        let p = (0..k * k)
            .map(|i| if i / k == i % k { accuracy } else { off })
            .collect();
        Confusion { k, p }
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.k
    }

    /// `P(label j | true class c)`.
    #[inline]
    pub fn get(&self, c: usize, j: usize) -> f64 {
        self.p[c * self.k + j]
    }

    /// Row `c`: the label distribution of true class `c`.
    pub fn row(&self, c: usize) -> &[f64] {
        &self.p[c * self.k..(c + 1) * self.k]
    }

    /// Mean of the diagonal (the accuracy under a uniform class prior).
    pub fn mean_accuracy(&self) -> f64 {
        (0..self.k).map(|c| self.get(c, c)).sum::<f64>() / self.k as f64
    }
}

/// Bayes update of `belief` with one observed `label` through `confusion`: `b_k ∝ b_k C[k][label]`.
pub fn update_with_label(belief: &[f64], confusion: &Confusion, label: usize) -> Vec<f64> {
    let mut b: Vec<f64> = belief
        .iter()
        .enumerate()
        .map(|(k, &x)| x * confusion.get(k, label))
        .collect();
    normalise(&mut b);
    b
}

/// Mutual information between the class and one label (bits): the expected entropy reduction of
/// `belief` from one observation through `confusion`.
pub fn expected_information_gain(belief: &[f64], confusion: &Confusion) -> f64 {
    let k = belief.len();
    let h0 = entropy_bits(belief);
    let mut post = vec![0.0; k];
    let mut expected_h = 0.0;
    for j in 0..k {
        let mut pj = 0.0;
        for (c, p) in post.iter_mut().enumerate() {
            *p = belief[c] * confusion.get(c, j);
            pj += *p;
        }
        if pj > 0.0 {
            post.iter_mut().for_each(|x| *x /= pj);
            expected_h += pj * entropy_bits(&post);
        }
    }
    (h0 - expected_h).max(0.0)
}

/// Most branches a [`PlannedOutcomes`] keeps.
pub const MAX_BRANCHES: usize = 96;

/// The distribution of a surfel's belief after the views planned so far (see the module doc).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlannedOutcomes {
    /// (probability of the branch, belief in that branch); empty = no planned view.
    branches: Vec<(f64, Vec<f64>)>,
}

impl PlannedOutcomes {
    /// No planned view yet.
    pub fn none() -> Self {
        PlannedOutcomes::default()
    }

    /// True while no view has been added.
    pub fn is_empty(&self) -> bool {
        self.branches.is_empty()
    }

    /// Number of distinct future beliefs carried.
    pub fn branch_count(&self) -> usize {
        self.branches.len().max(1)
    }

    fn for_each_branch(&self, belief: &[f64], mut f: impl FnMut(f64, &[f64])) {
        if self.branches.is_empty() {
            f(1.0, belief);
        } else {
            for (w, b) in &self.branches {
                f(*w, b);
            }
        }
    }

    /// Add one planned observation through `confusion` of a surfel whose current belief is
    /// `belief`: every branch splits by the label the view may return.
    pub fn add(&mut self, belief: &[f64], confusion: &Confusion) {
        let k = belief.len();
        let mut next: Vec<(f64, Vec<f64>)> = Vec::new();
        self.for_each_branch(belief, |w, b| {
            for j in 0..k {
                let mut post: Vec<f64> = (0..k).map(|c| b[c] * confusion.get(c, j)).collect();
                let pj: f64 = post.iter().sum();
                if pj <= 0.0 || w * pj < 1e-12 {
                    continue;
                }
                post.iter_mut().for_each(|x| *x /= pj);
                next.push((w * pj, post));
            }
        });
        // Merge branches with the same posterior (same label counts through the same confusion).
        let key = |b: &[f64]| -> Vec<i64> { b.iter().map(|x| (x * 1e6).round() as i64).collect() };
        next.sort_by_cached_key(|a| key(&a.1));
        let mut merged: Vec<(f64, Vec<f64>)> = Vec::with_capacity(next.len());
        for (w, b) in next {
            match merged.last_mut() {
                Some((mw, mb)) if key(mb) == key(&b) => *mw += w,
                _ => merged.push((w, b)),
            }
        }
        if merged.len() > MAX_BRANCHES {
            merged.sort_by(|a, b| b.0.total_cmp(&a.0));
            merged.truncate(MAX_BRANCHES);
        }
        let total: f64 = merged.iter().map(|x| x.0).sum();
        merged.iter_mut().for_each(|x| x.0 /= total);
        self.branches = merged;
    }

    /// Expected entropy (bits) of the belief after the planned views.
    pub fn expected_entropy(&self, belief: &[f64]) -> f64 {
        let mut h = 0.0;
        self.for_each_branch(belief, |w, b| h += w * entropy_bits(b));
        h
    }

    /// Expected information gain (bits) of one more observation through `confusion`, on top of
    /// the planned views: `Σ_branches w · I(class; label)`.
    pub fn gain_of(&self, belief: &[f64], confusion: &Confusion) -> f64 {
        let mut g = 0.0;
        self.for_each_branch(belief, |w, b| {
            g += w * expected_information_gain(b, confusion)
        });
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn entropy_of_uniform_is_log2_k() {
        assert!((entropy_bits(&[0.25; 4]) - 2.0).abs() < 1e-12);
        assert_eq!(entropy_bits(&[1.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn perfect_classifier_removes_all_entropy() {
        let c = Confusion::symmetric(4, 1.0);
        assert!((expected_information_gain(&[0.25; 4], &c) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn useless_classifier_gains_nothing() {
        let c = Confusion::symmetric(4, 0.25);
        assert!(expected_information_gain(&[0.4, 0.3, 0.2, 0.1], &c).abs() < 1e-12);
    }

    #[test]
    fn binary_symmetric_channel_matches_closed_form() {
        // Uniform binary class through a channel with error e: I = 1 − H2(e).
        let e: f64 = 0.1;
        let h2 = -(e * e.log2() + (1.0 - e) * (1.0 - e).log2());
        let c = Confusion::symmetric(2, 1.0 - e);
        let g = expected_information_gain(&[0.5, 0.5], &c);
        assert!((g - (1.0 - h2)).abs() < 1e-12, "{g}");
    }

    #[test]
    fn certain_surfel_gains_nothing() {
        let c = Confusion::symmetric(4, 0.8);
        assert!(expected_information_gain(&[1.0, 0.0, 0.0, 0.0], &c).abs() < 1e-12);
        let mut ev = PlannedOutcomes::none();
        ev.add(&[1.0, 0.0, 0.0, 0.0], &c);
        assert!(ev.gain_of(&[1.0, 0.0, 0.0, 0.0], &c).abs() < 1e-12);
    }

    #[test]
    fn bayes_update_hand_worked() {
        // b = (0.5, 0.5), C = [[0.8, 0.2], [0.3, 0.7]], label 0 → (0.4, 0.15)/0.55.
        let c = Confusion::from_rows(&[vec![0.8, 0.2], vec![0.3, 0.7]]).unwrap();
        let b = update_with_label(&[0.5, 0.5], &c, 0);
        assert!((b[0] - 0.4 / 0.55).abs() < 1e-12 && (b[1] - 0.15 / 0.55).abs() < 1e-12);
    }

    #[test]
    fn planned_views_give_diminishing_returns() {
        let c = Confusion::symmetric(4, 0.7);
        let b = [0.25; 4];
        let mut ev = PlannedOutcomes::none();
        let mut last = ev.gain_of(&b, &c);
        for _ in 0..6 {
            ev.add(&b, &c);
            let g = ev.gain_of(&b, &c);
            assert!(g < last, "gain did not fall: {g} ≥ {last}");
            assert!(g >= 0.0);
            last = g;
        }
        assert!(ev.expected_entropy(&b) < 2.0);
    }

    #[test]
    fn planned_gain_equals_brute_force_conditional_mutual_information() {
        // Two planned views through different confusions, then a third: compare with the
        // definition I(C; L3 | L1, L2) = H(C | L1, L2) − H(C | L1, L2, L3) by enumeration.
        let b = [0.5, 0.3, 0.2];
        let c1 = Confusion::from_rows(&[
            vec![0.8, 0.1, 0.1],
            vec![0.2, 0.7, 0.1],
            vec![0.1, 0.3, 0.6],
        ])
        .unwrap();
        let c2 = Confusion::symmetric(3, 0.6);
        let c3 = Confusion::from_rows(&[
            vec![0.9, 0.05, 0.05],
            vec![0.1, 0.6, 0.3],
            vec![0.2, 0.2, 0.6],
        ])
        .unwrap();
        let cond_entropy = |views: &[&Confusion]| -> f64 {
            let n = views.len();
            let mut h = 0.0;
            for code in 0..3usize.pow(n as u32) {
                let labels: Vec<usize> = (0..n).map(|v| code / 3usize.pow(v as u32) % 3).collect();
                let joint: Vec<f64> = (0..3)
                    .map(|c| {
                        b[c] * views
                            .iter()
                            .zip(&labels)
                            .map(|(m, &j)| m.get(c, j))
                            .product::<f64>()
                    })
                    .collect();
                let p: f64 = joint.iter().sum();
                let post: Vec<f64> = joint.iter().map(|x| x / p).collect();
                h += p * entropy_bits(&post);
            }
            h
        };
        let exact = cond_entropy(&[&c1, &c2]) - cond_entropy(&[&c1, &c2, &c3]);
        let mut ev = PlannedOutcomes::none();
        ev.add(&b, &c1);
        ev.add(&b, &c2);
        assert!((ev.expected_entropy(&b) - cond_entropy(&[&c1, &c2])).abs() < 1e-9);
        assert!(
            (ev.gain_of(&b, &c3) - exact).abs() < 1e-9,
            "{} vs {exact}",
            ev.gain_of(&b, &c3)
        );
    }

    #[test]
    fn rejects_malformed_confusion() {
        assert!(Confusion::from_rows(&[vec![1.0, 0.0]]).is_none());
        assert!(Confusion::from_rows(&[vec![1.0, -0.1], vec![0.0, 1.0]]).is_none());
        assert!(Confusion::from_rows(&[]).is_none());
    }

    fn belief_strategy() -> impl Strategy<Value = Vec<f64>> {
        proptest::collection::vec(0.0f64..1.0, 4).prop_map(|mut v| {
            v[0] += 1e-3;
            normalise(&mut v);
            v
        })
    }

    proptest! {
        #[test]
        fn gain_is_between_zero_and_entropy(b in belief_strategy(), acc in 0.25f64..1.0) {
            let c = Confusion::symmetric(4, acc);
            let g = expected_information_gain(&b, &c);
            prop_assert!(g >= 0.0);
            prop_assert!(g <= entropy_bits(&b) + 1e-9);
            // With no planned view, the evidence form equals the mutual information.
            let ev = PlannedOutcomes::none();
            prop_assert!((ev.gain_of(&b, &c) - g).abs() < 1e-12);
        }

        #[test]
        fn planned_view_never_raises_gain(b in belief_strategy(), acc in 0.3f64..0.99) {
            let c = Confusion::symmetric(4, acc);
            let mut ev = PlannedOutcomes::none();
            let g0 = ev.gain_of(&b, &c);
            ev.add(&b, &c);
            let g1 = ev.gain_of(&b, &c);
            prop_assert!(g1 <= g0 + 1e-9, "{} > {}", g1, g0);
        }
    }
}
