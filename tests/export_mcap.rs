//! `surfmap export --mcap`: the fused map of a real log as a ROS 2 MCAP log, read back with the
//! `mcap` crate and the crate's CDR decoder: the `/surfmap/surfels` PointCloud2 holds exactly the
//! PLY export's values (same binary run), framed in the URDF root link `fuse` recorded, and the
//! `/surfmap/frame_poses` PoseArray the map's frames' camera poses; both channels are offered
//! latched. A map without a recorded frame needs `--frame-id`; maps (and logs) fused in other
//! frames are not merged. (`tests/fixtures/ros_export/read_export.py` checks the same file with
//! rosbags and mcap-ros2-support.)

mod common;

use std::collections::BTreeMap;

use common::{fuse_args, model_and_light, run_surfmap, succeeds, surfmap, SMALL_CAMERA};
use surfmap::export::ply;
use surfmap::log::cdr;
use surfmap::log::point_cloud::PointCloud2Msg;
use surfmap::log::pose_array::PoseArrayMsg;
use surfmap::map::map_frame::MAP_FRAME_KEY;
use surfmap::map::SurfelMap;

struct Message {
    schema: String,
    metadata: BTreeMap<String, String>,
    data: Vec<u8>,
}

fn messages(path: &std::path::Path) -> BTreeMap<String, Message> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        let old = out.insert(
            m.channel.topic.clone(),
            Message {
                schema: schema.name.clone(),
                metadata: m.channel.metadata.clone(),
                data: m.data.to_vec(),
            },
        );
        assert!(old.is_none(), "one message per topic");
    }
    out
}

