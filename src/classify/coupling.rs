//! LIBSVM's probability outputs for one-versus-one C-SVC (paper 1, section II.E, "PWC-PSVM"):
//! each pairwise decision value `f` becomes `r = 1 / (1 + exp(A f + B))` with the sigmoid of
//! Platt as fitted by Lin, Lin and Weng, clamped to `[1e-7, 1 − 1e-7]`, and the pairwise
//! probabilities are coupled into class posteriors by Wu, Lin and Weng's method 2 (the
//! iterative solution of `min pᵀQp, Σp = 1`). The arithmetic, the iteration limit and the
//! stopping rule are LIBSVM 3.37's (`svm.cpp`, `sigmoid_predict`, `multiclass_probability`), so
//! the numbers agree with upstream to rounding. Dimensionless.
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use super::exact::kernel_exp;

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
    couple_observed(decision_values, prob_a, prob_b, scratch, p, &mut |_| {})
}

/// LIBSVM's stopping tolerance of the coupling iteration for `k` classes: it stops once
/// `max_t |(Qp)_t − pᵀQp| < 0.005 / k`.
pub fn stop_tolerance(k: usize) -> f64 {
    0.005 / k as f64
}

/// [`couple`] that also hands every value of the stopping test (`max_t |(Qp)_t − pᵀQp|`, one per
/// check, the last one below [`stop_tolerance`] unless the iteration limit was hit) to
/// `observe`. The arithmetic is exactly [`couple`]'s. A caller that computes the posteriors from
/// approximate decision values uses it to see how close each test came to flipping (which would
/// change the iteration count and so the result discontinuously).
pub fn couple_observed(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    scratch: &mut CouplingScratch,
    p: &mut [f64],
    observe: &mut impl FnMut(f64),
) -> usize {
    couple_with::<Libsvm>(decision_values, prob_a, prob_b, scratch, p, observe)
}

/// A faster [`couple_observed`] for the lookup grid's interpolated decision values: the same
/// algorithm, iteration limit, stopping rule and operation order, but each division by
/// `1 + diff` is a multiplication by its reciprocal and the sigmoid's exponential is
/// the kernel's `kernel_exp` (relative error < 1e-15). The results differ from LIBSVM's by rounding
/// (~1e-15), which can change the iteration count only where a stopping test lies within
/// rounding of its threshold; callers that compare against the exact path send such pixels
/// there (the grid's stopping-test margin is at least 1e-12).
pub fn couple_fast(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    scratch: &mut CouplingScratch,
    p: &mut [f64],
    observe: &mut impl FnMut(f64),
) -> usize {
    couple_with::<Fast>(decision_values, prob_a, prob_b, scratch, p, observe)
}

/// The arithmetic that distinguishes LIBSVM's coupling ([`Libsvm`]) from the grid's faster one
/// ([`Fast`]); the algorithm and the order of operations are shared ([`couple_fixed`],
/// [`couple_any`]).
trait Arithmetic {
    /// The clamped pairwise probability `r_ij` of a decision value.
    fn sigmoid(f: f64, a: f64, b: f64) -> f64;
    /// The factor that [`Arithmetic::rescale`] applies for an update `diff` of one class.
    fn factor(diff: f64) -> f64;
    /// `v / (1 + diff)` given `factor(diff)`.
    fn rescale(v: f64, factor: f64) -> f64;
}

/// LIBSVM 3.37's arithmetic: `std` exponential, divisions by `1 + diff`.
struct Libsvm;

impl Arithmetic for Libsvm {
    #[inline(always)]
    fn sigmoid(f: f64, a: f64, b: f64) -> f64 {
        sigmoid_predict(f, a, b).clamp(MIN_PAIRWISE_PROBABILITY, 1.0 - MIN_PAIRWISE_PROBABILITY)
    }
    #[inline(always)]
    fn factor(diff: f64) -> f64 {
        1.0 + diff
    }
    #[inline(always)]
    fn rescale(v: f64, factor: f64) -> f64 {
        v / factor
    }
}

/// The fast arithmetic: [`kernel_exp`], multiplications by the reciprocal of `1 + diff`.
struct Fast;

