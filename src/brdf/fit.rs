//! Bounded nonlinear least-squares fit of the Ashikhmin–Shirley parameters to the pixel values of
//! one surface point under many lights (paper 2, section 3.2.3). The error vector is the paper's
//! cosine-weighted `e_k = (i_k − î_k) · cos θ_i,k`; bounds `R_s, R_d ∈ [0, 1]`, `n_x, n_y ≥ 0`.
//!
//! The solver is a projected Levenberg–Marquardt method (the paper uses SciPy's trust-region
//! reflective method; both solve the same bounded problem): exponents are parameterised as
//! `u = ln(1 + n)` (so `n ≥ 0` is `u ≥ 0`, capped at `FitOptions::max_exponent`), variables at a
//! bound whose gradient points outwards are frozen for the step, the step is clipped to the box.
//! The Jacobian is analytic (one `exp` per sample per iteration). The fit runs from several
//! starting points — a given start (an earlier fit) or the two best candidates of a small linear
//! least-squares grid, then seeded random starts with `R_s, R_d ∈ [0.5, 1]` as in the paper and
//! exponents log-uniform in [1, 300] — keeps the lowest cost, and reports the fraction of starts
//! that converged to the same solution (the paper's repeatability check).

use nalgebra::{Matrix4, SMatrix, SVector, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use super::ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
use crate::rng::SplitMix64;

/// One observation of a surface point: light and view directions, the light's intensity and the
/// measured linear pixel value (same scale as the model of [`super::ashikhmin_shirley`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightSample {
    /// Unit vector from the surface point towards the light.
    pub light_dir: Vector3<f64>,
    /// Unit vector from the surface point towards the camera.
    pub view_dir: Vector3<f64>,
    /// Light intensity `E` at the point (for a near-field light: its intensity / r²).
    pub intensity: f64,
    /// Measured pixel value (linear, dark-subtracted, 1 = full scale).
    pub value: f64,
}

/// Settings of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Number of starting points (≥ 1, at most 16): the given or grid starts, then random ones.
    pub starts: usize,
    /// Iteration limit of one Levenberg–Marquardt run.
    pub max_iterations: usize,
    /// Upper bound of the exponents (the paper's bound is ∞; a finite cap keeps `exp` finite).
    pub max_exponent: f64,
    /// Seed of the random starting points (mixed with the pixel index).
    pub seed: u64,
    /// Minimum number of usable samples to fit.
    pub min_samples: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            starts: 3,
            max_iterations: 60,
            max_exponent: 10_000.0,
            seed: 0x5EED,
            min_samples: 6,
        }
    }
}

/// The fitted parameters of one point and how good the fit is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrdfFit {
    /// Best parameters over all starts.
    pub params: BrdfParams,
    /// Root mean square of the cosine-weighted error `e` at the best parameters.
    pub rms_error: f64,
    /// Fraction of the starts that converged to the best solution (1 = all did).
    pub repeatability: f64,
    /// Number of samples used.
    pub samples: usize,
}

/// Fit the model to `samples` of one surface point with tangent frame `frame` (for the per-surfel
/// fit of a map: samples from many frames, `frame` from the structure's geometry). Samples with
/// the light or the camera below the tangent plane are left out. `None` if fewer than
/// `opts.min_samples` remain.
pub fn fit_samples(
    samples: &[LightSample],
    frame: &TangentFrame,
    opts: &FitOptions,
) -> Option<BrdfFit> {
    let mut terms = Vec::with_capacity(samples.len());
    let mut values = Vec::with_capacity(samples.len());
    push_usable_terms(samples, frame, &mut terms, &mut values, |_| {});
    fit_terms(&terms, &values, opts, 0, None)
}

