//! A camera with lens distortion, end to end on the real binary: `surfmap simulate frame` and
//! `simulate sweep` render through a plumb_bob lens (`--distortion`) and record it (camera.json's
//! `distortion`, the log's CameraInfo D); `calibrate` and `fuse` undo it per pixel.
//! - The light is found through the lens within the 5 mm of the pinhole calibration test; the
//!   same frame read as a pinhole camera (its camera.json without `distortion`) misses by more,
//!   so the scene does exercise the lens.
//! - A sweep log of the bundled structure through the lens fuses into a map whose median
//!   geometric error stays at the pinhole figure (≤ 1 mm).
//! - A lens model that folds over the image, and one of an unsupported model, are one-line
//!   errors naming the file or argument, exit status 2, nothing written.

mod common;

use std::path::Path;

use common::{model_and_light, succeeds, succeeds_json, surfmap};
use surfmap::reflectance::LightCalibration;
use surfmap::sim::truth::FrameTruth;

/// A moderate barrel lens with a little decentring (about an 8 mm C-mount lens on a 1/2" sensor).
const LENS: &str = "--distortion=-0.1,0.02,0.0005,-0.0003,0";

/// `surfmap simulate frame` of the glossy calibration plane into `frame`, with `extra` options.
fn simulate_plane(frame: &Path, extra: &[&str]) {
    succeeds(
        surfmap()
            .args([
                "simulate",
                "frame",
                "--scene",
                "maps/calibration_plane.json",
                "--out",
            ])
            .arg(frame)
            .args(extra),
    );
}

fn light_error_mm(frame: &Path, light: &Path) -> f64 {
    let o = succeeds(
        surfmap()
            .args(["calibrate", "--frame"])
            .arg(frame)
            .arg("--out")
            .arg(light),
    );
    assert!(o.status.success());
    let cal: LightCalibration = surfmap::atomic::read_json(light).unwrap();
    let t = FrameTruth::read(&frame.join("truth.json"))
        .unwrap()
        .light_position_m;
    1e3 * (0..3)
        .map(|i| (cal.position_m[i] - t[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn the_light_is_calibrated_through_the_lens() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("f");
    simulate_plane(
        &frame,
        &[
            "--distance-mm",
            "500",
            "--tilt-deg",
            "10",
            "--light-mm=70,30,0",
            "--seed",
            "3",
            LENS,
        ],
    );
    let camera: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(frame.join("camera.json")).unwrap()).unwrap();
    assert_eq!(camera["distortion"]["model"], "plumb_bob");
    assert_eq!(camera["distortion"]["d"][0], -0.1);
    let with_lens = light_error_mm(&frame, &dir.path().join("light.json"));

    // the same frame read as a pinhole camera
    let pinhole = dir.path().join("g");
    std::fs::create_dir(&pinhole).unwrap();
    for f in ["rgb.png", "depth.png", "labels.png", "truth.json"] {
        std::fs::copy(frame.join(f), pinhole.join(f)).unwrap();
    }
    let mut cam = camera.clone();
    cam.as_object_mut().unwrap().remove("distortion");
    std::fs::write(pinhole.join("camera.json"), cam.to_string()).unwrap();
    let as_pinhole = light_error_mm(&pinhole, &dir.path().join("light_pinhole.json"));
    eprintln!("light error through the lens {with_lens:.2} mm, read as pinhole {as_pinhole:.2} mm");
    assert!(with_lens < 5.0, "{with_lens} mm");
    assert!(
        as_pinhole > 5.0,
        "{as_pinhole} mm: the lens does not matter in this scene"
    );
}

/// Median geometric error (mm) of the map fused from a 3-view, 320×240 sweep of the bundled
/// structure, rendered through `lens` (none: a pinhole camera).
fn fused_median_error_mm(dir: &Path, lens: Option<&str>) -> f64 {
    let name = if lens.is_some() { "lens" } else { "pinhole" };
    let log = dir.join(format!("{name}.mcap"));
    let mut sweep = surfmap();
    sweep
        .args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
        .args(["--structure", "maps/bridge_channel.json", "--out"])
        .arg(&log)
        .args([
            "--columns",
            "3",
            "--rows",
            "1",
            "--width",
            "320",
            "--height",
            "240",
        ])
        .args(["--focal-px", "262.5"])
        .args(lens);
    succeeds(&mut sweep);
    let info = succeeds_json(surfmap().args(["log", "info", "--json"]).arg(&log));
    assert_eq!(info["camera_info_distorted"], lens.is_some());
    let (model, light) = model_and_light(dir);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let map = dir.join(format!("{name}.surfmap"));
    let (log_s, model_s, light_s, map_s) = (s(&log), s(&model), s(&light), s(&map));
    succeeds(surfmap().args(common::fuse_args(&log_s, &model_s, &light_s, &map_s)));
    let eval_path = dir.join(format!("{name}.evaluation.json"));
    succeeds(
        surfmap()
            .args([
                "evaluate",
                "--map",
                &map_s,
                "--truth",
                "maps/bridge_channel.json",
            ])
            .arg("--json")
            .arg(&eval_path),
    );
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&eval_path).unwrap()).unwrap();
    eval["median_geometric_error_m"].as_f64().unwrap() * 1e3
}

#[test]
fn a_sweep_log_through_the_lens_fuses_to_the_true_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let pinhole = fused_median_error_mm(dir.path(), None);
    let lens = fused_median_error_mm(dir.path(), Some(LENS));
    eprintln!(
        "median geometric error: pinhole camera {pinhole:.3} mm, through the lens {lens:.3} mm"
    );
    assert!(lens <= 1.0 && pinhole <= 1.0, "{lens} / {pinhole} mm");
    assert!((lens - pinhole).abs() <= 0.1, "{lens} vs {pinhole} mm");
}

#[test]
fn a_lens_model_that_cannot_be_used_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // k1 = −0.5 at f = 320 px folds before the image corners (see frame::lens)
    let out = dir.path().join("fold");
    let (code, err) = common::run_surfmap(&[
        "simulate",
        "frame",
        "--scene",
        "maps/calibration_plane.json",
        "--out",
        out.to_str().unwrap(),
        "--focal-px",
        "320",
        "--distortion=-0.5,0,0,0,0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("--distortion") && err.contains("fold"),
        "{err}"
    );
    assert!(!out.exists());

    // a frame folder whose camera.json names a fisheye model
    let frame = dir.path().join("f");
    simulate_plane(
        &frame,
        &["--width", "64", "--height", "48", "--focal-px", "52"],
    );
    let camera = frame.join("camera.json");
    let mut cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&camera).unwrap()).unwrap();
    cam["distortion"] = serde_json::json!({"model": "equidistant", "d": [0.1, 0.0, 0.0, 0.0]});
    std::fs::write(&camera, cam.to_string()).unwrap();
    let light = dir.path().join("light.json");
    let (code, err) = common::run_surfmap(&[
        "calibrate",
        "--frame",
        frame.to_str().unwrap(),
        "--out",
        light.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("camera.json") && err.contains("equidistant") && err.contains("not supported"),
        "{err}"
    );
    assert!(!light.exists());
}
