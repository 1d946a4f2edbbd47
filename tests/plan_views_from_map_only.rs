//! `surfmap plan` without `--structure`: the candidates come from the map alone (its uncertain
//! surfels are the targets, its own surfels the occluder). The map file is a real one: two frames
//! of the bundled bridge channel rendered by the simulator, their points and PCA normals from the
//! single-view core, fused by the map module and written to disk (the posteriors are the rendered
//! truth made deliberately unsure, 0.55 on the true class, so that every surfel is worth another
//! look). The real binary plans on it; the test reads `views.json` as plain JSON and checks the
//! exact interface keys, that every view is reachable (FK of its joints, computed here
//! independently, equals its camera pose within 1 mm and 0.1°, joints within limits) and that it
//! sees map surfels from inside the working range.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use surfmap::classify::PosteriorImage;
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::map::{integrate, FrameId, MapConfig, Observation, SurfelMap};
use surfmap::plan::from_map::surfels_of_map;
use surfmap::plan::model::WorkingRange;
use surfmap::plan::view::{surfel_in_view, Sensor};
use surfmap::robot::{JointPositions, RobotModel};
use surfmap::sim::render::RenderOptions;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

const CAMERA_LINK: &str = "camera_color_optical_frame";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn light(robot: &RobotModel) -> LightSource {
    let t = robot
        .chain_between(CAMERA_LINK, "light_link")
        .unwrap()
        .forward_vec(&[])
        .translation
        .vector;
    LightSource::at(t.x, t.y, t.z)
}

/// Render two views of the bridge's web, fuse them, write the map; returns its path.
fn bridge_map(dir: &Path, light: &LightSource) -> PathBuf {
    let scene = Scene::load(&root().join("maps/bridge_channel.json")).unwrap();
    let classes = scene.class_names().to_vec();
    let camera = CameraIntrinsics::centred(320, 240, 262.5);
    let mut map = SurfelMap::new(MapConfig::default(), classes.clone()).unwrap();
    for (n, (distance, tilt)) in [(0.7, 0.0), (0.8, 20.0)].into_iter().enumerate() {
        let pose = surfmap::sim::camera_at_view(scene.view(), distance, tilt).unwrap();
        let out = surfmap::sim::render(
            &scene,
            &camera,
            &pose,
            light,
            &RenderOptions::default().with_seed(n as u64),
        );
        let obs = surfmap::single_view::observe(
            &out.frame,
            Some(light),
            FeatureKind::Kd,
            &FeatureParams::default(),
        )
        .unwrap();
        let labels = out
            .frame
            .labels
            .as_ref()
            .expect("the simulator renders labels");
        let k = classes.len();
        let mut posteriors = PosteriorImage::unclassified(labels.width, labels.height, k);
        for (i, &c) in labels.data.iter().enumerate() {
            if (c as usize) < k && obs.samples.point(i).is_some() {
                for j in 0..k {
                    posteriors.data[i * k + j] = if j == c as usize {
                        0.55
                    } else {
                        0.45 / (k - 1) as f32
                    };
                }
            }
        }
        let id = FrameId::new("bridge", n as i64);
        let observation = Observation {
            id: &id,
            camera_to_base: pose,
            points: &obs.samples.cloud.points,
            normals: &obs.samples.normals.normals,
            posteriors: &posteriors,
            kd: obs.samples.kd.as_ref(),
            rgb: &out.frame.rgb,
            light: *light,
            pixel_quality: None,
        };
        let config = *map.config();
        let record = integrate(&observation, config.cell_size_m, k, &config.rule).unwrap();
        map.add_frame(record).unwrap();
    }
    assert!(map.len() > 1000, "the map has {} surfels", map.len());
    let path = dir.join("bridge.map");
    map.write(&path).unwrap();
    path
}

