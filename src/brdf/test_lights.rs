//! Test support (compiled only for unit tests): the light directions of synthetic LED hemispheres
//! for the per-point fits, rings of lights at fixed polar angles from the optical axis, as unit
//! vectors from the surface point towards each light in the camera optical frame (the axis is −z,
//! towards the camera).

use nalgebra::Vector3;

/// Unit directions towards `count` lights per ring `(theta_deg, count)`, ring after ring: polar
/// angle θ (degrees) from the −z axis, azimuths φ_k = (k + `phase`) / count · 2π for k = 0, 1, ….
pub fn ring_lights(rings: &[(f64, usize)], phase: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    for &(theta, count) in rings {
        for k in 0..count {
            let phi = (k as f64 + phase) / count as f64 * std::f64::consts::TAU;
            let t = theta.to_radians();
            out.push(Vector3::new(
                t.sin() * phi.cos(),
                t.sin() * phi.sin(),
                -t.cos(),
            ));
        }
    }
    out
}
