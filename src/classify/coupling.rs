//! LIBSVM's probability outputs for one-versus-one C-SVC (paper 1, section II.E, "PWC-PSVM"):
//! each pairwise decision value `f` becomes `r = 1 / (1 + exp(A f + B))` with the sigmoid of
//! Platt as fitted by Lin, Lin and Weng, clamped to `[1e-7, 1 − 1e-7]`, and the pairwise
//! probabilities are coupled into class posteriors by Wu, Lin and Weng's method 2 (the
//! iterative solution of `min pᵀQp, Σp = 1`). The arithmetic, the iteration limit and the
//! stopping rule are LIBSVM 3.37's (`svm.cpp`, `sigmoid_predict`, `multiclass_probability`), so
//! the numbers agree with upstream to rounding. Dimensionless.
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

/// Smallest pairwise probability LIBSVM lets into the coupling.
pub const MIN_PAIRWISE_PROBABILITY: f64 = 1e-7;

/// LIBSVM's numerically stable sigmoid `1 / (1 + exp(a f + b))`.
#[inline]
pub fn sigmoid_predict(decision_value: f64, a: f64, b: f64) -> f64 {
    let f_apb = decision_value * a + b;
    if f_apb >= 0.0 {
        (-f_apb).exp() / (1.0 + (-f_apb).exp())
    } else {
        1.0 / (1.0 + f_apb.exp())
    }
}

/// Scratch space for [`couple`] (k × k matrix and two k-vectors), reused across pixels so that
/// the per-pixel loop does not allocate.
#[derive(Debug, Clone)]
pub struct CouplingScratch {
    k: usize,
    r: Vec<f64>,
    q: Vec<f64>,
    qp: Vec<f64>,
}

impl CouplingScratch {
    /// Scratch for `k` classes.
    pub fn new(k: usize) -> Self {
        CouplingScratch {
            k,
            r: vec![0.0; k * k],
            q: vec![0.0; k * k],
            qp: vec![0.0; k],
        }
    }
}

/// Class probabilities from the `k(k−1)/2` pairwise decision values of a one-versus-one model
/// (LIBSVM pair order: (0,1), (0,2), …, (1,2), …) and the per-pair sigmoid parameters.
/// `p` receives `k` probabilities in the model's class order. Returns the number of coupling
/// iterations LIBSVM's rule took (0 for two classes), which changes the result discontinuously
/// and is therefore reported to callers that interpolate.
pub fn couple(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    scratch: &mut CouplingScratch,
    p: &mut [f64],
) -> usize {
    let k = scratch.k;
    debug_assert_eq!(p.len(), k);
    let r = &mut scratch.r;
    let mut pair = 0;
    for i in 0..k {
        for j in (i + 1)..k {
            let rij = sigmoid_predict(decision_values[pair], prob_a[pair], prob_b[pair])
                .clamp(MIN_PAIRWISE_PROBABILITY, 1.0 - MIN_PAIRWISE_PROBABILITY);
            r[i * k + j] = rij;
            r[j * k + i] = 1.0 - rij;
            pair += 1;
        }
    }
    if k == 2 {
        p[0] = r[1];
        p[1] = r[k];
        return 0;
    }
    multiclass_probability(k, r, &mut scratch.q, &mut scratch.qp, p)
}

