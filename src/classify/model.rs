//! The classifier model file (`model.json`): format name and version, feature kind, class names,
//! feature scaling, hyper-parameters, training summary (resubstitution accuracy) and the SVM
//! itself as embedded LIBSVM model text, so that a model can be exported to and imported from
//! the plain LIBSVM tools (paper 1, section II.E). LIBSVM labels are class indices 0..K−1
//! into `classes`.

use std::path::Path;

use libsvm_rs::{KernelType, SvmModel, SvmType};
use serde::{Deserialize, Serialize};

use super::scaling::FeatureScaling;
use crate::error::{Error, Result};
use crate::features::FeatureKind;

/// The `format` string of a model file.
pub const MODEL_FORMAT: &str = "surfmap-svm-model";
/// The model file version this build reads and writes.
pub const MODEL_VERSION: u32 = 1;

/// SVM kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KernelChoice {
    /// Gaussian RBF `exp(−γ |x − s|²)`.
    Rbf,
    /// Linear `x · s`.
    Linear,
}

impl std::str::FromStr for KernelChoice {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "rbf" => Ok(KernelChoice::Rbf),
            "linear" => Ok(KernelChoice::Linear),
            _ => Err(Error::InvalidInput(format!(
                "unknown kernel '{s}' (expected rbf or linear)"
            ))),
        }
    }
}

/// Where C and γ came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case")]
pub enum ParameterSource {
    /// Given on the command line.
    User,
    /// Chosen by cross-validated grid search.
    GridSearch {
        /// Cross-validated accuracy (fraction) of the chosen pair.
        cv_accuracy: f64,
        /// Number of folds.
        folds: usize,
        /// Number of training samples the search used (a stratified subset).
        samples: usize,
    },
    /// Read from a plain LIBSVM model file.
    LibsvmImport,
}

/// The SVM hyper-parameters of a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HyperParameters {
    /// Kernel.
    pub kernel: KernelChoice,
    /// Soft-margin penalty C.
    pub c: f64,
    /// RBF width γ (in units of 1 / scaled feature²); unused for the linear kernel.
    pub gamma: f64,
    /// How they were chosen.
    #[serde(flatten)]
    pub source: ParameterSource,
}

/// What the model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Training samples per class (same order as `classes`).
    pub samples_per_class: Vec<usize>,
    /// Pixel stride along rows and columns used to pick samples.
    pub stride: usize,
    /// Fraction of training samples the model classifies correctly (resubstitution).
    pub resubstitution_accuracy: Option<f64>,
    /// The training frames (`DIR` or `DIR:CLASS` as given).
    pub frames: Vec<String>,
}

/// A trained per-pixel surface-type classifier.
#[derive(Debug, Clone)]
pub struct SurfaceModel {
    /// The feature the model classifies.
    pub feature: FeatureKind,
    /// Class names; class `i` is LIBSVM label `i`.
    pub classes: Vec<String>,
    /// Scaling applied to features before the SVM.
    pub scaling: FeatureScaling,
    /// C, γ, kernel.
    pub hyper: HyperParameters,
    /// Training data summary.
    pub training: TrainingSummary,
    /// Width and height of the training frames (K_d depends on the camera), if known.
    pub image_size: Option<[u32; 2]>,
    /// The LIBSVM model (labels 0..K−1, with probability sigmoids).
    pub svm: SvmModel,
}

#[derive(Serialize, Deserialize)]
struct ModelFile {
    format: String,
    version: u32,
    feature: FeatureKind,
    classes: Vec<String>,
    scaling: FeatureScaling,
    hyper_parameters: HyperParameters,
    training: TrainingSummary,
    image_size: Option<[u32; 2]>,
    libsvm_model: String,
}

impl SurfaceModel {
    /// Check that frames of `width`×`height` pixels can be classified: a K_d model only
    /// classifies frames of the camera it was trained with (K_d depends on the camera and the
    /// light calibration).
    pub fn check_frame_size(&self, width: usize, height: usize) -> Result<()> {
        if let Some([w, h]) = self.image_size {
            if self.feature == FeatureKind::Kd && (width, height) != (w as usize, h as usize) {
                return Err(Error::Model(format!(
                    "the model was trained on {w}x{h} frames but this frame is {width}x{height}; K_d depends on the camera and light calibration, so retrain for this camera"
                )));
            }
        }
        Ok(())
    }

