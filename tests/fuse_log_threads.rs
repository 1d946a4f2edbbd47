//! `map::fuse::fuse_log` analyses several frames of a log at once; the map it gives is the same
//! on one thread and on several: surfels, frame records and contributions bit for bit (records
//! are added in log order), beliefs within the classifier's lookup-grid bound (the grid's cache
//! fills in another order). With `frames_in_order` (`fuse --reproducible`) the beliefs too are
//! the same bit for bit, on any number of threads.

mod common;

use std::path::Path;

use common::{model_and_light, JOINTS, T0};
use surfmap::classify::{Classifier, SurfaceModel};
use surfmap::frame::{CameraIntrinsics, DepthImage, RgbImage};
use surfmap::log::{ChunkCompression, DepthEncoding, LogWriter, Topics};
use surfmap::map::fuse::{fuse_log, FuseInputs, FuseOptions};
use surfmap::map::{MapConfig, SurfelMap};
use surfmap::robot::JointPositions;
use surfmap::robot::RobotModel;
use surfmap::LightSource;

/// `n` frames of a tilted plane (depth 600–730 mm, a colour gradient), the arm still at a
/// different pose per frame, joint states at 50 Hz.
fn write_plane_log(path: &Path, n: usize, w: usize, h: usize) {
    let mut wr = LogWriter::create_with(path, &Topics::default(), ChunkCompression::Zstd).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 0.8 * w as f64);
    let pose = |k: usize| {
        JointPositions::from_pairs(
            JOINTS
                .iter()
                .enumerate()
                .map(|(j, name)| (*name, 0.2 * j as f64 - 1.0 + 0.01 * k as f64)),
        )
    };
    for step in 0..(n * 50 + 1) {
        let t = T0 + step as i64 * 20_000_000;
        wr.write_joint_state(t, &pose(step / 50)).unwrap();
    }
    for k in 0..n {
        let t = T0 + (k as i64) * 1_000_000_000 + 500_000_000;
        let mut rgb = RgbImage::new(w, h);
        let mut depth = DepthImage::new(w, h);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                depth.data[i] = (600.0 + 2.0 * u as f32 + k as f32).round() * 1e-3;
                let g = (60 + (u * 3 + v) % 120) as u8;
                rgb.data[3 * i..3 * i + 3].copy_from_slice(&[g, g / 2 + 20, g / 3 + 10]);
            }
        }
        let frame = "camera_color_optical_frame";
        wr.write_camera_info(t, &cam, frame).unwrap();
        wr.write_color(t, &rgb, frame).unwrap();
        wr.write_depth(t, &depth, DepthEncoding::Millimetres16, frame)
            .unwrap();
    }
    wr.finish().unwrap();
}

#[test]
fn fused_map_does_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let log = dir.path().join("log.mcap");
    write_plane_log(&log, 5, 64, 48);
    let robot = RobotModel::from_file(Path::new("robots/ur5e_camera.urdf")).unwrap();
    let model = SurfaceModel::read(&model).unwrap();
    let classes = model.classes.clone();
    let classifier = Classifier::new(model.clone());
    let light = LightSource::read(&light).unwrap();
    let fuse_with = |threads: usize, options: &FuseOptions, classifier: &Classifier| {
        let inputs = FuseInputs {
            robot: &robot,
            camera_frame: "camera_color_optical_frame",
            classifier,
            light: &light,
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut map = SurfelMap::new(MapConfig::default(), classes.clone()).unwrap();
                let mut seen = 0;
                let report = fuse_log(&mut map, &log, &inputs, options, |_, _| seen += 1).unwrap();
                assert_eq!(seen, 5, "every synchronised frame is reported");
                assert!(report.frames_used > 0);
                map
            })
    };
    // one classifier for these runs: its lookup grid's cache persists from run to run
    let fuse_on = |threads: usize, options: &FuseOptions| fuse_with(threads, options, &classifier);
    let default = FuseOptions::default();
    let one = fuse_on(1, &default);
    assert!(one.len() > 100, "{} surfels", one.len());
    for threads in [2, 4] {
        let many = fuse_on(threads, &default);
        // Geometry, weights, samples: bit for bit.
        assert_eq!(many.surfels(), one.surfels(), "{threads} threads");
        for (a, b) in many.frames().iter().zip(one.frames()) {
            assert_eq!(a.id, b.id);
            assert_eq!(a.keys, b.keys, "{threads} threads");
            assert_eq!(a.contributions, b.contributions, "{threads} threads");
        }
        // Beliefs: the classifier's lookup grid gives posteriors that depend on what its cache
        // already holds (within its bound of the exact SVM, ≤ 1e-3, tests/posterior_lookup.rs),
        // and frames now reach the cache in another order.
        let mut worst = 0f64;
        for i in 0..one.len() {
            for (x, y) in one.posterior_vec(i).iter().zip(many.posterior_vec(i)) {
                worst = worst.max((x - y).abs());
            }
        }
        eprintln!("{threads} threads: largest fused posterior difference {worst:.2e}");
        assert!(worst <= 1e-3, "{threads} threads: {worst}");
    }
    // Frames in order: the grid's cache fills in log order, so two runs of a fresh classifier
    // (as two `fuse --reproducible` processes) give the same beliefs bit for bit on the same
    // number of threads (each frame is still parallel per pixel, in chunks of the pool's size).
    let in_order = FuseOptions {
        frames_in_order: true,
        ..FuseOptions::default()
    };
    let fresh = |threads: usize| fuse_with(threads, &in_order, &Classifier::new(model.clone()));
    for threads in [1, 2, 4] {
        let (reference, again) = (fresh(threads), fresh(threads));
        assert_eq!(again.surfels(), reference.surfels(), "{threads} threads");
        for i in 0..reference.len() {
            assert_eq!(
                again.posterior_vec(i),
                reference.posterior_vec(i),
                "surfel {i}, {threads} threads"
            );
        }
    }
}
