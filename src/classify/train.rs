//! Training the per-pixel classifier (paper 1, section II.E): samples are every n-th pixel along
//! rows and columns of the training frames (paper: n = 10), the SVM is LIBSVM's C-SVC
//! (one-versus-one, `-b 1` probabilities: per-pair sigmoid from 5-fold cross-validated decision
//! values, Lin–Lin–Weng fit) through the `libsvm-rs` port, and C and γ are chosen by a
//! cross-validated grid search when the user gives none. Features in the units of their kind.
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use libsvm_rs::{KernelType, SvmNode, SvmParameter, SvmProblem, SvmType};
use rayon::prelude::*;

use super::exact::ExactSvm;
use super::model::{HyperParameters, KernelChoice, ParameterSource, SurfaceModel, TrainingSummary};
use super::scaling::{FeatureScaling, ScalingChoice};
use crate::error::{Error, Result};
use crate::features::{FeatureImage, FeatureKind};
use crate::frame::{LabelImage, IGNORE_LABEL};

/// Labelled feature vectors, flat (`dims` values per sample).
#[derive(Debug, Clone, Default)]
pub struct TrainingSet {
    /// Channels per sample.
    pub dims: usize,
    /// `dims × len` feature values.
    pub features: Vec<f64>,
    /// Class index per sample.
    pub labels: Vec<usize>,
}

/// Where a training frame's classes come from.
#[derive(Debug, Clone, Copy)]
pub enum PixelClasses<'a> {
    /// Every pixel with a defined feature is this class (`DIR:CLASS`).
    All(usize),
    /// Per-pixel labels (`labels.png`; 255 and indices ≥ K are ignored).
    Labels(&'a LabelImage),
}

impl TrainingSet {
    /// An empty set of `dims`-channel samples.
    pub fn new(dims: usize) -> Self {
        TrainingSet {
            dims,
            ..Default::default()
        }
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.labels.len()
    }
    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
    /// Sample `i`.
    pub fn sample(&self, i: usize) -> &[f64] {
        &self.features[i * self.dims..(i + 1) * self.dims]
    }
    /// Add one sample.
    pub fn push(&mut self, x: &[f64], class: usize) {
        self.features.extend_from_slice(&x[..self.dims]);
        self.labels.push(class);
    }
    /// Samples per class for `k` classes.
    pub fn counts(&self, k: usize) -> Vec<usize> {
        let mut c = vec![0; k];
        for &l in &self.labels {
            if l < k {
                c[l] += 1;
            }
        }
        c
    }

    /// Add every `stride`-th pixel along rows and columns (u, v multiples of `stride`) whose
    /// feature is defined and whose class is known; returns how many were added.
    pub fn add_frame(
        &mut self,
        features: &FeatureImage,
        classes: PixelClasses<'_>,
        class_count: usize,
        stride: usize,
    ) -> usize {
        let stride = stride.max(1);
        let before = self.len();
        let mut x = [0.0f64; 8];
        for v in (0..features.height).step_by(stride) {
            for u in (0..features.width).step_by(stride) {
                let i = v * features.width + u;
                if !features.is_defined(i) {
                    continue;
                }
                let class = match classes {
                    PixelClasses::All(c) => c,
                    PixelClasses::Labels(l) => {
                        let c = l.data[i];
                        if c == IGNORE_LABEL || c as usize >= class_count {
                            continue;
                        }
                        c as usize
                    }
                };
                for (d, f) in features.pixel(i).iter().enumerate() {
                    x[d] = *f as f64;
                }
                self.push(&x, class);
            }
        }
        self.len() - before
    }
}

/// Training options (`surfmap train` flags).
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Kernel.
    pub kernel: KernelChoice,
    /// C; chosen by grid search when `None`.
    pub c: Option<f64>,
    /// γ; chosen by grid search when `None` (RBF only).
    pub gamma: Option<f64>,
    /// Feature scaling (paper: none).
    pub scaling: ScalingChoice,
    /// Largest number of samples the grid search cross-validates on (stratified subset).
    pub search_samples: usize,
    /// Folds of the grid search.
    pub folds: usize,
    /// Pixel stride recorded in the model.
    pub stride: usize,
    /// Training frames recorded in the model.
    pub frames: Vec<String>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            kernel: KernelChoice::Rbf,
            c: None,
            gamma: None,
            scaling: ScalingChoice::None,
            search_samples: 1200,
            folds: 5,
            stride: 10,
            frames: vec![],
        }
    }
}

