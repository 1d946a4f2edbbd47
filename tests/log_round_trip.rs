//! A log written by the crate's writer reads back frame for frame: the same images (colour and
//! labels bit for bit, depth to the millimetre for 16UC1 and bit for bit for 32FC1), stamps, joint
//! positions and base pose, with zstd, lz4 and uncompressed chunks.

mod common;

use common::*;
use surfmap::log::{read_frames, ChunkCompression, DepthEncoding, SyncOptions, Topics};

fn check(compression: ChunkCompression, depth: DepthEncoding) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (n, w, h) = (4, 16, 12);
    write_log(&path, n, w, h, compression, depth);
    let options = SyncOptions {
        base_frame: Some("base_link".into()),
        ..SyncOptions::default()
    };
    let (frames, plan) = read_frames(&path, &Topics::default(), &options).unwrap();
    assert!(plan.dropped.is_empty(), "{:?}", plan.dropped);
    assert_eq!(frames.len(), n);
    for (k, f) in frames.iter().enumerate() {
        let (rgb, d, l) = images(k, w, h);
        assert_eq!(f.stamp_ns, T0 + k as i64 * 1_000_000_000 + 500_000_000);
        assert_eq!(f.frame.rgb, rgb);
        assert_eq!(f.frame.labels.as_ref(), Some(&l));
        match depth {
            DepthEncoding::Metres32 => assert_eq!(f.frame.depth, d),
            DepthEncoding::Millimetres16 => {
                assert_eq!(f.frame.depth.to_millimetres(), d.to_millimetres())
            }
        }
        assert_eq!(f.depth_offset_ns, 3_000_000);
        assert_eq!(f.frame.camera.width, w as u32);
        // The arm is still at the image stamp: exactly the dwell pose, zero speed.
        let want = joints_at(k as f64 + 0.5);
        for (name, v) in want.iter() {
            assert!((f.joints.get(name).unwrap() - v).abs() < 1e-12, "{name}");
        }
        assert_eq!(f.joint_speed, 0.0);
        let base = f.base_to_world.expect("base pose from /tf_static");
        assert!((base.translation.vector.y + 0.8).abs() < 1e-12);
    }
}

#[test]
fn zstd_16uc1_round_trip() {
    check(ChunkCompression::Zstd, DepthEncoding::Millimetres16);
}

#[test]
fn lz4_32fc1_round_trip() {
    check(ChunkCompression::Lz4, DepthEncoding::Metres32);
}

#[test]
fn uncompressed_round_trip() {
    check(ChunkCompression::None, DepthEncoding::Metres32);
}

#[test]
fn moving_images_are_dropped_with_their_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_log(
        &path,
        3,
        8,
        6,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    // A colour image at 1.9 s (during the move from pose 1 to 2) and one with no depth near it.
    let topics = Topics::default();
    let tmp = dir.path().join("extra.mcap");
    {
        let mut wr = surfmap::log::LogWriter::create(&tmp, &topics).unwrap();
        for step in 0..151 {
            let t = step as f64 * 0.02;
            let q = joints_at(t);
            // ramp 0.05 rad per second of every joint: continuous motion of 0.05 rad/s
            let q = surfmap::robot::JointPositions::from_pairs(
                q.iter()
                    .map(|(k, v)| (k.to_string(), v - 0.05 * t.floor() + 0.05 * t)),
            );
            wr.write_joint_state(T0 + (t * 1e9).round() as i64, &q)
                .unwrap();
        }
        let cam = surfmap::frame::CameraIntrinsics::centred(8, 6, 6.0);
        wr.write_camera_info(T0, &cam, "c").unwrap();
        let (rgb, d, _) = images(0, 8, 6);
        wr.write_color(T0 + 1_000_000_000, &rgb, "c").unwrap();
        wr.write_depth(T0 + 1_000_000_000, &d, DepthEncoding::Millimetres16, "c")
            .unwrap();
        wr.write_color(T0 + 2_000_000_000, &rgb, "c").unwrap();
        wr.write_depth(T0 + 2_100_000_000, &d, DepthEncoding::Millimetres16, "c")
            .unwrap();
        wr.write_color(T0 + 9_000_000_000, &rgb, "c").unwrap();
        wr.finish().unwrap();
    }
    let (frames, plan) = read_frames(&tmp, &topics, &SyncOptions::default()).unwrap();
    assert!(frames.is_empty());
    let r = plan.report();
    assert_eq!(r.color_images, 3);
    assert_eq!(r.dropped_by_reason.get("moving"), Some(&1), "{r:?}");
    assert_eq!(r.dropped_by_reason.get("no_depth"), Some(&2), "{r:?}");
    // With a higher speed limit the moving one is kept.
    let opts = SyncOptions {
        max_joint_speed: 0.06,
        ..SyncOptions::default()
    };
    let (frames, _) = read_frames(&tmp, &topics, &opts).unwrap();
    assert_eq!(frames.len(), 1);
    assert!((frames[0].joint_speed - 0.05).abs() < 1e-9);
}

/// Leaves a log at $SURFMAP_KEEP_LOG for the independent-reader check in datasets/README.md.
#[test]
fn keep_a_log_for_external_readers() {
    if let Ok(p) = std::env::var("SURFMAP_KEEP_LOG") {
        write_log(
            std::path::Path::new(&p),
            3,
            8,
            6,
            ChunkCompression::Zstd,
            DepthEncoding::Millimetres16,
        );
    }
}
