//! Exact evaluation of a trained model: the one-versus-one decision values
//! `f_ij(x) = Σ_s α_s K(x, s) − ρ_ij` over the support vectors, then LIBSVM's sigmoid and
//! pairwise coupling ([`super::coupling`]) — the reference every accelerated path is measured
//! against. Support vectors are stored densely (at most three channels) so that the per-pixel
//! loop is a flat pass over memory; scaling is applied first. Features in the units of their kind.
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use libsvm_rs::KernelType;

use super::coupling::{couple_fast, couple_observed, CouplingScratch};
use super::model::SurfaceModel;
use super::scaling::FeatureScaling;

/// Largest feature dimension a model may have.
pub const MAX_DIMS: usize = 3;

/// `exp(x)` for the RBF kernel, written so that the compiler vectorises it over the support
/// vectors: Cody–Waite reduction `x = n ln 2 + r`, |r| ≤ ln 2 / 2, Taylor polynomial to r¹³
/// (truncation < 2e-16 relative), `2ⁿ` built from the exponent bits. Relative error below 1e-15
/// over [−700, 0] (tested against `f64::exp`); `x < −700` gives 0, far below any tolerance here.
#[inline(always)]
pub fn kernel_exp(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // ln 2, high bits
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // ln 2 − LN2_HI
    const SHIFTER: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52: round to nearest integer
    let x = x.max(-700.0);
    let t = x * LOG2E + SHIFTER;
    let n_bits = t.to_bits();
    let n = t - SHIFTER;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Horner for Σ r^k / k!, k = 0..13
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // n is in the low bits of t's mantissa (two's complement offset by 2^51)
    let n_int = (n_bits.wrapping_sub(SHIFTER.to_bits())) as i64;
    let scale = f64::from_bits(((n_int + 1023) as u64) << 52);
    p * scale
}

/// One binary classifier (i, j) of the one-versus-one scheme.
#[derive(Debug, Clone)]
struct Pair {
    /// Support vectors of class i: start in the SV array and coefficients.
    i_start: usize,
    i_coef: Vec<f64>,
    /// Support vectors of class j.
    j_start: usize,
    j_coef: Vec<f64>,
    rho: f64,
    /// For the linear kernel: `w = Σ α_s s`.
    w: [f64; MAX_DIMS],
}

#[derive(Debug, Clone, Copy)]
enum Kernel {
    Rbf { gamma: f64 },
    Linear,
}

/// A model prepared for exact per-pixel evaluation.
#[derive(Debug, Clone)]
pub struct ExactSvm {
    dims: usize,
    classes: usize,
    kernel: Kernel,
    sv: Vec<[f64; MAX_DIMS]>,
    /// Support vector coordinates per channel (structure of arrays, for vectorised kernels).
    sv_axis: [Vec<f64>; MAX_DIMS],
    pairs: Vec<Pair>,
    prob_a: Vec<f64>,
    prob_b: Vec<f64>,
    /// Model class position m (LIBSVM order) → our class index.
    class_of: Vec<usize>,
    scaling: FeatureScaling,
}

/// Per-thread scratch for [`ExactSvm`] (kernel values, decision values, coupling).
#[derive(Debug, Clone)]
pub struct ExactScratch {
    kvalue: Vec<f64>,
    decision: Vec<f64>,
    p: Vec<f64>,
    coupling: CouplingScratch,
}

