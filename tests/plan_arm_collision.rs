//! `surfmap plan` keeps the arm's links, not only the camera, clear of the structure. The
//! structure (tests/fixtures/arm_collision/wall_under_beam.json) is a wall 1 m in front of the
//! UR5e and a beam over the arm's shoulder: the camera sees the wall from below the beam, but an
//! arm reaching forward raises its elbow into the beam. The links' clearance is measured here
//! independently of the planner: each collision cylinder of the URDF placed by FK of the view's
//! joints (one chain per link), sampled along its axis every h ≤ 5 mm, and the distance d of each
//! sample from the structure's own surfaces (`Scene::distance_to_surface`). That bounds the
//! cylinder's true clearance c (radius r) from both sides: every point of the cylinder lies
//! within √(r² + (h/2)²) of a sample, so c ≥ min d − √(r² + (h/2)²); a sample at least r from
//! both ends has its ball of radius r inside the cylinder, so c ≤ d − r there, and c ≤ d at any
//! sample.

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use surfmap::plan::output::read_views;
use surfmap::robot::{CollisionGeometry, JointPositions, RobotModel};
use surfmap::sim::Scene;

const SCENE: &str = "tests/fixtures/arm_collision/wall_under_beam.json";
const START: &str = "shoulder_pan_joint=0,shoulder_lift_joint=-1.57,elbow_joint=1.57,\
                     wrist_1_joint=-1.57,wrist_2_joint=-1.57,wrist_3_joint=0";
const STEP_M: f64 = 0.005;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn plan(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["--views", "8", "--candidates", "300"];
    args.extend_from_slice(extra);
    common::plan_on_empty_map(dir, Path::new("robots/ur5e_camera.urdf"), SCENE, &args)
}

/// Lower and upper bounds of the least clearance of the URDF's collision cylinders at `q`.
fn link_clearance(robot: &RobotModel, scene: &Scene, q: &JointPositions) -> (f64, f64) {
    let (mut lower, mut upper) = (f64::INFINITY, f64::INFINITY);
    let mut cylinders = 0;
    for c in robot.collisions() {
        let CollisionGeometry::Cylinder { radius, length } = c.geometry else {
            // the camera's box lies inside the camera body the planner checks apart
            assert_eq!(c.link, "camera_link", "{c:?}");
            continue;
        };
        cylinders += 1;
        let chain = robot.chain(&c.link).unwrap();
        let pose = chain.forward(q).unwrap() * c.origin;
        let n = (length / STEP_M).ceil() as usize;
        let h = length / n as f64;
        for i in 0..=n {
            let z = -0.5 * length + i as f64 * h;
            let d = scene.distance_to_surface(&(pose * Point3::from(Vector3::new(0.0, 0.0, z))));
            lower = lower.min(d - (radius * radius + 0.25 * h * h).sqrt());
            let ball_inside = z.abs() <= 0.5 * length - radius;
            upper = upper.min(if ball_inside { d - radius } else { d });
        }
    }
    assert_eq!(cylinders, 19, "the bundled URDF's arm cylinders");
    (lower, upper)
}

/// Per view of `dir/views.json`: the bounds measured here, and the clearance `plan` printed
/// ("view  k: ..., arm links D m clear").
fn view_clearances(dir: &Path, stdout: &str) -> Vec<(f64, f64, f64)> {
    let robot = RobotModel::from_file(&root().join("robots/ur5e_camera.urdf")).unwrap();
    let scene = Scene::load(&root().join(SCENE)).unwrap();
    let printed: Vec<f64> = stdout
        .lines()
        .filter(|l| l.starts_with("view "))
        .map(|l| {
            let (_, rest) = l.split_once("arm links ").expect(l);
            rest.split_whitespace().next().unwrap().parse().unwrap()
        })
        .collect();
    let views = read_views(&dir.join("views.json")).unwrap();
    assert_eq!(printed.len(), views.len(), "{stdout}");
    views
        .iter()
        .zip(printed)
        .map(|(v, p)| {
            let q = JointPositions::from_pairs(v.joint_positions.clone());
            let (lo, hi) = link_clearance(&robot, &scene, &q);
            (lo, hi, p)
        })
        .collect()
}