/// Append the model terms and measured values of the usable `samples` in `frame` to `terms` and
/// `values`: a finite value, a positive light intensity, and the light and the camera above the
/// tangent plane. `kept` sees each sample used, in order.
pub(crate) fn push_usable_terms(
    samples: &[LightSample],
    frame: &TangentFrame,
    terms: &mut Vec<SampleTerms>,
    values: &mut Vec<f64>,
    mut kept: impl FnMut(&LightSample),
) {
    for s in samples {
        if !(s.value.is_finite() && s.intensity > 0.0) {
            continue;
        }
        if let Some(t) = SampleTerms::new(frame, &s.light_dir, &s.view_dir, s.intensity) {
            terms.push(t);
            values.push(s.value);
            kept(s);
        }
    }
}

/// Fit from precomputed terms and measured values (same length). `stream` is mixed into the seed
/// of the random starts (e.g. the pixel index) so that results do not depend on thread order.
/// The first start is `first` when given (e.g. an earlier fit), else the best of a small grid.
pub fn fit_terms(
    terms: &[SampleTerms],
    values: &[f64],
    opts: &FitOptions,
    stream: u64,
    first: Option<&BrdfParams>,
) -> Option<BrdfFit> {
    debug_assert_eq!(terms.len(), values.len());
    if terms.len() < opts.min_samples.max(4) {
        return None;
    }
    let bounds = Bounds::new(opts.max_exponent);
    let mut rng =
        SplitMix64::new(opts.seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17));
    let starts = opts.starts.max(1);
    let mut results = [(Vector4::zeros(), f64::INFINITY); 16];
    let n_starts = starts.min(results.len());
    // Deterministic starts: the given one, else the two best grid candidates.
    let grid = if first.is_none() {
        Some(grid_starts(terms, values, &bounds))
    } else {
        None
    };
    let n_fixed = if first.is_some() { 1 } else { 2.min(n_starts) };
    for (s, slot) in results.iter_mut().enumerate().take(n_starts) {
        let x0 = if s < n_fixed {
            match (first, &grid) {
                (Some(p), _) => bounds.clamp(to_internal(p)),
                (None, Some(g)) => g[s].1,
                (None, None) => unreachable!("grid computed when no start is given"),
            }
        } else {
            bounds.clamp(Vector4::new(
                rng.range(0.5, 1.0),
                rng.range(0.5, 1.0),
                rng.range(1f64.ln_1p(), 300f64.ln_1p()),
                rng.range(1f64.ln_1p(), 300f64.ln_1p()),
            ))
        };
        *slot = levenberg_marquardt(terms, values, x0, &bounds, opts.max_iterations);
    }
    let (best_x, best_cost) = results[..n_starts]
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if !best_cost.is_finite() {
        return None;
    }
    let best = to_params(&best_x);
    let same = results[..n_starts]
        .iter()
        .filter(|(x, _)| same_solution(&best, &to_params(x)))
        .count();
    Some(BrdfFit {
        params: best,
        rms_error: (best_cost / terms.len() as f64).sqrt(),
        repeatability: same as f64 / n_starts as f64,
        samples: terms.len(),
    })
}

/// Distinct local solutions from the `k` best grid starts (at most `GRID.len()`), lowest cost
/// first, as (parameters, sum of squared cosine-weighted errors). Used to try more than one basin
/// when the normal is refined jointly.
pub fn grid_solutions(
    terms: &[SampleTerms],
    values: &[f64],
    opts: &FitOptions,
    k: usize,
) -> Vec<(BrdfParams, f64)> {
    let bounds = Bounds::new(opts.max_exponent);
    let mut out: Vec<(BrdfParams, f64)> = Vec::with_capacity(k);
    for (_, x0) in grid_starts(terms, values, &bounds).iter().take(k) {
        let (x, cost) = levenberg_marquardt(terms, values, *x0, &bounds, opts.max_iterations);
        let p = to_params(&x);
        if cost.is_finite() && !out.iter().any(|(q, _)| same_solution(q, &p)) {
            out.push((p, cost));
        }
    }
    out.sort_by(|a, b| a.1.total_cmp(&b.1));
    out
}

