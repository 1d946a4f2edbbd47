//! `surfmap simulate sweep` end to end: the log it writes reads back frame for frame as the
//! frames the simulator rendered (re-rendering each view from the logged joint positions gives
//! the logged colour bit for bit and the logged depth to the millimetre), joint states come at a
//! higher rate than images, the truth sidecar agrees with the log, and `log info` finds no
//! dropped frames.

mod common;

use std::path::Path;
use std::process::Command;

use common::{succeeds, succeeds_json, surfmap, SMALL_CAMERA};

use surfmap::log::{read_frames, SyncOptions, Topics};
use surfmap::robot::RobotModel;
use surfmap::sim::render::{render, RenderOptions};
use surfmap::sim::scene::Scene;
use surfmap::sim::sweep::SweepTruth;
use surfmap::LightSource;

/// `surfmap simulate sweep` of the UR5e with its camera over `structure`, the log written to
/// `out`; the caller adds the layout and image options.
fn sweep(structure: &Path, out: &Path) -> Command {
    let mut c = surfmap();
    c.args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
        .arg("--structure")
        .arg(structure)
        .arg("--out")
        .arg(out);
    c
}

#[test]
fn sweep_log_reads_back_as_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.mcap");
    succeeds(
        sweep(Path::new("maps/bridge_channel.json"), &out)
            .args(["--columns", "3", "--rows", "1"])
            .args(SMALL_CAMERA)
            .args(["--seed", "7", "--base-pose", "0.05,0,0,0,0,0.1"]),
    );
    let truth: SweepTruth =
        surfmap::atomic::read_json(&dir.path().join("sweep.truth.json")).unwrap();
    assert_eq!(truth.frames.len() + truth.skipped.len(), 3);
    assert!(!truth.frames.is_empty());
    assert!(
        truth.joint_states > 20 * truth.frames.len(),
        "joint states at a higher rate"
    );

    let robot = RobotModel::from_file(Path::new("robots/ur5e_camera.urdf")).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let options = SyncOptions {
        joints: Some(chain.variable_names().to_vec()),
        base_frame: Some(robot.root.clone()),
        ..SyncOptions::default()
    };
    let (frames, plan) = read_frames(&out, &Topics::default(), &options).unwrap();
    assert!(plan.dropped.is_empty(), "{:?}", plan.dropped);
    assert_eq!(frames.len(), truth.frames.len());
    let scene = Scene::load(Path::new("maps/bridge_channel.json")).unwrap();
    let light = LightSource {
        position_m: nalgebra::Vector3::from(truth.light_position_m),
    };
    assert!((light.position_m - nalgebra::Vector3::new(0.06, -0.04, 0.0)).norm() < 1e-12);
    for (f, t) in frames.iter().zip(&truth.frames) {
        assert_eq!(f.stamp_ns, t.stamp_ns);
        for (name, v) in t.joints.iter() {
            assert!((f.joints.get(name).unwrap() - v).abs() < 1e-12, "{name}");
        }
        let base = f.base_to_world.expect("base pose on /tf_static");
        let camera_to_world = base * chain.forward(&f.joints).unwrap();
        let want = t.camera_to_world.to_isometry();
        assert!((camera_to_world.translation.vector - want.translation.vector).norm() < 1e-9);
        // Faces the structure at the planned standoff (0.5–1.0 m).
        assert!((0.5..=1.0).contains(&t.distance_m));
        let target = nalgebra::Point3::from(t.target_m);
        let d = (target - nalgebra::Point3::from(camera_to_world.translation.vector)).norm();
        assert!((d - t.distance_m).abs() < 1e-6, "{d} vs {}", t.distance_m);
        let r = render(
            &scene,
            &f.frame.camera,
            &camera_to_world,
            &light,
            &RenderOptions::default().with_seed(t.seed),
        );
        assert_eq!(f.frame.rgb, r.frame.rgb, "colour of frame {}", t.index);
        assert_eq!(
            f.frame.depth.to_millimetres(),
            r.frame.depth.to_millimetres()
        );
        assert_eq!(f.frame.labels, r.frame.labels);
    }
    let v = succeeds_json(
        Command::new(env!("CARGO_BIN_EXE_surfmap"))
            .args([
                "log",
                "info",
                "--json",
                "--robot",
                "robots/ur5e_camera.urdf",
            ])
            .arg(&out),
    );
    assert_eq!(v["synchronised_frames"], truth.frames.len());
    assert_eq!(v["dropped_frames"], 0);
}

#[test]
fn unreachable_structure_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("far.mcap");
    let o = sweep(Path::new("maps/bridge_channel.json"), &out)
        .args([
            "--columns",
            "2",
            "--rows",
            "1",
            "--width",
            "32",
            "--height",
            "24",
            "--base-pose",
            "-5,0,0,0,0,0",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no view of 'bridge_channel' is reachable"),
        "{err}"
    );
    assert!(!out.exists(), "no half-written log");
}

