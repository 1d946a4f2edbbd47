//! Multi-illumination reflectance (paper 2): image stacks under many lights, photometric-stereo
//! normals, the anisotropic Phong (Ashikhmin–Shirley) BRDF fit per pixel or per surfel, K-means.

pub mod ashikhmin_shirley;
pub mod fit;
pub mod joint;
pub mod photometric_stereo;
pub mod point;
pub mod rng;

pub use ashikhmin_shirley::{BrdfParams, SampleTerms, TangentFrame};
pub use fit::{fit_samples, BrdfFit, FitOptions, LightSample};
pub mod stack;