#[test]
fn exported_cloud_equals_the_ply_and_poses_equal_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let log = dir.path().join("run.mcap");
    succeeds(
        surfmap()
            .args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
            .args(["--structure", "maps/bridge_channel.json", "--out"])
            .arg(&log)
            .args(["--columns", "3", "--rows", "1"])
            .args(SMALL_CAMERA)
            .args(["--seed", "7"]),
    );
    let map_path = dir.path().join("m.map");
    let args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        map_path.to_str().unwrap(),
    );
    succeeds(surfmap().args(&args));
    let map = SurfelMap::read(&map_path).unwrap();
    assert_eq!(map.recorded_frames(), vec!["base_link"]);
    assert!(map.len() > 100, "{} surfels", map.len());

    let (mcap_path, ply_path) = (dir.path().join("m.mcap"), dir.path().join("m.ply"));
    let out = succeeds(
        surfmap()
            .args(["export", "--map"])
            .arg(&map_path)
            .arg("--mcap")
            .arg(&mcap_path)
            .arg("--ply")
            .arg(&ply_path),
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("frame 'base_link'"), "{stdout}");

    let msgs = messages(&mcap_path);
    assert_eq!(
        msgs.keys().collect::<Vec<_>>(),
        ["/surfmap/frame_poses", "/surfmap/surfels"]
    );
    let m = &msgs["/surfmap/surfels"];
    assert_eq!(m.schema, "sensor_msgs/msg/PointCloud2");
    let qos = &m.metadata["offered_qos_profiles"];
    assert!(qos.contains("durability: 1"), "latched: {qos}");
    let cloud: PointCloud2Msg = cdr::decode(&m.data).unwrap();
    cloud.check().unwrap();
    assert_eq!(cloud.header.frame_id, "base_link");
    let latest = map.frames().iter().map(|f| f.id.stamp_ns).max().unwrap();
    assert_eq!(cloud.header.stamp.to_nanos(), latest);
    assert_eq!((cloud.height, cloud.width as usize), (1, map.len()));

    // every field against the PLY column of the same name (the PLY's nx is the cloud's normal_x)
    let p = ply::read(&ply_path).unwrap();
    let mut compared = 0;
    for f in &cloud.fields {
        let ply_name = match f.name.as_str() {
            "rgb" => continue,
            "normal_x" => "nx",
            "normal_y" => "ny",
            "normal_z" => "nz",
            n => n,
        };
        let want = p
            .column(ply_name)
            .unwrap_or_else(|| panic!("PLY has no {ply_name}"));
        let got = cloud.values(&f.name).unwrap();
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                g == w || (g.is_nan() && w.is_nan()),
                "{} of point {i}: {g} vs {w}",
                f.name
            );
        }
        compared += 1;
    }
    assert_eq!(compared, cloud.fields.len() - 1);
    assert!(cloud.field("prob_timber").is_some() && cloud.field("brdf_rd").is_some());
    let (r, g, b) = (
        p.column("red").unwrap(),
        p.column("green").unwrap(),
        p.column("blue").unwrap(),
    );
    for (i, c) in cloud.rgb().unwrap().iter().enumerate() {
        assert_eq!([c[0] as f64, c[1] as f64, c[2] as f64], [r[i], g[i], b[i]]);
    }

    let m = &msgs["/surfmap/frame_poses"];
    assert_eq!(m.schema, "geometry_msgs/msg/PoseArray");
    let poses: PoseArrayMsg = cdr::decode(&m.data).unwrap();
    assert_eq!(poses.header.frame_id, "base_link");
    let mut frames: Vec<_> = map.frames().iter().collect();
    frames.sort_by_key(|f| f.id.stamp_ns);
    assert_eq!(poses.poses.len(), frames.len());
    for (pose, f) in poses.poses.iter().zip(&frames) {
        let iso = pose.to_isometry().unwrap();
        let d = iso.inverse() * f.camera_to_base;
        assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-9);
    }

    // --no-brdf: no brdf_* fields
    let plain = dir.path().join("plain.mcap");
    succeeds(
        surfmap()
            .args(["export", "--no-brdf", "--map"])
            .arg(&map_path)
            .arg("--mcap")
            .arg(&plain),
    );
    let cloud: PointCloud2Msg = cdr::decode(&messages(&plain)["/surfmap/surfels"].data).unwrap();
    assert!(!cloud.fields.iter().any(|f| f.name.starts_with("brdf")));
    assert_eq!(cloud.width as usize, map.len());

    // a map that does not record its frame: a one-line error naming it, nothing written; with
    // --frame-id it is written in that frame
    let mut old = map.clone();
    for mut run in old.runs().to_vec() {
        run.provenance.remove(MAP_FRAME_KEY);
        old.set_run_info(run);
    }
    let old_path = dir.path().join("old.map");
    old.write(&old_path).unwrap();
    let target = dir.path().join("old.mcap");
    let (o, t) = (old_path.to_str().unwrap(), target.to_str().unwrap());
    let (code, err) = run_surfmap(&["export", "--map", o, "--mcap", t]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(o) && err.contains("--frame-id"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!target.exists());
    succeeds(surfmap().args([
        "export",
        "--no-brdf",
        "--map",
        o,
        "--mcap",
        t,
        "--frame-id",
        "world",
    ]));
    let cloud: PointCloud2Msg = cdr::decode(&messages(&target)["/surfmap/surfels"].data).unwrap();
    assert_eq!(cloud.header.frame_id, "world");

    // a map fused in another frame is not merged, nor is a log fused into it
    let mut other = map.clone();
    for mut run in other.runs().to_vec() {
        run.provenance.insert(MAP_FRAME_KEY.into(), "world".into());
        run.source = format!("{}-world", run.source);
        other.set_run_info(run);
    }
    let other_path = dir.path().join("world.map");
    other.write(&other_path).unwrap();
    let merged = dir.path().join("merged.map");
    let (code, err) = run_surfmap(&[
        "merge",
        map_path.to_str().unwrap(),
        other_path.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("fused in frame 'world'") && err.contains("'base_link'"),
        "{err}"
    );
    assert!(!merged.exists());
    let into = dir.path().join("into.map");
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        into.to_str().unwrap(),
    );
    args.extend([
        "--into",
        other_path.to_str().unwrap(),
        "--run-name",
        "again",
    ]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("fused in frame 'base_link'"), "{err}");
    assert!(!into.exists());
}
