//! Per-pixel surface-type classification (paper 1, section II.E): a multi-class C-SVC with
//! LIBSVM's pairwise-coupled probability outputs, trained on feature images, giving class
//! posteriors per pixel.

mod posterior;

pub use posterior::PosteriorImage;
