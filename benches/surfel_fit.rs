//! Per-surfel BRDF fit benchmark (issue 7, part 5): the fit `surfmap export` runs for every surfel
//! of a map, on 30,000 surfels × 16 reflectance samples (the map's default bound) in parallel with
//! rayon, as [`surfmap::brdf::surfel::fit_map`] does. Samples are rendered with the
//! Ashikhmin–Shirley model (R_s 0.1, R_d 0.3, n_x 20, n_y 40) for cameras 0.4–0.8 m away within 40°
//! of the normal, the light 6 cm beside the camera — the geometry of a sweep.
#![allow(missing_docs)] // criterion_group! generates an undocumented function
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use rayon::prelude::*;
use surfmap::brdf::ashikhmin_shirley::{pixel_value, BrdfParams, TangentFrame};
use surfmap::brdf::surfel::{fit_light_samples, SurfelFitOptions};
use surfmap::brdf::LightSample;
use surfmap::rng::SplitMix64;

const SURFELS: usize = 30_000;
const SAMPLES: usize = 16;

fn sample_sets(frame: &TangentFrame, truth: &BrdfParams, e1: f64) -> Vec<Vec<LightSample>> {
    let mut rng = SplitMix64::new(7);
    (0..SURFELS)
        .map(|_| {
            (0..SAMPLES)
                .map(|_| {
                    let theta = 40f64.to_radians() * rng.uniform().sqrt();
                    let phi = std::f64::consts::TAU * rng.uniform();
                    let d = 0.4 + 0.4 * rng.uniform();
                    let cam = Vector3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    ) * d;
                    let light = cam + Vector3::new(-phi.sin(), phi.cos(), 0.0) * 0.06;
                    let (l, v) = (light.normalize(), cam.normalize());
                    let e = e1 / light.norm_squared();
                    LightSample {
                        light_dir: l,
                        view_dir: v,
                        intensity: e,
                        value: pixel_value(truth, frame, &l, &v, e),
                    }
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let frame = TangentFrame::from_normal(Vector3::z(), Vector3::x());
    let truth = BrdfParams {
        rs: 0.1,
        rd: 0.3,
        nx: 20.0,
        ny: 40.0,
    };
    let opts = SurfelFitOptions {
        light_intensity: 0.35,
        ..SurfelFitOptions::default()
    };
    let sets = sample_sets(&frame, &truth, opts.light_intensity);
    let fit_all = || -> usize {
        sets.par_iter()
            .enumerate()
            .map(|(i, s)| fit_light_samples(s, &frame, &opts, i as u64))
            .filter(|f| f.fit.is_some())
            .count()
    };
    eprintln!("{} of {SURFELS} surfels fitted", fit_all());
    let mut group = c.benchmark_group("surfel_fit");
    group.sample_size(10);
    group.bench_function("fit_30k_surfels_16_samples", |b| b.iter(fit_all));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