/// Wu–Lin–Weng method 2 exactly as LIBSVM's `multiclass_probability`; `r` is k×k row-major
/// with `r[i][j] = P(i | i or j)`. Returns the iterations used.
fn multiclass_probability(
    k: usize,
    r: &[f64],
    q: &mut [f64],
    qp: &mut [f64],
    p: &mut [f64],
) -> usize {
    let max_iter = 100.max(k);
    let eps = 0.005 / k as f64;
    for t in 0..k {
        p[t] = 1.0 / k as f64;
        q[t * k + t] = 0.0;
        for j in 0..t {
            q[t * k + t] += r[j * k + t] * r[j * k + t];
            q[t * k + j] = q[j * k + t];
        }
        for j in (t + 1)..k {
            q[t * k + t] += r[j * k + t] * r[j * k + t];
            q[t * k + j] = -r[j * k + t] * r[t * k + j];
        }
    }
    let mut iter = 0;
    while iter < max_iter {
        let mut p_qp = 0.0;
        for t in 0..k {
            qp[t] = 0.0;
            for j in 0..k {
                qp[t] += q[t * k + j] * p[j];
            }
            p_qp += p[t] * qp[t];
        }
        let mut max_error: f64 = 0.0;
        for &v in qp.iter().take(k) {
            let error = (v - p_qp).abs();
            if error > max_error {
                max_error = error;
            }
        }
        if max_error < eps {
            break;
        }
        for t in 0..k {
            let diff = (-qp[t] + p_qp) / q[t * k + t];
            p[t] += diff;
            p_qp =
                (p_qp + diff * (diff * q[t * k + t] + 2.0 * qp[t])) / (1.0 + diff) / (1.0 + diff);
            for j in 0..k {
                qp[j] = (qp[j] + diff * q[t * k + j]) / (1.0 + diff);
                p[j] /= 1.0 + diff;
            }
        }
        iter += 1;
    }
    iter
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigmoid_is_half_at_zero_and_stable_far_out() {
        assert!((sigmoid_predict(0.0, -2.0, 0.0) - 0.5).abs() < 1e-15);
        assert!(sigmoid_predict(1e6, -2.0, 0.0) > 1.0 - 1e-12);
        assert!(sigmoid_predict(-1e6, -2.0, 0.0) < 1e-12);
        assert!(sigmoid_predict(1e6, -2.0, 0.0).is_finite());
    }

    #[test]
    fn two_classes_are_the_sigmoid() {
        let mut s = CouplingScratch::new(2);
        let mut p = [0.0; 2];
        couple(&[0.7], &[-3.0], &[0.1], &mut s, &mut p);
        let r = sigmoid_predict(0.7, -3.0, 0.1);
        assert!((p[0] - r).abs() < 1e-15 && (p[1] - (1.0 - r)).abs() < 1e-15);
    }

    #[test]
    fn consistent_pairwise_probabilities_give_the_true_posterior() {
        // r_ij = p_i / (p_i + p_j) is exactly consistent; method 2 recovers p (to its tolerance).
        let truth = [0.5, 0.3, 0.15, 0.05];
        let k = 4;
        let (mut a, mut b, mut f) = (vec![], vec![], vec![]);
        for i in 0..k {
            for j in (i + 1)..k {
                let r: f64 = truth[i] / (truth[i] + truth[j]);
                // choose A = -1, B = 0: r = 1/(1+exp(-f)) → f = ln(r/(1-r))
                a.push(-1.0);
                b.push(0.0);
                f.push((r / (1.0 - r)).ln());
            }
        }
        let mut s = CouplingScratch::new(k);
        let mut p = [0.0; 4];
        couple(&f, &a, &b, &mut s, &mut p);
        let sum: f64 = p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "sum {sum}");
        for (x, t) in p.iter().zip(truth) {
            assert!((x - t).abs() < 5e-3, "{p:?}");
        }
    }

    #[test]
    fn matches_libsvm_rs() {
        let k = 4;
        let f = [0.3, -1.2, 2.5, 0.01, -0.7, 1.9];
        let a = [-2.1, -1.5, -3.0, -0.9, -2.2, -1.1];
        let b = [0.05, -0.1, 0.2, 0.0, 0.3, -0.2];
        let mut s = CouplingScratch::new(k);
        let mut p = [0.0; 4];
        couple(&f, &a, &b, &mut s, &mut p);
        let mut r = vec![vec![0.0; k]; k];
        let mut n = 0;
        for i in 0..k {
            for j in (i + 1)..k {
                let x = libsvm_rs::probability::sigmoid_predict(f[n], a[n], b[n])
                    .clamp(1e-7, 1.0 - 1e-7);
                r[i][j] = x;
                r[j][i] = 1.0 - x;
                n += 1;
            }
        }
        let mut q = [0.0; 4];
        libsvm_rs::probability::multiclass_probability(k, &r, &mut q);
        for (x, y) in p.iter().zip(q) {
            assert_eq!(*x, y);
        }
    }
}