fn number(v: &serde_json::Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

fn numbers(v: &serde_json::Value, what: &str, n: usize) -> Vec<f64> {
    let a = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is not an array: {v}"));
    assert_eq!(a.len(), n, "{what}: {v}");
    a.iter().map(|x| number(x, what)).collect()
}

#[test]
fn map_only_views_have_the_exact_keys_are_reachable_and_in_the_working_range() {
    let dir = tempfile::tempdir().unwrap();
    let robot = RobotModel::from_file(&root().join("robots/ur5e_camera.urdf")).unwrap();
    let light = light(&robot);
    let map_path = bridge_map(dir.path(), &light);
    let views_path = dir.path().join("views.json");
    let out = Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .current_dir(root())
        .arg("plan")
        .arg("--map")
        .arg(&map_path)
        .args(["--robot", "robots/ur5e_camera.urdf"])
        .args(["--camera-frame", CAMERA_LINK])
        .args(["--views", "4", "--candidates", "150"])
        .arg("--out")
        .arg(&views_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&views_path).unwrap()).unwrap();
    let views = json.as_array().expect("views.json is a JSON array");
    assert_eq!(views.len(), 4, "{json}");

    let chain = robot.chain(CAMERA_LINK).unwrap();
    let map = SurfelMap::read(&map_path).unwrap();
    let surfels = surfels_of_map(&map);
    let sensor = Sensor {
        camera: CameraIntrinsics::centred(640, 480, 525.0),
        light,
        border_px: 4.0,
    };
    let range = WorkingRange::default();
    for (i, v) in views.iter().enumerate() {
        let obj = v.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "camera_pose",
                "expected_gain",
                "joint_positions",
                "visible_surfels"
            ],
            "view {i}"
        );
        let pose_obj = v["camera_pose"].as_object().unwrap();
        let mut pose_keys: Vec<&str> = pose_obj.keys().map(|k| k.as_str()).collect();
        pose_keys.sort_unstable();
        assert_eq!(pose_keys, ["position", "quaternion_xyzw"], "view {i}");
        let p = numbers(&v["camera_pose"]["position"], "position", 3);
        let q = numbers(&v["camera_pose"]["quaternion_xyzw"], "quaternion_xyzw", 4);
        let q_norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((q_norm - 1.0).abs() < 1e-6, "view {i}: |q| = {q_norm}");
        let pose = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
        );
        let expected_gain = number(&v["expected_gain"], "expected_gain");
        let visible = v["visible_surfels"]
            .as_u64()
            .unwrap_or_else(|| panic!("view {i}: visible_surfels is not a count"));
        assert!(expected_gain > 0.0 && visible > 0, "view {i}: {v}");

        // joint_positions: every variable joint of the chain, by name.
        let joints = v["joint_positions"].as_object().unwrap();
        for name in chain.variable_names() {
            assert!(joints.contains_key(name), "view {i}: no joint {name}");
        }
        let q = JointPositions::from_pairs(
            joints
                .iter()
                .map(|(k, x)| (k.clone(), number(x, "joint position"))),
        );
        let fk = chain.forward(&q).unwrap();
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

        // Working range: the map surfels in the image within 0.5–1.0 m and 45° of incidence
        // (no occlusion test here) are at least the ones the planner says it sees.
        let in_range: Vec<f64> = surfels
            .surfels
            .iter()
            .enumerate()
            .filter_map(|(j, s)| surfel_in_view(&pose, &sensor, &range, j, s))
            .map(|s| s.distance_m)
            .collect();
        assert!(
            in_range.len() as u64 >= visible,
            "view {i}: {} surfels in range < {visible} visible",
            in_range.len()
        );
        assert!(in_range
            .iter()
            .all(|d| (range.min_distance_m..=range.max_distance_m).contains(d)));
        // The camera is on the open side of the web, in front of the surfels it sees.
        let eye = Point3::from(pose.translation.vector);
        assert!(eye.x < 0.994, "view {i}: camera at {eye}");
    }
}
