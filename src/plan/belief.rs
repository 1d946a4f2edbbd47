//! Class beliefs and the expected information gain of one more observation of a surfel.
//!
//! A view of a surfel is an observation channel ([`Channel`]): it returns one of M outcomes with
//! probability `P(o | true class c)` (depending on the view's distance and incidence, measured:
//! [`super::model`]), and outcome `o` turns the surfel's belief `b` into `b'_k ∝ b_k f_o[k]`.
//! With a *label* channel the outcome is the classifier's label `j` and `f_j[k] = C[k][j]`, the
//! confusion (Bayes' rule). With a *fused* channel the outcome is what the surface map holds
//! after the frame alone — most probable class, confidence level, or nothing — and `f_o` is the
//! measured mean posterior it leaves; the map adds a frame's log-evidence to the belief
//! (`crate::map::belief`), so `b ⊙ f_o` is what the map will hold, tempering and all. The
//! expected information gain of a view is `H(b) − Σ_o P(o) H(b'_o)` with
//! `P(o) = Σ_c b_c P(o | c)` — the expected reduction of class entropy (bits; for a label
//! channel, the mutual information between class and label). This is the quantity paper 1's
//! future work asks the views to maximise. [`GainKind::Confident`] instead counts the expected
//! rise of the probability that the surfel ends confident and correct.
//!
//! Observations already *planned* but not yet made (greedy selection of several views) are
//! carried exactly as a [`PlannedOutcomes`]: the distribution of the surfel's future belief over
//! the outcomes those views may return — a list of weighted branches, one per distinct posterior
//! (views of the same channel give the same posterior for the same outcome counts, so branches
//! merge; at most [`MAX_BRANCHES`] are kept, the lightest pruned, and none below
//! [`MIN_BRANCH_WEIGHT`]). The gain of one more view is
//! then `Σ_branches w · gain(branch belief)`; for label channels this is the conditional mutual
//! information `I(class; new label | planned labels)`. Labels of different views are
//! independent given the class, so this gain is never negative and never grows when a view is
//! added (the entropy reduction is submodular, Krause & Guestrin 2005): diminishing returns, and
//! a surfel that is already certain gains nothing. (A fused channel's update is the map's, not
//! Bayes' rule, so its gain is the expected entropy reduction of the map's belief, clamped at 0.)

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

/// The rows, each normalised ([`normalise`]), one after the other.
fn normalised_rows(rows: &[Vec<f64>]) -> Vec<f64> {
    let mut p = Vec::with_capacity(rows.iter().map(Vec::len).sum());
    for r in rows {
        let at = p.len();
        p.extend_from_slice(r);
        normalise(&mut p[at..]);
    }
    p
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
        Some(Confusion {
            k,
            p: normalised_rows(rows),
        })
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

/// What one view does to a surfel: it returns one of M outcomes with probability
/// `P(o | class c)`, and outcome `o` multiplies the surfel's belief by the factors `f_o[k]`
/// (then normalised), `b'_k ∝ b_k f_o[k]`.
///
/// Two kinds are built from measurements ([`super::model`]):
/// - **label** ([`Channel::bayes`]): the outcome is the classifier's label, the factors are the
///   confusion column `f_o[k] = C[k][o]` (Bayes' rule);
/// - **fused** ([`Channel::fused`]): the outcome is what the surface map holds after the view
///   alone (label, confidence level, or nothing), and the factors are the measured mean belief
///   the map is left with, `f_o[k] = exp(mean ln P_k)` — fusion adds a frame's log-evidence
///   (`crate::map::belief`), so a prior belief `b` becomes `b ⊙ f_o` exactly as the map makes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    k: usize,
    m: usize,
    /// Row-major K×M: `P(outcome o | class c)`, every row sums to one.
    p: Vec<f64>,
    /// Row-major M×K: the factors of outcome `o`, largest 1.
    factor: Vec<f64>,
    /// `log2` of `factor` (−∞ for a zero factor), for the posterior entropies of
    /// [`expected_information_gain`] without a logarithm per class and outcome.
    log2_factor: Vec<f64>,
}

