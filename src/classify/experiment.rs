//! Paper 1's two experiments (section III) on the built-in simulator. Experiment 1: one
//! single-surface training frame per class at 500 mm and 0° incidence, three test samples per
//! class between 500–1000 mm and 0–45°, accuracy per frame for RGB, a*b* and K_d classifiers
//! (Table I). Experiment 2: the same classifiers on scenes with several surface types on two or
//! three planes (`maps/multi_planes.json`), confusion matrices (Table II) and average accuracies
//! over more viewpoints (Table III). Every number is measured here; the per-sample accuracies
//! against distance and incidence are also the observation model the planner can use. The light
//! position is the simulator's (a calibrated light, as in the paper).

#![allow(clippy::needless_range_loop)] // class-indexed tables

use std::path::Path;

use serde::Serialize;

use super::{train, Classifier, Confusion, PixelClasses, TrainOptions, TrainingSet};
use crate::error::{Error, Result};
use crate::features::{FeatureKind, FeatureParams};
use crate::frame::{CameraIntrinsics, Frame};
use crate::reflectance::LightSource;
use crate::sim::{self, render::RenderOptions, scene::Scene};

/// The three feature kinds of the paper, in Table I's column order.
pub const FEATURES: [FeatureKind; 3] = [FeatureKind::Rgb, FeatureKind::Ab, FeatureKind::Kd];

/// Settings of the experiments.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Training pixel stride (paper: 10).
    pub stride: usize,
    /// Light position in the camera optical frame, metres.
    pub light: LightSource,
    /// Base seed of the sensor noise.
    pub seed: u64,
    /// Fixed C (grid search when `None`).
    pub c: Option<f64>,
    /// Fixed γ (grid search when `None`).
    pub gamma: Option<f64>,
    /// Test samples of Experiment 1 as (distance mm, incidence degrees).
    pub samples: Vec<(f64, f64)>,
    /// Viewpoints of Experiment 2 as (distance mm, incidence degrees); the first is Table II's.
    pub multi_views: Vec<(f64, f64)>,
}

impl Default for ExperimentOptions {
    fn default() -> Self {
        let l = sim::render::DEFAULT_LIGHT_OFFSET_M;
        ExperimentOptions {
            width: 640,
            height: 480,
            focal_px: 525.0,
            stride: 10,
            light: LightSource::at(l[0], l[1], l[2]),
            seed: 1,
            c: None,
            gamma: None,
            samples: vec![(650.0, 15.0), (800.0, 30.0), (1000.0, 45.0)],
            multi_views: vec![(900.0, 10.0), (800.0, 20.0), (1000.0, 30.0), (1100.0, 5.0)],
        }
    }
}

/// Accuracy of one frame for the three feature kinds.
#[derive(Debug, Clone, Serialize)]
pub struct FrameResult {
    /// Class of the single-surface frame.
    pub class: String,
    /// "Training" or "Sample n".
    pub sample: String,
    /// Camera distance to the view target, mm.
    pub distance_mm: f64,
    /// Incidence of the centre ray on the surface, degrees.
    pub incidence_deg: f64,
    /// Classified pixels (K_d).
    pub pixels: u64,
    /// Accuracy (fraction of classified pixels) for RGB, a*b*, K_d.
    pub accuracy: [Option<f64>; 3],
    /// Coverage (fraction of labelled pixels that were classified) for RGB, a*b*, K_d.
    pub coverage: [Option<f64>; 3],
}

/// A trained classifier's summary.
#[derive(Debug, Clone, Serialize)]
pub struct ModelSummary {
    /// Feature kind.
    pub feature: FeatureKind,
    /// C.
    pub c: f64,
    /// γ.
    pub gamma: f64,
    /// Support vectors.
    pub support_vectors: usize,
    /// Resubstitution accuracy (fraction).
    pub resubstitution_accuracy: Option<f64>,
}

/// Experiment 2 for one feature kind.
#[derive(Debug, Clone, Serialize)]
pub struct MultiResult {
    /// Feature kind.
    pub feature: FeatureKind,
    /// Confusion matrix of the first view (Table II), rows = truth.
    pub confusion: Vec<Vec<u64>>,
    /// Per-class accuracy of the first view.
    pub per_class: Vec<Option<f64>>,
    /// Overall accuracy of the first view.
    pub accuracy: Option<f64>,
    /// Coverage (classified / labelled pixels) of the first view.
    pub coverage: Option<f64>,
    /// Per-class accuracy averaged over the other views (Table III).
    pub average_per_class: Vec<Option<f64>>,
    /// Overall accuracy averaged over the other views (Table III).
    pub average_accuracy: Option<f64>,
    /// Coverage averaged over the other views.
    pub average_coverage: Option<f64>,
    /// Overall accuracy of every view.
    pub view_accuracy: Vec<Option<f64>>,
}

