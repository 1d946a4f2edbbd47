//! Geometry of one depth image: back-projection to an organised point cloud in the camera optical
//! frame (metres, [`cloud`]), PCA surface normals with a curvature value per point (paper 1,
//! ref. \[19\]) on organised frames in O(1) per pixel from integral images of the moments
//! ([`normals`]) and on unorganised clouds by k-nearest neighbours ([`knn_normals`](mod@knn_normals)), the 3×3
//! symmetric eigen solver both use ([`eigen`]), and planes fitted by RANSAC with a least-squares
//! refit on the inliers (ref. \[18\], [`plane`], [`ransac`]).

pub mod cloud;
pub mod eigen;
pub mod knn_normals;
pub mod normals;
pub mod plane;
pub mod ransac;
#[cfg(test)]
pub(crate) mod test_scene;

pub use cloud::OrganizedCloud;
pub use knn_normals::knn_normals;
pub use normals::{NormalImage, NormalParams};
pub use plane::Plane;
pub use ransac::{fit_plane_ransac, PlaneFit, RansacParams};
