//! The geometry of one camera view of one surfel: distance, view incidence and light incidence,
//! the pixel it falls on, and the look-at construction of candidate camera poses.
//!
//! Frames: `camera_to_base` maps the camera's ROS optical frame (x right, y down, z forward) into
//! the robot base frame; the light sits at `LightSource::position_m` in the optical frame (as
//! calibrated, paper 1 eqs. 5–9). Incidence is the angle between the surfel's outward normal and
//! the direction from the surfel to the camera (or to the light), in degrees.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::model::WorkingRange;
use super::surfels::PlanSurfel;
use crate::frame::CameraIntrinsics;
use crate::reflectance::LightSource;

/// The sensor the planner plans for: pinhole intrinsics, the light's calibrated position, and
/// how far inside the image border a surfel must fall to count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Pinhole intrinsics of the colour camera.
    pub camera: CameraIntrinsics,
    /// The near-field light in the optical frame.
    pub light: LightSource,
    /// Pixels kept free at the image border (PCA normals need neighbours).
    pub border_px: f64,
}

#[cfg(test)]
impl Sensor {
    /// The planner tests' sensor: 640×480 at f = 525 px, the light `light_up_m` above the lens
    /// in the optical frame, a 4 px border.
    pub(crate) fn test_640x480(light_up_m: f64) -> Self {
        Sensor {
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            light: LightSource::at(0.0, -light_up_m, 0.0),
            border_px: 4.0,
        }
    }
}

/// How one surfel appears in one view (only for surfels inside the image and the working range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfelInView {
    /// Index of the surfel in its set.
    pub surfel: usize,
    /// Camera centre to surfel, metres.
    pub distance_m: f64,
    /// Angle between normal and direction to the camera, degrees.
    pub incidence_deg: f64,
    /// Angle between normal and direction to the light, degrees.
    pub light_incidence_deg: f64,
}

/// The geometry of `surfel` seen from `camera_to_base`, or `None` if it is outside the image,
/// outside the working range, facing away from the camera, or unlit. Occlusion is not checked
/// here (see [`super::visibility`]).
pub fn surfel_in_view(
    camera_to_base: &Isometry3<f64>,
    sensor: &Sensor,
    range: &WorkingRange,
    index: usize,
    surfel: &PlanSurfel,
) -> Option<SurfelInView> {
    let eye = camera_to_base.translation.vector;
    let to_cam = eye - surfel.position.coords;
    let distance_m = to_cam.norm();
    if !(distance_m >= range.min_distance_m && distance_m <= range.max_distance_m) {
        return None;
    }
    let cos_v = surfel.normal.dot(&to_cam) / distance_m;
    let incidence_deg = cos_v.clamp(-1.0, 1.0).acos().to_degrees();
    if cos_v <= 0.0 || incidence_deg > range.max_incidence_deg {
        return None;
    }
    let p_cam = camera_to_base.inverse_transform_point(&surfel.position);
    let (u, v) = sensor.camera.project(&p_cam)?;
    let b = sensor.border_px;
    if u < b
        || v < b
        || u > sensor.camera.width as f64 - 1.0 - b
        || v > sensor.camera.height as f64 - 1.0 - b
    {
        return None;
    }
    let light = camera_to_base.transform_point(&Point3::from(sensor.light.position_m));
    let to_light = light - surfel.position;
    let cos_l = surfel.normal.dot(&to_light) / to_light.norm();
    let light_incidence_deg = cos_l.clamp(-1.0, 1.0).acos().to_degrees();
    if cos_l <= 0.0 || light_incidence_deg > range.max_light_incidence_deg {
        return None;
    }
    Some(SurfelInView {
        surfel: index,
        distance_m,
        incidence_deg,
        light_incidence_deg,
    })
}

/// A camera pose at `eye` whose optical axis (z) points at `target`, with the image's y axis
/// ("down") as close as possible to `down_hint`, then rolled by `roll_rad` about the optical axis.
/// Returns `None` if eye and target coincide or the hint is parallel to the axis.
pub fn look_at(
    eye: &Point3<f64>,
    target: &Point3<f64>,
    down_hint: &Vector3<f64>,
    roll_rad: f64,
) -> Option<Isometry3<f64>> {
    let z = (target - eye).try_normalize(1e-9)?;
    let y = (down_hint - z * down_hint.dot(&z)).try_normalize(1e-6)?;
    let x = y.cross(&z);
    let r = Rotation3::from_basis_unchecked(&[x, y, z]);
    let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), roll_rad);
    Some(Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&(r * roll)),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> Sensor {
        Sensor::test_640x480(0.08)
    }

    #[test]
    fn look_at_points_z_at_target_and_y_down() {
        let eye = Point3::new(1.0, 2.0, 3.0);
        let target = Point3::new(1.0, 2.0, 0.0);
        let pose = look_at(&eye, &target, &Vector3::new(0.0, -1.0, 0.0), 0.0).unwrap();
        let z = pose.rotation * Vector3::z();
        let y = pose.rotation * Vector3::y();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((y - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        // right-handed: x × y = z
        let x = pose.rotation * Vector3::x();
        assert!((x.cross(&y) - z).norm() < 1e-12);
        // the target projects onto the principal point
        let p = pose.inverse_transform_point(&target);
        let (u, v) = sensor().camera.project(&p).unwrap();
        assert!((u - 319.5).abs() < 1e-9 && (v - 239.5).abs() < 1e-9);
    }

    #[test]
    fn head_on_surfel_has_zero_incidence_and_its_distance() {
        let s = PlanSurfel::unobserved(Point3::origin(), Vector3::z(), 4);
        let pose = look_at(
            &Point3::new(0.0, 0.0, 0.8),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let v = surfel_in_view(&pose, &sensor(), &WorkingRange::default(), 0, &s).unwrap();
        assert!((v.distance_m - 0.8).abs() < 1e-12);
        assert!(v.incidence_deg < 1e-6);
        // light 8 cm off axis at 0.8 m: atan(0.08 / 0.8)
        assert!((v.light_incidence_deg - (0.1f64).atan().to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn out_of_range_backfacing_and_outside_image_are_rejected() {
        let range = WorkingRange::default();
        let s = PlanSurfel::unobserved(Point3::origin(), Vector3::z(), 4);
        let at = |eye: Point3<f64>, target: Point3<f64>| {
            look_at(&eye, &target, &Vector3::y(), 0.0).unwrap()
        };
        // too close
        let p = at(Point3::new(0.0, 0.0, 0.3), Point3::origin());
        assert!(surfel_in_view(&p, &sensor(), &range, 0, &s).is_none());
        // from behind
        let p = at(Point3::new(0.0, 0.0, -0.8), Point3::origin());
        assert!(surfel_in_view(&p, &sensor(), &range, 0, &s).is_none());
        // 60° incidence
        let a = 60f64.to_radians();
        let p = at(
            Point3::new(0.8 * a.sin(), 0.0, 0.8 * a.cos()),
            Point3::origin(),
        );
        assert!(surfel_in_view(&p, &sensor(), &range, 0, &s).is_none());
        // looking 1 m to the side: outside the image
        let p = at(Point3::new(0.0, 0.0, 0.8), Point3::new(1.0, 0.0, 0.0));
        assert!(surfel_in_view(&p, &sensor(), &range, 0, &s).is_none());
    }
}
