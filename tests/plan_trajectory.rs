//! `surfmap plan --mcap`: the planned views as a ROS 2 joint trajectory, read back with the
//! `mcap` crate and the crate's CDR decoder, and checked independently of the planner: the
//! waypoints that dwell are the views of views.json in order (same joints), every move's
//! rest-to-rest cubic stays within `--speed-scale` × the URDF's velocity limits, the camera
//! (FK through the URDF, distance from the structure's own mesh) stays clear of the bridge along
//! every move's joint-space line, and the PoseArray holds the views' camera poses. Bad options
//! fail with one line and exit 2, writing nothing.

mod common;

use std::path::{Path, PathBuf};

use surfmap::log::cdr;
use surfmap::log::joint_trajectory::JointTrajectoryMsg;
use surfmap::log::pose_array::PoseArrayMsg;
use surfmap::plan::output::read_views;
use surfmap::robot::{JointPositions, RobotModel};
use surfmap::sim::Scene;

const START: &str = "shoulder_pan_joint=0,shoulder_lift_joint=-1.57,elbow_joint=1.57,\
                     wrist_1_joint=-1.57,wrist_2_joint=-1.57,wrist_3_joint=0";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn plan(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["--views", "6", "--candidates", "200"];
    args.extend_from_slice(extra);
    common::plan_on_empty_map(
        dir,
        Path::new("robots/ur5e_camera.urdf"),
        "maps/bridge_channel.json",
        &args,
    )
}

