//! The lookup grid's warm path for instruction counting (benches/README.md, "Classify: what
//! changed and how it was measured"). `prepare DIR` trains the `classify_frame` bench's K_d model
//! and writes it with the features of the bench's multi_planes 900 mm / 10° frame to DIR; `run DIR
//! N` classifies those features N times through one lookup grid and prints the last call's grid
//! statistics. Per warm call:
//! `RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/classify_calls run DIR N`
//! for N = 36 and N = 26, the difference of the two totals divided by 10.

use std::path::Path;

use surfmap::classify::experiment::{render_view, single_class_training_set};
use surfmap::classify::{train, Classifier, PredictionMode, SurfaceModel, TrainOptions};
use surfmap::features::{FeatureImage, FeatureKind, FeatureParams};
use surfmap::sim::{scene::Scene, CLASS_NAMES};
use surfmap::single_view::observe;
use surfmap::{CameraIntrinsics, LightSource};

fn prepare(dir: &Path) {
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let camera = CameraIntrinsics::centred(640, 480, 525.0);
    let light = LightSource::at(0.06, -0.04, 0.0);
    let params = FeatureParams::default();
    let classes: Vec<String> = CLASS_NAMES.iter().map(|s| s.to_string()).collect();
    let set = single_class_training_set(
        &maps.join("plane.json"),
        &camera,
        &light,
        FeatureKind::Kd,
        &params,
        10,
    )
    .expect("training frames");
    let model = train(&set, FeatureKind::Kd, &classes, &TrainOptions::default()).expect("train");
    std::fs::create_dir_all(dir).expect("output folder");
    model.write(&dir.join("model.json")).expect("model");
    let multi = Scene::load(&maps.join("multi_planes.json")).expect("multi_planes.json");
    let f = render_view(&multi, &camera, &light, 0.9, 10.0, 1000).expect("view");
    let obs = observe(&f, Some(&light), FeatureKind::Kd, &params).expect("features");
    obs.features
        .write_npy(&dir.join("features.npy"))
        .expect("features.npy");
}

fn run(dir: &Path, calls: usize) {
    let model = SurfaceModel::read(&dir.join("model.json")).expect("model.json");
    let a = surfmap::npy::read(&dir.join("features.npy")).expect("features.npy");
    let features = FeatureImage {
        width: a.shape[1],
        height: a.shape[0],
        channels: a.shape[2],
        data: a.data,
    };
    let clf = Classifier::new(model);
    let mut last = None;
    for _ in 0..calls {
        last = clf
            .posteriors_with(&features, PredictionMode::Lookup)
            .expect("classify")
            .1;
    }
    println!("{last:?}");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1..).unwrap_or_default() {
        [cmd, dir] if cmd == "prepare" => prepare(Path::new(dir)),
        [cmd, dir, n] if cmd == "run" => run(Path::new(dir), n.parse().expect("N")),
        _ => eprintln!("usage: classify_calls prepare DIR | classify_calls run DIR N"),
    }
}