/// Refine `start` by one Levenberg–Marquardt run (used when the normal has been re-estimated);
/// returns the parameters and the sum of squared cosine-weighted errors.
pub fn refine(
    terms: &[SampleTerms],
    values: &[f64],
    start: &BrdfParams,
    opts: &FitOptions,
) -> (BrdfParams, f64) {
    let bounds = Bounds::new(opts.max_exponent);
    let x0 = bounds.clamp(to_internal(start));
    let (x, cost) = levenberg_marquardt(terms, values, x0, &bounds, opts.max_iterations);
    (to_params(&x), cost)
}

/// Whether two fits are the same solution: R_s, R_d within 0.005 or 1 %, exponents within 0.05 or
/// 1 % of their value.
pub fn same_solution(a: &BrdfParams, b: &BrdfParams) -> bool {
    let close = |x: f64, y: f64, abs: f64| (x - y).abs() <= abs.max(0.01 * x.abs().max(y.abs()));
    close(a.rs, b.rs, 0.005)
        && close(a.rd, b.rd, 0.005)
        && close(a.nx, b.nx, 0.05)
        && close(a.ny, b.ny, 0.05)
}

/// Box bounds of the internal variables `(R_s, R_d, ln(1+n_x), ln(1+n_y))`.
pub(crate) struct Bounds {
    pub(crate) lo: Vector4<f64>,
    pub(crate) hi: Vector4<f64>,
}

impl Bounds {
    pub(crate) fn new(max_exponent: f64) -> Self {
        let umax = max_exponent.max(1.0).ln_1p();
        Bounds {
            lo: Vector4::zeros(),
            hi: Vector4::new(1.0, 1.0, umax, umax),
        }
    }

    fn clamp(&self, x: Vector4<f64>) -> Vector4<f64> {
        x.zip_zip_map(&self.lo, &self.hi, |v, lo, hi| v.clamp(lo, hi))
    }
}

/// The internal variables of `p`.
pub(crate) fn to_internal(p: &BrdfParams) -> Vector4<f64> {
    Vector4::new(p.rs, p.rd, p.nx.max(0.0).ln_1p(), p.ny.max(0.0).ln_1p())
}

/// The parameters of internal variables `x`.
pub(crate) fn to_params(x: &Vector4<f64>) -> BrdfParams {
    BrdfParams {
        rs: x[0],
        rd: x[1],
        nx: x[2].exp_m1(),
        ny: x[3].exp_m1(),
    }
}

/// The model quantities that depend only on the internal variables `x`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prepared {
    rs: f64,
    rd: f64,
    nx: f64,
    ny: f64,
    ex: f64,
    ey: f64,
    q: f64,
}

impl Prepared {
    pub(crate) fn new(x: &Vector4<f64>) -> Self {
        let (ex, ey) = (x[2].exp(), x[3].exp()); // n + 1
        Prepared {
            rs: x[0],
            rd: x[1],
            nx: ex - 1.0,
            ny: ey - 1.0,
            ex,
            ey,
            q: (ex * ey).sqrt(),
        }
    }

    /// The weighted residual `(i − y) cos θ_i` of one sample and its gradient in `x`.
    #[inline]
    pub(crate) fn residual(&self, t: &SampleTerms, y: f64) -> (f64, Vector4<f64>) {
        let lobe = (self.nx * t.wx + self.ny * t.wy).exp();
        let base = t.g * self.q * t.d * lobe; // specular part without Fresnel
        let f = t.s5 + self.rs * (1.0 - t.s5);
        let spec = base * f;
        let i = spec + t.g * self.rd * (1.0 - self.rs) * t.a;
        let c = t.cos_i;
        let j = Vector4::new(
            c * (base * (1.0 - t.s5) - t.g * self.rd * t.a),
            c * t.g * (1.0 - self.rs) * t.a,
            c * spec * (0.5 + self.ex * t.wx),
            c * spec * (0.5 + self.ey * t.wy),
        );
        ((i - y) * c, j)
    }
}