impl Channel {
    /// The label channel of a confusion matrix (outcome = label, Bayes update).
    pub fn bayes(confusion: &Confusion) -> Self {
        let k = confusion.classes();
        let p = confusion.p.clone();
        let mut factor = vec![0.0; k * k];
        for o in 0..k {
            let col: Vec<f64> = (0..k).map(|c| confusion.get(c, o)).collect();
            let max = col.iter().copied().fold(0.0, f64::max);
            for c in 0..k {
                factor[o * k + c] = if max > 0.0 { col[c] / max } else { 1.0 };
            }
        }
        Channel::new(k, k, p, factor)
    }

    fn new(k: usize, m: usize, p: Vec<f64>, factor: Vec<f64>) -> Self {
        let log2_factor = factor.iter().map(|f| f.log2()).collect();
        Channel {
            k,
            m,
            p,
            factor,
            log2_factor,
        }
    }

    /// A channel from outcome probabilities `prob_rows[c][o]` (each row normalised) and the mean
    /// log-belief `log_evidence[o][k]` each outcome leaves. `None` if the shapes disagree or a
    /// value is negative (probabilities) or not finite.
    pub fn fused(prob_rows: &[Vec<f64>], log_evidence: &[Vec<f64>]) -> Option<Self> {
        let k = prob_rows.len();
        let m = log_evidence.len();
        if k == 0
            || m == 0
            || prob_rows.iter().any(|r| r.len() != m)
            || log_evidence.iter().any(|r| r.len() != k)
            || prob_rows
                .iter()
                .flatten()
                .any(|x| !x.is_finite() || *x < 0.0)
            || log_evidence.iter().flatten().any(|x| !x.is_finite())
        {
            return None;
        }
        let p = normalised_rows(prob_rows);
        let mut factor = Vec::with_capacity(m * k);
        for u in log_evidence {
            let max = u.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            factor.extend(u.iter().map(|x| (x - max).exp()));
        }
        Some(Channel::new(k, m, p, factor))
    }

    /// The channel without the outcomes that no class returns with probability `min_prob` or
    /// more (each row renormalised over the others): fewer outcomes to sum over when planning.
    pub fn compact(&self, min_prob: f64) -> Self {
        let keep: Vec<usize> = (0..self.m)
            .filter(|&o| (0..self.k).any(|c| self.prob(c, o) >= min_prob))
            .collect();
        if keep.is_empty() || keep.len() == self.m {
            return self.clone();
        }
        let m = keep.len();
        let mut p = Vec::with_capacity(self.k * m);
        for c in 0..self.k {
            let mut row: Vec<f64> = keep.iter().map(|&o| self.prob(c, o)).collect();
            normalise(&mut row);
            p.extend(row);
        }
        let factor = keep
            .iter()
            .flat_map(|&o| self.factors(o).iter().copied())
            .collect();
        Channel::new(self.k, m, p, factor)
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.k
    }

    /// Number of outcomes.
    pub fn outcomes(&self) -> usize {
        self.m
    }

    /// `P(outcome o | true class c)`.
    #[inline]
    pub fn prob(&self, c: usize, o: usize) -> f64 {
        self.p[c * self.m + o]
    }

    /// The factors outcome `o` multiplies a belief with.
    #[inline]
    pub fn factors(&self, o: usize) -> &[f64] {
        &self.factor[o * self.k..(o + 1) * self.k]
    }

    /// Probability that a view of a surfel of class `c` leaves an *uninformed* surfel (uniform
    /// belief) with its true class at `≥ confident` (what one view alone makes confident).
    pub fn confident_alone(&self, c: usize, confident: f64) -> f64 {
        let uniform = vec![1.0 / self.k as f64; self.k];
        let mut post = vec![0.0; self.k];
        (0..self.m)
            .filter(|&o| {
                self.posterior_into(&uniform, o, &mut post);
                post[c] >= confident
            })
            .map(|o| self.prob(c, o))
            .sum()
    }

