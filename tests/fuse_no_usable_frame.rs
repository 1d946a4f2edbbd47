//! `surfmap fuse` on real files that cannot give a map: a log without the depth topic asked for
//! (so no colour image has a depth image) or with depth too far in time from every colour image, a log whose images were all taken while the
//! arm moved (every image dropped by the motion threshold), and a model whose classes differ
//! from the map it should be fused into. Each is a one-line error naming the file, exit status 2,
//! and the `--out` map is neither created nor overwritten (nor the `--into` map changed).

mod common;

use std::path::Path;

use common::{fuse_args, images, model_and_light, run_surfmap, write_log, JOINTS, T0};
use surfmap::frame::CameraIntrinsics;
use surfmap::log::{ChunkCompression, DepthEncoding, LogWriter, Topics};
use surfmap::map::{MapConfig, SurfelMap};
use surfmap::robot::JointPositions;

/// A log whose arm never stops (0.3 rad/s on every joint): colour, depth, camera info and joint
/// states are all there, but every image is taken while moving.
fn write_moving_log(path: &Path, n: usize) {
    let (w, h) = (32, 24);
    let mut wr = LogWriter::create_with(path, &Topics::default(), ChunkCompression::Zstd).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 0.8 * w as f64);
    for step in 0..(n * 50 + 1) {
        let t = step as f64 * 0.02;
        let q = JointPositions::from_pairs(
            JOINTS
                .iter()
                .enumerate()
                .map(|(j, name)| (*name, 0.1 * j as f64 + 0.3 * t)),
        );
        wr.write_joint_state(T0 + (t * 1e9).round() as i64, &q)
            .unwrap();
    }
    for k in 0..n {
        let t = T0 + (k as i64) * 1_000_000_000 + 500_000_000;
        let (rgb, d, _) = images(k, w, h);
        let frame = "camera_color_optical_frame";
        wr.write_camera_info(t, &cam, frame).unwrap();
        wr.write_color(t, &rgb, frame).unwrap();
        wr.write_depth(t, &d, DepthEncoding::Millimetres16, frame)
            .unwrap();
    }
    wr.finish().unwrap();
}

#[test]
fn log_without_a_usable_frame_is_one_line_error_and_writes_no_map() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let (model, light) = (model.to_str().unwrap(), light.to_str().unwrap());

    // 1. The depth topic is not in the log: every colour image lacks depth.
    let log = dir.path().join("sweep.mcap");
    write_log(
        &log,
        3,
        32,
        24,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let out = dir.path().join("new.map");
    let mut args = fuse_args(log.to_str().unwrap(), model, light, out.to_str().unwrap());
    args.extend(["--depth-topic", "/camera/aligned_depth/image_raw"]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(log.to_str().unwrap())
            && err.contains("no depth images on '/camera/aligned_depth/image_raw'"),
        "{err}"
    );
    assert!(
        err.contains("/camera/depth/image_raw"),
        "lists the log's topics: {err}"
    );
    assert!(!out.exists(), "no map may be written");

    // 1b. Depth is logged 3 ms after colour; with a 1 ms tolerance no image has depth.
    let mut args = fuse_args(log.to_str().unwrap(), model, light, out.to_str().unwrap());
    args.extend(["--depth-tolerance-ms", "1"]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(log.to_str().unwrap()) && err.contains("no usable frame"),
        "{err}"
    );
    assert!(err.contains("no_depth 3"), "the reason and count: {err}");
    assert!(!out.exists(), "no map may be written");

    // 2. Every image taken while the arm moves: dropped by the motion threshold. An existing
    // --out file stays as it was.
    let moving = dir.path().join("moving.mcap");
    write_moving_log(&moving, 3);
    let existing = dir.path().join("existing.map");
    std::fs::write(&existing, b"previous map").unwrap();
    let args = fuse_args(
        moving.to_str().unwrap(),
        model,
        light,
        existing.to_str().unwrap(),
    );
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(moving.to_str().unwrap()) && err.contains("no usable frame"),
        "{err}"
    );
    assert!(err.contains("moving 3"), "the reason and count: {err}");
    assert_eq!(std::fs::read(&existing).unwrap(), b"previous map");

    // The same log fuses once the threshold admits the motion: the failure above was the
    // threshold, not a broken log.
    let ok_map = dir.path().join("ok.map");
    let mut args = fuse_args(
        moving.to_str().unwrap(),
        model,
        light,
        ok_map.to_str().unwrap(),
    );
    args.extend(["--max-joint-speed", "1.0"]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(SurfelMap::read(&ok_map).unwrap().frames().len(), 3);

    // 3. Joint states are 20 ms apart: not bridged when at most 10 ms may be, so no image has
    // a pose; a negative gap is refused before anything is read.
    let gap_map = dir.path().join("gap.map");
    let mut args = fuse_args(
        moving.to_str().unwrap(),
        model,
        light,
        gap_map.to_str().unwrap(),
    );
    args.extend(["--max-joint-speed", "1.0", "--max-joint-gap-ms", "10"]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(moving.to_str().unwrap()) && err.contains("no usable frame"),
        "{err}"
    );
    assert!(err.contains("joint_gap 3"), "the reason and count: {err}");
    assert!(!gap_map.exists(), "no map may be written");
    args.truncate(args.len() - 2);
    args.push("--max-joint-gap-ms=-1");
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--max-joint-gap-ms") && err.trim().lines().count() == 1,
        "{err}"
    );
}

#[test]
fn model_with_other_classes_than_the_map_is_refused_and_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let log = dir.path().join("sweep.mcap");
    write_log(
        &log,
        2,
        32,
        24,
        ChunkCompression::Lz4,
        DepthEncoding::Millimetres16,
    );
    // An existing map of other classes.
    let other = dir.path().join("steel_wood.map");
    SurfelMap::new(MapConfig::default(), vec!["steel".into(), "wood".into()])
        .unwrap()
        .write(&other)
        .unwrap();
    let other_bytes = std::fs::read(&other).unwrap();
    let out = dir.path().join("out.map");
    std::fs::write(&out, b"previous map").unwrap();
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    args.extend(["--into", other.to_str().unwrap()]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(model.to_str().unwrap())
            && err.contains("steel_wood.map")
            && err.contains("classes"),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"previous map");
    assert_eq!(std::fs::read(&other).unwrap(), other_bytes);

    // Fused into itself (--into = --out), the other-class map is not touched either.
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        other.to_str().unwrap(),
    );
    args.extend(["--into", other.to_str().unwrap()]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert_eq!(std::fs::read(&other).unwrap(), other_bytes);

    // A map fused with this model merges with its own kind but not with the other classes.
    let good = dir.path().join("good.map");
    let (code, err) = run_surfmap(&fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        good.to_str().unwrap(),
    ));
    assert_eq!(code, 0, "{err}");
    let merged = dir.path().join("merged.map");
    let (code, err) = run_surfmap(&[
        "merge",
        good.to_str().unwrap(),
        other.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("steel_wood.map") && err.contains("classes"),
        "{err}"
    );
    assert!(!merged.exists());
}
