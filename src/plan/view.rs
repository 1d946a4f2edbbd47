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

/// The sensor the planner plans for: intrinsics (with the lens model), the light's calibrated position, and
/// how far inside the image border a surfel must fall to count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Intrinsics of the colour camera, lens model included.
    pub camera: CameraIntrinsics,
    /// The near-field light in the optical frame.
    pub light: LightSource,
    /// Pixels kept free at the image border (PCA normals need neighbours).
    pub border_px: f64,
}

/// The extent of a view across a plane facing it head-on, metres (see [`Sensor::footprint_m`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Along the image rows (camera x).
    pub across_m: f64,
    /// Along the image columns (camera y).
    pub down_m: f64,
}

impl Sensor {
    /// The footprint at distance `d` (metres) on a plane facing the camera head-on: the largest
    /// axis-aligned rectangle of undistorted image coordinates inside the image less its border,
    /// scaled by `d`. For a pinhole camera that is `d·(W − 2b)/f_x` by `d·(H − 2b)/f_y`; with a
    /// lens model the rectangle is the one inscribed in the undistorted image border (barrel
    /// distortion widens it, pincushion narrows it), found from 65 rays along each border edge.
    pub fn footprint_m(&self, d: f64) -> Footprint {
        let cam = &self.camera;
        let b = self.border_px;
        let (w, h) = (cam.width as f64, cam.height as f64);
        if cam.distortion.is_none() {
            return Footprint {
                across_m: d * (w - 2.0 * b) / cam.fx,
                down_m: d * (h - 2.0 * b) / cam.fy,
            };
        }
        const N: usize = 64;
        // pixel edges: the image spans -0.5 … W - 0.5, as the pinhole formula counts it
        let (u0, u1, v0, v1) = (b - 0.5, w - 0.5 - b, b - 0.5, h - 0.5 - b);
        let (mut left, mut right) = (f64::NEG_INFINITY, f64::INFINITY);
        let (mut top, mut bottom) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..=N {
            let t = i as f64 / N as f64;
            let (u, v) = (u0 + t * (u1 - u0), v0 + t * (v1 - v0));
            left = left.max(cam.ray(u0, v).x);
            right = right.min(cam.ray(u1, v).x);
            top = top.max(cam.ray(u, v0).y);
            bottom = bottom.min(cam.ray(u, v1).y);
        }
        Footprint {
            across_m: d * (right - left).max(0.0),
            down_m: d * (bottom - top).max(0.0),
        }
    }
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
    fn footprint_is_the_pinhole_one_or_the_rectangle_inside_the_lens_image() {
        let pinhole = sensor();
        let f = pinhole.footprint_m(0.75);
        assert_eq!(f.across_m, 0.75 * (640.0 - 8.0) / 525.0);
        assert_eq!(f.down_m, 0.75 * (480.0 - 8.0) / 525.0);
        for (k1, wider) in [(-0.2, true), (0.15, false)] {
            let mut lens = pinhole;
            lens.camera = lens
                .camera
                .with_distortion(crate::frame::LensDistortion::plumb_bob([
                    k1, 0.0, 0.0, 0.0, 0.0,
                ]));
            let g = lens.footprint_m(0.75);
            // barrel distortion sees more of a plane than the pinhole, pincushion less
            assert_eq!(g.across_m > f.across_m, wider, "{g:?} vs {f:?}");
            assert_eq!(g.down_m > f.down_m, wider, "{g:?} vs {f:?}");
            // the rectangle's corners and edge midpoints project inside the usable image
            // (pixel edges 3.5 … 635.5 with the 4 px border; principal point at the centre)
            let (hx, hy) = (g.across_m / 1.5, g.down_m / 1.5);
            for (x, y) in [
                (-hx, -hy),
                (hx, -hy),
                (-hx, hy),
                (hx, hy),
                (hx, 0.0),
                (0.0, hy),
            ] {
                let (u, v) = lens.camera.project(&Point3::new(x, y, 1.0)).unwrap();
                assert!(
                    (3.499..=635.501).contains(&u) && (3.499..=475.501).contains(&v),
                    "k1 {k1}: ({x}, {y}) at ({u}, {v})"
                );
            }
        }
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