    /// The belief after outcome `o` of a surfel believed `belief`, written into `out`; returns
    /// the probability of the outcome, `Σ_c b_c P(o | c)`.
    #[inline]
    pub fn posterior_into(&self, belief: &[f64], o: usize, out: &mut [f64]) -> f64 {
        let f = self.factors(o);
        let mut s = 0.0;
        let mut po = 0.0;
        for c in 0..self.k {
            out[c] = belief[c] * f[c];
            s += out[c];
            po += belief[c] * self.p[c * self.m + o];
        }
        if s > 0.0 {
            out.iter_mut().for_each(|x| *x /= s);
        } else {
            out.copy_from_slice(belief);
        }
        po
    }
}

impl From<Confusion> for Channel {
    fn from(c: Confusion) -> Self {
        Channel::bayes(&c)
    }
}

/// The expected entropy reduction (bits) of `belief` from one observation through `channel`:
/// `H(b) − Σ_o P(o) H(b'_o)`. For a label channel this is the mutual information between the
/// class and the label; for a fused channel it is the expected entropy reduction of the *map's*
/// belief (never below zero).
///
/// The posterior after outcome `o` is `u / s` with `u_k = b_k f_o[k]` and `s = Σ u_k`, so its
/// entropy is `log2 s − (Σ_k u_k (log2 b_k + log2 f_o[k])) / s`: one logarithm per outcome, the
/// class logarithms taken once per belief and once per channel (the planner's greedy loop spends
/// most of its time here).
pub fn expected_information_gain(belief: &[f64], channel: &Channel) -> f64 {
    let (k, m) = (channel.k, channel.m);
    let h0 = entropy_bits(belief);
    let expected_h = with_scratch(k, |log2_b| {
        for (l, &b) in log2_b.iter_mut().zip(belief) {
            *l = b.log2();
        }
        let mut expected_h = 0.0;
        for o in 0..m {
            let f = &channel.factor[o * k..(o + 1) * k];
            let lf = &channel.log2_factor[o * k..(o + 1) * k];
            let (mut s, mut t, mut po) = (0.0, 0.0, 0.0);
            for c in 0..k {
                let u = belief[c] * f[c];
                if u > 0.0 {
                    s += u;
                    t += u * (log2_b[c] + lf[c]);
                }
                po += belief[c] * channel.p[c * m + o];
            }
            if po > 0.0 {
                // a posterior with no mass is left as the prior (as `posterior_into` does)
                let h = if s > 0.0 {
                    (s.log2() - t / s).max(0.0)
                } else {
                    h0
                };
                expected_h += po * h;
            }
        }
        expected_h
    });
    (h0 - expected_h).max(0.0)
}

/// `f` run on a zeroed scratch belief of `k` classes, on the stack up to 16 classes (the gains
/// run per surfel and outcome inside the planner's greedy loop: no allocation there).
#[inline]
fn with_scratch<R>(k: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    if k <= 16 {
        f(&mut [0.0f64; 16][..k])
    } else {
        f(&mut vec![0.0; k])
    }
}

/// What a view's gain on one surfel measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainKind {
    /// The expected reduction of class entropy, bits ([`expected_information_gain`]).
    Entropy,
    /// The expected rise of the probability that the surfel ends confident and correct — its
    /// most probable class is the true one with probability ≥ `confident`
    /// ([`expected_confident_gain`]; the true class is unknown, so it is averaged over the belief).
    Confident {
        /// The confidence threshold, e.g. 0.9.
        confident: f64,
    },
}