fn to_nodes(x: &[f64]) -> Vec<SvmNode> {
    x.iter()
        .enumerate()
        .map(|(d, &value)| SvmNode {
            index: d as i32 + 1,
            value,
        })
        .collect()
}

fn parameters(kernel: KernelChoice, c: f64, gamma: f64, probability: bool) -> SvmParameter {
    SvmParameter {
        svm_type: SvmType::CSvc,
        kernel_type: match kernel {
            KernelChoice::Rbf => KernelType::Rbf,
            KernelChoice::Linear => KernelType::Linear,
        },
        gamma,
        c,
        cache_size: 200.0,
        probability,
        ..Default::default()
    }
}

/// The result of the hyper-parameter search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSearchResult {
    /// Chosen C.
    pub c: f64,
    /// Chosen γ.
    pub gamma: f64,
    /// Its cross-validated accuracy (fraction).
    pub cv_accuracy: f64,
    /// Samples used.
    pub samples: usize,
}

/// Cross-validated grid search over C ∈ 2^{−1,1,…,9} and γ ∈ γ₀ · 2^{−2,0,…,8}, with
/// γ₀ = 1 / (dims · mean channel variance) of the (scaled) data; fixed C or γ are not searched.
/// Folds are deterministic (sample i of each class goes to fold i mod `folds`); ties go to the
/// smaller C, then the smaller γ. Rows of `x` are already scaled.
pub fn grid_search(
    x: &[Vec<SvmNode>],
    labels: &[usize],
    kernel: KernelChoice,
    fixed_c: Option<f64>,
    fixed_gamma: Option<f64>,
    folds: usize,
) -> GridSearchResult {
    let dims = x.first().map_or(1, |r| r.len()).max(1);
    let n = x.len() as f64;
    let mut var_sum = 0.0;
    for d in 0..dims {
        let mean = x.iter().map(|r| r[d].value).sum::<f64>() / n;
        var_sum += x.iter().map(|r| (r[d].value - mean).powi(2)).sum::<f64>() / n;
    }
    let gamma0 = if var_sum > 0.0 { 1.0 / var_sum } else { 1.0 };
    let cs: Vec<f64> = match fixed_c {
        Some(c) => vec![c],
        None => (-1..=9).step_by(2).map(|e| 2f64.powi(e)).collect(),
    };
    let gammas: Vec<f64> = match (kernel, fixed_gamma) {
        (KernelChoice::Linear, _) => vec![0.0],
        (_, Some(g)) => vec![g],
        _ => (-2..=8).step_by(2).map(|e| gamma0 * 2f64.powi(e)).collect(),
    };
    // fold of each sample: the i-th sample of its class goes to fold i mod folds
    let mut seen = vec![0usize; labels.iter().max().map_or(1, |m| m + 1)];
    let fold: Vec<usize> = labels
        .iter()
        .map(|&l| {
            seen[l] += 1;
            (seen[l] - 1) % folds
        })
        .collect();
    let combos: Vec<(f64, f64)> = cs
        .iter()
        .flat_map(|&c| gammas.iter().map(move |&g| (c, g)))
        .collect();
    let scores: Vec<f64> = combos
        .par_iter()
        .map(|&(c, g)| {
            let param = parameters(kernel, c, g, false);
            let mut correct = 0usize;
            for f in 0..folds {
                let mut prob = SvmProblem {
                    labels: vec![],
                    instances: vec![],
                };
                for (i, row) in x.iter().enumerate() {
                    if fold[i] != f {
                        prob.labels.push(labels[i] as f64);
                        prob.instances.push(row.clone());
                    }
                }
                if prob.labels.is_empty() {
                    continue;
                }
                let m = libsvm_rs::train::svm_train(&prob, &param);
                for (i, row) in x.iter().enumerate() {
                    if fold[i] == f && libsvm_rs::predict::predict(&m, row) as usize == labels[i] {
                        correct += 1;
                    }
                }
            }
            correct as f64 / x.len() as f64
        })
        .collect();
    let mut best = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > scores[best] + 1e-12 {
            best = i;
        }
    }
    GridSearchResult {
        c: combos[best].0,
        gamma: combos[best].1,
        cv_accuracy: scores[best],
        samples: x.len(),
    }
}

/// A stratified, deterministic subset of at most `max` sample indices (every m-th per class).
fn stratified_subset(labels: &[usize], k: usize, max: usize) -> Vec<usize> {
    if labels.len() <= max {
        return (0..labels.len()).collect();
    }
    let step = labels.len().div_ceil(max);
    let mut seen = vec![0usize; k];
    let mut out = vec![];
    for (i, &l) in labels.iter().enumerate() {
        if seen[l].is_multiple_of(step) {
            out.push(i);
        }
        seen[l] += 1;
    }
    out
}

