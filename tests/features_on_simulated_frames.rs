//! `surfmap features` end to end on the real simulator (`surfmap simulate frame`):
//! - PCA normals of a noisy plane at 0.5–1.0 m have a median angular error ≤ 2°;
//! - K_d of one uniform surface (noise-free, matte render) from 500 to 1000 mm and 0 to 45° is
//!   constant within 2 % (per-view medians), with the light found by `surfmap calibrate` on a
//!   noisy glossy frame, while the RGB of the same pixels varies several-fold;
//! - the .npy outputs are H×W×C float32 with NaN exactly where a feature is undefined.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::Vector3;
use surfmap::sim::truth::FrameTruth;

/// The binary under test; `SURFMAP_BIN` overrides it (parallel worktrees sharing one target
/// directory overwrite each other's `target/debug/surfmap`).
fn bin() -> Command {
    Command::new(std::env::var_os("SURFMAP_BIN").unwrap_or(env!("CARGO_BIN_EXE_surfmap").into()))
}

fn maps(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(name)
}

fn run(cmd: &mut Command) {
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn simulate(scene: &str, out: &Path, distance_mm: f64, tilt_deg: f64, extra: &[&str]) {
    run(bin()
        .args(["simulate", "frame", "--scene"])
        .arg(maps(scene))
        .arg("--out")
        .arg(out)
        .args(["--distance-mm", &distance_mm.to_string()])
        .args(["--tilt-deg", &tilt_deg.to_string()])
        .args(["--light-mm=70,-30,0", "--seed", "4"])
        .args(extra));
}

fn features(frame: &Path, kind: &str, light: Option<&Path>, out: &Path) -> surfmap::npy::NpyArray {
    let mut c = bin();
    c.args(["features", "--frame"])
        .arg(frame)
        .args(["--kind", kind]);
    if let Some(l) = light {
        // eq. 10's invariance is tested on every lit pixel: the dark-pixel trust limit (which
        // leaves pixels below SNR 10 unclassified) is switched off here
        c.arg("--light").arg(l).args(["--min-snr", "0"]);
    }
    run(c.arg("--out").arg(out));
    surfmap::npy::read(out).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// The plane's unit normal (world −y, towards the camera) in the camera optical frame.
fn plane_normal_in_camera(frame: &Path) -> Vector3<f64> {
    let t = FrameTruth::read(&frame.join("truth.json")).unwrap();
    let camera_to_world = t.camera_to_world.to_isometry();
    camera_to_world.rotation.inverse() * Vector3::new(0.0, -1.0, 0.0)
}

#[test]
fn normals_of_a_noisy_plane_have_median_error_under_2_degrees() {
    let dir = tempfile::tempdir().unwrap();
    for (z, tilt) in [(500.0, 0.0), (750.0, 30.0), (1000.0, 0.0), (1000.0, 45.0)] {
        let f = dir.path().join(format!("n{z}_{tilt}"));
        simulate("plane.json", &f, z, tilt, &[]);
        let n = features(&f, "normal", None, &dir.path().join("n.npy"));
        assert_eq!(n.shape, vec![480, 640, 3]);
        let truth = plane_normal_in_camera(&f);
        let errs: Vec<f64> = n
            .data
            .chunks(3)
            .filter(|c| c[0].is_finite())
            .map(|c| {
                let m = Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64);
                m.dot(&truth).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .collect();
        assert!(errs.len() > 250_000, "only {} normals", errs.len());
        let med = median(errs);
        eprintln!("simulated noisy plane at {z} mm, tilt {tilt}°: median normal error {med:.3}°");
        assert!(med <= 2.0, "median {med:.3}° at {z} mm, {tilt}°");
    }
}

#[test]
fn kd_is_constant_from_500_to_1000_mm_and_0_to_45_degrees_while_rgb_is_not() {
    let dir = tempfile::tempdir().unwrap();
    // calibrate on the glossy plane (with sensor noise), as a user would
    let cal = dir.path().join("cal");
    simulate("calibration_plane.json", &cal, 500.0, 0.0, &[]);
    let light = dir.path().join("light.json");
    run(bin()
        .args(["calibrate", "--frame"])
        .arg(&cal)
        .arg("--out")
        .arg(&light));
    let mut kd_medians: Vec<[f64; 3]> = Vec::new();
    let mut red_medians = Vec::new();
    for z in [500.0, 750.0, 1000.0] {
        for tilt in [0.0, 20.0, 45.0] {
            let f = dir.path().join(format!("k{z}_{tilt}"));
            simulate(
                "calibration_plane.json",
                &f,
                z,
                tilt,
                &["--no-noise", "--matte"],
            );
            let kd = features(&f, "kd", Some(&light), &dir.path().join("kd.npy"));
            let rgb = features(&f, "rgb", None, &dir.path().join("rgb.npy"));
            assert_eq!(kd.shape, vec![480, 640, 3]);
            assert_eq!(rgb.shape, vec![480, 640, 3]);
            let defined: Vec<usize> = (0..480 * 640)
                .filter(|&i| kd.data[3 * i].is_finite())
                .collect();
            assert!(defined.len() > 200_000, "{} K_d pixels", defined.len());
            let m = [0, 1, 2]
                .map(|c| median(defined.iter().map(|&i| kd.data[3 * i + c] as f64).collect()));
            let red = median(defined.iter().map(|&i| rgb.data[3 * i] as f64).collect());
            eprintln!("{z} mm, {tilt}°: median K_d {m:.5?}, median red {red:.4}");
            kd_medians.push(m);
            red_medians.push(red);
        }
    }
    for c in 0..3 {
        let v: Vec<f64> = kd_medians.iter().map(|m| m[c]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let worst = v.iter().map(|x| (x / mean - 1.0).abs()).fold(0.0, f64::max);
        eprintln!(
            "channel {c}: K_d medians within {:.3} % of their mean",
            worst * 100.0
        );
        assert!(worst <= 0.02, "channel {c}: {:.3} %", worst * 100.0);
    }
    let ratio = red_medians.iter().cloned().fold(0.0, f64::max)
        / red_medians.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!("red RGB medians vary {ratio:.2}-fold");
    assert!(ratio >= 3.0, "RGB varies only {ratio:.2}-fold");
}

#[test]
fn feature_files_have_their_shapes_and_nan_where_undefined() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("f");
    simulate("multi_planes.json", &f, 800.0, 10.0, &[]);
    let frame = surfmap::Frame::read(&f).unwrap();
    let no_depth: Vec<usize> = (0..frame.width() * frame.height())
        .filter(|&i| frame.depth.data[i] <= 0.0)
        .collect();
    let light = dir.path().join("light.json");
    surfmap::atomic::write_json(
        &light,
        &serde_json::json!({"position_m": [0.07, -0.03, 0.0]}),
    )
    .unwrap();
    for (kind, ch) in [("kd", 3), ("rgb", 3), ("ab", 2), ("normal", 3)] {
        let a = features(
            &f,
            kind,
            Some(&light),
            &dir.path().join(format!("{kind}.npy")),
        );
        assert_eq!(a.shape, vec![frame.height(), frame.width(), ch], "{kind}");
        let nan_at = |i: usize| a.data[ch * i..ch * (i + 1)].iter().any(|v| v.is_nan());
        match kind {
            "rgb" | "ab" => assert!((0..a.data.len() / ch).all(|i| !nan_at(i)), "{kind}"),
            _ => assert!(
                no_depth.iter().all(|&i| nan_at(i)),
                "{kind} defined without depth"
            ),
        }
    }
}