/// The expected rise of `P(confident and correct)` from one observation through `channel`:
/// `Σ_c b_c Σ_o P(o | c) [b'_o,c ≥ t] − Σ_c b_c [b_c ≥ t]`, where `b'_o` is the belief after
/// outcome `o` and the true class `c` is drawn from the belief `b` (never below zero).
pub fn expected_confident_gain(belief: &[f64], channel: &Channel, confident: f64) -> f64 {
    let now: f64 = belief.iter().filter(|&&b| b >= confident).sum();
    let after = with_scratch(belief.len(), |post| {
        let mut after = 0.0;
        for o in 0..channel.outcomes() {
            channel.posterior_into(belief, o, post);
            for (c, &p) in post.iter().enumerate() {
                if p >= confident {
                    after += belief[c] * channel.prob(c, o);
                }
            }
        }
        after
    });
    (after - now).max(0.0)
}

impl GainKind {
    /// The gain of one observation through `channel` of a surfel believed `belief`.
    #[inline]
    pub fn of(self, belief: &[f64], channel: &Channel) -> f64 {
        match self {
            GainKind::Entropy => expected_information_gain(belief, channel),
            GainKind::Confident { confident } => {
                expected_confident_gain(belief, channel, confident)
            }
        }
    }
}

/// Most branches a [`PlannedOutcomes`] keeps.
pub const MAX_BRANCHES: usize = 32;

/// Branches whose beliefs agree to `1 / MERGE_RESOLUTION` in every class are merged (their
/// weights add) when a planned view is added.
pub const MERGE_RESOLUTION: f64 = 1e3;