/// Train a model on `set` for `classes` with `options`. Errors: no samples, a class without
/// samples, bad C/γ.
pub fn train(
    set: &TrainingSet,
    feature: FeatureKind,
    classes: &[String],
    options: &TrainOptions,
) -> Result<SurfaceModel> {
    let k = classes.len();
    if k < 2 {
        return Err(Error::InvalidInput(format!(
            "need at least two classes to train, got {k}"
        )));
    }
    if set.dims != feature.channels() {
        return Err(Error::InvalidInput(format!(
            "training samples have {} channels but feature {feature} has {}",
            set.dims,
            feature.channels()
        )));
    }
    if set.is_empty() {
        return Err(Error::InvalidInput(
            "no training pixels: the training frames have no pixel with depth, a defined feature and a class".into(),
        ));
    }
    let counts = set.counts(k);
    if let Some(missing) = counts.iter().position(|&c| c == 0) {
        return Err(Error::InvalidInput(format!(
            "class '{}' has no training pixels (give a frame DIR:{} or labels for it)",
            classes[missing], classes[missing]
        )));
    }
    for (name, v) in [("C", options.c), ("gamma", options.gamma)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidInput(format!(
                    "{name} = {v} must be positive"
                )));
            }
        }
    }
    libsvm_rs::set_quiet(true);
    let scaling = FeatureScaling::fit(options.scaling, &set.features, set.dims);
    let rows: Vec<Vec<SvmNode>> = set
        .features
        .chunks_exact(set.dims)
        .map(|x| {
            let mut v = x.to_vec();
            scaling.apply(&mut v);
            to_nodes(&v)
        })
        .collect();
    let need_search =
        options.c.is_none() || (options.kernel == KernelChoice::Rbf && options.gamma.is_none());
    let (c, gamma, source) = if need_search {
        let subset = stratified_subset(
            &set.labels,
            k,
            options.search_samples.max(k * options.folds),
        );
        let xs: Vec<Vec<SvmNode>> = subset.iter().map(|&i| rows[i].clone()).collect();
        let ls: Vec<usize> = subset.iter().map(|&i| set.labels[i]).collect();
        let r = grid_search(
            &xs,
            &ls,
            options.kernel,
            options.c,
            options.gamma,
            options.folds,
        );
        (
            r.c,
            r.gamma,
            ParameterSource::GridSearch {
                cv_accuracy: r.cv_accuracy,
                folds: options.folds,
                samples: r.samples,
            },
        )
    } else {
        (
            options.c.unwrap_or(1.0),
            options.gamma.unwrap_or(0.0),
            ParameterSource::User,
        )
    };
    let gamma = if options.kernel == KernelChoice::Linear {
        0.0
    } else {
        gamma
    };
    let problem = SvmProblem {
        labels: set.labels.iter().map(|&l| l as f64).collect(),
        instances: rows,
    };
    let svm = libsvm_rs::train::svm_train(&problem, &parameters(options.kernel, c, gamma, true));
    let mut model = SurfaceModel {
        feature,
        classes: classes.to_vec(),
        scaling,
        hyper: HyperParameters {
            kernel: options.kernel,
            c,
            gamma,
            source,
        },
        training: TrainingSummary {
            samples_per_class: counts,
            stride: options.stride,
            resubstitution_accuracy: None,
            frames: options.frames.clone(),
        },
        image_size: None,
        svm,
    };
    model
        .validate()
        .map_err(|m| Error::Model(format!("training produced an unusable model: {m}")))?;
    model.training.resubstitution_accuracy = Some(resubstitution_accuracy(&model, set));
    Ok(model)
}

/// Fraction of `set` the model's most probable class gets right.
pub fn resubstitution_accuracy(model: &SurfaceModel, set: &TrainingSet) -> f64 {
    let exact = ExactSvm::new(model);
    let correct: usize = (0..set.len())
        .into_par_iter()
        .map_init(
            || {
                (
                    exact.scratch(),
                    vec![0.0; exact.classes()],
                    vec![0f32; set.dims],
                )
            },
            |(s, p, raw), i| {
                for (r, v) in raw.iter_mut().zip(set.sample(i)) {
                    *r = *v as f32;
                }
                exact.posterior(raw, s, p);
                let best = super::argmax(p);
                usize::from(best == set.labels[i])
            },
        )
        .sum();
    correct as f64 / set.len().max(1) as f64
}