impl Arithmetic for Fast {
    #[inline(always)]
    fn sigmoid(f: f64, a: f64, b: f64) -> f64 {
        let f_apb = f * a + b;
        if f_apb >= 0.0 {
            let e = kernel_exp(-f_apb);
            e / (1.0 + e)
        } else {
            1.0 / (1.0 + kernel_exp(f_apb))
        }
        .clamp(MIN_PAIRWISE_PROBABILITY, 1.0 - MIN_PAIRWISE_PROBABILITY)
    }
    #[inline(always)]
    fn factor(diff: f64) -> f64 {
        1.0 / (1.0 + diff)
    }
    #[inline(always)]
    fn rescale(v: f64, factor: f64) -> f64 {
        v * factor
    }
}

/// Dispatch to the unrolled coupling for 3–6 classes, the general one otherwise.
#[inline]
fn couple_with<A: Arithmetic>(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    scratch: &mut CouplingScratch,
    p: &mut [f64],
    observe: &mut impl FnMut(f64),
) -> usize {
    match scratch.k {
        3 => couple_fixed::<A, 3, 3>(decision_values, prob_a, prob_b, p, observe),
        4 => couple_fixed::<A, 4, 6>(decision_values, prob_a, prob_b, p, observe),
        5 => couple_fixed::<A, 5, 10>(decision_values, prob_a, prob_b, p, observe),
        6 => couple_fixed::<A, 6, 15>(decision_values, prob_a, prob_b, p, observe),
        _ => couple_any::<A>(decision_values, prob_a, prob_b, scratch, p, observe),
    }
}

/// Wu–Lin–Weng method 2 as LIBSVM's `multiclass_probability`, for `K` classes and
/// `P = K(K−1)/2` pairs on the stack (unrolled loops); `r[i][j] = P(i | i or j)`.
#[inline]
fn couple_fixed<A: Arithmetic, const K: usize, const P: usize>(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    p: &mut [f64],
    observe: &mut impl FnMut(f64),
) -> usize {
    let (f, a, b) = (&decision_values[..P], &prob_a[..P], &prob_b[..P]);
    let mut rp = [0.0f64; P];
    for n in 0..P {
        rp[n] = A::sigmoid(f[n], a[n], b[n]);
    }
    let mut r = [[0.0f64; K]; K];
    let mut pair = 0;
    for i in 0..K {
        for j in (i + 1)..K {
            r[i][j] = rp[pair];
            r[j][i] = 1.0 - rp[pair];
            pair += 1;
        }
    }
    let mut q = [[0.0f64; K]; K];
    let mut pp = [1.0 / K as f64; K];
    for t in 0..K {
        for j in 0..t {
            q[t][t] += r[j][t] * r[j][t];
            q[t][j] = q[j][t];
        }
        for j in (t + 1)..K {
            q[t][t] += r[j][t] * r[j][t];
            q[t][j] = -r[j][t] * r[t][j];
        }
    }
    let max_iter = 100.max(K);
    let eps = stop_tolerance(K);
    let mut qp = [0.0f64; K];
    let mut iter = 0;
    while iter < max_iter {
        let mut p_qp = 0.0;
        for t in 0..K {
            qp[t] = 0.0;
            for j in 0..K {
                qp[t] += q[t][j] * pp[j];
            }
            p_qp += pp[t] * qp[t];
        }
        let mut max_error: f64 = 0.0;
        for v in qp {
            max_error = max_error.max((v - p_qp).abs());
        }
        observe(max_error);
        if max_error < eps {
            break;
        }
        for t in 0..K {
            let diff = (-qp[t] + p_qp) / q[t][t];
            pp[t] += diff;
            let g = A::factor(diff);
            p_qp = A::rescale(
                A::rescale(p_qp + diff * (diff * q[t][t] + 2.0 * qp[t]), g),
                g,
            );
            for j in 0..K {
                qp[j] = A::rescale(qp[j] + diff * q[t][j], g);
                pp[j] = A::rescale(pp[j], g);
            }
        }
        iter += 1;
    }
    p[..K].copy_from_slice(&pp);
    iter
}