/// Branches lighter than this are dropped when a planned view is added (their weight goes to the
/// others): a fused channel has K·Q + 1 outcomes (25 for 4 classes), most of them nearly
/// impossible for a given belief, and carrying them would multiply the planning time.
pub const MIN_BRANCH_WEIGHT: f64 = 1e-4;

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

    /// Add one planned observation through `channel` of a surfel whose current belief is
    /// `belief`: every branch splits by the outcome the view may return.
    pub fn add(&mut self, belief: &[f64], channel: &Channel) {
        let k = belief.len();
        let mut next: Vec<(f64, Vec<f64>)> = Vec::new();
        self.for_each_branch(belief, |w, b| {
            for o in 0..channel.outcomes() {
                let mut post = vec![0.0; k];
                let po = channel.posterior_into(b, o, &mut post);
                if po <= 0.0 || w * po < MIN_BRANCH_WEIGHT {
                    continue;
                }
                next.push((w * po, post));
            }
        });
        // Merge branches with the same posterior (same label counts through the same confusion).
        let key = |b: &[f64]| -> Vec<i64> {
            b.iter()
                .map(|x| (x * MERGE_RESOLUTION).round() as i64)
                .collect()
        };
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

    /// Expected information gain (bits) of one more observation through `channel`, on top of
    /// the planned views: `Σ_branches w · I(class; outcome)`.
    pub fn gain_of(&self, belief: &[f64], channel: &Channel) -> f64 {
        self.gain_of_kind(belief, channel, GainKind::Entropy)
    }

    /// The gain of `kind` of one more observation through `channel` on top of the planned
    /// views: `Σ_branches w · gain(branch belief)`.
    pub fn gain_of_kind(&self, belief: &[f64], channel: &Channel, kind: GainKind) -> f64 {
        let mut g = 0.0;
        self.for_each_branch(belief, |w, b| g += w * kind.of(b, channel));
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
        let c = Channel::bayes(&Confusion::symmetric(4, 1.0));
        assert!((expected_information_gain(&[0.25; 4], &c) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn useless_classifier_gains_nothing() {
        let c = Channel::bayes(&Confusion::symmetric(4, 0.25));
        assert!(expected_information_gain(&[0.4, 0.3, 0.2, 0.1], &c).abs() < 1e-12);
    }

    #[test]
    fn binary_symmetric_channel_matches_closed_form() {
        // Uniform binary class through a channel with error e: I = 1 − H2(e).
        let e: f64 = 0.1;
        let h2 = -(e * e.log2() + (1.0 - e) * (1.0 - e).log2());
        let c = Channel::bayes(&Confusion::symmetric(2, 1.0 - e));
        let g = expected_information_gain(&[0.5, 0.5], &c);
        assert!((g - (1.0 - h2)).abs() < 1e-12, "{g}");
    }

    #[test]
    fn certain_surfel_gains_nothing() {
        let c = Channel::bayes(&Confusion::symmetric(4, 0.8));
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
        let c = Channel::bayes(&Confusion::symmetric(4, 0.7));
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
        let (h1, h2, h3) = (
            Channel::bayes(&c1),
            Channel::bayes(&c2),
            Channel::bayes(&c3),
        );
        ev.add(&b, &h1);
        ev.add(&b, &h2);
        assert!((ev.expected_entropy(&b) - cond_entropy(&[&c1, &c2])).abs() < 1e-9);
        assert!(
            (ev.gain_of(&b, &h3) - exact).abs() < 1e-9,
            "{} vs {exact}",
            ev.gain_of(&b, &h3)
        );
    }

    #[test]
    fn fused_channel_updates_like_the_map_adds_log_evidence() {
        // Two classes, outcomes: "0 strong" (the map holds P = (0.95, 0.05)), "1 weak"
        // (0.4, 0.6), "not observed" (no evidence). Prior belief (0.5, 0.5) → the outcome's
        // belief itself; prior (0.2, 0.8) after "0 strong" → (0.2·0.95, 0.8·0.05) normalised.
        let prob = vec![vec![0.7, 0.2, 0.1], vec![0.1, 0.8, 0.1]];
        let ev = vec![
            vec![0.95f64.ln(), 0.05f64.ln()],
            vec![0.4f64.ln(), 0.6f64.ln()],
            vec![0.0, 0.0],
        ];
        let ch = Channel::fused(&prob, &ev).unwrap();
        assert_eq!((ch.classes(), ch.outcomes()), (2, 3));
        let mut post = [0.0; 2];
        let p0 = ch.posterior_into(&[0.5, 0.5], 0, &mut post);
        assert!((post[0] - 0.95).abs() < 1e-12 && (p0 - 0.4).abs() < 1e-12);
        let p0 = ch.posterior_into(&[0.2, 0.8], 0, &mut post);
        assert!((post[0] - 0.19 / 0.23).abs() < 1e-12, "{post:?}");
        assert!((p0 - (0.2 * 0.7 + 0.8 * 0.1)).abs() < 1e-12);
        ch.posterior_into(&[0.2, 0.8], 2, &mut post);
        assert!(
            (post[0] - 0.2).abs() < 1e-12,
            "not observed leaves the belief"
        );
        // Gain by hand: H(0.5, 0.5) = 1 − Σ_o P(o) H(b'_o).
        let h = |p: f64| entropy_bits(&[p, 1.0 - p]);
        let exact = 1.0 - (0.4 * h(0.95) + 0.5 * h(0.4) + 0.1 * 1.0);
        assert!((expected_information_gain(&[0.5, 0.5], &ch) - exact).abs() < 1e-12);
        // Only "0 strong" makes the uninformed surfel confident at 0.9, for class 0.
        assert!((ch.confident_alone(0, 0.9) - 0.7).abs() < 1e-12);
        assert_eq!(ch.confident_alone(1, 0.9), 0.0);
        // Confident gain by hand: P(confident & correct) rises from 0 to 0.5 · 0.7.
        let g = expected_confident_gain(&[0.5, 0.5], &ch, 0.9);
        assert!((g - 0.35).abs() < 1e-12, "{g}");
        // Without its rare outcomes ("not observed" is below 0.15 for both classes here).
        let c = ch.compact(0.15);
        assert_eq!(c.outcomes(), 2);
        assert!((c.prob(0, 0) - 0.7 / 0.9).abs() < 1e-12 && c.factors(1) == ch.factors(1));
        assert_eq!(ch.compact(0.01), ch);
        assert!(Channel::fused(&prob, &ev[..2]).is_none());
        assert!(
            Channel::fused(&prob, &[vec![f64::NAN, 0.0], ev[1].clone(), ev[2].clone()]).is_none()
        );
    }

    #[test]
    fn a_fused_channel_of_bayes_factors_is_the_label_channel() {
        // Factors equal to the confusion's columns: the map's update is Bayes' rule, so the
        // fused channel gives the mutual information of the label channel.
        let c = Confusion::from_rows(&[
            vec![0.8, 0.1, 0.1],
            vec![0.2, 0.7, 0.1],
            vec![0.1, 0.3, 0.6],
        ])
        .unwrap();
        let prob: Vec<Vec<f64>> = (0..3).map(|r| c.row(r).to_vec()).collect();
        let ev: Vec<Vec<f64>> = (0..3)
            .map(|o| (0..3).map(|k| c.get(k, o).ln()).collect())
            .collect();
        let fused = Channel::fused(&prob, &ev).unwrap();
        let bayes = Channel::bayes(&c);
        for b in [[0.5, 0.3, 0.2], [0.1, 0.1, 0.8], [1.0 / 3.0; 3]] {
            let (g1, g2) = (
                expected_information_gain(&b, &fused),
                expected_information_gain(&b, &bayes),
            );
            assert!((g1 - g2).abs() < 1e-12, "{g1} vs {g2}");
            let mut ev1 = PlannedOutcomes::none();
            ev1.add(&b, &fused);
            let mut ev2 = PlannedOutcomes::none();
            ev2.add(&b, &bayes);
            assert!((ev1.gain_of(&b, &fused) - ev2.gain_of(&b, &bayes)).abs() < 1e-9);
        }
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
            let c = Channel::bayes(&Confusion::symmetric(4, acc));
            let g = expected_information_gain(&b, &c);
            prop_assert!(g >= 0.0);
            prop_assert!(g <= entropy_bits(&b) + 1e-9);
            // With no planned view, the evidence form equals the mutual information.
            let ev = PlannedOutcomes::none();
            prop_assert!((ev.gain_of(&b, &c) - g).abs() < 1e-12);
        }

        /// The one-logarithm-per-outcome form equals `H(b) − Σ_o P(o) H(posterior)` computed
        /// the direct way, for label channels and for fused channels with uneven factors.
        #[test]
        fn gain_equals_the_direct_entropy_sum(b in belief_strategy(), acc in 0.25f64..1.0,
                                              ev in proptest::collection::vec(-6.0f64..0.0, 12)) {
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|c| (0..3).map(|o| 0.2 + ((c + 2 * o) % 3) as f64).collect())
                .collect();
            let log_evidence: Vec<Vec<f64>> = ev.chunks(4).map(|r| r.to_vec()).collect();
            let fused = Channel::fused(&rows, &log_evidence).unwrap();
            for c in [Channel::bayes(&Confusion::symmetric(4, acc)), fused] {
                let mut post = [0.0; 4];
                let direct = entropy_bits(&b)
                    - (0..c.outcomes())
                        .map(|o| c.posterior_into(&b, o, &mut post) * entropy_bits(&post))
                        .sum::<f64>();
                let g = expected_information_gain(&b, &c);
                prop_assert!((g - direct.max(0.0)).abs() < 1e-12, "{} vs {}", g, direct);
            }
        }

        #[test]
        fn confident_gain_is_a_probability_rise(b in belief_strategy(), acc in 0.25f64..1.0) {
            let c = Channel::bayes(&Confusion::symmetric(4, acc));
            let g = expected_confident_gain(&b, &c, 0.9);
            let now: f64 = b.iter().filter(|&&x| x >= 0.9).sum();
            prop_assert!(g >= 0.0 && g <= 1.0 - now + 1e-12, "{} with {}", g, now);
        }

        #[test]
        fn planned_view_never_raises_gain(b in belief_strategy(), acc in 0.3f64..0.99) {
            let c = Channel::bayes(&Confusion::symmetric(4, acc));
            let mut ev = PlannedOutcomes::none();
            let g0 = ev.gain_of(&b, &c);
            ev.add(&b, &c);
            let g1 = ev.gain_of(&b, &c);
            prop_assert!(g1 <= g0 + 1e-9, "{} > {}", g1, g0);
        }
    }
}