impl ExactSvm {
    /// Prepare a validated model.
    pub fn new(model: &SurfaceModel) -> Self {
        let svm = &model.svm;
        let dims = model.feature.channels();
        let k = svm.nr_class;
        let sv: Vec<[f64; MAX_DIMS]> = svm
            .sv
            .iter()
            .map(|nodes| {
                let mut x = [0.0; MAX_DIMS];
                for n in nodes {
                    let d = (n.index - 1) as usize;
                    if d < MAX_DIMS {
                        x[d] = n.value;
                    }
                }
                x
            })
            .collect();
        let mut start = vec![0usize; k];
        for i in 1..k {
            start[i] = start[i - 1] + svm.n_sv[i - 1];
        }
        let mut pairs = Vec::with_capacity(k * (k - 1) / 2);
        let mut p = 0;
        for i in 0..k {
            for j in (i + 1)..k {
                let (si, sj) = (start[i], start[j]);
                let i_coef = svm.sv_coef[j - 1][si..si + svm.n_sv[i]].to_vec();
                let j_coef = svm.sv_coef[i][sj..sj + svm.n_sv[j]].to_vec();
                let mut w = [0.0; MAX_DIMS];
                for (c, s) in i_coef
                    .iter()
                    .zip(&sv[si..])
                    .chain(j_coef.iter().zip(&sv[sj..]))
                {
                    for d in 0..MAX_DIMS {
                        w[d] += c * s[d];
                    }
                }
                pairs.push(Pair {
                    i_start: si,
                    i_coef,
                    j_start: sj,
                    j_coef,
                    rho: svm.rho[p],
                    w,
                });
                p += 1;
            }
        }
        let kernel = match svm.param.kernel_type {
            KernelType::Linear => Kernel::Linear,
            _ => Kernel::Rbf {
                gamma: svm.param.gamma,
            },
        };
        let sv_axis = [0, 1, 2].map(|d| sv.iter().map(|s| s[d]).collect::<Vec<f64>>());
        ExactSvm {
            dims,
            classes: k,
            kernel,
            sv_axis,
            sv,
            pairs,
            prob_a: svm.prob_a.clone(),
            prob_b: svm.prob_b.clone(),
            class_of: svm.label.iter().map(|&l| l as usize).collect(),
            scaling: model.scaling.clone(),
        }
    }

