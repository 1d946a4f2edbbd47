//! `surfmap simulate sweep` end to end: the log it writes reads back frame for frame as the
//! frames the simulator rendered (re-rendering each view from the logged joint positions gives
//! the logged colour bit for bit and the logged depth to the millimetre), joint states come at a
//! higher rate than images, the truth sidecar agrees with the log, and `log info` finds no
//! dropped frames.

use std::path::Path;

use surfmap::log::{read_frames, SyncOptions, Topics};
use surfmap::robot::RobotModel;
use surfmap::sim::render::{render, RenderOptions};
use surfmap::sim::scene::Scene;
use surfmap::sim::sweep::SweepTruth;
use surfmap::LightSource;

#[test]
fn sweep_log_reads_back_as_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.mcap");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args([
            "simulate",
            "sweep",
            "--robot",
            "robots/ur5e_camera.urdf",
            "--structure",
        ])
        .arg("maps/bridge_channel.json")
        .arg("--out")
        .arg(&out)
        .args([
            "--columns",
            "3",
            "--rows",
            "1",
            "--width",
            "64",
            "--height",
            "48",
            "--focal-px",
            "52",
        ])
        .args(["--seed", "7", "--base-pose", "0.05,0,0,0,0,0.1"])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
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
    let info = std::process::Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args([
            "log",
            "info",
            "--json",
            "--robot",
            "robots/ur5e_camera.urdf",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(v["synchronised_frames"], truth.frames.len());
    assert_eq!(v["dropped_frames"], 0);
}

#[test]
fn unreachable_structure_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("far.mcap");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args([
            "simulate",
            "sweep",
            "--robot",
            "robots/ur5e_camera.urdf",
            "--structure",
            "maps/bridge_channel.json",
        ])
        .arg("--out")
        .arg(&out)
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