/// All measured results.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentResults {
    /// Class names.
    pub classes: Vec<String>,
    /// Image size.
    pub image_size: [u32; 2],
    /// Training stride.
    pub stride: usize,
    /// Classifiers (RGB, a*b*, K_d).
    pub models: Vec<ModelSummary>,
    /// Experiment 1 rows (Table I).
    pub experiment1: Vec<FrameResult>,
    /// Experiment 1 mean test-sample accuracy per feature (RGB, a*b*, K_d).
    pub experiment1_mean: [Option<f64>; 3],
    /// Experiment 1 mean test-sample coverage per feature (RGB, a*b*, K_d).
    pub experiment1_mean_coverage: [Option<f64>; 3],
    /// Experiment 2 per feature.
    pub experiment2: Vec<MultiResult>,
    /// Experiment 2 viewpoints (distance mm, incidence degrees).
    pub experiment2_views: Vec<(f64, f64)>,
}

fn render(
    scene: &Scene,
    o: &ExperimentOptions,
    distance_mm: f64,
    tilt_deg: f64,
    seed: u64,
) -> Result<Frame> {
    let camera = CameraIntrinsics::centred(o.width, o.height, o.focal_px);
    render_view(scene, &camera, &o.light, distance_mm * 1e-3, tilt_deg, seed)
}

/// A frame of `scene` as the experiments render it: `camera` placed by [`sim::camera_at_view`]
/// `distance_m` metres from the scene's view point at `tilt_deg` degrees of incidence, `light` in
/// the camera optical frame (metres), default render options with sensor-noise seed `seed`.
pub fn render_view(
    scene: &Scene,
    camera: &CameraIntrinsics,
    light: &LightSource,
    distance_m: f64,
    tilt_deg: f64,
    seed: u64,
) -> Result<Frame> {
    let pose = sim::camera_at_view(scene.view(), distance_m, tilt_deg)?;
    let options = RenderOptions::default().with_seed(seed);
    Ok(sim::render(scene, camera, &pose, light, &options).frame)
}

/// The scene file `plane` (`maps/plane.json`) with every surface of class index `class`.
pub fn single_class_scene(plane: &Path, class: usize) -> Result<Scene> {
    let mut scene = Scene::load(plane)?;
    scene.set_single_class(class as u8)?;
    Ok(scene)
}

/// Experiment 1's training set of one feature kind: for each class of the scene file `plane`
/// (`maps/plane.json`), the plane all of that class ([`single_class_scene`]) rendered by
/// [`render_view`] at 0.5 m and 0° with noise seed class + 1 (the seeds [`run`] uses with the
/// default [`ExperimentOptions::seed`]), its `kind` features (computed with `params`, `light`
/// known) added with class `PixelClasses::All(class)` every `stride`-th pixel. Benches, tests
/// and examples train their K_d model on it.
pub fn single_class_training_set(
    plane: &Path,
    camera: &CameraIntrinsics,
    light: &LightSource,
    kind: FeatureKind,
    params: &FeatureParams,
    stride: usize,
) -> Result<TrainingSet> {
    let classes = Scene::load(plane)?.class_names().len();
    let mut set = TrainingSet::new(kind.channels());
    for class in 0..classes {
        let scene = single_class_scene(plane, class)?;
        let frame = render_view(&scene, camera, light, 0.5, 0.0, class as u64 + 1)?;
        let obs = crate::single_view::observe(&frame, Some(light), kind, params)?;
        set.add_frame(&obs.features, PixelClasses::All(class), classes, stride);
    }
    Ok(set)
}

/// Fraction of labelled pixels that got a prediction.
fn coverage(c: &Confusion) -> Option<f64> {
    let labelled = c.total() + c.unclassified;
    (labelled > 0).then(|| c.total() as f64 / labelled as f64)
}