/// [`couple_fixed`] for any number of classes (scratch on the heap); two classes are the
/// sigmoid itself.
fn couple_any<A: Arithmetic>(
    decision_values: &[f64],
    prob_a: &[f64],
    prob_b: &[f64],
    scratch: &mut CouplingScratch,
    p: &mut [f64],
    observe: &mut impl FnMut(f64),
) -> usize {
    let k = scratch.k;
    debug_assert_eq!(p.len(), k);
    let r = &mut scratch.r;
    let mut pair = 0;
    for i in 0..k {
        for j in (i + 1)..k {
            let rij = A::sigmoid(decision_values[pair], prob_a[pair], prob_b[pair]);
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
    let (q, qp) = (&mut scratch.q, &mut scratch.qp);
    let max_iter = 100.max(k);
    let eps = stop_tolerance(k);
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
            max_error = max_error.max((v - p_qp).abs());
        }
        observe(max_error);
        if max_error < eps {
            break;
        }
        for t in 0..k {
            let diff = (-qp[t] + p_qp) / q[t * k + t];
            p[t] += diff;
            let g = A::factor(diff);
            p_qp = A::rescale(
                A::rescale(p_qp + diff * (diff * q[t * k + t] + 2.0 * qp[t]), g),
                g,
            );
            for j in 0..k {
                qp[j] = A::rescale(qp[j] + diff * q[t * k + j], g);
                p[j] = A::rescale(p[j], g);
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
    fn observed_coupling_is_identical_and_sees_every_stop_test() {
        let f = [0.3, -1.2, 2.5, 0.01, -0.7, 1.9];
        let a = [-2.1, -1.5, -3.0, -0.9, -2.2, -1.1];
        let b = [0.05, -0.1, 0.2, 0.0, 0.3, -0.2];
        let mut s = CouplingScratch::new(4);
        let (mut p, mut q) = ([0.0; 4], [0.0; 4]);
        let iters = couple(&f, &a, &b, &mut s, &mut p);
        let mut seen = vec![];
        let iters2 = couple_observed(&f, &a, &b, &mut s, &mut q, &mut |e| seen.push(e));
        assert_eq!(iters, iters2);
        assert_eq!(p, q);
        // one test per iteration plus the final one that stopped it
        assert_eq!(seen.len(), iters + 1);
        assert!(*seen.last().unwrap() < stop_tolerance(4));
        assert!(seen[..iters].iter().all(|&e| e >= stop_tolerance(4)));
    }

    #[test]
    fn fast_coupling_agrees_with_libsvm_to_rounding() {
        let mut state = 5u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut s = CouplingScratch::new(4);
        let (mut p, mut q) = ([0.0; 4], [0.0; 4]);
        let mut worst = 0.0f64;
        for _ in 0..20_000 {
            let f: Vec<f64> = (0..6).map(|_| 6.0 * (next() - 0.5)).collect();
            let a: Vec<f64> = (0..6).map(|_| -1.0 - 6.0 * next()).collect();
            let b: Vec<f64> = (0..6).map(|_| next() - 0.5).collect();
            let (mut ta, mut tb) = (vec![], vec![]);
            let ia = couple_observed(&f, &a, &b, &mut s, &mut p, &mut |e| ta.push(e));
            let ib = couple_fast(&f, &a, &b, &mut s, &mut q, &mut |e| tb.push(e));
            let close = ta.iter().any(|e| (e - stop_tolerance(4)).abs() < 1e-12);
            if !close {
                assert_eq!(ia, ib);
                for (x, y) in p.iter().zip(&q) {
                    worst = worst.max((x - y).abs());
                }
            }
        }
        assert!(worst < 1e-13, "fast coupling differs by {worst}");
        // the unrolled 4-class version and the general one agree exactly
        let f = [0.3, -1.2, 2.5, 0.01, -0.7, 1.9];
        let a = [-2.1, -1.5, -3.0, -0.9, -2.2, -1.1];
        let b = [0.05, -0.1, 0.2, 0.0, 0.3, -0.2];
        let i1 = couple_fast(&f, &a, &b, &mut s, &mut p, &mut |_| {});
        let i2 = couple_any::<Fast>(&f, &a, &b, &mut s, &mut q, &mut |_| {});
        assert_eq!((i1, p), (i2, q));
        // and so do LIBSVM's
        let i1 = couple(&f, &a, &b, &mut s, &mut p);
        let i2 = couple_any::<Libsvm>(&f, &a, &b, &mut s, &mut q, &mut |_| {});
        assert_eq!((i1, p), (i2, q));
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
