//! Camera placement for the simulator: a look-at pose in the ROS optical convention (z forward
//! along the viewing ray, x right, y down, so image rows run along −up), and the placement used by
//! `surfmap simulate frame --distance-mm D --tilt-deg T`: the camera at distance D from the scene's
//! view target, its optical axis at incidence T to the target's surface normal.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::scene::ViewTarget;
use crate::error::{Error, Result};

/// A unit vector perpendicular to `n` (deterministic choice).
pub fn any_perpendicular(n: &Vector3<f64>) -> Vector3<f64> {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    (a - n * a.dot(n) / n.norm_squared()).normalize()
}

/// The unit direction in the plane of `view`'s surface (unit normal `n`) that views tilt
/// towards: `view.tilt_towards` projected onto the plane, or [`any_perpendicular`] when it is
/// absent or (nearly) along the normal.
pub fn tilt_direction(view: &ViewTarget, n: &Vector3<f64>) -> Vector3<f64> {
    view.tilt_towards
        .map(Vector3::from)
        .map(|t| t - n * t.dot(n))
        .filter(|t| t.norm() > 1e-9)
        .map(|t| t.normalize())
        .unwrap_or_else(|| any_perpendicular(n))
}

/// The camera-to-world pose of a camera at `from` looking at `target`, with world up +z.
/// Looking straight along ±z, image "up" is world +y instead.
pub fn camera_looking_at(target: &Point3<f64>, from: &Point3<f64>) -> Isometry3<f64> {
    camera_looking_at_up(target, from, &Vector3::z())
}

/// As [`camera_looking_at`] with a given world `up` (falls back to +y, then +x, when the viewing
/// direction is parallel to it). `target` and `from` must differ.
pub fn camera_looking_at_up(
    target: &Point3<f64>,
    from: &Point3<f64>,
    up: &Vector3<f64>,
) -> Isometry3<f64> {
    let fwd = (target - from).normalize();
    let mut right = Vector3::zeros();
    for u in [*up, Vector3::y(), Vector3::x()] {
        let r = fwd.cross(&u);
        if r.norm() > 1e-6 {
            right = r.normalize();
            break;
        }
    }
    let down = fwd.cross(&right);
    let m = nalgebra::Matrix3::from_columns(&[right, down, fwd]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Isometry3::from_parts(Translation3::from(from.coords), rot)
}

/// The camera pose at `distance_m` from the view target, tilted by `tilt_deg` from its normal
/// towards `view.tilt_towards` (or a fixed perpendicular), looking at the target.
pub fn camera_at_view(view: &ViewTarget, distance_m: f64, tilt_deg: f64) -> Result<Isometry3<f64>> {
    if !(distance_m.is_finite() && distance_m > 0.0) {
        return Err(Error::InvalidInput(format!(
            "distance {distance_m} m must be positive"
        )));
    }
    if !(tilt_deg.is_finite() && tilt_deg.abs() < 89.0) {
        return Err(Error::InvalidInput(format!(
            "tilt {tilt_deg}° must be within ±89°"
        )));
    }
    let n = Vector3::from(view.normal).normalize();
    let towards = tilt_direction(view, &n);
    let t = tilt_deg.to_radians();
    let target = Point3::from(view.point);
    let from = target + (n * t.cos() + towards * t.sin()) * distance_m;
    let up = view.up.map(Vector3::from).unwrap_or_else(Vector3::z);
    Ok(camera_looking_at_up(&target, &from, &up))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looks_along_z_with_y_down() {
        let from = Point3::new(0.0, -1.0, 0.5);
        let target = Point3::new(0.0, 0.0, 0.5);
        let p = camera_looking_at(&target, &from);
        let z = p.rotation * Vector3::z();
        let y = p.rotation * Vector3::y();
        let x = p.rotation * Vector3::x();
        assert!((z - Vector3::y()).norm() < 1e-12);
        assert!((y + Vector3::z()).norm() < 1e-12, "{y}");
        assert!((x - Vector3::x()).norm() < 1e-12, "{x}");
        // the target is on the optical axis
        let t = p.inverse() * target;
        assert!(t.x.abs() < 1e-12 && t.y.abs() < 1e-12 && (t.z - 1.0).abs() < 1e-12);
        // straight down: falls back to +y as up
        let p = camera_looking_at(&Point3::origin(), &Point3::new(0.0, 0.0, 2.0));
        assert!((p.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn tilt_gives_incidence() {
        let view = ViewTarget {
            point: [0.0, 0.0, 0.0],
            normal: [0.0, -1.0, 0.0],
            tilt_towards: Some([1.0, 0.0, 0.0]),
            up: None,
        };
        let p = camera_at_view(&view, 0.7, 30.0).unwrap();
        let axis = p.rotation * Vector3::z();
        let inc = (-axis.dot(&Vector3::new(0.0, -1.0, 0.0)))
            .acos()
            .to_degrees();
        assert!((inc - 30.0).abs() < 1e-9, "{inc}");
        assert!((p.translation.vector.norm() - 0.7).abs() < 1e-12);
        assert!(p.translation.vector.x > 0.0);
    }
}