fn mean(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let xs: Vec<f64> = v.flatten().collect();
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Run both experiments with the scenes in `maps` (`plane.json`, `multi_planes.json`);
/// `progress` receives one line per step.
pub fn run(
    maps: &Path,
    o: &ExperimentOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResults> {
    let plane = maps.join("plane.json");
    let multi = Scene::load(&maps.join("multi_planes.json"))?;
    let classes: Vec<String> = multi.class_names().to_vec();
    let plane_classes = Scene::load(&plane)?.class_names().to_vec();
    if plane_classes != classes {
        return Err(Error::invalid_file(
            &plane,
            format!("classes {plane_classes:?} differ from multi_planes.json's {classes:?}"),
        ));
    }
    let k = classes.len();
    let params = FeatureParams::default();
    let light = Some(&o.light);
    // training frames: 500 mm, 0°
    let mut training = Vec::with_capacity(k);
    let mut tests = Vec::with_capacity(k);
    for c in 0..k {
        let scene = single_class_scene(&plane, c)?;
        training.push(render(&scene, o, 500.0, 0.0, o.seed + c as u64)?);
        let mut samples = vec![];
        for (s, &(d, t)) in o.samples.iter().enumerate() {
            samples.push(render(&scene, o, d, t, o.seed + 100 + (c * 10 + s) as u64)?);
        }
        tests.push(samples);
        progress(&format!("rendered {} training and test frames", classes[c]));
    }
    let mut models = vec![];
    let mut classifiers = vec![];
    for kind in FEATURES {
        let mut set = TrainingSet::new(kind.channels());
        for (c, frame) in training.iter().enumerate() {
            let obs = crate::single_view::observe(frame, light, kind, &params)?;
            set.add_frame(&obs.features, PixelClasses::All(c), k, o.stride);
        }
        let opts = TrainOptions {
            c: o.c,
            gamma: o.gamma,
            stride: o.stride,
            frames: classes
                .iter()
                .map(|c| format!("sim:plane:{c}:500mm:0deg"))
                .collect(),
            ..Default::default()
        };
        let mut model = train(&set, kind, &classes, &opts)?;
        model.image_size = Some([o.width, o.height]);
        models.push(ModelSummary {
            feature: kind,
            c: model.hyper.c,
            gamma: model.hyper.gamma,
            support_vectors: model.svm.sv.len(),
            resubstitution_accuracy: model.training.resubstitution_accuracy,
        });
        progress(&format!(
            "trained {kind}: C = {}, gamma = {:.4}, {} SVs, resubstitution {:.2} %",
            model.hyper.c,
            model.hyper.gamma,
            model.svm.sv.len(),
            model.training.resubstitution_accuracy.unwrap_or(f64::NAN) * 100.0
        ));
        classifiers.push(Classifier::new(model));
    }
    type Scores = ([Option<f64>; 3], [Option<f64>; 3], u64, Vec<Confusion>);
    let accuracy_of = |frame: &Frame| -> Result<Scores> {
        let mut acc = [None; 3];
        let mut cov = [None; 3];
        let mut pixels = 0;
        let mut confusions = vec![];
        for (f, clf) in classifiers.iter().enumerate() {
            let view = crate::single_view::analyse(frame, light, clf)?;
            let truth = frame
                .labels
                .as_ref()
                .ok_or_else(|| Error::InvalidInput("simulated frame has no labels".into()))?;
            let c = Confusion::from_images(&view.posteriors, truth);
            acc[f] = c.accuracy();
            cov[f] = coverage(&c);
            pixels = c.total();
            confusions.push(c);
        }
        Ok((acc, cov, pixels, confusions))
    };
    let mut experiment1 = vec![];
    for c in 0..k {
        let (acc, cov, pixels, _) = accuracy_of(&training[c])?;
        experiment1.push(FrameResult {
            class: classes[c].clone(),
            sample: "Training".into(),
            distance_mm: 500.0,
            incidence_deg: 0.0,
            pixels,
            accuracy: acc,
            coverage: cov,
        });
        for (s, frame) in tests[c].iter().enumerate() {
            let (acc, cov, pixels, _) = accuracy_of(frame)?;
            experiment1.push(FrameResult {
                class: classes[c].clone(),
                sample: format!("Sample {}", s + 1),
                distance_mm: o.samples[s].0,
                incidence_deg: o.samples[s].1,
                pixels,
                accuracy: acc,
                coverage: cov,
            });
        }
        progress(&format!("experiment 1: classified {}", classes[c]));
    }
    let experiment1_mean = [0, 1, 2].map(|f| {
        mean(
            experiment1
                .iter()
                .filter(|r| r.sample != "Training")
                .map(|r| r.accuracy[f]),
        )
    });
    let experiment1_mean_coverage = [0, 1, 2].map(|f| {
        mean(
            experiment1
                .iter()
                .filter(|r| r.sample != "Training")
                .map(|r| r.coverage[f]),
        )
    });
    // Experiment 2
    let mut per_view: Vec<Vec<Confusion>> = vec![];
    for (v, &(d, t)) in o.multi_views.iter().enumerate() {
        let frame = render(&multi, o, d, t, o.seed + 1000 + v as u64)?;
        per_view.push(accuracy_of(&frame)?.3);
        progress(&format!("experiment 2: view {} ({d} mm, {t}°)", v + 1));
    }
    let experiment2 = FEATURES
        .iter()
        .enumerate()
        .map(|(f, &feature)| {
            let first = &per_view[0][f];
            let rest = &per_view[1..];
            MultiResult {
                feature,
                confusion: first.rows(),
                per_class: first.per_class(),
                accuracy: first.accuracy(),
                coverage: coverage(first),
                average_per_class: (0..k)
                    .map(|c| mean(rest.iter().map(|v| v[f].per_class()[c])))
                    .collect(),
                average_accuracy: mean(rest.iter().map(|v| v[f].accuracy())),
                average_coverage: mean(rest.iter().map(|v| coverage(&v[f]))),
                view_accuracy: per_view.iter().map(|v| v[f].accuracy()).collect(),
            }
        })
        .collect();
    Ok(ExperimentResults {
        classes,
        image_size: [o.width, o.height],
        stride: o.stride,
        models,
        experiment1,
        experiment1_mean,
        experiment1_mean_coverage,
        experiment2,
        experiment2_views: o.multi_views.clone(),
    })
}

fn pct(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |x| format!("{:.2}%", x * 100.0))
}

/// The tables as Markdown (Table I, II, III analogues).
pub fn markdown(r: &ExperimentResults) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "Simulator, {}x{} px, training stride {}. Classifiers: {}.\n\n",
        r.image_size[0],
        r.image_size[1],
        r.stride,
        r.models
            .iter()
            .map(|m| format!(
                "{} (C = {}, γ = {:.4}, {} SVs, resubstitution {})",
                m.feature,
                m.c,
                m.gamma,
                m.support_vectors,
                pct(m.resubstitution_accuracy)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    ));
    s.push_str("**Table I analogue — Experiment 1 (single surfaces), accuracy**\n\n");
    s.push_str(
        "Accuracy over the classified pixels; coverage = classified / labelled pixels (RGB and \
         a*b* need depth, K_d also a lit, unsaturated pixel bright enough to measure).\n\n",
    );
    s.push_str("| Surface | Sample | Distance | Incidence | RGB | a*b* | K_d | coverage RGB | coverage a*b* | coverage K_d |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for row in &r.experiment1 {
        s.push_str(&format!(
            "| {} | {} | {:.0} mm | {:.0}° | {} | {} | {} | {} | {} | {} |\n",
            row.class,
            row.sample,
            row.distance_mm,
            row.incidence_deg,
            pct(row.accuracy[0]),
            pct(row.accuracy[1]),
            pct(row.accuracy[2]),
            pct(row.coverage[0]),
            pct(row.coverage[1]),
            pct(row.coverage[2])
        ));
    }
    s.push_str(&format!(
        "| **Mean of test samples** | | | | {} | {} | {} | {} | {} | {} |\n\n",
        pct(r.experiment1_mean[0]),
        pct(r.experiment1_mean[1]),
        pct(r.experiment1_mean[2]),
        pct(r.experiment1_mean_coverage[0]),
        pct(r.experiment1_mean_coverage[1]),
        pct(r.experiment1_mean_coverage[2])
    ));
    let (d0, t0) = r.experiment2_views[0];
    s.push_str(&format!(
        "**Table II analogue — Experiment 2 (multi_planes, {d0:.0} mm, {t0:.0}°), confusion matrices (rows = truth)**\n\n"
    ));
    for m in &r.experiment2 {
        s.push_str(&format!(
            "Confusion matrix: {}\n\n| | {} | Acc |\n|---|{}---|\n",
            m.feature,
            r.classes.join(" | "),
            "---|".repeat(r.classes.len())
        ));
        for (c, row) in m.confusion.iter().enumerate() {
            s.push_str(&format!(
                "| {} | {} | {} |\n",
                r.classes[c],
                row.iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(" | "),
                pct(m.per_class[c])
            ));
        }
        s.push_str(&format!(
            "\nOverall: {} (coverage {})\n\n",
            pct(m.accuracy),
            pct(m.coverage)
        ));
    }
    let others: Vec<String> = r.experiment2_views[1..]
        .iter()
        .map(|(d, t)| format!("{d:.0} mm/{t:.0}°"))
        .collect();
    s.push_str(&format!(
        "**Table III analogue — average over {} more views ({})**\n\n| | RGB | a*b* | K_d |\n|---|---|---|---|\n",
        others.len(),
        others.join(", ")
    ));
    for (c, name) in r.classes.iter().enumerate() {
        s.push_str(&format!(
            "| Average {name} accuracy | {} |\n",
            r.experiment2
                .iter()
                .map(|m| pct(m.average_per_class[c]))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
    }
    s.push_str(&format!(
        "| Overall accuracy | {} |\n",
        r.experiment2
            .iter()
            .map(|m| pct(m.average_accuracy))
            .collect::<Vec<_>>()
            .join(" | ")
    ));
    s.push_str(&format!(
        "| Coverage | {} |\n",
        r.experiment2
            .iter()
            .map(|m| pct(m.average_coverage))
            .collect::<Vec<_>>()
            .join(" | ")
    ));
    s
}
