//! The single-view core: one RGB-D observation to per-pixel class posteriors (DESIGN.md). Every
//! caller (classify, train, fuse, the planner's predictions, the simulator's checks) uses this
//! module; nothing copies it. One pass computes the frame's points, PCA normals and K_d
//! ([`SurfaceSamples`], paper 1 eqs. 10–12), the feature image of the model's kind (K_d, RGB or
//! a*b*, eqs. 13–16) restricted to pixels with a surface point (a pixel without depth is
//! unclassified for every kind, as the paper crops regions without depth), and then the SVM
//! posteriors (section II.E). Points in the camera optical frame, metres.

use crate::classify::{Classifier, GridStats, PosteriorImage, PredictionMode};
use crate::error::{Error, Result};
use crate::features::{FeatureImage, FeatureKind, FeatureParams, SurfaceSamples};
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
    frame.check_sizes()?;
    if kind.needs_light() && light.is_none() {
        return Err(Error::InvalidInput(format!(
            "feature {kind} needs the light position: calibrate it with `surfmap calibrate` and pass --light light.json"
        )));
    }
    let samples = SurfaceSamples::compute(frame, light, params);
    let mut features = samples.feature(frame, kind)?;
    let c = features.channels;
    for (i, px) in features.data.chunks_exact_mut(c).enumerate() {
        if samples.point(i).is_none() {
            px.iter_mut().for_each(|v| *v = f32::NAN);
        }
    }
    Ok(Observation { samples, features })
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
    if let Some([w, h]) = model.image_size {
        if model.feature == FeatureKind::Kd
            && (frame.width(), frame.height()) != (w as usize, h as usize)
        {
            return Err(Error::Model(format!(
                "the model was trained on {w}x{h} frames but this frame is {}x{}; K_d depends on the camera and light calibration, so retrain for this camera",
                frame.width(),
                frame.height()
            )));
        }
    }
    Ok(())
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

/// [`analyse`] with explicit feature parameters and prediction mode; grid statistics for the
/// lookup mode.
pub fn analyse_with(
    frame: &Frame,
    light: Option<&LightSource>,
    classifier: &Classifier,
    params: &FeatureParams,
    mode: PredictionMode,
) -> Result<(SingleView, Option<GridStats>)> {
    check_frame(frame, light, classifier)?;
    let obs = observe(frame, light, classifier.model().feature, params)?;
    let (posteriors, stats) = classifier.posteriors_with(&obs.features, mode)?;
    Ok((
        SingleView {
            samples: obs.samples,
            features: obs.features,
            posteriors,
        },
        stats,
    ))
}
