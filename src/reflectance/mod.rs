//! Reflectance from one RGB-D frame with a near-field light (paper 1, section II.B–D): the light
//! source and its record ([`light`]), its calibration from a specular highlight on a plane
//! (eqs. 5–9, [`calibrate`]), the light-independent diffuse reflectance K_d (eqs. 10–12, [`kd`]),
//! and the CIE a*b* baseline (eqs. 13–16, [`lab`]).

pub mod calibrate;
pub mod kd;
pub mod lab;
pub mod light;

pub use calibrate::{calibrate_light, CalibrationParams};
pub use kd::{kd_image, KdParams, SensorNoise, DEFAULT_MIN_SNR};
pub use light::{LightCalibration, LightSource};
