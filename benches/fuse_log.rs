//! Fusing a 30-view 640×480 sweep log end to end (goal ≤ 5 s): the library call behind
//! `surfmap fuse` — read and synchronise the MCAP log, forward kinematics, the single-view core
//! (points, PCA normals, K_d, SVM posteriors) and integration of every frame into an empty map.
//! The set-up renders the simulator's default sweep of `maps/bridge_channel.json` with the UR5e
//! (`surfmap simulate sweep` defaults: 15 × 2 views) and trains a K_d model on four single-class
//! frames at 500 mm, as the demo does (the light is the sweep's own instead of a calibrated one);
//! both are cached in `CARGO_TARGET_TMPDIR` and redone when the simulator, the structure or the
//! robot is newer than the cache.
//! `cargo bench --bench fuse_log -- --warm-up-time 1 --measurement-time 3`
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::classify::experiment::single_class_training_set;
use surfmap::classify::{train, Classifier, SurfaceModel, TrainOptions};
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::log::{SyncOptions, Topics};
use surfmap::map::fuse::{fuse_log, FuseInputs, FuseOptions};
use surfmap::map::{MapConfig, SurfelMap};
use surfmap::robot::RobotModel;
use surfmap::sim::scene::Scene;
use surfmap::sim::sweep::{simulate_sweep, SweepOptions, SweepTruth};
use surfmap::{CameraIntrinsics, LightSource};

const CAMERA_LINK: &str = "camera_color_optical_frame";

fn newest_mtime(paths: &[PathBuf]) -> SystemTime {
    let mut newest = SystemTime::UNIX_EPOCH;
    for p in paths {
        let entries: Vec<PathBuf> = if p.is_dir() {
            std::fs::read_dir(p)
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect()
        } else {
            vec![p.clone()]
        };
        for e in entries {
            if let Ok(t) = std::fs::metadata(&e).and_then(|m| m.modified()) {
                newest = newest.max(t);
            }
        }
    }
    newest
}

/// The sweep log, its light and the trained model (cached).
fn inputs(root: &Path) -> (PathBuf, LightSource, SurfaceModel) {
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuse_log_bench");
    std::fs::create_dir_all(&cache).unwrap();
    let (log, truth_path, model_path) = (
        cache.join("sweep.mcap"),
        cache.join("sweep.truth.json"),
        cache.join("model.json"),
    );
    let structure = root.join("maps/bridge_channel.json");
    let urdf = root.join("robots/ur5e_camera.urdf");
    let sources = newest_mtime(&[
        root.join("src/sim"),
        root.join("src/plan"),
        structure.clone(),
        urdf.clone(),
        root.join("maps/plane.json"),
    ]);
    let fresh = |p: &Path| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t > sources)
    };
    if !(fresh(&log) && fresh(&truth_path)) {
        let t = Instant::now();
        let robot = RobotModel::from_file(&urdf).unwrap();
        let scene = Scene::load(&structure).unwrap();
        let truth = simulate_sweep(
            &scene,
            &structure,
            &robot,
            &urdf,
            &log,
            &SweepOptions::default(),
        )
        .unwrap();
        surfmap::atomic::write_json(&truth_path, &truth).unwrap();
        eprintln!(
            "set-up: rendered the sweep log ({} images, {} views unreachable) in {:.1} s",
            truth.frames.len(),
            truth.skipped.len(),
            t.elapsed().as_secs_f64()
        );
    }
    let truth: SweepTruth = surfmap::atomic::read_json(&truth_path).unwrap();
    let light = LightSource {
        position_m: nalgebra::Vector3::from(truth.light_position_m),
    };
    let model = match fresh(&model_path)
        .then(|| SurfaceModel::read(&model_path).ok())
        .flatten()
    {
        Some(m) => m,
        None => {
            let t = Instant::now();
            let cam = CameraIntrinsics::centred(640, 480, 525.0);
            let set = single_class_training_set(
                &root.join("maps/plane.json"),
                &cam,
                &light,
                FeatureKind::Kd,
                &FeatureParams::default(),
                10,
            )
            .unwrap();
            let m = train(
                &set,
                FeatureKind::Kd,
                &truth.classes,
                &TrainOptions::default(),
            )
            .unwrap();
            m.write(&model_path).unwrap();
            eprintln!(
                "set-up: trained the K_d model in {:.1} s",
                t.elapsed().as_secs_f64()
            );
            m
        }
    };
    (log, light, model)
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (log, light, model) = inputs(root);
    let robot = RobotModel::from_file(&root.join("robots/ur5e_camera.urdf")).unwrap();
    let classes = model.classes.clone();
    let classifier = Classifier::new(model);
    let fuse_inputs = FuseInputs {
        robot: &robot,
        camera_frame: CAMERA_LINK,
        classifier: &classifier,
        light: &light,
    };
    let options = FuseOptions {
        topics: Topics::default(),
        sync: SyncOptions::default(),
        run_name: None,
        truncated: Default::default(),
    };
    let fuse = || {
        let mut map = SurfelMap::new(MapConfig::default(), classes.clone()).unwrap();
        let report = fuse_log(&mut map, &log, &fuse_inputs, &options, |_, _| {}).unwrap();
        (map, report)
    };
    // One run with its figures first (the criterion runs below share the classifier's warm cache).
    let t = Instant::now();
    let (map, report) = fuse();
    let frame_ms: f64 = report.frames.iter().map(|f| f.millis).sum();
    eprintln!(
        "first run: {:.2} s for {} frames used of {} colour images ({} surfels); \
         sum of per-frame analyse + integrate times {:.2} s; rayon threads {}",
        t.elapsed().as_secs_f64(),
        report.frames_used,
        report.color_images,
        map.len(),
        frame_ms * 1e-3,
        rayon::current_num_threads()
    );
    let mut g = c.benchmark_group("fuse_log");
    g.sample_size(10);
    g.bench_function("fuse_30_view_640x480_sweep_log", |b| b.iter(fuse));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
