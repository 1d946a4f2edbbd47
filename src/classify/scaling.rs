//! Feature scaling before the SVM, as an explicit option recorded in the model file. The paper
//! (section II.E) applies none, because its small training set does not span the lighting
//! variation; `min-max` maps each channel linearly so that the training data span [−1, 1] (as
//! LIBSVM's `svm-scale`). Units are those of the feature (K_d, linear RGB in [0, 1], a*b*).
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How features are transformed before they reach the SVM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FeatureScaling {
    /// Features go to the SVM unchanged (the paper's choice).
    None,
    /// Channel `d` is mapped by `x' = −1 + 2 (x − lower[d]) / (upper[d] − lower[d])`.
    MinMax {
        /// Per-channel minimum of the training data.
        lower: Vec<f64>,
        /// Per-channel maximum of the training data.
        upper: Vec<f64>,
    },
}

/// Which scaling `surfmap train --scaling` asks for (the bounds come from the data).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScalingChoice {
    /// No scaling (paper).
    None,
    /// Min-max to [−1, 1] from the training data.
    MinMax,
}

impl std::str::FromStr for ScalingChoice {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "none" => Ok(ScalingChoice::None),
            "min-max" | "minmax" => Ok(ScalingChoice::MinMax),
            _ => Err(Error::InvalidInput(format!(
                "unknown scaling '{s}' (expected none or min-max)"
            ))),
        }
    }
}

impl FeatureScaling {
    /// The scaling `choice` fitted to `samples` (flat, `dims` values per sample).
    pub fn fit(choice: ScalingChoice, samples: &[f64], dims: usize) -> Self {
        match choice {
            ScalingChoice::None => FeatureScaling::None,
            ScalingChoice::MinMax => {
                let mut lower = vec![f64::INFINITY; dims];
                let mut upper = vec![f64::NEG_INFINITY; dims];
                for x in samples.chunks_exact(dims) {
                    for d in 0..dims {
                        lower[d] = lower[d].min(x[d]);
                        upper[d] = upper[d].max(x[d]);
                    }
                }
                FeatureScaling::MinMax { lower, upper }
            }
        }
    }

    /// Check the scaling against a feature dimension (used when reading model files).
    pub fn validate(&self, dims: usize) -> std::result::Result<(), String> {
        match self {
            FeatureScaling::None => Ok(()),
            FeatureScaling::MinMax { lower, upper } => {
                if lower.len() != dims || upper.len() != dims {
                    return Err(format!(
                        "min-max scaling has {} / {} bounds but the feature has {dims} channels",
                        lower.len(),
                        upper.len()
                    ));
                }
                if lower.iter().chain(upper).any(|v| !v.is_finite()) {
                    return Err("min-max scaling bound is not finite".into());
                }
                Ok(())
            }
        }
    }

    /// Scale one feature vector in place.
    #[inline]
    pub fn apply(&self, x: &mut [f64]) {
        if let FeatureScaling::MinMax { lower, upper } = self {
            for (d, v) in x.iter_mut().enumerate() {
                let span = upper[d] - lower[d];
                // A constant channel carries no information: map it to 0 like svm-scale.
                *v = if span > 0.0 {
                    -1.0 + 2.0 * (*v - lower[d]) / span
                } else {
                    0.0
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_max_maps_training_range_to_unit_interval() {
        let data = [0.0, 10.0, 1.0, 20.0, 0.5, 15.0];
        let s = FeatureScaling::fit(ScalingChoice::MinMax, &data, 2);
        let mut a = [0.0, 10.0];
        s.apply(&mut a);
        assert_eq!(a, [-1.0, -1.0]);
        let mut b = [1.0, 20.0];
        s.apply(&mut b);
        assert_eq!(b, [1.0, 1.0]);
        let mut c = [0.5, 15.0];
        s.apply(&mut c);
        assert_eq!(c, [0.0, 0.0]);
    }

    #[test]
    fn none_is_identity() {
        let mut a = [0.3, -2.0];
        FeatureScaling::None.apply(&mut a);
        assert_eq!(a, [0.3, -2.0]);
    }
}
