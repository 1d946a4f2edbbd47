//! The single-view core: one RGB-D observation to per-pixel class posteriors (DESIGN.md). Every
//! caller (classify, train, fuse, the planner's predictions, the simulator's checks) uses this
//! module; nothing copies it. One pass computes the frame's points, PCA normals and K_d
//! ([`SurfaceSamples`], paper 1 eqs. 10–12), the feature image of the model's kind (K_d, RGB or
//! a*b*, eqs. 13–16) restricted to pixels with a surface point (a pixel without depth is
//! unclassified for every kind, as the paper crops regions without depth), and then the SVM
//! posteriors (section II.E). Points in the camera optical frame, metres.

use rayon::prelude::*;

use crate::classify::{Classifier, GridStats, PosteriorImage, PredictionMode};
use crate::error::{Error, Result};
use crate::features::{FeatureImage, FeatureKind, FeatureParams, SurfaceSampler, SurfaceSamples};
use crate::frame::Frame;
use crate::reflectance::LightSource;

/// The features of one frame: the geometry pass and the feature image of one kind.
#[derive(Debug, Clone)]
pub struct Observation {
    /// Points, normals and K_d (when the light is known), one pass.
    pub samples: SurfaceSamples,
    /// The feature image of the requested kind, NaN where undefined or without depth.
    pub features: FeatureImage,
}

/// One analysed frame: geometry, features and per-pixel posteriors.
#[derive(Debug, Clone)]
pub struct SingleView {
    /// Points, normals and K_d of the frame.
    pub samples: SurfaceSamples,
    /// The model's feature image.
    pub features: FeatureImage,
    /// Class posteriors per pixel (NaN = unclassified), summing to 1.
    pub posteriors: PosteriorImage,
}

/// Points, normals, K_d and the feature image of `kind` for `frame`. K_d needs `light`.
pub fn observe(
    frame: &Frame,
    light: Option<&LightSource>,
    kind: FeatureKind,
    params: &FeatureParams,
) -> Result<Observation> {
    check_observable(frame, light, kind)?;
    let samples = SurfaceSamples::compute(frame, light, params);
    let mut features = FeatureImage::nan(0, 0, 0);
    feature_into(&samples, frame, kind, &mut features)?;
    Ok(Observation { samples, features })
}

/// Check that features of `kind` can be computed for `frame` with `light`.
fn check_observable(frame: &Frame, light: Option<&LightSource>, kind: FeatureKind) -> Result<()> {
    frame.check_sizes()?;
    if kind.needs_light() && light.is_none() {
        return Err(Error::InvalidInput(format!(
            "feature {kind} needs the light position: calibrate it with `surfmap calibrate` and pass --light light.json"
        )));
    }
    Ok(())
}

/// Check that `frame` can be classified by `classifier` with `light`.
fn check_frame(frame: &Frame, light: Option<&LightSource>, classifier: &Classifier) -> Result<()> {
    let model = classifier.model();
    if model.feature.needs_light() && light.is_none() {
        return Err(Error::Model(format!(
            "the model classifies feature '{}', which needs the light position (--light light.json)",
            model.feature
        )));
    }
    model.check_frame_size(frame.width(), frame.height())
}

/// Analyse one frame with the default feature parameters and the lookup grid: points, normals,
/// K_d and per-pixel posteriors.
pub fn analyse(
    frame: &Frame,
    light: Option<&LightSource>,
    classifier: &Classifier,
) -> Result<SingleView> {
    Ok(analyse_with(
        frame,
        light,
        classifier,
        &FeatureParams::default(),
        PredictionMode::Lookup,
    )?
    .0)
}

/// The single-view core for a stream of frames (a robot's loop, a log): the same computation as
/// [`analyse_with`], but the geometry pass, the feature image and the posteriors are written
/// into the buffers of the previous frame instead of fresh allocations (about 7 MB a 640×480
/// frame, page-faulted in anew every time otherwise).
#[derive(Debug, Clone)]
pub struct SingleViewAnalyser {
    sampler: SurfaceSampler,
}

impl Default for SingleViewAnalyser {
    /// The analyser of [`analyse`]: default feature parameters.
    fn default() -> Self {
        Self::new(FeatureParams::default())
    }
}

impl SingleViewAnalyser {
    /// An analyser with feature parameters `params`.
    pub fn new(params: FeatureParams) -> Self {
        SingleViewAnalyser {
            sampler: SurfaceSampler::new(params),
        }
    }

    /// Analyse `frame` into `out` (reusing its buffers); grid statistics for the lookup mode.
    /// On error `out` holds no meaningful result.
    pub fn analyse_into(
        &mut self,
        frame: &Frame,
        light: Option<&LightSource>,
        classifier: &Classifier,
        mode: PredictionMode,
        out: &mut SingleView,
    ) -> Result<Option<GridStats>> {
        check_frame(frame, light, classifier)?;
        let kind = classifier.model().feature;
        check_observable(frame, light, kind)?;
        self.sampler.sample_into(frame, light, &mut out.samples);
        feature_into(&out.samples, frame, kind, &mut out.features)?;
        classifier.posteriors_into(&out.features, mode, &mut out.posteriors)
    }
}

impl SingleView {
    /// An empty view, to be filled by [`SingleViewAnalyser::analyse_into`].
    pub fn empty() -> Self {
        SingleView {
            samples: SurfaceSamples::default(),
            features: FeatureImage::nan(0, 0, 0),
            posteriors: PosteriorImage::unclassified(0, 0, 0),
        }
    }
}

/// The feature image of `kind` into `out`, NaN wherever the pixel has no surface point.
fn feature_into(
    samples: &SurfaceSamples,
    frame: &Frame,
    kind: FeatureKind,
    out: &mut FeatureImage,
) -> Result<()> {
    match (kind, &samples.kd) {
        (FeatureKind::Kd, Some(kd)) => {
            (out.width, out.height, out.channels) = (kd.width, kd.height, kd.channels);
            out.data.resize(kd.data.len(), f32::NAN);
            out.data.copy_from_slice(&kd.data);
        }
        _ => *out = samples.feature(frame, kind)?,
    }
    let c = out.channels;
    out.data
        .par_chunks_mut(c)
        .enumerate()
        .filter(|(i, _)| samples.point(*i).is_none())
        .for_each(|(_, px)| px.iter_mut().for_each(|v| *v = f32::NAN));
    Ok(())
}

/// [`analyse`] with explicit feature parameters and prediction mode; grid statistics for the
/// lookup mode.
pub fn analyse_with(
    frame: &Frame,
    light: Option<&LightSource>,
    classifier: &Classifier,
    params: &FeatureParams,
    mode: PredictionMode,
) -> Result<(SingleView, Option<GridStats>)> {
    let mut view = SingleView::empty();
    let stats =
        SingleViewAnalyser::new(*params).analyse_into(frame, light, classifier, mode, &mut view)?;
    Ok((view, stats))
}
