//! Forward kinematics of robots/ur5e_camera.urdf against the UR5e's published standard DH
//! parameters (Universal Robots, "DH parameters for calculations of kinematics and dynamics"):
//! T = Π_i Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i), written out here as plain 4×4 matrices, independent
//! of the URDF code. The URDF's `base` frame is the DH base and `tool0` the DH flange frame.

mod common;

use std::path::Path;

use common::{succeeds_json, surfmap, JOINTS as NAMES};
use nalgebra::Matrix4;
use surfmap::robot::{JointPositions, RobotModel};

const D: [f64; 6] = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996];
const A: [f64; 6] = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0];
const ALPHA: [f64; 6] = [
    std::f64::consts::FRAC_PI_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];

/// The standard DH link transform, element by element.
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        st,
        ct * ca,
        -ct * sa,
        a * st, //
        0.0,
        sa,
        ca,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

fn dh_flange(q: &[f64; 6]) -> Matrix4<f64> {
    (0..6).fold(Matrix4::identity(), |t, i| {
        t * dh(q[i], D[i], A[i], ALPHA[i])
    })
}

fn configs() -> Vec<[f64; 6]> {
    vec![
        [0.0; 6],
        [0.0, -1.5, 1.6, -1.55, -1.58, 0.0],
        [0.3, -0.9, 1.2, -2.0, 0.7, 1.1],
        [-2.5, -2.1, -1.4, 0.4, 2.9, -3.0],
        [1.0, 0.5, -2.8, 3.5, -4.0, 5.9],
        [-5.0, 1.7, 2.2, -0.1, 0.05, -6.0],
    ]
}

fn urdf() -> RobotModel {
    RobotModel::from_file(Path::new("robots/ur5e_camera.urdf")).unwrap()
}

#[test]
fn fk_matches_published_dh_parameters() {
    let robot = urdf();
    let to_tool0 = robot.chain("tool0").unwrap();
    let to_base = robot.chain("base").unwrap();
    for q in configs() {
        let joints = JointPositions::from_pairs(NAMES.iter().copied().zip(q));
        let tool0_in_base =
            to_base.forward(&joints).unwrap().inverse() * to_tool0.forward(&joints).unwrap();
        let got = tool0_in_base.to_homogeneous();
        let want = dh_flange(&q);
        let dp = (got.fixed_view::<3, 1>(0, 3) - want.fixed_view::<3, 1>(0, 3)).norm();
        let dr = (got.fixed_view::<3, 3>(0, 0) - want.fixed_view::<3, 3>(0, 0)).amax();
        assert!(dp < 1e-6, "q = {q:?}: position differs by {dp} m");
        assert!(dr < 1e-9, "q = {q:?}: rotation differs by {dr}");
    }
}

#[test]
fn cli_fk_prints_the_dh_pose_of_the_camera() {
    // Camera in the DH base: DH flange · (tool0 → camera_color_optical_frame), the mount being
    // 0.05 m along the flange z axis with the optical axis along it.
    let q = [0.3, -0.9, 1.2, -2.0, 0.7, 1.1];
    let joints: Vec<String> = NAMES
        .iter()
        .zip(q)
        .map(|(n, v)| format!("{n}={v}"))
        .collect();
    let v = succeeds_json(
        surfmap()
            .args([
                "robot",
                "fk",
                "--robot",
                "robots/ur5e_camera.urdf",
                "--link",
            ])
            .arg("camera_color_optical_frame")
            .args(["--joints", &joints.join(",")]),
    );
    let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
    let quat: Vec<f64> = serde_json::from_value(v["quaternion_xyzw"].clone()).unwrap();
    assert_eq!(quat.len(), 4);
    // base_link = DH base turned by π about z: (x, y, z) → (−x, −y, z).
    let f = dh_flange(&q);
    let cam_dh = f * nalgebra::Vector4::new(0.0, 0.0, 0.05, 1.0);
    let want = [-cam_dh.x, -cam_dh.y, cam_dh.z];
    for k in 0..3 {
        assert!((p[k] - want[k]).abs() < 1e-6, "{p:?} vs {want:?}");
    }
    // The optical z axis is the flange z axis (turned into base_link).
    let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        quat[3], quat[0], quat[1], quat[2],
    ));
    let z = rot * nalgebra::Vector3::z();
    let fz = [-f[(0, 2)], -f[(1, 2)], f[(2, 2)]];
    for k in 0..3 {
        assert!((z[k] - fz[k]).abs() < 1e-9);
    }
}
