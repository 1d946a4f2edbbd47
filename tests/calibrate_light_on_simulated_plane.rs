//! `surfmap calibrate` end to end on the real simulator: `surfmap simulate frame` renders the
//! glossy calibration plane (maps/calibration_plane.json) at 500 mm with sensor noise and a light
//! 5–10 cm off the optical axis; the calibrated position must be within 5 mm of the truth
//! (truth.json). A matte plane (no highlight) must fail with one line, exit status 2 and no
//! light.json.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use surfmap::reflectance::LightCalibration;
use surfmap::sim::truth::FrameTruth;

/// The binary under test; `SURFMAP_BIN` overrides it (parallel worktrees sharing one target
/// directory overwrite each other's `target/debug/surfmap`).
fn bin() -> Command {
    Command::new(std::env::var_os("SURFMAP_BIN").unwrap_or(env!("CARGO_BIN_EXE_surfmap").into()))
}

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/calibration_plane.json")
}

fn simulate(out: &Path, light_mm: &str, tilt_deg: f64, seed: u64, extra: &[&str]) {
    let o = bin()
        .args(["simulate", "frame", "--scene"])
        .arg(scene())
        .arg("--out")
        .arg(out)
        .args(["--distance-mm", "500", "--tilt-deg", &tilt_deg.to_string()])
        .arg(format!("--light-mm={light_mm}"))
        .args(["--seed", &seed.to_string()])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn calibrate(frame: &Path, out: &Path) -> Output {
    bin()
        .args(["calibrate", "--frame"])
        .arg(frame)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn light_5_to_10_cm_off_axis_is_found_within_5_mm_at_500_mm() {
    let dir = tempfile::tempdir().unwrap();
    // (light in the optical frame in mm, tilt of the plane in degrees)
    let cases = [
        ("50,0,0", 0.0),
        ("60,-40,0", 0.0),
        ("0,70,20", 0.0),
        ("-50,-60,10", 0.0),
        ("0,-100,0", 0.0),
        ("70,30,0", 10.0),
    ];
    for (k, (light_mm, tilt)) in cases.iter().enumerate() {
        let frame = dir.path().join(format!("f{k}"));
        simulate(&frame, light_mm, *tilt, 10 + k as u64, &[]);
        let out = dir.path().join(format!("light{k}.json"));
        let o = calibrate(&frame, &out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let cal: LightCalibration = surfmap::atomic::read_json(&out).unwrap();
        let truth = FrameTruth::read(&frame.join("truth.json")).unwrap();
        let t = truth.light_position_m;
        let off_axis = (t[0] * t[0] + t[1] * t[1]).sqrt();
        assert!((0.05..=0.1001).contains(&off_axis), "{off_axis}");
        let err = (0..3)
            .map(|i| (cal.position_m[i] - t[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        eprintln!(
            "light {light_mm} mm, tilt {tilt}°: estimate {:.4?} m, error {:.2} mm, residual {:.4}, \
             {} saturated px, {} diffuse px",
            cal.position_m,
            err * 1e3,
            cal.residual,
            cal.saturated_pixels,
            cal.diffuse_pixels
        );
        assert!(err <= 0.005, "light {light_mm}: error {:.2} mm", err * 1e3);
        assert!(cal.saturated_pixels > 0 && cal.diffuse_pixels > 100_000);
        // the light file reads back as the light the features command takes
        let l = surfmap::LightSource::read(&out).unwrap();
        assert_eq!(l.position_m.as_slice(), &cal.position_m);
    }
}

#[test]
fn matte_plane_has_no_highlight_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("matte");
    simulate(&frame, "60,-40,0", 0.0, 1, &["--matte"]);
    let out = dir.path().join("light.json");
    let o = calibrate(&frame, &out);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("no highlight") && err.contains("matte"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(!out.exists());
}
