//! `surfmap train` and `surfmap classify` end to end on simulated frame folders, and their
//! errors on bad input (one line naming the problem, exit status 2, no output written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
}

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

fn ok(cmd: &mut Command) -> String {
    let out = run(cmd);
    assert!(
        out.status.success(),
        "{:?} failed: {}{}",
        cmd,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Run a command that must fail with status 2 and a one-line error containing every `needle`.
fn fails(cmd: &mut Command, needles: &[&str]) {
    let out = run(cmd);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{cmd:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' not in: {err}");
    }
}

fn simulate(dir: &Path, material: Option<&str>, scene: &str, size: (u32, u32), extra: &[&str]) {
    let mut c = bin();
    c.args(["simulate", "frame", "--scene"])
        .arg(maps().join(scene))
        .arg("--out")
        .arg(dir)
        .args([
            "--width",
            &size.0.to_string(),
            "--height",
            &size.1.to_string(),
        ])
        .args(["--focal-px", &(size.0 as f64 * 525.0 / 640.0).to_string()])
        .args(extra);
    if let Some(m) = material {
        c.args(["--material", m]);
    }
    ok(&mut c);
}

const CLASSES: &str = "painted,timber,rusted,blasted";

struct Fixture {
    _tmp: tempfile::TempDir,
    root: PathBuf,
}

fn fixture() -> Fixture {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().to_path_buf();
    for m in ["painted", "timber", "rusted", "blasted"] {
        simulate(
            &root.join(m),
            Some(m),
            "plane.json",
            (160, 120),
            &["--seed", "3"],
        );
    }
    simulate(
        &root.join("multi"),
        None,
        "multi_planes.json",
        (160, 120),
        &["--distance-mm", "900", "--tilt-deg", "10"],
    );
    std::fs::write(
        root.join("light.json"),
        r#"{"position_m":[0.06,-0.04,0.0]}"#,
    )
    .unwrap();
    Fixture { _tmp: tmp, root }
}

fn train_args(f: &Fixture, kind: &str, out: &Path) -> Command {
    let mut c = bin();
    c.args(["train", "--features", kind, "--classes", CLASSES]);
    for m in ["painted", "timber", "rusted", "blasted"] {
        c.arg("--train")
            .arg(format!("{}:{m}", f.root.join(m).display()));
    }
    c.arg("--light").arg(f.root.join("light.json"));
    c.args(["--stride", "4", "--c", "8", "--gamma", "58"]);
    c.arg("--out").arg(out);
    c
}

/// `surfmap train --features rgb` from the one training folder `dir_class` (`DIR:CLASS`) into
/// `out`: the bad-input cases that must fail before any model is written.
fn train_rgb_from(dir_class: String, out: &Path) -> Command {
    let mut c = bin();
    c.args([
        "train",
        "--features",
        "rgb",
        "--classes",
        CLASSES,
        "--train",
    ])
    .arg(dir_class)
    .arg("--out")
    .arg(out);
    c
}

/// `surfmap classify` of `frame` with `model` and the fixture's light into `out`.
fn classify_args(f: &Fixture, model: &Path, frame: &Path, out: &Path) -> Command {
    let mut c = bin();
    c.args(["classify", "--model"])
        .arg(model)
        .arg("--light")
        .arg(f.root.join("light.json"))
        .arg("--frame")
        .arg(frame)
        .arg("--out")
        .arg(out);
    c
}

#[test]
fn train_classify_round_trip_and_bad_input() {
    let f = fixture();
    let r = &f.root;
    let model = r.join("kd.json");
    let stdout = ok(&mut train_args(&f, "kd", &model));
    assert!(stdout.contains("resubstitution accuracy"), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(m["format"], "surfmap-svm-model");
    assert_eq!(m["version"], 1);
    assert_eq!(m["feature"], "kd");
    assert_eq!(m["scaling"]["kind"], "none");
    assert!(m["training"]["resubstitution_accuracy"].as_f64().unwrap() > 0.9);
    assert!(m["libsvm_model"]
        .as_str()
        .unwrap()
        .starts_with("svm_type c_svc"));

    // classify the multi-surface frame (it has labels.png → report.json)
    let out = r.join("out");
    let stdout = ok(&mut classify_args(&f, &model, &r.join("multi"), &out));
    assert!(stdout.contains("accuracy"), "{stdout}");
    let labels = image::open(out.join("labels.png")).unwrap();
    assert_eq!(labels.color(), image::ColorType::L8);
    assert_eq!((labels.width(), labels.height()), (160, 120));
    let classes = image::open(out.join("classes.png")).unwrap();
    assert_eq!(classes.color(), image::ColorType::Rgb8);
    let npy = npyz::NpyFile::new(std::fs::File::open(out.join("posterior.npy")).unwrap()).unwrap();
    assert_eq!(npy.shape(), &[120, 160, 4]);
    let data: Vec<f32> = npy.into_vec().unwrap();
    let lab = labels.to_luma8();
    for (i, p) in data.chunks(4).enumerate() {
        let l = lab.as_raw()[i];
        if p[0].is_nan() {
            assert_eq!(l, 255);
        } else {
            let s: f32 = p.iter().sum();
            assert!((s - 1.0).abs() < 1e-5, "pixel {i} sums to {s}");
            let best = (0..4).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
            assert_eq!(l as usize, best);
        }
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["classes"].as_array().unwrap().len(), 4);
    assert!(report["accuracy"].as_f64().unwrap() > 0.5);
    assert_eq!(report["per_class"].as_array().unwrap().len(), 4);
    let confusion = report["confusion"].as_array().unwrap();
    assert_eq!(confusion.len(), 4);
    let total: u64 = confusion
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|v| v.as_u64().unwrap()))
        .sum();
    assert!(total > 0);

    // exact mode gives the same posteriors within the lookup grid's bound (1e-3), the same
    // unclassified pixels, and the same labels wherever the exact top two are not within 2e-3
    let out_exact = r.join("out_exact");
    ok(classify_args(&f, &model, &r.join("multi"), &out_exact).arg("--exact"));
    let npy =
        npyz::NpyFile::new(std::fs::File::open(out_exact.join("posterior.npy")).unwrap()).unwrap();
    let exact: Vec<f32> = npy.into_vec().unwrap();
    assert_eq!(exact.len(), data.len());
    let lab_exact = image::open(out_exact.join("labels.png"))
        .unwrap()
        .to_luma8();
    let mut compared = 0;
    for (i, (e, g)) in exact.chunks(4).zip(data.chunks(4)).enumerate() {
        assert_eq!(e[0].is_nan(), g[0].is_nan(), "pixel {i}");
        if e[0].is_nan() {
            continue;
        }
        for k in 0..4 {
            assert!(
                (e[k] - g[k]).abs() <= 1e-3,
                "pixel {i} class {k}: {} vs {}",
                e[k],
                g[k]
            );
        }
        let mut sorted = e.to_vec();
        sorted.sort_by(|a, b| b.total_cmp(a));
        if sorted[0] - sorted[1] > 2e-3 {
            assert_eq!(lab_exact.as_raw()[i], lab.as_raw()[i], "pixel {i}");
            compared += 1;
        }
    }
    assert!(compared > 1000, "only {compared} pixels compared");

    // LIBSVM export → import gives the same model numbers
    let exported = r.join("kd.model");
    let model2 = r.join("kd_export.json");
    let mut c = train_args(&f, "kd", &model2);
    c.arg("--export-libsvm").arg(&exported);
    ok(&mut c);
    let imported = r.join("imported.json");
    ok(bin()
        .args([
            "train",
            "--features",
            "kd",
            "--classes",
            CLASSES,
            "--libsvm-model",
        ])
        .arg(&exported)
        .arg("--out")
        .arg(&imported));
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model2).unwrap()).unwrap();
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&imported).unwrap()).unwrap();
    assert_eq!(a["libsvm_model"], b["libsvm_model"]);

    // --- bad input ---
    let classify = |model: &Path, frame: &Path, out: &Path| classify_args(&f, model, frame, out);
    // a model for another feature kind
    let rgb_model = r.join("rgb.json");
    ok(&mut train_args(&f, "rgb", &rgb_model));
    let bad_out = r.join("bad_out");
    let mut c = classify(&rgb_model, &r.join("multi"), &bad_out);
    c.args(["--features", "kd"]);
    fails(&mut c, &["rgb.json", "feature 'rgb'", "--features kd"]);
    assert!(!bad_out.exists(), "no output on error");
    // a frame of another size than the K_d model was trained on
    simulate(
        &r.join("big"),
        Some("painted"),
        "plane.json",
        (200, 150),
        &[],
    );
    fails(
        &mut classify(&model, &r.join("big"), &bad_out),
        &["160x120", "200x150"],
    );
    assert!(!bad_out.exists());
    // kd model without the light
    fails(
        bin()
            .args(["classify", "--model"])
            .arg(&model)
            .arg("--frame")
            .arg(r.join("multi"))
            .arg("--out")
            .arg(&bad_out),
        &["light"],
    );
    // corrupt, truncated and wrong-version model files
    let text = std::fs::read_to_string(&model).unwrap();
    let truncated = r.join("truncated.json");
    std::fs::write(&truncated, &text[..text.len() / 2]).unwrap();
    fails(
        &mut classify(&truncated, &r.join("multi"), &bad_out),
        &["truncated.json", "truncated"],
    );
    let wrong = r.join("v99.json");
    std::fs::write(
        &wrong,
        text.replace("\"version\": 1", "\"version\": 99")
            .replace("\"version\":1", "\"version\":99"),
    )
    .unwrap();
    fails(
        &mut classify(&wrong, &r.join("multi"), &bad_out),
        &["v99.json", "version 99"],
    );
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["libsvm_model"] =
        serde_json::Value::String("svm_type c_svc\nkernel_type rbf\nnr_class 4\n".into());
    let corrupt = r.join("corrupt.json");
    std::fs::write(&corrupt, v.to_string()).unwrap();
    fails(
        &mut classify(&corrupt, &r.join("multi"), &bad_out),
        &["corrupt.json", "LIBSVM"],
    );
    assert!(!bad_out.exists());
    // a class name in DIR:CLASS that is not in --classes
    let bad_model = r.join("never.json");
    fails(
        &mut train_rgb_from(format!("{}:moss", r.join("painted").display()), &bad_model),
        &["moss", "--classes"],
    );
    // no training pixels: a frame without depth
    let empty = r.join("empty");
    simulate(&empty, Some("painted"), "plane.json", (160, 120), &[]);
    let zero = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(160, 120);
    zero.save(empty.join("depth.png")).unwrap();
    fails(
        &mut train_rgb_from(format!("{}:painted", empty.display()), &bad_model),
        &["no training pixels"],
    );
    // a class without training pixels
    fails(
        &mut train_rgb_from(
            format!("{}:painted", r.join("painted").display()),
            &bad_model,
        ),
        &["class 'timber' has no training pixels"],
    );
    assert!(!bad_model.exists(), "no model written on error");
}
