//! Equal to LIBSVM: on the small fixed data set in `tests/fixtures/libsvm_reference/` (made once
//! by `make_reference.py` with upstream LIBSVM 3.37, `libsvm-official`), the decision values and
//! `-b 1` probabilities of our training and prediction agree with upstream's within 1e-3 and the
//! predicted labels agree exactly — both for models we train (same C, γ) and for upstream's own
//! model files imported into a surfmap model (which fixes the sigmoids, independent of the
//! cross-validation shuffle).
//!
//! One test function on purpose: LIBSVM's `-b 1` shuffles with the C library's `rand()`, which
//! libsvm-rs replicates as one process-wide stream; training the RBF model first and the linear
//! model second replays the reference script's stream exactly.

use std::path::{Path, PathBuf};

use libsvm_rs::{KernelType, SvmParameter, SvmType};
use surfmap::classify::{ExactSvm, FeatureScaling, SurfaceModel};
use surfmap::features::FeatureKind;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/libsvm_reference")
}

struct Reference {
    labels: Vec<i32>,
    decision_values: Vec<Vec<f64>>,
    prob_labels: Vec<i32>,
    probabilities: Vec<Vec<f64>>,
}

fn reference(name: &str) -> Reference {
    let text = std::fs::read_to_string(dir().join("reference.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let m = &v["models"][name];
    let ints = |key: &str| -> Vec<i32> {
        m[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_i64().unwrap() as i32)
            .collect()
    };
    let rows = |key: &str| -> Vec<Vec<f64>> {
        m[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    assert_eq!(ints("class_order"), vec![1, 2, 3, 4]);
    Reference {
        labels: ints("labels"),
        decision_values: rows("decision_values"),
        prob_labels: ints("prob_labels"),
        probabilities: rows("probabilities"),
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Print the largest deviations from the reference of `who`'s decision values and probabilities
/// on model `what`, and require both to be at most 1e-3.
fn within_reference(what: &str, who: &str, worst_dec: f64, worst_prob: f64) {
    println!(
        "{what}: {who}: max |Δ decision| = {worst_dec:.2e}, max |Δ probability| = {worst_prob:.2e}"
    );
    assert!(
        worst_dec <= 1e-3,
        "{what}: decision values differ by {worst_dec}"
    );
    assert!(
        worst_prob <= 1e-3,
        "{what}: probabilities differ by {worst_prob}"
    );
}

/// Check a libsvm-rs model (labels 1..4) against the reference with libsvm-rs's own prediction.
fn check_trained(
    model: &libsvm_rs::SvmModel,
    test: &libsvm_rs::SvmProblem,
    r: &Reference,
    what: &str,
) {
    let (mut worst_dec, mut worst_prob) = (0.0f64, 0.0f64);
    for (i, x) in test.instances.iter().enumerate() {
        let mut dec = vec![0.0; 6];
        let label = libsvm_rs::predict::predict_values(model, x, &mut dec);
        assert_eq!(label as i32, r.labels[i], "{what}: label of test point {i}");
        worst_dec = worst_dec.max(max_diff(&dec, &r.decision_values[i]));
        let (plabel, prob) = libsvm_rs::predict::predict_probability(model, x).unwrap();
        assert_eq!(
            plabel as i32, r.prob_labels[i],
            "{what}: -b 1 label of test point {i}"
        );
        worst_prob = worst_prob.max(max_diff(&prob, &r.probabilities[i]));
    }
    within_reference(what, "trained by libsvm-rs", worst_dec, worst_prob);
}

/// Check our exact evaluator on a model against the reference (classes 0..3 = labels 1..4).
fn check_ours(model: &SurfaceModel, test: &libsvm_rs::SvmProblem, r: &Reference, what: &str) {
    let exact = ExactSvm::new(model);
    let mut s = exact.scratch();
    let mut p = vec![0.0; 4];
    let (mut worst_dec, mut worst_prob) = (0.0f64, 0.0f64);
    for (i, x) in test.instances.iter().enumerate() {
        let raw: Vec<f32> = x.iter().map(|n| n.value as f32).collect();
        // the reference read the same 6-decimal text; use the f64 values for the comparison
        let mut xs = [0.0; 3];
        for n in x {
            xs[(n.index - 1) as usize] = n.value;
        }
        let dec = exact.decision_values(&xs, &mut s).to_vec();
        worst_dec = worst_dec.max(max_diff(&dec, &r.decision_values[i]));
        exact.posterior_scaled(&xs, &mut s, &mut p);
        let sum: f64 = p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9, "posteriors sum to {sum}");
        worst_prob = worst_prob.max(max_diff(&p, &r.probabilities[i]));
        let best = surfmap::classify::argmax(&p) as i32 + 1;
        assert_eq!(
            best, r.prob_labels[i],
            "{what}: -b 1 label of test point {i}"
        );
        // f32 input path (what images use) gives the same label
        exact.posterior(&raw, &mut s, &mut p);
        assert_eq!(surfmap::classify::argmax(&p) as i32 + 1, r.prob_labels[i]);
    }
    within_reference(what, "surfmap evaluator", worst_dec, worst_prob);
}

#[test]
fn equal_to_upstream_libsvm() {
    libsvm_rs::set_quiet(true);
    let train = libsvm_rs::io::load_problem(&dir().join("train.libsvm")).unwrap();
    let test = libsvm_rs::io::load_problem(&dir().join("test.libsvm")).unwrap();
    let classes: Vec<String> = ["a", "b", "c", "d"].iter().map(|s| s.to_string()).collect();
    for (name, kernel, c, gamma) in [
        ("rbf", KernelType::Rbf, 4.0, 8.0),
        ("linear", KernelType::Linear, 2.0, 0.0),
    ] {
        let r = reference(name);
        // 1. train with the same C, γ (the `-b 1` CV replays upstream's rand() stream)
        let param = SvmParameter {
            svm_type: SvmType::CSvc,
            kernel_type: kernel,
            c,
            gamma: if gamma > 0.0 { gamma } else { 1.0 / 3.0 },
            probability: true,
            ..Default::default()
        };
        let trained = libsvm_rs::train::svm_train(&train, &param);
        check_trained(&trained, &test, &r, name);
        let ours = SurfaceModel::from_libsvm(
            trained,
            FeatureKind::Kd,
            classes.clone(),
            FeatureScaling::None,
            Path::new("trained"),
        )
        .unwrap();
        check_ours(&ours, &test, &r, &format!("{name} (trained here)"));
        // 2. upstream's model file imported: sigmoids fixed by upstream
        let path = dir().join(format!("{name}.model"));
        let text = std::fs::read_to_string(&path).unwrap();
        let svm = SurfaceModel::parse_libsvm_text(&text, &path).unwrap();
        let imported = SurfaceModel::from_libsvm(
            svm,
            FeatureKind::Kd,
            classes.clone(),
            FeatureScaling::None,
            &path,
        )
        .unwrap();
        check_ours(
            &imported,
            &test,
            &r,
            &format!("{name} (upstream model imported)"),
        );
        // 3. the model file round trip keeps every number
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("model.json");
        imported.write(&file).unwrap();
        let back = SurfaceModel::read(&file).unwrap();
        check_ours(
            &back,
            &test,
            &r,
            &format!("{name} (after model.json round trip)"),
        );
    }
}