/// A 0.6 m × 0.3 m plate 0.8 m in front of the arm, written into `dir`.
fn plate(dir: &Path) -> std::path::PathBuf {
    let structure = dir.join("plate.json");
    std::fs::write(
        &structure,
        r#"{"name":"plate","classes":["painted","timber","rusted","blasted"],
            "view":{"point":[0.8,0,0.35],"normal":[-1,0,0]},
            "surfaces":[{"type":"quad","name":"plate","origin":[0.8,-0.3,0.2],
              "u":[0,0,0.3],"v":[0,0.6,0],"class":"painted",
              "patches":[{"class":"rusted","rect":[0.0,0.0,0.15,0.2]}]}]}"#,
    )
    .unwrap();
    structure
}

/// The coverage layout keeps the arm's links clear of the structure; a link whose collision
/// mesh is not on this machine is named on stderr (as `plan` names it), and the sweep is
/// still written.
#[test]
fn coverage_layout_names_a_link_whose_collision_mesh_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let structure = plate(dir.path());
    let urdf = std::fs::read_to_string("robots/ur5e_camera.urdf").unwrap();
    let cylinder = r#"<geometry><cylinder radius="0.040" length="0.395"/></geometry>"#;
    assert!(urdf.contains(cylinder));
    let robot = dir.path().join("arm.urdf");
    std::fs::write(
        &robot,
        urdf.replace(
            cylinder,
            r#"<geometry><mesh filename="package://not_here/forearm.stl"/></geometry>"#,
        ),
    )
    .unwrap();
    let out = dir.path().join("sweep.mcap");
    let done = succeeds(
        surfmap()
            .args(["simulate", "sweep", "--robot"])
            .arg(&robot)
            .arg("--structure")
            .arg(&structure)
            .arg("--out")
            .arg(&out)
            .args(["--layout", "coverage", "--coverage-layers", "1"])
            .args(["--width", "64", "--height", "48", "--focal-px", "52.5"])
            .args(["--base-pose", "0.05,0,0,0,0,0.1"]),
    );
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(
        err.contains("link 'forearm_link' is not checked for collisions")
            && err.contains("not_here/forearm.stl"),
        "{err}"
    );
    assert!(out.exists());
}

/// `--layout coverage` flies the planner's coverage sweep of the whole structure (here a
/// 0.6 m × 0.3 m plate in front of an arm whose base is moved and turned): every surfel of the
/// plate is in the working range of some logged view, and with two layers of at least two.
#[test]
fn coverage_layout_sees_the_whole_structure_twice() {
    use surfmap::plan::model::WorkingRange;
    use surfmap::plan::prior::prior_from_scene;
    use surfmap::plan::view::{surfel_in_view, Sensor};

    let dir = tempfile::tempdir().unwrap();
    let structure = plate(dir.path());
    let out = dir.path().join("sweep.mcap");
    succeeds(
        sweep(&structure, &out)
            .args(["--layout", "coverage", "--coverage-layers", "2"])
            .args(["--width", "64", "--height", "48", "--focal-px", "52.5"])
            .args(["--base-pose", "0.05,0,0,0,0,0.1"]),
    );
    let truth: SweepTruth =
        surfmap::atomic::read_json(&dir.path().join("sweep.truth.json")).unwrap();
    assert!(truth.frames.len() >= 2, "{} frames", truth.frames.len());
    assert!(truth.skipped.is_empty());
    let scene = Scene::load(&structure).unwrap();
    let prior = prior_from_scene(&scene, 0.02).unwrap();
    let sensor = Sensor {
        camera: truth.camera,
        light: LightSource {
            position_m: truth.light_position_m.into(),
        },
        border_px: 4.0,
    };
    let range = WorkingRange::default();
    let poses: Vec<_> = truth
        .frames
        .iter()
        .map(|f| f.camera_to_world.to_isometry())
        .collect();
    let counts: Vec<usize> = prior
        .surfels
        .surfels
        .iter()
        .enumerate()
        .map(|(i, s)| {
            poses
                .iter()
                .filter(|p| surfel_in_view(p, &sensor, &range, i, s).is_some())
                .count()
        })
        .collect();
    let once = counts.iter().filter(|&&c| c >= 1).count();
    let twice = counts.iter().filter(|&&c| c >= 2).count();
    eprintln!(
        "{} frames; {} surfels, {once} seen, {twice} seen twice",
        truth.frames.len(),
        counts.len()
    );
    assert_eq!(once, counts.len());
    assert_eq!(twice, counts.len());
}
