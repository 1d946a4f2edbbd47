//! Fusing a 30-view 640×480 sweep log end to end (goal ≤ 5 s): the library call behind
//! `surfmap fuse` — read and synchronise the MCAP log, forward kinematics, the single-view core
//! (points, PCA normals, K_d, SVM posteriors) and integration of every frame into an empty map.
//! The set-up renders the simulator's default sweep of `maps/bridge_channel.json` with the UR5e
//! (`surfmap simulate sweep` defaults: 15 × 2 views) and trains a K_d model on four single-class
//! frames at 500 mm, as the demo does (the light is the sweep's own instead of a calibrated one);
//! both are cached in `CARGO_TARGET_TMPDIR` and redone when the simulator, the structure or the
//! robot is newer than the cache.
//! `cargo bench --bench fuse_log -- --warm-up-time 1 --measurement-time 3`
//!
//! `follow_batch`: one batch of `fuse --follow` on a map of the demo's size (see
//! [`follow_batch`]): `cargo bench --bench fuse_log -- follow_batch`.
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use surfmap::classify::experiment::single_class_training_set;
use surfmap::classify::{train, Classifier, SurfaceModel, TrainOptions};
use surfmap::features::{FeatureKind, FeatureParams};
use surfmap::log::{InspectionLog, SyncOptions, SyncPlan, Topics};
use surfmap::map::fuse::{fuse_log, fuse_plan, sync_options, FuseInputs, FuseOptions, FuseRun};
use surfmap::map::{MapConfig, SurfelMap};
use surfmap::plan::coverage::CoverageOptions;
use surfmap::robot::RobotModel;
use surfmap::sim::scene::Scene;
use surfmap::sim::sweep::{simulate_sweep, SweepLayout, SweepOptions, SweepTruth};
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

/// The sweep log `name` rendered with `sweep`, its light and the trained model (cached).
fn inputs(root: &Path, name: &str, sweep: &SweepOptions) -> (PathBuf, LightSource, SurfaceModel) {
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuse_log_bench");
    std::fs::create_dir_all(&cache).unwrap();
    let (log, truth_path, model_path) = (
        cache.join(format!("{name}.mcap")),
        cache.join(format!("{name}.truth.json")),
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
        let truth = simulate_sweep(&scene, &structure, &robot, &urdf, &log, sweep).unwrap();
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
    let (log, light, model) = inputs(root, "sweep", &SweepOptions::default());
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
        frames_in_order: false,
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

/// One batch of `fuse --follow` on a map of the demo's size: the demo's coverage sweep (`simulate
/// sweep --layout coverage --coverage-layers 2`) fused but for its last `b` frames, then those
/// `b` frames fused into it by `fuse_plan` (what `follow::fuse_batch` calls once per read that
/// decided frames; `fuse_<b>_into_<frames>_frames`), against a clone of that map alone
/// (`clone_map_of_<frames>_frames`); the same on a map of ten times the frames.
fn follow_batch(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sweep = SweepOptions {
        layout: SweepLayout::Coverage(CoverageOptions {
            layers: 2,
            ..Default::default()
        }),
        ..SweepOptions::default()
    };
    let (log, light, model) = inputs(root, "coverage", &sweep);
    let robot = RobotModel::from_file(&root.join("robots/ur5e_camera.urdf")).unwrap();
    let classes = model.classes.clone();
    let classifier = Classifier::new(model);
    let fuse_inputs = FuseInputs {
        robot: &robot,
        camera_frame: CAMERA_LINK,
        classifier: &classifier,
        light: &light,
    };
    let options = FuseOptions::default();
    let run = FuseRun::new(&log, &fuse_inputs, &options);
    let sync = sync_options(&robot.chain(CAMERA_LINK).unwrap(), &options);
    let opened = InspectionLog::open_with(&log, &options.topics, options.truncated).unwrap();
    let plan = opened.synchronise(&sync).unwrap();
    let n = plan.frames.len();
    let part = |r: std::ops::Range<usize>| SyncPlan {
        frames: plan.frames[r].to_vec(),
        dropped: Vec::new(),
    };
    let fuse = |map: &mut SurfelMap, batch: &SyncPlan| {
        fuse_plan(map, &log, &opened, batch, &run, &fuse_inputs, |_, _| {}).unwrap()
    };
    let mut g = c.benchmark_group("follow_batch");
    g.sample_size(10);
    // (frames in the batch, copies of the map's frames): the demo's map, and one of a
    // recording ten times as long over the same structure (its frames added again under nine
    // other run names: ten times the frame records, the same surfels)
    for (b, copies) in [(1, 1), (5, 1), (1, 10)] {
        let mut before = SurfelMap::new(MapConfig::default(), classes.clone()).unwrap();
        fuse(&mut before, &part(0..n - b));
        let records = before.frames().to_vec();
        for copy in 1..copies {
            for r in &records {
                let mut r = r.clone();
                r.id.source = format!("copy_{copy}");
                before.add_frame(r).unwrap();
            }
        }
        let batch = part(n - b..n);
        let t = Instant::now();
        let mut after = before.clone();
        let clone_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        fuse(&mut after, &batch);
        let frames = before.frames().len();
        eprintln!(
            "{frames} frames: {} surfels, {:.1} MB of surfels + {:.1} MB of frame records; one \
             clone {:.1} ms; the last {b} of the log's {n} frames fused in {:.1} ms ({} surfels)",
            before.len(),
            before.surfel_memory_bytes() as f64 / 1e6,
            before.frame_memory_bytes() as f64 / 1e6,
            clone_s * 1e3,
            t.elapsed().as_secs_f64() * 1e3,
            after.len()
        );
        if b == 1 || copies > 1 {
            g.bench_function(format!("clone_map_of_{frames}_frames"), |bench| {
                bench.iter(|| before.clone())
            });
        }
        g.bench_function(format!("fuse_{b}_into_{frames}_frames"), |bench| {
            bench.iter_batched(
                || before.clone(),
                |mut map| {
                    fuse(&mut map, &batch);
                    map
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench, follow_batch);
criterion_main!(benches);
