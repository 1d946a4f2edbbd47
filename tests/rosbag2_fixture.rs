//! Logs written by independent ROS 2 tools read correctly: `tests/fixtures/rosbag2/` holds a bag
//! written by the `rosbags` package (zstd chunks; rgb8 and bgr8 colour; 16UC1 depth, one image in
//! big-endian CDR with big-endian pixels; distorted camera info; /tf and /tf_static) and one by
//! `mcap` + `mcap-ros2-support` (lz4 chunks; 32FC1 depth). `make_fixture.py` there made them; the
//! expected pixels and joint values follow its formulas.

mod common;

use std::path::Path;

use common::{succeeds_json, surfmap, JOINTS as NAMES};
use surfmap::log::{read_frames, InspectionLog, SyncOptions, Topics};

const W: usize = 8;
const H: usize = 6;
const T0: i64 = 1_700_000_000_000_000_000;

fn rgb(k: usize) -> Vec<u8> {
    (0..W * H * 3)
        .map(|i| ((i * 31 + k * 17) % 251) as u8)
        .collect()
}

fn depth_mm(k: usize) -> Vec<u16> {
    (0..W * H)
        .map(|i| (500 + (i * 7 + k * 3) % 500) as u16)
        .collect()
}

fn joint(j: usize, t: f64) -> f64 {
    let frac = t - t.floor();
    0.1 * j as f64 + 0.25 * t.floor() + if frac > 0.5 { 0.5 * (frac - 0.5) } else { 0.0 }
}

fn check_frames(path: &Path, n: usize, depth_offset_ns: i64) {
    let options = SyncOptions {
        base_frame: Some("base_link".into()),
        ..SyncOptions::default()
    };
    let (frames, plan) = read_frames(path, &Topics::default(), &options).unwrap();
    assert!(plan.dropped.is_empty(), "{:?}", plan.dropped);
    assert_eq!(frames.len(), n);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.stamp_ns, T0 + k as i64 * 1_000_000_000 + 250_000_000);
        assert_eq!(f.depth_offset_ns, depth_offset_ns);
        assert_eq!(f.frame.rgb.data, rgb(k), "colour of frame {k}");
        assert_eq!(
            f.frame.depth.to_millimetres(),
            depth_mm(k),
            "depth of frame {k}"
        );
        let c = f.frame.camera;
        assert_eq!(
            (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
            (8, 6, 6.5, 6.4, 3.5, 2.5)
        );
        let t = k as f64 + 0.25;
        for (j, name) in NAMES.iter().enumerate() {
            assert!(
                (f.joints.get(name).unwrap() - joint(j, t)).abs() < 1e-12,
                "{name} at {t}"
            );
        }
    }
}

#[test]
fn reads_the_rosbags_fixture() {
    let path = Path::new("tests/fixtures/rosbag2/rosbags_zstd.mcap");
    check_frames(path, 3, 5_000_000);
    let log = InspectionLog::open(path, &Topics::default()).unwrap();
    assert!(log.camera_info.iter().all(|c| c.distorted));
    assert_eq!(log.tf.len(), 2);
    let base = log.tf.lookup("world", "base_link", T0).unwrap();
    assert!((base.translation.vector - nalgebra::Vector3::new(0.0, -0.8, 0.0)).norm() < 1e-12);
    assert_eq!(
        log.depth
            .iter()
            .map(|d| d.encoding.as_str())
            .collect::<Vec<_>>(),
        ["16UC1"; 3]
    );
}

#[test]
fn reads_the_mcap_ros2_support_fixture() {
    let path = Path::new("tests/fixtures/rosbag2/mcap_ros2_lz4.mcap");
    check_frames(path, 2, 0);
    let log = InspectionLog::open(path, &Topics::default()).unwrap();
    assert_eq!(log.depth[0].encoding, "32FC1");
}

#[test]
fn log_info_counts_the_fixture() {
    let v = succeeds_json(surfmap().args([
        "log",
        "info",
        "tests/fixtures/rosbag2/rosbags_zstd.mcap",
        "--json",
    ]));
    assert_eq!(v["messages"], 42);
    assert_eq!(v["synchronised_frames"], 3);
    assert_eq!(v["dropped_frames"], 0);
    assert_eq!(v["duration_s"], 3.0);
    let js = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == "/joint_states")
        .unwrap();
    assert_eq!(js["count"], 31);
}
