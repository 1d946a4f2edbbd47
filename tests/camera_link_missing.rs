//! A camera link that is not in the URDF, for `robot fk`, `robot ik` and `log info --robot`, and
//! a URDF that is not a URDF: one-line errors naming the link and file, exit status 2.

mod common;

use common::*;
use surfmap::log::{ChunkCompression, DepthEncoding};

const URDF: &str = "robots/ur5e_camera.urdf";

#[test]
fn fk_and_ik_name_the_missing_link() {
    let (code, err) = run_surfmap(&[
        "robot",
        "fk",
        "--robot",
        URDF,
        "--link",
        "camera_depth_optical_frame",
        "--joints",
        "",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("ur5e_camera.urdf")
            && err.contains("'camera_depth_optical_frame' is not in the URDF"),
        "{err}"
    );
    let (code, err) = run_surfmap(&[
        "robot",
        "ik",
        "--robot",
        URDF,
        "--link",
        "camera_depth_optical_frame",
        "--position",
        "0.4,0,0.4",
        "--quaternion-xyzw",
        "0,0,0,1",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("'camera_depth_optical_frame' is not in the URDF"),
        "{err}"
    );
}

#[test]
fn log_info_names_the_missing_link() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    write_log(
        &p,
        2,
        8,
        6,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let (code, err) = run_surfmap(&[
        "log",
        "info",
        p.to_str().unwrap(),
        "--robot",
        URDF,
        "--camera-link",
        "camera",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("'camera' is not in the URDF"), "{err}");
    assert_eq!(
        run_surfmap(&["log", "info", p.to_str().unwrap(), "--robot", URDF]).0,
        0
    );
}

#[test]
fn not_a_urdf() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("arm.urdf");
    std::fs::write(&p, "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint></robot>").unwrap();
    let (code, err) = run_surfmap(&["robot", "fk", "--robot", p.to_str().unwrap(), "--link", "a"]);
    assert_eq!(code, 2);
    assert!(err.contains("arm.urdf"), "{err}");
}
