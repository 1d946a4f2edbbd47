//! The lookup grid's posteriors against the exact SVM's on real simulated frames (K_d model
//! trained as in Experiment 1): the largest deviation must stay ≤ 1e-3, every classified pixel's
//! posteriors sum to 1, and both paths classify the same pixels.

use surfmap::classify::experiment::{render_view, single_class_scene, single_class_training_set};
use surfmap::classify::{max_posterior_deviation, train, Classifier, PredictionMode, TrainOptions};
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::sim::{scene::Scene, CLASS_NAMES};
use surfmap::single_view::{analyse_with, SingleView, SingleViewAnalyser};
use surfmap::{CameraIntrinsics, Frame, LightSource};

fn maps() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
}

/// The camera of this test: a quarter of the bench's 640×480 frame, the same field of view.
fn camera() -> CameraIntrinsics {
    CameraIntrinsics::centred(320, 240, 262.5)
}

fn frame(scene: &Scene, d: f64, t: f64, seed: u64) -> Frame {
    let light = LightSource::at(0.06, -0.04, 0.0);
    render_view(scene, &camera(), &light, d, t, seed).unwrap()
}

/// The K_d model of Experiment 1 (at this test's image size) and three test frames.
fn model_and_frames() -> (Classifier, [Frame; 3]) {
    let light = LightSource::at(0.06, -0.04, 0.0);
    let params = FeatureParams::default();
    let classes: Vec<String> = CLASS_NAMES.iter().map(|s| s.to_string()).collect();
    let plane = maps().join("plane.json");
    let set =
        single_class_training_set(&plane, &camera(), &light, FeatureKind::Kd, &params, 5).unwrap();
    // C and γ as the grid search picks them for these frames (Experiment 1), fixed for speed
    let opts = TrainOptions {
        c: Some(8.0),
        gamma: Some(58.4),
        ..Default::default()
    };
    let model = train(&set, FeatureKind::Kd, &classes, &opts).unwrap();
    let clf = Classifier::new(model);
    let multi = Scene::load(&maps().join("multi_planes.json")).unwrap();
    let painted = single_class_scene(&plane, 0).unwrap();
    let frames = [
        frame(&multi, 0.9, 10.0, 1000),
        frame(&multi, 1.0, 30.0, 1001),
        frame(&painted, 1.0, 45.0, 7),
    ];
    (clf, frames)
}

#[test]
fn lookup_grid_within_1e_3_of_exact_on_simulated_frames() {
    let light = LightSource::at(0.06, -0.04, 0.0);
    let params = FeatureParams::default();
    let (clf, frames) = model_and_frames();
    let mut worst = 0.0f64;
    let mut interpolated = 0;
    // twice over the frames: the second pass runs on the filled cache
    for pass in 0..2 {
        for f in &frames {
            let (exact, _) =
                analyse_with(f, Some(&light), &clf, &params, PredictionMode::Exact).unwrap();
            let (fast, stats) =
                analyse_with(f, Some(&light), &clf, &params, PredictionMode::Lookup).unwrap();
            let (dev, mismatch) = max_posterior_deviation(&exact.posteriors, &fast.posteriors);
            assert_eq!(mismatch, 0, "both paths classify the same pixels");
            worst = worst.max(dev);
            if pass == 1 {
                interpolated += stats.unwrap().interpolated;
            }
            let p = &fast.posteriors;
            for i in 0..p.width * p.height {
                if let Some(q) = p.get(i) {
                    let s: f32 = q.iter().sum();
                    assert!((s - 1.0).abs() < 1e-5, "pixel {i} sums to {s}");
                }
            }
        }
    }
    println!("largest posterior deviation lookup vs exact: {worst:.3e}; {interpolated} pixels interpolated in the warm pass");
    assert!(interpolated > 0, "the warm pass interpolated nothing");
    assert!(worst <= 1e-3, "lookup deviates from exact by {worst}");
}

/// The analyser that reuses one frame's buffers for the next gives what a fresh analysis gives,
/// frame after frame of different content: geometry, features and exact posteriors bit for bit,
/// lookup posteriors within the grid's bound.
#[test]
fn reused_buffers_give_the_fresh_analysis() {
    let light = LightSource::at(0.06, -0.04, 0.0);
    let params = FeatureParams::default();
    let (clf, frames) = model_and_frames();
    let mut analyser = SingleViewAnalyser::new(params);
    let mut view = SingleView::empty();
    for i in [0, 2, 1, 0, 2] {
        let f = &frames[i];
        let (fresh, _) =
            analyse_with(f, Some(&light), &clf, &params, PredictionMode::Exact).unwrap();
        let stats = analyser
            .analyse_into(f, Some(&light), &clf, PredictionMode::Exact, &mut view)
            .unwrap();
        assert!(stats.is_none());
        let same_bits = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let points = |v: &SingleView| -> Vec<f32> {
            v.samples
                .cloud
                .points
                .iter()
                .flat_map(|p| p.coords.iter().copied())
                .collect()
        };
        let normals = |v: &SingleView| -> Vec<f32> {
            v.samples
                .normals
                .normals
                .iter()
                .flat_map(|n| n.iter().copied())
                .collect()
        };
        assert!(
            same_bits(&points(&view), &points(&fresh)),
            "frame {i} points"
        );
        assert!(
            same_bits(&normals(&view), &normals(&fresh)),
            "frame {i} normals"
        );
        assert!(
            same_bits(&view.features.data, &fresh.features.data),
            "frame {i} features"
        );
        assert!(
            same_bits(&view.posteriors.data, &fresh.posteriors.data),
            "frame {i} posteriors"
        );
        analyser
            .analyse_into(f, Some(&light), &clf, PredictionMode::Lookup, &mut view)
            .unwrap();
        let (dev, mismatch) = max_posterior_deviation(&fresh.posteriors, &view.posteriors);
        assert_eq!(mismatch, 0);
        assert!(dev <= 1e-3, "frame {i}: reused lookup deviates by {dev}");
    }
}
