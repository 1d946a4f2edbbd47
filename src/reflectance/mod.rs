//! Reflectance from one RGB-D frame with a near-field light (paper 1, section II.B–D): the light
//! source, its calibration from a specular highlight on a plane (eqs. 5–9), the light-independent
//! diffuse reflectance K_d (eqs. 10–12), and the RGB and CIE a*b* baselines (eqs. 13–16).

mod light;

pub use light::LightSource;
