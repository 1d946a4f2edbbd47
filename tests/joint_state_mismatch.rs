//! Joint states that do not fit the URDF: a joint the URDF lacks (in a log and on the command
//! line), and a log missing a joint the camera chain needs. One-line errors, exit status 2.

mod common;

use common::*;
use surfmap::log::{LogWriter, Topics};
use surfmap::robot::JointPositions;

const URDF: &str = "robots/ur5e_camera.urdf";

fn log_with_joints(path: &std::path::Path, q: &JointPositions) {
    let mut wr = LogWriter::create(path, &Topics::default()).unwrap();
    let cam = surfmap::frame::CameraIntrinsics::centred(8, 6, 6.0);
    wr.write_camera_info(T0, &cam, "c").unwrap();
    for s in 0..3 {
        wr.write_joint_state(T0 + s * 500_000_000, q).unwrap();
    }
    let (rgb, d, _) = images(0, 8, 6);
    wr.write_color(T0 + 500_000_000, &rgb, "c").unwrap();
    wr.write_depth(
        T0 + 500_000_000,
        &d,
        surfmap::log::DepthEncoding::Millimetres16,
        "c",
    )
    .unwrap();
    wr.finish().unwrap();
}

#[test]
fn joint_the_urdf_lacks() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("gripper.mcap");
    let mut q = joints_at(0.5);
    q.insert("gripper_finger_joint", 0.01);
    log_with_joints(&p, &q);
    // Without a robot the log is fine.
    assert_eq!(run_surfmap(&["log", "info", p.to_str().unwrap()]).0, 0);
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap(), "--robot", URDF]);
    assert_eq!(code, 2);
    assert!(
        err.contains("gripper.mcap")
            && err.contains("'gripper_finger_joint'")
            && err.contains("lacks"),
        "{err}"
    );
}

#[test]
fn joint_the_chain_needs_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("five.mcap");
    let q = JointPositions::from_pairs(
        joints_at(0.5)
            .iter()
            .filter(|(n, _)| *n != "wrist_3_joint")
            .map(|(n, v)| (n.to_string(), v)),
    );
    log_with_joints(&p, &q);
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap(), "--robot", URDF]);
    assert_eq!(code, 2);
    assert!(
        err.contains("five.mcap") && err.contains("never give joint 'wrist_3_joint'"),
        "{err}"
    );
}

#[test]
fn fk_with_unknown_or_missing_joint() {
    let (code, err) = run_surfmap(&[
        "robot", "fk", "--robot", URDF, "--link", "tool0", "--joints",
        "shoulder_pan_joint=0,shoulder_lift_joint=0,elbow_joint=0,wrist_1_joint=0,wrist_2_joint=0,wrist_3_joint=0,elbow=1",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("'elbow' is not a joint of the URDF"), "{err}");
    let (code, err) = run_surfmap(&[
        "robot",
        "fk",
        "--robot",
        URDF,
        "--link",
        "tool0",
        "--joints",
        "shoulder_pan_joint=0",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no position for joint 'shoulder_lift_joint'"),
        "{err}"
    );
    // A link before the arm's first joint needs no joint values.
    assert_eq!(
        run_surfmap(&["robot", "fk", "--robot", URDF, "--link", "base"]).0,
        0
    );
}
