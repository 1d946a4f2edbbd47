//! Bad frame folders given to `surfmap calibrate` and `surfmap features` (the real binary): a
//! missing folder or file, an 8-bit depth image, rgb/depth of different sizes, a corrupt PNG,
//! camera.json with fx ≤ 0 or a missing key, a bad light.json. Each must give one line on stderr
//! naming the file and what is wrong, exit status 2, no panic, and no output file.

use std::path::Path;
use std::process::Command;

use surfmap::frame::{CameraIntrinsics, DepthImage, LabelImage, RgbImage};
use surfmap::Frame;

/// The binary under test; `SURFMAP_BIN` overrides it (parallel worktrees sharing one target
/// directory overwrite each other's `target/debug/surfmap`).
fn bin() -> Command {
    Command::new(std::env::var_os("SURFMAP_BIN").unwrap_or(env!("CARGO_BIN_EXE_surfmap").into()))
}

/// A small valid frame folder.
fn good_frame(dir: &Path) {
    let camera = CameraIntrinsics::centred(16, 12, 15.0);
    let mut rgb = RgbImage::new(16, 12);
    rgb.data.iter_mut().for_each(|c| *c = 100);
    let mut depth = DepthImage::new(16, 12);
    depth.data.iter_mut().for_each(|z| *z = 0.5);
    Frame {
        camera,
        rgb,
        depth,
        labels: None,
    }
    .write(dir)
    .unwrap();
}

/// Run `args` (with `--out OUT` appended) and check the failure contract; returns stderr.
fn fails(args: &[&str], out: &Path, names: &str, says: &str) -> String {
    let o = bin().args(args).arg("--out").arg(out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(
        err.contains(names),
        "{args:?}: does not name {names}: {err}"
    );
    assert_eq!(
        err.matches(says).count(),
        1,
        "{args:?}: does not say {says} once: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
    err
}

/// Break a fresh frame with `spoil`, then check both commands reject it.
fn check(case: &str, spoil: impl Fn(&Path), names: &str, says: &str) {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame");
    good_frame(&frame);
    spoil(&frame);
    let f = frame.to_str().unwrap();
    let out = dir.path().join("out.npy");
    let e1 = fails(
        &["features", "--frame", f, "--kind", "rgb"],
        &out,
        names,
        says,
    );
    let e2 = fails(
        &["calibrate", "--frame", f],
        &dir.path().join("light.json"),
        names,
        says,
    );
    eprintln!("{case}:\n  {}  {}", e1.trim_end(), e2);
}

#[test]
fn missing_folder() {
    check(
        "missing folder",
        |f| std::fs::remove_dir_all(f).unwrap(),
        "frame",
        "no such directory",
    );
}

#[test]
fn missing_files() {
    for name in ["rgb.png", "depth.png", "camera.json"] {
        check(
            name,
            |f| std::fs::remove_file(f.join(name)).unwrap(),
            name,
            "No such file",
        );
    }
}

#[test]
fn eight_bit_depth() {
    check(
        "8-bit depth",
        |f| {
            LabelImage::new(16, 12)
                .write_png(&f.join("depth.png"))
                .unwrap()
        },
        "depth.png",
        "16-bit",
    );
}

#[test]
fn rgb_and_depth_sizes_differ() {
    check(
        "size mismatch",
        |f| {
            DepthImage::new(15, 12)
                .write_png(&f.join("depth.png"))
                .unwrap()
        },
        "depth.png",
        "registered",
    );
}

#[test]
fn corrupt_png() {
    check(
        "corrupt rgb.png",
        |f| {
            let p = f.join("rgb.png");
            let bytes = std::fs::read(&p).unwrap();
            std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        },
        "rgb.png",
        "PNG",
    );
}

#[test]
fn camera_with_non_positive_focal_length() {
    for fx in ["0", "-525"] {
        check(
            "fx <= 0",
            |f| {
                std::fs::write(
                    f.join("camera.json"),
                    format!(r#"{{"width":16,"height":12,"fx":{fx},"fy":15,"cx":7.5,"cy":5.5}}"#),
                )
                .unwrap()
            },
            "camera.json",
            "fx",
        );
    }
}

#[test]
fn camera_with_a_missing_key() {
    check(
        "missing fy",
        |f| {
            std::fs::write(
                f.join("camera.json"),
                r#"{"width":16,"height":12,"fx":15,"cx":7.5,"cy":5.5}"#,
            )
            .unwrap()
        },
        "camera.json",
        "fy",
    );
}

#[test]
fn kd_needs_a_good_light_file() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame");
    good_frame(&frame);
    let f = frame.to_str().unwrap();
    let out = dir.path().join("kd.npy");
    fails(
        &["features", "--frame", f, "--kind", "kd"],
        &out,
        "--light",
        "light.json",
    );
    let light = dir.path().join("light.json");
    let l = light.to_str().unwrap();
    let args = ["features", "--frame", f, "--kind", "kd", "--light", l];
    fails(&args, &out, "light.json", "No such file");
    std::fs::write(&light, r#"{"position_m":[0.1,0]}"#).unwrap();
    fails(&args, &out, "light.json", "three numbers");
    std::fs::write(&light, "not json").unwrap();
    fails(&args, &out, "light.json", "invalid JSON");
}

#[test]
fn unknown_feature_kind_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame");
    good_frame(&frame);
    let out = dir.path().join("x.npy");
    let o = bin()
        .args([
            "features",
            "--frame",
            frame.to_str().unwrap(),
            "--kind",
            "hsv",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown feature kind 'hsv'"));
    assert!(!out.exists());
}
