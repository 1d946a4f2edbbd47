//! The per-point pipeline of paper 2 (sections 3.2.2–3.2.3) for one pixel or surfel: photometric
//! stereo normal from the usable samples (brightest ones trimmed), Ashikhmin–Shirley fit in the
//! tangent frame of that normal, then a joint refinement of normal and parameters
//! ([`super::joint`], removing the bias that highlights and the non-Lambertian diffuse term put
//! into the Woodham normal), and a final multi-start fit (the refined parameters plus random
//! starts) that reports residual and repeatability.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::ashikhmin_shirley::BrdfParams;
use super::ashikhmin_shirley::{SampleTerms, TangentFrame};
use super::fit::{fit_terms, grid_solutions, same_solution, BrdfFit, FitOptions, LightSample};
use super::joint::{refine_normal, JointScratch};
use super::photometric_stereo::{corrected_normal, woodham_trimmed};

/// Settings of the per-point pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointOptions {
    /// The BRDF fit.
    pub fit: FitOptions,
    /// Fraction of the brightest samples left out of the first photometric-stereo estimate.
    pub trim_fraction: f64,
    /// Refine the normal jointly with the BRDF parameters (see [`super::joint`]).
    pub refine_normal: bool,
}

impl Default for PointOptions {
    fn default() -> Self {
        PointOptions {
            fit: FitOptions::default(),
            trim_fraction: 0.25,
            refine_normal: true,
        }
    }
}

/// The result for one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointFit {
    /// Final normal (optical frame, towards the camera side).
    pub normal: Vector3<f64>,
    /// Photometric-stereo albedo with the final correction.
    pub albedo: f64,
    /// The BRDF fit in the tangent frame of `normal`.
    pub fit: BrdfFit,
}

/// Reusable buffers of [`fit_point`] (one per thread: keeps allocation out of the pixel loop).
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    terms: Vec<SampleTerms>,
    values: Vec<f64>,
    joint: JointScratch,
}

fn fill(scratch: &mut Scratch, samples: &[LightSample], frame: &TangentFrame) {
    scratch.terms.clear();
    scratch.values.clear();
    for s in samples {
        if let Some(t) = SampleTerms::new(frame, &s.light_dir, &s.view_dir, s.intensity) {
            scratch.terms.push(t);
            scratch.values.push(s.value);
        }
    }
}

/// Normal and BRDF of one point from its usable samples (shadowed and saturated ones already
/// left out). `reference` is the direction the tangent `s_x` follows (camera x for images).
/// `stream` seeds the random starts. `None` if photometric stereo or the fit fails.
pub fn fit_point(
    samples: &[LightSample],
    reference: &Vector3<f64>,
    opts: &PointOptions,
    stream: u64,
    scratch: &mut Scratch,
) -> Option<PointFit> {
    let first = woodham_trimmed(samples, opts.trim_fraction)?;
    let mean_view = samples.iter().fold(Vector3::zeros(), |a, s| a + s.view_dir);
    if first.normal.dot(&mean_view) <= 0.0 {
        return None;
    }
    let mut frame = TangentFrame::from_normal(first.normal, *reference);
    fill(scratch, samples, &frame);
    // Local solutions from the best grid starts; with normal refinement, refine the two best
    // distinct ones jointly with the normal and keep the lower cost (a wrong Woodham normal can
    // make a wrong basin the lowest before refinement).
    let candidates = grid_solutions(&scratch.terms, &scratch.values, &opts.fit, 3);
    let mut params = candidates.first()?.0;
    if opts.refine_normal {
        let mut best: Option<(Vector3<f64>, BrdfParams, f64)> = None;
        for (start, _) in candidates.iter().take(2) {
            let (normal, p, cost) = refine_normal(
                samples,
                &frame.normal,
                reference,
                start,
                &opts.fit,
                &mut scratch.joint,
            );
            if normal.dot(&mean_view) > 0.0 && best.as_ref().is_none_or(|b| cost < b.2) {
                best = Some((normal, p, cost));
            }
        }
        if let Some((normal, p, _)) = best {
            frame = TangentFrame::from_normal(normal, *reference);
            params = p;
            fill(scratch, samples, &frame);
        }
    }
    let mut fit = fit_terms(
        &scratch.terms,
        &scratch.values,
        &opts.fit,
        stream,
        Some(&params),
    )?;
    if opts.refine_normal && !same_solution(&fit.params, &params) {
        // A random start found a better basin than the refined one: refine the normal there.
        let (normal, p, _) = refine_normal(
            samples,
            &frame.normal,
            reference,
            &fit.params,
            &opts.fit,
            &mut scratch.joint,
        );
        if normal.dot(&mean_view) > 0.0 {
            frame = TangentFrame::from_normal(normal, *reference);
            params = p;
            fill(scratch, samples, &frame);
            fit = fit_terms(
                &scratch.terms,
                &scratch.values,
                &opts.fit,
                stream,
                Some(&params),
            )?;
        }
    }
    let albedo = corrected_normal(samples, &frame, &fit.params).map_or(first.albedo, |e| e.albedo);
    Some(PointFit {
        normal: frame.normal,
        albedo,
        fit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::ashikhmin_shirley::pixel_value;
    use crate::brdf::test_lights::ring_lights;

    #[test]
    fn recovers_normal_and_parameters_of_a_tilted_glossy_point() {
        let n = Vector3::new(-0.12, 0.08, -1.0).normalize();
        let frame = TangentFrame::for_image(n);
        let truth = BrdfParams {
            rs: 0.25,
            rd: 0.3,
            nx: 15.0,
            ny: 45.0,
        };
        let v = Vector3::new(0.03, 0.02, -1.0).normalize();
        let mut samples = Vec::new();
        for l in ring_lights(&[(25.0, 6), (40.0, 9), (55.0, 12), (70.0, 15)], 0.5) {
            let value = pixel_value(&truth, &frame, &l, &v, 0.6);
            if value > 0.0 {
                samples.push(LightSample {
                    light_dir: l,
                    view_dir: v,
                    intensity: 0.6,
                    value,
                });
            }
        }
        let r = fit_point(
            &samples,
            &Vector3::x(),
            &PointOptions::default(),
            1,
            &mut Scratch::default(),
        )
        .unwrap();
        assert!(
            r.normal.angle(&n).to_degrees() < 0.05,
            "{}",
            r.normal.angle(&n).to_degrees()
        );
        let p = r.fit.params;
        assert!((p.rs - truth.rs).abs() < 0.01 * truth.rs, "{p:?}");
        assert!((p.rd - truth.rd).abs() < 0.01 * truth.rd, "{p:?}");
        assert!((p.nx - truth.nx).abs() < 0.03 * truth.nx, "{p:?}");
        assert!((p.ny - truth.ny).abs() < 0.03 * truth.ny, "{p:?}");
    }
}
