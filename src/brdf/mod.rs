//! Multi-illumination reflectance (paper 2): image stacks under many lights ([`stack`]),
//! photometric-stereo normals ([`photometric_stereo`]), the anisotropic Phong (Ashikhmin–Shirley)
//! model ([`ashikhmin_shirley`]) fitted per point by bounded nonlinear least squares ([`fit`],
//! [`joint`], [`point`]) — per pixel of a stack ([`image_fit`]) or per surfel of a map
//! ([`surfel`], on [`fit_samples`]) — K-means reflectance classes ([`kmeans`], [`classes`]), the output folder
//! of `surfmap brdf` ([`outputs`]) and the comparison with simulated truth ([`truth`], with the
//! (adjusted) Rand index of [`rand_index`]).

pub mod ashikhmin_shirley;
pub mod classes;
pub mod fit;
pub mod image_fit;
pub mod joint;
pub mod kmeans;
pub mod outputs;
pub mod photometric_stereo;
pub mod point;
pub mod rand_index;
pub mod stack;
pub mod surfel;
#[cfg(test)]
pub(crate) mod test_lights;
pub mod truth;

pub use ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
pub use fit::{fit_samples, BrdfFit, FitOptions, LightSample};
pub use image_fit::{fit_stack, fit_stack_with_progress, StackFit, StackFitOptions, ViewModel};
pub use point::{fit_point, PointFit, PointOptions};
pub use stack::{read_stack, Stack, StackOptions};