    /// Feature channels.
    pub fn dims(&self) -> usize {
        self.dims
    }
    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.classes
    }
    /// Number of one-versus-one pairs, k(k−1)/2.
    pub fn pairs(&self) -> usize {
        self.pairs.len()
    }
    /// Number of support vectors.
    pub fn support_vectors(&self) -> usize {
        self.sv.len()
    }
    /// The RBF γ, `None` for the linear kernel.
    pub fn gamma(&self) -> Option<f64> {
        match self.kernel {
            Kernel::Rbf { gamma } => Some(gamma),
            Kernel::Linear => None,
        }
    }
    /// Largest norm of a pairwise weight vector `w` (linear kernel; 0 for RBF).
    pub fn linear_weight_norm(&self) -> f64 {
        match self.kernel {
            Kernel::Linear => self
                .pairs
                .iter()
                .map(|p| p.w.iter().map(|v| v * v).sum::<f64>().sqrt())
                .fold(0.0, f64::max),
            Kernel::Rbf { .. } => 0.0,
        }
    }
    /// The feature scaling the model applies.
    pub fn scaling(&self) -> &FeatureScaling {
        &self.scaling
    }

    /// Scratch buffers sized for this model.
    pub fn scratch(&self) -> ExactScratch {
        ExactScratch {
            kvalue: vec![0.0; self.sv.len()],
            decision: vec![0.0; self.pairs.len()],
            p: vec![0.0; self.classes],
            coupling: CouplingScratch::new(self.classes),
        }
    }

    /// [`ExactSvm::scale`] for `D` feature channels (the per-pixel loops of the lookup grid).
    #[inline(always)]
    pub fn scale_fixed<const D: usize>(&self, raw: &[f32]) -> [f64; MAX_DIMS] {
        let mut x = [0.0; MAX_DIMS];
        for d in 0..D {
            x[d] = raw[d] as f64;
        }
        if !matches!(self.scaling, FeatureScaling::None) {
            self.scaling.apply(&mut x[..D]);
        }
        x
    }

    /// Scale a raw feature vector into the SVM's input space (`MAX_DIMS` padded with 0).
    #[inline]
    pub fn scale(&self, raw: &[f32]) -> [f64; MAX_DIMS] {
        let mut x = [0.0; MAX_DIMS];
        for d in 0..self.dims {
            x[d] = raw[d] as f64;
        }
        self.scaling.apply(&mut x[..self.dims]);
        x
    }

    /// Pairwise decision values (LIBSVM pair order) of a scaled feature vector.
    pub fn decision_values<'s>(
        &self,
        x: &[f64; MAX_DIMS],
        scratch: &'s mut ExactScratch,
    ) -> &'s [f64] {
        match self.kernel {
            Kernel::Linear => {
                for (out, pair) in scratch.decision.iter_mut().zip(&self.pairs) {
                    let mut s = -pair.rho;
                    for d in 0..MAX_DIMS {
                        s += pair.w[d] * x[d];
                    }
                    *out = s;
                }
            }
            Kernel::Rbf { gamma } => {
                let [a0, a1, a2] = &self.sv_axis;
                let n = scratch.kvalue.len();
                let (kv, a0, a1, a2) = (&mut scratch.kvalue[..n], &a0[..n], &a1[..n], &a2[..n]);
                for i in 0..n {
                    let d0 = x[0] - a0[i];
                    let d1 = x[1] - a1[i];
                    let d2 = x[2] - a2[i];
                    kv[i] = kernel_exp(-gamma * (d0 * d0 + d1 * d1 + d2 * d2));
                }
                let kvalue = &scratch.kvalue;
                for (out, pair) in scratch.decision.iter_mut().zip(&self.pairs) {
                    let mut s = 0.0;
                    for (c, k) in pair.i_coef.iter().zip(&kvalue[pair.i_start..]) {
                        s += c * k;
                    }
                    for (c, k) in pair.j_coef.iter().zip(&kvalue[pair.j_start..]) {
                        s += c * k;
                    }
                    *out = s - pair.rho;
                }
            }
        }
        &scratch.decision
    }

    /// Class posteriors (our class order) of a scaled feature vector into `out`; returns the
    /// number of coupling iterations.
    pub fn posterior_scaled(
        &self,
        x: &[f64; MAX_DIMS],
        scratch: &mut ExactScratch,
        out: &mut [f64],
    ) -> usize {
        self.decision_values(x, scratch);
        self.couple_scratch(scratch, out, &mut |_| {})
    }

    /// The decision values the next [`ExactSvm::couple_scratch`] couples (LIBSVM pair order),
    /// for callers that obtain them otherwise (the lookup grid interpolates them).
    pub fn decision_buffer<'s>(&self, scratch: &'s mut ExactScratch) -> &'s mut [f64] {
        &mut scratch.decision
    }

    /// Sigmoids and pairwise coupling (LIBSVM's arithmetic) of the decision values in
    /// `scratch` (left by [`ExactSvm::decision_values`] or written through
    /// [`ExactSvm::decision_buffer`]) into posteriors `out` in our class order; every value of
    /// the coupling's stopping test goes to `observe`. Returns the coupling iterations.
    pub fn couple_scratch(
        &self,
        scratch: &mut ExactScratch,
        out: &mut [f64],
        observe: &mut impl FnMut(f64),
    ) -> usize {
        self.couple_into(scratch, out, |f, a, b, c, p| {
            couple_observed(f, a, b, c, p, observe)
        })
    }

    /// [`ExactSvm::couple_scratch`] through [`couple_fast`] (LIBSVM's coupling to rounding, for
    /// interpolated decision values).
    pub fn couple_scratch_fast(
        &self,
        scratch: &mut ExactScratch,
        out: &mut [f64],
        observe: &mut impl FnMut(f64),
    ) -> usize {
        self.couple_into(scratch, out, |f, a, b, c, p| {
            couple_fast(f, a, b, c, p, observe)
        })
    }

    /// The decision values in `scratch` through `couple` (decision values, sigmoid A and B,
    /// coupling scratch, posteriors in LIBSVM's order → iterations) into `out` in our order.
    #[inline(always)]
    fn couple_into(
        &self,
        scratch: &mut ExactScratch,
        out: &mut [f64],
        couple: impl FnOnce(&[f64], &[f64], &[f64], &mut CouplingScratch, &mut [f64]) -> usize,
    ) -> usize {
        let iters = couple(
            &scratch.decision,
            &self.prob_a,
            &self.prob_b,
            &mut scratch.coupling,
            &mut scratch.p,
        );
        self.to_class_order(&scratch.p, out);
        iters
    }

    /// Posteriors `p` in LIBSVM's label order written into `out` in our class order.
    fn to_class_order(&self, p: &[f64], out: &mut [f64]) {
        for (m, &c) in self.class_of.iter().enumerate() {
            out[c] = p[m];
        }
    }

    /// Class posteriors of a raw feature vector (scaling applied here).
    pub fn posterior(&self, raw: &[f32], scratch: &mut ExactScratch, out: &mut [f64]) -> usize {
        let x = self.scale(raw);
        self.posterior_scaled(&x, scratch, out)
    }
}

#[cfg(test)]
mod tests {
    use super::kernel_exp;

    #[test]
    fn kernel_exp_matches_std_exp() {
        let mut worst = 0.0f64;
        let mut x = 0.0;
        while x > -700.0 {
            let rel = (kernel_exp(x) - x.exp()).abs() / x.exp();
            worst = worst.max(rel);
            x -= 0.013_7;
        }
        assert!(worst < 1e-15, "relative error {worst}");
        assert_eq!(kernel_exp(0.0), 1.0);
        assert!(kernel_exp(-800.0) < 1e-300);
    }
}
