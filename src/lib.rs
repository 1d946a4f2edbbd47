//! # surfmap
//!
//! Surface-type maps of structures (painted steel, timber, rusted steel, grit-blasted steel) from
//! RGB-D images taken by a camera with a near-field light on a robot arm.
//!
//! The crate follows the data flow of `DESIGN.md`: a [`frame`] is turned into points and normals
//! ([`geometry`]), diffuse reflectance K_d ([`reflectance`]) and per-pixel class posteriors
//! ([`classify`]); the camera pose comes from the robot's URDF ([`robot`]) and ROS 2 logs ([`log`]);
//! posteriors are fused into a surfel [`map`], which is exported ([`export`]) and used to plan the
//! next views ([`plan`]). [`sim`] renders synthetic data for all of it.
#![warn(missing_docs)]

pub mod atomic;
pub mod brdf;
pub mod classify;
pub mod error;
pub mod export;
pub mod features;
pub mod frame;
pub mod geometry;
pub mod log;
pub mod map;
pub mod npy;
pub mod plan;
pub mod reflectance;
pub mod report;
pub mod rng;
pub mod robot;
pub mod roughness;
pub mod sim;
pub mod single_view;

pub use classify::PosteriorImage;
pub use error::{Error, Result};
pub use features::{FeatureImage, FeatureKind};
pub use frame::{CameraIntrinsics, Frame};
pub use reflectance::LightSource;
