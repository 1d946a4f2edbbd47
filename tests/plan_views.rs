//! `surfmap plan` end to end on the bundled structure: every returned view is reachable (the FK of
//! its joints, computed here independently, equals its camera pose within 1 mm and 0.1°, joints
//! within limits) and looks at the structure from inside the working range, also when candidates
//! come from the coverage passes and aimed proposals; bad input fails with one line and exit
//! status 2, writing nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use surfmap::map::{MapConfig, SurfelMap};
use surfmap::plan::model::WorkingRange;
use surfmap::plan::output::read_views;
use surfmap::plan::prior::prior_from_scene;
use surfmap::plan::view::{surfel_in_view, Sensor};
use surfmap::robot::{JointPositions, RobotModel};
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn empty_map(dir: &Path) -> PathBuf {
    let scene = Scene::load(&root().join("maps/bridge_channel.json")).unwrap();
    let map = SurfelMap::new(MapConfig::default(), scene.class_names().to_vec()).unwrap();
    let p = dir.join("empty.map");
    map.write(&p).unwrap();
    p
}

fn plan(dir: &Path, map: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .current_dir(root())
        .arg("plan")
        .arg("--map")
        .arg(map)
        .args(["--robot", "robots/ur5e_camera.urdf"])
        .args(["--camera-frame", "camera_color_optical_frame"])
        .args(["--views", "6"])
        .arg("--out")
        .arg(dir.join("views.json"))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn every_view_is_reachable_and_in_the_working_range() {
    let dir = tempfile::tempdir().unwrap();
    let map = empty_map(dir.path());
    let out = plan(
        dir.path(),
        &map,
        &[
            "--structure",
            "maps/bridge_channel.json",
            "--candidates",
            "200",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_views(&dir.path().join("views.json"));
}

/// Every view of views.json is reachable and looks at the structure from the working range
/// (see the module doc).
fn check_views(path: &Path) {
    let views = read_views(path).unwrap();
    assert_eq!(views.len(), 6);
    let robot = RobotModel::from_file(&root().join("robots/ur5e_camera.urdf")).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let scene = Scene::load(&root().join("maps/bridge_channel.json")).unwrap();
    let prior = prior_from_scene(&scene, 0.02).unwrap();
    let sensor = Sensor {
        camera: CameraIntrinsics::centred(640, 480, 525.0),
        light: LightSource::at(0.0, -0.07, 0.0),
        border_px: 4.0,
    };
    let range = WorkingRange::default();
    for (i, v) in views.iter().enumerate() {
        let q = JointPositions::from_pairs(v.joint_positions.iter().map(|(k, x)| (k.clone(), *x)));
        let fk = chain.forward(&q).unwrap();
        let pose = v.camera_pose.to_isometry().unwrap();
        let dp = (fk.translation.vector - pose.translation.vector).norm();
        let dr = fk.rotation.angle_to(&pose.rotation).to_degrees();
        assert!(
            dp <= 1e-3 && dr <= 0.1,
            "view {i}: FK differs by {dp} m, {dr}°"
        );
        let qv = chain.variable_vector(&q).unwrap();
        assert!(
            chain.within_limits(&qv, 1e-9),
            "view {i}: joints outside limits"
        );
        assert!(
            v.expected_gain > 0.0 && v.visible_surfels > 0,
            "view {i}: {v:?}"
        );
        // It sees structure surfels from inside the working range (0.5–1.0 m, ≤ 45°).
        let in_range = prior
            .surfels
            .surfels
            .iter()
            .enumerate()
            .filter(|(j, s)| surfel_in_view(&pose, &sensor, &range, *j, s).is_some())
            .count();
        assert!(
            in_range >= v.visible_surfels,
            "view {i}: {in_range} < {}",
            v.visible_surfels
        );
        // The optical axis meets the structure within the working range.
        let axis = pose.rotation * nalgebra::Vector3::z();
        let hit = scene
            .cast_ray(&nalgebra::Point3::from(pose.translation.vector), &axis)
            .expect("the view looks at the structure");
        assert!(
            hit.distance >= range.min_distance_m - 0.05
                && hit.distance <= range.max_distance_m + 0.05,
            "view {i}: axis meets the structure at {} m",
            hit.distance
        );
    }
}

#[test]
fn views_from_the_coverage_passes_and_aimed_proposals_are_reachable_too() {
    let dir = tempfile::tempdir().unwrap();
    let map = empty_map(dir.path());
    let out = plan(
        dir.path(),
        &map,
        &[
            "--structure",
            "maps/bridge_channel.json",
            "--candidates",
            "100",
            "--nbv-candidates",
            "sweep,aimed",
            "--sweep-standoffs",
            "0.75",
            "--sweep-tilts",
            "0,40",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // The coverage passes contributed ready feasible views.
    let line = err
        .lines()
        .find(|l| l.starts_with("candidates:"))
        .unwrap_or_else(|| panic!("{err}"));
    let from_passes: usize = line
        .split(", ")
        .last()
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(from_passes > 50, "{line}");
    check_views(&dir.path().join("views.json"));
}

#[test]
fn an_unknown_candidate_source_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let map = empty_map(dir.path());
    let out = plan(dir.path(), &map, &["--nbv-candidates", "sweep,psychic"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("psychic"), "{err}");
    assert!(!dir.path().join("views.json").exists());
}

#[test]
fn a_corrupt_map_is_a_one_line_error_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.map");
    std::fs::write(&bad, b"not a map at all").unwrap();
    let out = plan(
        dir.path(),
        &bad,
        &["--structure", "maps/bridge_channel.json"],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("bad.map"), "{err}");
    assert!(!dir.path().join("views.json").exists());
}

#[test]
fn an_unknown_camera_link_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let map = empty_map(dir.path());
    let out = Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .current_dir(root())
        .args(["plan", "--map"])
        .arg(&map)
        .args([
            "--robot",
            "robots/ur5e_camera.urdf",
            "--camera-frame",
            "no_such_link",
        ])
        .args(["--views", "2", "--out"])
        .arg(dir.path().join("views.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no_such_link"), "{err}");
    assert!(!dir.path().join("views.json").exists());
}