    /// Check that the SVM is a probabilistic C-SVC over exactly these classes and features.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let k = self.classes.len();
        if k < 2 {
            return Err(format!("a model needs at least two classes, has {k}"));
        }
        for (i, c) in self.classes.iter().enumerate() {
            if c.trim().is_empty() {
                return Err(format!("class {i} has an empty name"));
            }
            if self.classes[..i].contains(c) {
                return Err(format!("class '{c}' is named twice"));
            }
        }
        if self.feature == FeatureKind::Normal {
            return Err(
                "feature 'normal' is not a surface-type feature (a model classifies kd, rgb or ab)"
                    .into(),
            );
        }
        let svm = &self.svm;
        if svm.param.svm_type != SvmType::CSvc {
            return Err("the SVM is not a C-SVC classifier".into());
        }
        if !matches!(svm.param.kernel_type, KernelType::Rbf | KernelType::Linear) {
            return Err("the SVM kernel must be rbf or linear".into());
        }
        if svm.nr_class != k {
            return Err(format!(
                "the SVM has {} classes but the model names {k}",
                svm.nr_class
            ));
        }
        let mut labels = svm.label.clone();
        labels.sort_unstable();
        if labels != (0..k as i32).collect::<Vec<_>>() {
            return Err(format!(
                "the SVM labels {:?} are not the class indices 0..{}",
                svm.label,
                k - 1
            ));
        }
        let pairs = k * (k - 1) / 2;
        if svm.prob_a.len() != pairs || svm.prob_b.len() != pairs {
            return Err("the SVM has no probability outputs (it must be trained with -b 1)".into());
        }
        let dims = self.feature.channels() as i32;
        for sv in &svm.sv {
            if sv
                .iter()
                .any(|n| n.index < 1 || n.index > dims || !n.value.is_finite())
            {
                return Err(format!(
                    "a support vector has a feature index outside 1..{dims} (feature {}) or a non-finite value",
                    self.feature
                ));
            }
        }
        self.scaling.validate(self.feature.channels())?;
        Ok(())
    }

    /// The embedded LIBSVM model as text (the plain LIBSVM model file format).
    pub fn libsvm_text(&self) -> Result<String> {
        let mut bytes = Vec::new();
        libsvm_rs::io::save_model_to_writer(&mut bytes, &self.svm)
            .map_err(|e| Error::Model(format!("cannot write the LIBSVM model: {e}")))?;
        String::from_utf8(bytes).map_err(|e| Error::Model(e.to_string()))
    }

    /// Parse plain LIBSVM model text; `what` names its origin in errors.
    pub fn parse_libsvm_text(text: &str, what: &Path) -> Result<SvmModel> {
        libsvm_rs::io::load_model_from_reader(std::io::Cursor::new(text.as_bytes()))
            .map_err(|e| Error::invalid_file(what, format!("not a valid LIBSVM model: {e}")))
    }

    /// Wrap a plain LIBSVM model (e.g. from `svm-train -b 1`): the i-th smallest LIBSVM label
    /// becomes class `classes[i]`, and labels are renumbered 0..K−1.
    pub fn from_libsvm(
        mut svm: SvmModel,
        feature: FeatureKind,
        classes: Vec<String>,
        scaling: FeatureScaling,
        origin: &Path,
    ) -> Result<Self> {
        let mut sorted = svm.label.clone();
        sorted.sort_unstable();
        if sorted.len() != classes.len() {
            return Err(Error::invalid_file(
                origin,
                format!(
                    "the LIBSVM model has {} classes but {} class names were given",
                    sorted.len(),
                    classes.len()
                ),
            ));
        }
        for l in svm.label.iter_mut() {
            *l = sorted.iter().position(|s| s == l).unwrap_or(0) as i32;
        }
        let kernel = match svm.param.kernel_type {
            KernelType::Rbf => KernelChoice::Rbf,
            KernelType::Linear => KernelChoice::Linear,
            _ => {
                return Err(Error::invalid_file(
                    origin,
                    "only rbf and linear LIBSVM models are supported",
                ))
            }
        };
        let model = SurfaceModel {
            feature,
            hyper: HyperParameters {
                kernel,
                c: svm.param.c,
                gamma: svm.param.gamma,
                source: ParameterSource::LibsvmImport,
            },
            training: TrainingSummary {
                samples_per_class: svm.n_sv.iter().map(|_| 0).collect(),
                stride: 0,
                resubstitution_accuracy: None,
                frames: vec![],
            },
            classes,
            scaling,
            image_size: None,
            svm,
        };
        model
            .validate()
            .map_err(|m| Error::invalid_file(origin, m))?;
        Ok(model)
    }

    /// Write the model file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let file = ModelFile {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            feature: self.feature,
            classes: self.classes.clone(),
            scaling: self.scaling.clone(),
            hyper_parameters: self.hyper.clone(),
            training: self.training.clone(),
            image_size: self.image_size,
            libsvm_model: self.libsvm_text()?,
        };
        crate::atomic::write_json(path, &file)
    }

    /// Read and validate a model file; a corrupt, truncated or wrong-version file is an error
    /// naming the file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            Error::invalid_file(
                path,
                format!("not a surfmap model (corrupt or truncated JSON: {e})"),
            )
        })?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(MODEL_FORMAT) => {}
            _ => {
                return Err(Error::invalid_file(
                    path,
                    format!("not a surfmap model (no \"format\": \"{MODEL_FORMAT}\")"),
                ))
            }
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == MODEL_VERSION as u64 => {}
            Some(v) => {
                return Err(Error::invalid_file(
                    path,
                    format!(
                        "model format version {v} is not supported by this build (reads version {MODEL_VERSION}); retrain with this surfmap"
                    ),
                ))
            }
            None => return Err(Error::invalid_file(path, "model has no \"version\" number")),
        }
        let file: ModelFile = serde_json::from_value(value)
            .map_err(|e| Error::invalid_file(path, format!("invalid model: {e}")))?;
        let svm = Self::parse_libsvm_text(&file.libsvm_model, path)?;
        let model = SurfaceModel {
            feature: file.feature,
            classes: file.classes,
            scaling: file.scaling,
            hyper: file.hyper_parameters,
            training: file.training,
            image_size: file.image_size,
            svm,
        };
        model
            .validate()
            .map_err(|m| Error::invalid_file(path, format!("invalid model: {m}")))?;
        Ok(model)
    }

    /// Number of classes.
    pub fn class_count(&self) -> usize {
        self.classes.len()
    }
}
