//! Classifying one 640×480 frame: features (points, PCA normals, K_d) + SVM posteriors for every
//! pixel, through the lookup grid (warm cache, the steady state of a run over one structure) and
//! exactly. Before the timings it prints, for several grid settings, the share of interpolated
//! pixels, the cold (first-frame) and warm (after 10 frames) times and the largest posterior
//! deviation from the exact SVM over all 14 calls on real simulated frames.
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::classify::experiment::{render_view, single_class_scene, single_class_training_set};
use surfmap::classify::{max_posterior_deviation, train, Classifier, PredictionMode, TrainOptions};
use surfmap::features::{FeatureKind, FeatureParams, SurfaceSampler, SurfaceSamples};
use surfmap::sim::{scene::Scene, CLASS_NAMES};
use surfmap::single_view::{analyse_with, observe, SingleView, SingleViewAnalyser};
use surfmap::{CameraIntrinsics, LightSource};

fn bench(c: &mut Criterion) {
    let maps = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let camera = CameraIntrinsics::centred(640, 480, 525.0);
    let light = LightSource::at(0.06, -0.04, 0.0);
    let frame = |scene: &Scene, d: f64, t: f64, seed: u64| {
        render_view(scene, &camera, &light, d, t, seed).unwrap()
    };
    let params = FeatureParams::default();
    let classes: Vec<String> = CLASS_NAMES.iter().map(|s| s.to_string()).collect();
    let plane = maps.join("plane.json");
    let set =
        single_class_training_set(&plane, &camera, &light, FeatureKind::Kd, &params, 10).unwrap();
    let model = train(&set, FeatureKind::Kd, &classes, &TrainOptions::default()).unwrap();
    println!(
        "kd model: C = {}, gamma = {:.3}, {} support vectors, {} training pixels",
        model.hyper.c,
        model.hyper.gamma,
        model.svm.sv.len(),
        set.len()
    );
    let multi = Scene::load(&maps.join("multi_planes.json")).unwrap();
    let painted = single_class_scene(&plane, 0).unwrap();
    let frames = [
        ("multi_planes 900 mm 10°", frame(&multi, 0.9, 10.0, 1000)),
        ("multi_planes 1000 mm 30°", frame(&multi, 1.0, 30.0, 1002)),
        ("painted 1000 mm 45°", frame(&painted, 1.0, 45.0, 103)),
    ];
    let exact_clf = Classifier::new(model.clone());
    let exact: Vec<_> = frames
        .iter()
        .map(|(_, f)| {
            analyse_with(f, Some(&light), &exact_clf, &params, PredictionMode::Exact)
                .unwrap()
                .0
                .posteriors
        })
        .collect();
    println!(
        "| κ | check tol | frame | interpolated (posterior + decision) | margin fallbacks | cold ms | warm ms | max deviation |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (kappa, tol) in [(0.05, 1e-4), (0.1, 1e-4), (0.25, 1e-4), (0.1, 3e-4)] {
        let clf = Classifier::with_grid(model.clone(), kappa, tol);
        for ((name, f), ex) in frames.iter().zip(&exact) {
            let t0 = Instant::now();
            let (v, _) =
                analyse_with(f, Some(&light), &clf, &params, PredictionMode::Lookup).unwrap();
            let cold = t0.elapsed().as_secs_f64() * 1e3;
            let mut dev = max_posterior_deviation(ex, &v.posteriors).0;
            // the cache settles over a few frames (deferred cubes, splits): warm = after 10
            let mut warm = vec![];
            let mut last = None;
            for call in 0..13 {
                let t0 = Instant::now();
                let (v, s) =
                    analyse_with(f, Some(&light), &clf, &params, PredictionMode::Lookup).unwrap();
                if call >= 10 {
                    warm.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                let (d, mismatch) = max_posterior_deviation(ex, &v.posteriors);
                assert_eq!(mismatch, 0);
                dev = dev.max(d);
                last = s;
            }
            warm.sort_by(f64::total_cmp);
            let s = last.unwrap();
            let all = (s.interpolated + s.exact).max(1) as f64;
            println!(
                "| {kappa} | {tol:e} | {name} | {:.1} % ({:.1} + {:.1}) | {:.2} % | {cold:.0} | {:.0} | {dev:.2e} |",
                100.0 * s.interpolated as f64 / all,
                100.0 * s.interpolated_posterior as f64 / all,
                100.0 * s.interpolated_decision as f64 / all,
                100.0 * s.margin_fallbacks as f64 / all,
                warm[1]
            );
        }
    }
    let f = &frames[0].1;
    let clf = Classifier::new(model);
    for _ in 0..10 {
        analyse_with(f, Some(&light), &clf, &params, PredictionMode::Lookup).unwrap();
    }
    let mut g = c.benchmark_group("classify_frame_640x480");
    g.sample_size(10);
    g.bench_function("features_only_kd", |b| {
        b.iter(|| observe(f, Some(&light), FeatureKind::Kd, &params).unwrap())
    });
    g.bench_function("features_and_posteriors_lookup_warm", |b| {
        b.iter(|| analyse_with(f, Some(&light), &clf, &params, PredictionMode::Lookup).unwrap())
    });
    // a stream of frames (the robot's loop, a log): the buffers of the previous frame reused
    let mut analyser = SingleViewAnalyser::new(params);
    let mut view = SingleView::empty();
    g.bench_function("features_only_kd_reused_buffers", |b| {
        let mut sampler = SurfaceSampler::new(params);
        let mut samples = SurfaceSamples::default();
        b.iter(|| sampler.sample_into(f, Some(&light), &mut samples))
    });
    g.bench_function("features_and_posteriors_lookup_warm_reused_buffers", |b| {
        b.iter(|| {
            analyser
                .analyse_into(f, Some(&light), &clf, PredictionMode::Lookup, &mut view)
                .unwrap()
        })
    });
    g.bench_function("features_and_posteriors_exact", |b| {
        b.iter(|| analyse_with(f, Some(&light), &clf, &params, PredictionMode::Exact).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
