//! Joint refinement of a point's normal and its Ashikhmin–Shirley parameters. Woodham's
//! photometric stereo (paper 2, section 2.2) assumes Lambertian reflection; highlights and the
//! model's non-Lambertian diffuse fall-off bias it by degrees on glossy points. Here the normal is
//! refined together with `(R_s, R_d, n_x, n_y)` by minimising the same cosine-weighted error
//! `e = (i − î) cos θ_i` (section 3.2.3) over six variables: the four of [`super::fit`] and two
//! tilt angles `(a, b)` with `n = normalize(n₀ + a t₁ + b t₂)` around the starting normal `n₀`
//! (tangents `t₁, t₂` of `n₀`). The tangent frame `s_x` keeps following the image reference
//! direction. The model derivatives are analytic, the tilt derivatives forward differences.

use nalgebra::{SMatrix, SVector, Vector3, Vector4};

use super::ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
use super::fit::{projected_lm, to_internal, to_params, Bounds, FitOptions, LightSample};

/// Largest tilt away from the starting normal, radians per axis.
const MAX_TILT: f64 = 0.6;
/// Iteration limit of the joint refinement (each iteration costs three model set-ups).
const MAX_JOINT_ITERATIONS: usize = 30;
/// Forward-difference step of the tilt angles, radians.
const TILT_STEP: f64 = 1e-6;

/// Reusable buffers of [`refine_normal`].
#[derive(Debug, Default, Clone)]
pub struct JointScratch {
    terms: Vec<SampleTerms>,
    terms_a: Vec<SampleTerms>,
    terms_b: Vec<SampleTerms>,
}

/// A sample that falls below the tangent plane contributes nothing (zero gain and weight).
const ZERO_TERMS: SampleTerms = SampleTerms {
    g: 0.0,
    d: 0.0,
    wx: 0.0,
    wy: 0.0,
    s5: 0.0,
    a: 0.0,
    cos_i: 0.0,
};

fn frame_at(n0: &TangentFrame, reference: &Vector3<f64>, a: f64, b: f64) -> TangentFrame {
    let n = n0.normal + n0.tangent_x * a + n0.tangent_y * b;
    TangentFrame::from_normal(n, *reference)
}

fn fill(out: &mut Vec<SampleTerms>, samples: &[LightSample], frame: &TangentFrame) {
    out.clear();
    out.extend(samples.iter().map(|s| {
        SampleTerms::new(frame, &s.light_dir, &s.view_dir, s.intensity).unwrap_or(ZERO_TERMS)
    }));
}

/// Refine `normal0` and `start` jointly on `samples`; returns the refined normal, parameters and
/// the sum of squared cosine-weighted errors.
pub fn refine_normal(
    samples: &[LightSample],
    normal0: &Vector3<f64>,
    reference: &Vector3<f64>,
    start: &BrdfParams,
    opts: &FitOptions,
    scratch: &mut JointScratch,
) -> (Vector3<f64>, BrdfParams, f64) {
    let base = TangentFrame::from_normal(*normal0, *reference);
    let bounds = Bounds::new(opts.max_exponent);
    let mut lo = SVector::<f64, 6>::zeros();
    let mut hi = SVector::<f64, 6>::zeros();
    for k in 0..4 {
        lo[k] = bounds.lo[k];
        hi[k] = bounds.hi[k];
    }
    lo[4] = -MAX_TILT;
    lo[5] = -MAX_TILT;
    hi[4] = MAX_TILT;
    hi[5] = MAX_TILT;
    let x4 = to_internal(start);
    let x0 = SVector::<f64, 6>::from_fn(|k, _| if k < 4 { x4[k] } else { 0.0 });
    let scale = samples.iter().map(|s| s.value * s.value).sum::<f64>();
    let JointScratch {
        terms,
        terms_a,
        terms_b,
    } = scratch;
    let eval = |x: &SVector<f64, 6>| {
        let pre = super::fit::Prepared::new(&Vector4::new(x[0], x[1], x[2], x[3]));
        fill(terms, samples, &frame_at(&base, reference, x[4], x[5]));
        fill(
            terms_a,
            samples,
            &frame_at(&base, reference, x[4] + TILT_STEP, x[5]),
        );
        fill(
            terms_b,
            samples,
            &frame_at(&base, reference, x[4], x[5] + TILT_STEP),
        );
        let mut cost = 0.0;
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        for (k, s) in samples.iter().enumerate() {
            let (r, j4) = pre.residual(&terms[k], s.value);
            let (ra, _) = pre.residual(&terms_a[k], s.value);
            let (rb, _) = pre.residual(&terms_b[k], s.value);
            let j = SVector::<f64, 6>::from_column_slice(&[
                j4[0],
                j4[1],
                j4[2],
                j4[3],
                (ra - r) / TILT_STEP,
                (rb - r) / TILT_STEP,
            ]);
            cost += r * r;
            jtr += j * r;
            jtj.syger(1.0, &j, &j, 1.0);
        }
        (cost, jtj, jtr)
    };
    let iterations = opts.max_iterations.min(MAX_JOINT_ITERATIONS);
    let (x, cost) = projected_lm(x0, &lo, &hi, iterations, scale, eval);
    let frame = frame_at(&base, reference, x[4], x[5]);
    (
        frame.normal,
        to_params(&Vector4::new(x[0], x[1], x[2], x[3])),
        cost,
    )
}
