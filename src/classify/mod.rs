//! Per-pixel surface-type classification (paper 1, section II.E): a multi-class C-SVC with
//! LIBSVM's pairwise-coupled probability outputs ("PWC-PSVM", `-b 1`), trained on feature images
//! ([`train()`]), stored as a model file ([`SurfaceModel`]), and evaluated per pixel either exactly
//! ([`ExactSvm`], the reference) or through the lazily filled feature-space lookup grid
//! ([`LookupGrid`], the default), giving class posteriors per pixel that sum to 1. Also the
//! evaluation against labels ([`Confusion`]) and the class colour pictures ([`palette`]).

mod coupling;
mod evaluate;
mod exact;
pub mod experiment;
mod grid;
mod model;
pub mod palette;
mod posterior;
mod scaling;
mod train;

pub use coupling::{
    couple, couple_fast, couple_observed, sigmoid_predict, stop_tolerance, CouplingScratch,
    MIN_PAIRWISE_PROBABILITY,
};
pub use evaluate::{ClassificationReport, Confusion};
pub use exact::{ExactScratch, ExactSvm, MAX_DIMS};
pub use grid::{GridStats, LookupGrid, DEFAULT_CHECK_TOLERANCE, DEFAULT_KAPPA};
pub use model::{
    HyperParameters, KernelChoice, ParameterSource, SurfaceModel, TrainingSummary, MODEL_FORMAT,
    MODEL_VERSION,
};
pub use posterior::PosteriorImage;
pub use scaling::{FeatureScaling, ScalingChoice};
pub use train::{
    grid_search, resubstitution_accuracy, train, GridSearchResult, PixelClasses, TrainOptions,
    TrainingSet,
};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::features::FeatureImage;

/// Index of the largest value (the first one on ties), as LIBSVM picks the `-b 1` label.
pub fn argmax(p: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in p.iter().enumerate() {
        if *v > p[best] {
            best = i;
        }
    }
    best
}

/// How posteriors are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictionMode {
    /// Every pixel through the full SVM (reference).
    Exact,
    /// Through the lookup grid, with exact fallback (default).
    Lookup,
}

/// A model ready to classify images: the exact evaluator and its lookup grid.
#[derive(Debug)]
pub struct Classifier {
    model: SurfaceModel,
    exact: ExactSvm,
    grid: LookupGrid,
}

impl Classifier {
    /// Prepare a validated model with the default grid.
    pub fn new(model: SurfaceModel) -> Self {
        Self::with_grid(model, DEFAULT_KAPPA, DEFAULT_CHECK_TOLERANCE)
    }

    /// Prepare a model with a grid of cube edge κ kernel lengths and centre-check tolerance.
    pub fn with_grid(model: SurfaceModel, kappa: f64, check_tolerance: f64) -> Self {
        let exact = ExactSvm::new(&model);
        let grid = LookupGrid::new(&exact, kappa, check_tolerance);
        Classifier { model, exact, grid }
    }

    /// The model.
    pub fn model(&self) -> &SurfaceModel {
        &self.model
    }
    /// The exact evaluator.
    pub fn exact(&self) -> &ExactSvm {
        &self.exact
    }
    /// The lookup grid.
    pub fn grid(&self) -> &LookupGrid {
        &self.grid
    }

    /// Check that `features` are of the model's kind (channel count).
    pub fn check_features(&self, features: &FeatureImage) -> Result<()> {
        if features.channels != self.exact.dims() {
            return Err(Error::Model(format!(
                "model is for feature '{}' ({} channels) but the features have {} channels",
                self.model.feature,
                self.exact.dims(),
                features.channels
            )));
        }
        Ok(())
    }

    /// Posteriors of every pixel through the lookup grid (NaN where the feature is undefined).
    pub fn posteriors(&self, features: &FeatureImage) -> Result<PosteriorImage> {
        Ok(self.posteriors_with(features, PredictionMode::Lookup)?.0)
    }

    /// Posteriors with the chosen mode; grid statistics for [`PredictionMode::Lookup`].
    pub fn posteriors_with(
        &self,
        features: &FeatureImage,
        mode: PredictionMode,
    ) -> Result<(PosteriorImage, Option<GridStats>)> {
        let mut post = PosteriorImage::unclassified(0, 0, self.exact.classes());
        let stats = self.posteriors_into(features, mode, &mut post)?;
        Ok((post, stats))
    }

    /// [`Classifier::posteriors_with`] into `out`, reusing its allocation (a stream of frames).
    pub fn posteriors_into(
        &self,
        features: &FeatureImage,
        mode: PredictionMode,
        out: &mut PosteriorImage,
    ) -> Result<Option<GridStats>> {
        self.check_features(features)?;
        Ok(match mode {
            PredictionMode::Lookup => Some(self.grid.posteriors_into(&self.exact, features, out)),
            PredictionMode::Exact => {
                self.posteriors_exact_into(features, out);
                None
            }
        })
    }

    fn posteriors_exact_into(&self, features: &FeatureImage, post: &mut PosteriorImage) {
        let k = self.exact.classes();
        post.reset(features.width, features.height, k);
        post.data.par_chunks_mut(k).enumerate().for_each_init(
            || (self.exact.scratch(), vec![0.0f64; k]),
            |(s, p), (i, out)| {
                let raw = features.pixel(i);
                if raw.iter().all(|v| v.is_finite()) {
                    self.exact.posterior(raw, s, p);
                    for (o, v) in out.iter_mut().zip(p.iter()) {
                        *o = *v as f32;
                    }
                }
            },
        );
    }
}

/// Largest absolute difference between two posterior images over pixels classified in both,
/// and the number of pixels classified in one but not the other.
pub fn max_posterior_deviation(a: &PosteriorImage, b: &PosteriorImage) -> (f64, usize) {
    let k = a.classes;
    let mut max = 0.0f64;
    let mut mismatch = 0;
    for (pa, pb) in a.data.chunks(k).zip(b.data.chunks(k)) {
        match (pa[0].is_finite(), pb[0].is_finite()) {
            (true, true) => {
                for (x, y) in pa.iter().zip(pb) {
                    max = max.max((x - y).abs() as f64);
                }
            }
            (false, false) => {}
            _ => mismatch += 1,
        }
    }
    (max, mismatch)
}