fn messages(path: &Path) -> (JointTrajectoryMsg, PoseArrayMsg) {
    let bytes = std::fs::read(path).unwrap();
    let (mut traj, mut poses) = (None, None);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap().name.clone();
        match m.channel.topic.as_str() {
            "/surfmap/planned_trajectory" => {
                assert_eq!(schema, "trajectory_msgs/msg/JointTrajectory");
                traj = Some(cdr::decode(&m.data).unwrap());
            }
            "/surfmap/planned_views" => {
                assert_eq!(schema, "geometry_msgs/msg/PoseArray");
                poses = Some(cdr::decode(&m.data).unwrap());
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    (traj.unwrap(), poses.unwrap())
}

#[test]
fn trajectory_visits_the_views_within_speed_limits_and_clear_of_the_structure() {
    let dir = tempfile::tempdir().unwrap();
    let mcap_path = dir.path().join("views.mcap");
    let out = plan(
        dir.path(),
        &[
            "--mcap",
            mcap_path.to_str().unwrap(),
            "--speed-scale",
            "0.4",
            "--view-time",
            "2",
            "--start-joints",
            START,
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("via point"), "{stdout}");
    let views = read_views(&dir.path().join("views.json")).unwrap();
    assert_eq!(views.len(), 6);
    let (traj, poses) = messages(&mcap_path);

    let robot = RobotModel::from_file(&root().join("robots/ur5e_camera.urdf")).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let names: Vec<String> = chain.variable_names().to_vec();
    assert_eq!(traj.joint_names, names);
    let joints_of = |v: &[f64]| JointPositions::from_pairs(names.iter().cloned().zip(v.to_vec()));

    // the dwelling waypoints (two equal consecutive points 2 s apart) are the views, in order
    let t: Vec<f64> = traj
        .points
        .iter()
        .map(|p| p.time_from_start.seconds())
        .collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]), "times increase: {t:?}");
    let mut dwells = Vec::new();
    for (k, w) in traj.points.windows(2).enumerate() {
        if w[0].positions == w[1].positions && (t[k + 1] - t[k] - 2.0).abs() < 1e-6 {
            dwells.push(w[0].positions.clone());
        }
    }
    assert_eq!(dwells.len(), views.len());
    for (d, v) in dwells.iter().zip(&views) {
        let want: Vec<f64> = names.iter().map(|n| v.joint_positions[n]).collect();
        assert_eq!(d, &want);
    }
    assert!(traj.points.iter().all(|p| p.velocities == vec![0.0; 6]));

    // speed: the cubic's peak 1.5 Δq / T within 0.4 × the URDF's velocity limit, joint by joint
    let limits = chain.speed_limits();
    let start = chain
        .variable_vector(&JointPositions::parse(START).unwrap())
        .unwrap();
    let mut prev = (start, 0.0);
    for (p, &tp) in traj.points.iter().zip(&t) {
        for ((a, b), v) in prev.0.iter().zip(&p.positions).zip(limits) {
            let dt = tp - prev.1;
            assert!(
                1.5 * (b - a).abs() / dt <= 0.4 * v * (1.0 + 1e-6),
                "too fast"
            );
        }
        prev = (p.positions.clone(), tp);
    }

    // the move time `plan` prints per view ("move T s at the speed limits") is the flown route's:
    // its legs through any via point, each max_j |Δq_j| / v_j at the URDF's velocity limits
    let printed: Vec<f64> = stdout
        .lines()
        .filter(|l| l.starts_with("view "))
        .map(|l| {
            let (_, rest) = l.split_once(", move ").expect(l);
            rest.split_whitespace().next().unwrap().parse().unwrap()
        })
        .collect();
    assert_eq!(printed.len(), views.len(), "{stdout}");
    let mut flown = Vec::new();
    let mut at = chain
        .variable_vector(&JointPositions::parse(START).unwrap())
        .unwrap();
    let mut leg_sum = 0.0;
    for p in &traj.points {
        leg_sum += at
            .iter()
            .zip(&p.positions)
            .zip(limits)
            .map(|((a, b), v)| (b - a).abs() / v)
            .fold(0.0, f64::max);
        at = p.positions.clone();
        if flown.len() < dwells.len() && p.positions == dwells[flown.len()] {
            flown.push(leg_sum);
            leg_sum = 0.0;
        }
    }
    assert_eq!(flown.len(), views.len());
    for (k, (p, f)) in printed.iter().zip(&flown).enumerate() {
        assert!(
            (p - f).abs() <= 0.005 + 1e-9,
            "view {}: printed {p} s, flown {f} s",
            k + 1
        );
    }

    // clearance along every move's joint-space line, from the start through every waypoint
    let scene = Scene::load(&root().join("maps/bridge_channel.json")).unwrap();
    let mut least = f64::INFINITY;
    let mut from = chain
        .variable_vector(&JointPositions::parse(START).unwrap())
        .unwrap();
    for p in &traj.points {
        for i in 0..=200 {
            let s = i as f64 / 200.0;
            let q: Vec<f64> = from
                .iter()
                .zip(&p.positions)
                .map(|(a, b)| a + s * (b - a))
                .collect();
            let cam = chain.forward(&joints_of(&q)).unwrap();
            least = least.min(scene.distance_to_surface(&cam.translation.vector.into()));
        }
        from = p.positions.clone();
    }
    // the planner samples every 0.01 rad; 200 samples of the longest move are coarser or finer,
    // so allow the camera to cut 5 mm deeper between samples than the 6 cm body radius
    assert!(least >= 0.055, "camera passes {least} m from the structure");

    // the PoseArray: the views' camera poses in the URDF root frame
    assert_eq!(poses.header.frame_id, "base_link");
    assert_eq!(poses.poses.len(), views.len());
    for (p, v) in poses.poses.iter().zip(&views) {
        let d = p.to_isometry().unwrap().inverse() * v.camera_pose.to_isometry().unwrap();
        assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-9);
    }
}

#[test]
fn bad_trajectory_options_fail_with_one_line_and_write_nothing() {
    for (extra, want) in [
        (vec!["--speed-scale", "0"], "--speed-scale"),
        (vec!["--speed-scale", "1.5"], "--speed-scale"),
        (vec!["--lead-in-s", "-1"], "--lead-in-s"),
        (
            vec!["--start-joints", "shoulder_pan_joint=oops"],
            "--start-joints",
        ),
        (vec!["--start-joints", "no_such_joint=0"], "no_such_joint"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mcap_path = dir.path().join("views.mcap");
        let mut args = vec!["--mcap", mcap_path.to_str().unwrap()];
        args.extend(extra.iter().copied());
        let out = plan(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        let last = err.trim().lines().last().unwrap_or("");
        assert!(last.contains(want), "{extra:?}: {err}");
        assert!(!mcap_path.exists() && !dir.path().join("views.json").exists());
    }
}