#[test]
fn views_and_moves_keep_the_arms_links_clear_of_a_beam_the_camera_never_meets() {
    // without the links' clearance enforced, the planner puts links into or against the beam
    let free = tempfile::tempdir().unwrap();
    let out = plan(free.path(), &["--arm-clearance", "0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let unchecked = view_clearances(free.path(), &String::from_utf8_lossy(&out.stdout));
    assert_eq!(unchecked.len(), 8);
    let too_close = unchecked.iter().filter(|c| c.1 < 0.02).count();
    assert!(
        too_close >= 1,
        "the fixture must make the unchecked planner's links come within 2 cm: {unchecked:?}"
    );

    // enforced (the default 2 cm), every view keeps them 2 cm away, and plan says how far
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("views.mcap");
    let out = plan(
        dir.path(),
        &["--mcap", mcap.to_str().unwrap(), "--start-joints", START],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let checked = view_clearances(dir.path(), &stdout);
    assert_eq!(checked.len(), 8);
    for (i, &(lo, hi, reported)) in checked.iter().enumerate() {
        assert!(
            reported >= 0.02 && hi >= 0.02,
            "view {}: links {reported} m ({lo}..{hi} m) from the structure",
            i + 1
        );
        // parry3d's distance (f32, printed to 0.1 mm) within the independent bounds
        assert!(
            reported >= lo - 1e-4 && reported <= hi + 1e-4,
            "view {}: reported {reported}, measured {lo}..{hi}",
            i + 1
        );
    }

    // the trajectory's moves: every joint-space line from the start through the waypoints
    let robot = RobotModel::from_file(&root().join("robots/ur5e_camera.urdf")).unwrap();
    let scene = Scene::load(&root().join(SCENE)).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let names = chain.variable_names().to_vec();
    let bytes = std::fs::read(&mcap).unwrap();
    let mut points = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/surfmap/planned_trajectory" {
            let t: surfmap::log::joint_trajectory::JointTrajectoryMsg =
                surfmap::log::cdr::decode(&m.data).unwrap();
            points = t.points.into_iter().map(|p| p.positions).collect();
        }
    }
    assert!(points.len() >= 16, "{} waypoints", points.len());
    let mut from = chain
        .variable_vector(&JointPositions::parse(START).unwrap())
        .unwrap();
    let mut least = f64::INFINITY;
    for p in &points {
        for i in 0..=100 {
            let s = i as f64 / 100.0;
            let q: Vec<f64> = from.iter().zip(p).map(|(a, b)| a + s * (b - a)).collect();
            let q = JointPositions::from_pairs(names.iter().cloned().zip(q));
            least = least.min(link_clearance(&robot, &scene, &q).1);
        }
        from = p.clone();
    }
    // the planner samples every 0.01 rad and 100 samples of a move are coarser or finer: allow
    // the links to come 5 mm nearer between samples than the 2 cm asked
    assert!(
        least >= 0.015,
        "the links pass {least} m from the structure"
    );
}

#[test]
fn a_start_in_the_beam_fails_with_one_line_and_writes_nothing() {
    // the arm straight up: its forearm goes through the beam
    let start = "shoulder_pan_joint=0,shoulder_lift_joint=-1.57,elbow_joint=0,\
                 wrist_1_joint=-1.57,wrist_2_joint=-1.57,wrist_3_joint=0";
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("views.mcap");
    let out = plan(
        dir.path(),
        &["--mcap", mcap.to_str().unwrap(), "--start-joints", start],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let last = err.trim().lines().last().unwrap_or("");
    assert!(
        last.contains("--start-joints") && last.contains("arm's links 0.000 m"),
        "{err}"
    );
    assert!(!mcap.exists() && !dir.path().join("views.json").exists());
}

#[test]
fn a_bad_arm_clearance_or_a_broken_collision_mesh_fails_with_one_line() {
    for bad in ["-0.01", "nan"] {
        let dir = tempfile::tempdir().unwrap();
        let out = plan(dir.path(), &[&format!("--arm-clearance={bad}")]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.trim()
                .lines()
                .last()
                .unwrap()
                .contains("--arm-clearance"),
            "{err}"
        );
        assert!(!dir.path().join("views.json").exists());
    }
    // the bundled URDF with the forearm's collision given as a mesh that is not STL inside
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::fs::read_to_string(root().join("robots/ur5e_camera.urdf")).unwrap();
    let mesh = dir.path().join("forearm.stl");
    std::fs::write(&mesh, "solid forearm\n  vertex 0 0\nendsolid\n").unwrap();
    let cylinder = r#"<geometry><cylinder radius="0.040" length="0.395"/></geometry>"#;
    assert!(urdf.contains(cylinder));
    let broken = urdf.replace(
        cylinder,
        r#"<geometry><mesh filename="forearm.stl"/></geometry>"#,
    );
    let robot = dir.path().join("arm.urdf");
    std::fs::write(&robot, broken).unwrap();
    let out = common::plan_on_empty_map(dir.path(), &robot, SCENE, &["--views", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let last = err.trim().lines().last().unwrap();
    assert!(
        last.contains("forearm.stl") && last.contains("vertex"),
        "{err}"
    );
    assert!(!dir.path().join("views.json").exists());
}