/// Sum of squared weighted residuals, `JᵀJ` and `Jᵀr` at internal variables `x`.
fn evaluate(
    terms: &[SampleTerms],
    values: &[f64],
    x: &Vector4<f64>,
) -> (f64, Matrix4<f64>, Vector4<f64>) {
    let pre = Prepared::new(x);
    let mut cost = 0.0;
    let mut jtj = Matrix4::zeros();
    let mut jtr = Vector4::zeros();
    for (t, &y) in terms.iter().zip(values) {
        let (r, j) = pre.residual(t, y);
        cost += r * r;
        jtr += j * r;
        jtj.syger(1.0, &j, &j, 1.0);
    }
    (cost, jtj, jtr)
}

/// Projected Levenberg–Marquardt from `x0` on the 4 model variables.
fn levenberg_marquardt(
    terms: &[SampleTerms],
    values: &[f64],
    x0: Vector4<f64>,
    bounds: &Bounds,
    max_iterations: usize,
) -> (Vector4<f64>, f64) {
    let scale = values.iter().map(|v| v * v).sum::<f64>();
    projected_lm(x0, &bounds.lo, &bounds.hi, max_iterations, scale, |x| {
        evaluate(terms, values, x)
    })
}

/// Projected Levenberg–Marquardt in N variables with box bounds `lo ≤ x ≤ hi`. `eval` returns the
/// cost `Σ r²`, `JᵀJ` and `Jᵀr` at `x`; `scale` (`Σ y²`) sets the relative tolerances. Variables at
/// a bound whose descent direction leaves the box are frozen for the step; steps are clipped to
/// the box; the damping is Marquardt's (diagonal of `JᵀJ`). Returns the final `x` and cost.
pub(crate) fn projected_lm<const N: usize>(
    x0: SVector<f64, N>,
    lo: &SVector<f64, N>,
    hi: &SVector<f64, N>,
    max_iterations: usize,
    scale: f64,
    mut eval: impl FnMut(&SVector<f64, N>) -> (f64, SMatrix<f64, N, N>, SVector<f64, N>),
) -> (SVector<f64, N>, f64) {
    let clamp = |x: SVector<f64, N>| x.zip_zip_map(lo, hi, |v, l, h| v.clamp(l, h));
    let scale = scale.max(1e-300);
    let mut x = clamp(x0);
    let (mut cost, mut jtj, mut jtr) = eval(&x);
    let mut lambda = 1e-3;
    for _ in 0..max_iterations {
        let mut free = [true; N];
        for k in 0..N {
            let at_lo = x[k] <= lo[k] + 1e-12 && jtr[k] > 0.0;
            let at_hi = x[k] >= hi[k] - 1e-12 && jtr[k] < 0.0;
            free[k] = !(at_lo || at_hi);
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut a = jtj;
            let mut b = -jtr;
            for k in 0..N {
                if free[k] {
                    a[(k, k)] += lambda * jtj[(k, k)].max(1e-12 * scale);
                } else {
                    for m in 0..N {
                        a[(k, m)] = 0.0;
                        a[(m, k)] = 0.0;
                    }
                    a[(k, k)] = 1.0;
                    b[k] = 0.0;
                }
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let xn = clamp(x + ch.solve(&b));
            let (cn, jn, rn) = eval(&xn);
            if cn.is_finite() && cn < cost {
                let decrease = cost - cn;
                let moved = (xn - x).amax();
                x = xn;
                cost = cn;
                jtj = jn;
                jtr = rn;
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                if decrease <= 1e-9 * cost.max(1e-12 * scale) || moved < 1e-8 {
                    return (x, cost);
                }
                break;
            }
            lambda *= 5.0;
        }
        if !improved {
            break;
        }
    }
    (x, cost)
}

/// Isotropic exponents of the starting grid.
const GRID: [f64; 8] = [2.0, 5.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0];

/// Starts from a small grid, best first: for isotropic exponents n₀ ∈ [`GRID`] the model is linear
/// in `(R_s, R_d (1 − R_s))`; solve that 2×2 weighted least-squares problem, clip to the bounds,
/// and rank the candidates by cost.
fn grid_starts(
    terms: &[SampleTerms],
    values: &[f64],
    bounds: &Bounds,
) -> [(f64, Vector4<f64>); GRID.len()] {
    let mut out = [(f64::INFINITY, Vector4::zeros()); GRID.len()];
    for (slot, &n0) in out.iter_mut().zip(GRID.iter()) {
        let q = n0 + 1.0;
        // y − g q d L s5 = R_s · g q d L (1 − s5) + c · g a, weighted by cos θ_i.
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (t, &y) in terms.iter().zip(values) {
            let base = t.g * q * t.d * (n0 * (t.wx + t.wy)).exp();
            let w = t.cos_i * t.cos_i;
            let (p1, p2, rhs) = (base * (1.0 - t.s5), t.g * t.a, y - base * t.s5);
            a11 += w * p1 * p1;
            a12 += w * p1 * p2;
            a22 += w * p2 * p2;
            b1 += w * p1 * rhs;
            b2 += w * p2 * rhs;
        }
        let det = a11 * a22 - a12 * a12;
        let (mut rs, mut c) = if det.abs() > 1e-18 * (a11 * a22).max(1e-300) {
            ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det)
        } else {
            (0.0, if a22 > 0.0 { b2 / a22 } else { 0.0 })
        };
        if rs < 0.0 {
            rs = 0.0;
            c = if a22 > 0.0 { b2 / a22 } else { 0.0 };
        }
        rs = rs.min(1.0);
        let rd = if rs < 1.0 { c / (1.0 - rs) } else { 0.0 };
        let x = bounds.clamp(Vector4::new(rs, rd, n0.ln_1p(), n0.ln_1p()));
        *slot = (evaluate_cost(terms, values, &x), x);
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn evaluate_cost(terms: &[SampleTerms], values: &[f64], x: &Vector4<f64>) -> f64 {
    let p = to_params(x);
    terms
        .iter()
        .zip(values)
        .map(|(t, &y)| ((t.intensity(&p) - y) * t.cos_i).powi(2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::test_lights::ring_lights;

    /// Directions of a 42-LED hemisphere (rows at 15°, 30°, 45°, 60° from the axis).
    fn lights() -> Vec<Vector3<f64>> {
        ring_lights(&[(15.0, 6), (30.0, 10), (45.0, 12), (60.0, 14)], 0.5)
    }

    fn synth(p: &BrdfParams, frame: &TangentFrame, noise: f64, seed: u64) -> Vec<LightSample> {
        let v = Vector3::new(0.02, -0.01, -1.0).normalize();
        let mut rng = SplitMix64::new(seed);
        lights()
            .into_iter()
            .map(|l| {
                let i = super::super::ashikhmin_shirley::pixel_value(p, frame, &l, &v, 0.8);
                LightSample {
                    light_dir: l,
                    view_dir: v,
                    intensity: 0.8,
                    value: i * (1.0 + noise * rng.normal()),
                }
            })
            .collect()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn recovers_exact_parameters_without_noise() {
        let frame = TangentFrame::for_image(Vector3::new(0.05, 0.1, -1.0));
        for truth in [
            BrdfParams {
                rs: 0.1,
                rd: 0.5,
                nx: 10.0,
                ny: 40.0,
            },
            BrdfParams {
                rs: 0.3,
                rd: 0.2,
                nx: 30.0,
                ny: 30.0,
            },
            BrdfParams {
                rs: 0.05,
                rd: 0.8,
                nx: 6.0,
                ny: 3.0,
            },
        ] {
            let fit = fit_samples(
                &synth(&truth, &frame, 0.0, 1),
                &frame,
                &FitOptions::default(),
            )
            .unwrap();
            let p = fit.params;
            assert!(rel(p.rs, truth.rs) < 1e-3, "{p:?} vs {truth:?}");
            assert!(rel(p.rd, truth.rd) < 1e-3, "{p:?} vs {truth:?}");
            assert!(rel(p.nx, truth.nx) < 1e-3, "{p:?} vs {truth:?}");
            assert!(rel(p.ny, truth.ny) < 1e-3, "{p:?} vs {truth:?}");
            assert!(fit.rms_error < 1e-6);
            assert_eq!(fit.samples, 42);
        }
    }

    #[test]
    fn noisy_fit_is_close_and_repeatable() {
        let frame = TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0));
        let truth = BrdfParams {
            rs: 0.15,
            rd: 0.4,
            nx: 12.0,
            ny: 35.0,
        };
        let opts = FitOptions {
            starts: 6,
            ..FitOptions::default()
        };
        let fit = fit_samples(&synth(&truth, &frame, 0.01, 9), &frame, &opts).unwrap();
        let p = fit.params;
        assert!(rel(p.rd, truth.rd) < 0.05, "{p:?}");
        assert!(rel(p.rs, truth.rs) < 0.10, "{p:?}");
        assert!(
            rel(p.nx, truth.nx) < 0.15 && rel(p.ny, truth.ny) < 0.15,
            "{p:?}"
        );
        assert!(fit.repeatability >= 0.5, "{fit:?}");
    }

    #[test]
    fn respects_bounds() {
        // Values brighter than any R ≤ 1 can explain: R_d must stop at 1.
        let frame = TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0));
        let truth = BrdfParams {
            rs: 0.0,
            rd: 1.0,
            nx: 1.0,
            ny: 1.0,
        };
        let mut s = synth(&truth, &frame, 0.0, 2);
        for x in &mut s {
            x.value *= 3.0;
        }
        let fit = fit_samples(&s, &frame, &FitOptions::default()).unwrap();
        let p = fit.params;
        assert!((0.0..=1.0).contains(&p.rs) && (0.0..=1.0).contains(&p.rd));
        assert!(p.nx >= 0.0 && p.ny >= 0.0);
    }

    #[test]
    fn too_few_samples_is_none() {
        let frame = TangentFrame::for_image(Vector3::new(0.0, 0.0, -1.0));
        let truth = BrdfParams {
            rs: 0.1,
            rd: 0.5,
            nx: 5.0,
            ny: 5.0,
        };
        let s = synth(&truth, &frame, 0.0, 3);
        assert!(fit_samples(&s[..3], &frame, &FitOptions::default()).is_none());
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let frame = TangentFrame::for_image(Vector3::new(0.1, 0.0, -1.0));
        let truth = BrdfParams {
            rs: 0.2,
            rd: 0.5,
            nx: 8.0,
            ny: 20.0,
        };
        let s = synth(&truth, &frame, 0.0, 4);
        let terms: Vec<_> = s
            .iter()
            .filter_map(|x| SampleTerms::new(&frame, &x.light_dir, &x.view_dir, x.intensity))
            .collect();
        let values: Vec<f64> = s.iter().map(|x| x.value * 1.1).collect();
        let x = Vector4::new(0.3, 0.4, 2.0, 3.5);
        let (c0, _, g) = evaluate(&terms, &values, &x);
        for k in 0..4 {
            let mut xp = x;
            xp[k] += 1e-6;
            let (c1, _, _) = evaluate(&terms, &values, &xp);
            let fd = (c1 - c0) / 1e-6 / 2.0; // d(Σr²)/dx = 2 Jᵀr
            assert!(
                (fd - g[k]).abs() < 1e-4 * g[k].abs().max(1e-6),
                "{k}: {fd} vs {}",
                g[k]
            );
        }
    }
}
