//! `surfmap simulate frame` end to end: the real binary writes a frame folder that the frame
//! reader accepts, the same seed gives identical bytes, and bad scene files fail with one line
//! naming the file and exit status 2, writing nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use surfmap::sim::truth::FrameTruth;
use surfmap::Frame;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
}

fn maps(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(name)
}

fn simulate(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["simulate", "frame", "--scene"])
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--width", "160", "--height", "120", "--focal-px", "131.25"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn writes_a_readable_frame_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let o = simulate(
        &maps("multi_planes.json"),
        &out,
        &["--seed", "3", "--distance-mm", "700", "--tilt-deg", "15"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = Frame::read(&out).unwrap();
    assert_eq!((f.width(), f.height()), (160, 120));
    let labels = f.labels.as_ref().unwrap();
    let t = FrameTruth::read(&out.join("truth.json")).unwrap();
    assert_eq!(t.seed, 3);
    assert_eq!(t.classes, ["painted", "timber", "rusted", "blasted"]);
    // the truth's class counts are those of labels.png
    for (c, &n) in t.pixels_per_class.iter().enumerate() {
        assert_eq!(
            labels.data.iter().filter(|&&l| l as usize == c).count() as u64,
            n
        );
    }
    // several classes are in view and the camera is where we asked
    assert!(
        t.pixels_per_class.iter().filter(|&&n| n > 100).count() >= 3,
        "{:?}",
        t.pixels_per_class
    );
    let p = t.camera_to_world.position;
    let target = t.scene.view.point;
    let d = ((p[0] - target[0]).powi(2) + (p[1] - target[1]).powi(2) + (p[2] - target[2]).powi(2))
        .sqrt();
    assert!((d - 0.7).abs() < 1e-9, "{d}");
}

#[test]
fn same_seed_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    let scene = maps("bridge_channel.json");
    for (out, seed) in [(&a, "5"), (&b, "5"), (&c, "6")] {
        let o = simulate(&scene, out, &["--seed", seed, "--tilt-deg", "25"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in [
        "rgb.png",
        "depth.png",
        "labels.png",
        "camera.json",
        "truth.json",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_ne!(
        std::fs::read(a.join("rgb.png")).unwrap(),
        std::fs::read(c.join("rgb.png")).unwrap()
    );
    assert_ne!(
        std::fs::read(a.join("depth.png")).unwrap(),
        std::fs::read(c.join("depth.png")).unwrap()
    );
}

fn assert_bad_scene(text: Option<&str>, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bad_scene.json");
    if let Some(t) = text {
        std::fs::write(&scene, t).unwrap();
    }
    let out = dir.path().join("out");
    let o = simulate(&scene, &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(
        err.contains("bad_scene.json") && err.contains(expect),
        "{err}"
    );
    assert!(!out.exists(), "output written for a bad scene");
}

#[test]
fn bad_scene_files_fail_with_one_line_naming_the_file() {
    assert_bad_scene(None, "No such file");
    assert_bad_scene(Some("{ not json"), "invalid scene description");
    let good = std::fs::read_to_string(maps("multi_planes.json")).unwrap();
    assert_bad_scene(
        Some(&good.replacen("\"rusted\", \"rect\"", "\"rust\", \"rect\"", 1)),
        "unknown class \"rust\"",
    );
    assert_bad_scene(
        Some(&good.replacen("\"timber\", \"rusted\"", "\"rusted\", \"timber\"", 1)),
        "fixed class order",
    );
    assert_bad_scene(
        Some(&good.replacen("[0.76, 0.35, 1.00, 0.62]", "[1.0, 0.35, 0.76, 0.62]", 1)),
        "u0 < u1",
    );
    assert_bad_scene(
        Some(&good.replacen("\"u\": [2, 0, 0]", "\"u\": [2, 0, 1]", 1)),
        "perpendicular",
    );
}

#[test]
fn bad_arguments_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = simulate(&maps("plane.json"), &out, &["--material", "concrete"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("concrete"));
    let o = simulate(&maps("plane.json"), &out, &["--distance-mm", "-5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn material_matte_uniform_and_explicit_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rust");
    let o = simulate(&maps("plane.json"), &out, &["--material", "rusted"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = Frame::read(&out).unwrap();
    assert!(f.labels.unwrap().data.iter().all(|&l| l == 2));
    let t = FrameTruth::read(&out.join("truth.json")).unwrap();
    assert_eq!(t.pixels_per_class, [0, 0, 160 * 120, 0]);

    // glossy paint saturates at 0.5 m, the matte uniform paint does not and is smooth
    let glossy = dir.path().join("glossy");
    let matte = dir.path().join("matte");
    let o = simulate(&maps("plane.json"), &glossy, &["--no-noise"]);
    assert!(o.status.success());
    let o = simulate(
        &maps("plane.json"),
        &matte,
        &["--no-noise", "--matte", "--uniform"],
    );
    assert!(o.status.success());
    let g = Frame::read(&glossy).unwrap();
    let m = Frame::read(&matte).unwrap();
    assert!(g.rgb.data.contains(&255));
    assert!(!m.rgb.data.contains(&255));
    // neighbouring pixels of a uniform matte plane differ by at most 1 DN (rounding)
    for v in 0..120 {
        for u in 1..160 {
            let (a, b) = (m.rgb.get(u - 1, v), m.rgb.get(u, v));
            for c in 0..3 {
                assert!((a[c] as i32 - b[c] as i32).abs() <= 1, "({u},{v})");
            }
        }
    }
    let t = FrameTruth::read(&matte.join("truth.json")).unwrap();
    assert_eq!(t.scene.materials["painted"].specular, Some(0.0));
    assert!(!t.rgb_noise && !t.depth_noise);

    // explicit camera: 0.8 m in front of the plane, looking at a point on it
    let cam = dir.path().join("cam");
    let o = simulate(
        &maps("plane.json"),
        &cam,
        &[
            "--camera-position",
            "0.1,-0.8,0.2",
            "--look-at",
            "0.1,0,0.2",
            "--no-noise",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = Frame::read(&cam).unwrap();
    assert!(f.depth.data.iter().all(|&z| (z - 0.8).abs() < 1e-6));
    let t = FrameTruth::read(&cam.join("truth.json")).unwrap();
    assert_eq!(t.camera_to_world.position, [0.1, -0.8, 0.2]);
    // light 60 mm right, 40 mm up of the camera: world (0.16, -0.8, 0.24)
    let lw = t.light_position_world_m;
    assert!(
        (lw[0] - 0.16).abs() < 1e-12 && (lw[1] + 0.8).abs() < 1e-12 && (lw[2] - 0.24).abs() < 1e-12
    );
}

#[test]
fn absurd_image_size_is_refused() {
    // (the 8-Mpixel render cap is tested in the library: an unchecked binary would allocate GBs)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = bin()
        .args(["simulate", "frame", "--scene"])
        .arg(maps("plane.json"))
        .arg("--out")
        .arg(&out)
        .args(["--width", "20000", "--height", "2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--width") && err.contains("20000"), "{err}");
    assert!(!out.exists());
}
