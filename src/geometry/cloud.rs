//! The organised point cloud of a depth image: one 3-D point per pixel in the camera optical frame
//! (ROS: x right, y down, z forward; metres), `p = z · (x, y, 1)` with (x, y) the pixel's ray,
//! `((u − cx)/fx, (v − cy)/fy)` for a pinhole camera and that point undistorted through the lens
//! model otherwise (a per-pixel table, [`PixelRays`], built once per camera). Pixels
//! without depth hold a point whose coordinates are all NaN — never (0, 0, 0) — so that no later
//! step can mistake them for a surface at the camera centre.

use nalgebra::Point3;
use rayon::prelude::*;

use crate::frame::{CameraIntrinsics, DepthImage, Frame, PixelRays};

/// The point every pixel without depth holds.
pub const INVALID_POINT: Point3<f32> = Point3::new(f32::NAN, f32::NAN, f32::NAN);

/// One point per pixel, row-major (index `v × width + u`), NaN where there is no depth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OrganizedCloud {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` points in the camera optical frame, metres; [`INVALID_POINT`] where there
    /// is no depth.
    pub points: Vec<Point3<f32>>,
}

impl OrganizedCloud {
    /// Back-project the depth of `frame` through its intrinsics.
    pub fn from_frame(frame: &Frame) -> Self {
        Self::from_depth(&frame.camera, &frame.depth)
    }

    /// Back-project `depth` (metres; 0, negative or non-finite = no depth) through `camera`.
    /// The image sizes must agree (a [`Frame`] guarantees it); extra or missing depth values are
    /// treated as no depth.
    pub fn from_depth(camera: &CameraIntrinsics, depth: &DepthImage) -> Self {
        let mut cloud = OrganizedCloud {
            width: camera.width as usize,
            height: camera.height as usize,
            points: Vec::new(),
        };
        cloud.fill_from_depth(camera, depth);
        cloud
    }

    /// Back-project into this cloud's storage, reusing its allocation (for per-frame loops). A
    /// camera with lens distortion builds its ray table for this call: a loop over frames of
    /// one such camera keeps the table and calls [`Self::fill_through`].
    pub fn fill_from_depth(&mut self, camera: &CameraIntrinsics, depth: &DepthImage) {
        if !camera.distortion.is_none() {
            return self.fill_through(&PixelRays::new(camera), depth);
        }
        let Some(w) = self.reset(camera, depth) else {
            return;
        };
        let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
        self.points
            .par_chunks_mut(w)
            .zip(depth.data.par_chunks(w))
            .enumerate()
            .for_each(|(v, (row, drow))| {
                let ry = ((v as f64 - cy) / fy) as f32;
                for (u, (p, &z)) in row.iter_mut().zip(drow).enumerate() {
                    if z.is_finite() && z > 0.0 {
                        let rx = ((u as f64 - cx) / fx) as f32;
                        *p = Point3::new(rx * z, ry * z, z);
                    }
                }
            });
    }

    /// Back-project `depth` through the ray table of its camera (any lens), reusing this cloud's
    /// storage.
    pub fn fill_through(&mut self, rays: &PixelRays, depth: &DepthImage) {
        let Some(w) = self.reset(rays.camera(), depth) else {
            return;
        };
        self.points
            .par_chunks_mut(w)
            .zip(depth.data.par_chunks(w))
            .zip(rays.rays().par_chunks(w))
            .for_each(|((row, drow), rrow)| {
                for ((p, &z), r) in row.iter_mut().zip(drow).zip(rrow) {
                    if z.is_finite() && z > 0.0 {
                        *p = Point3::new(r[0] * z, r[1] * z, z);
                    }
                }
            });
    }

    /// Size the cloud for `camera`, every point invalid; the row length when `depth` matches
    /// the camera (otherwise every pixel stays without a point).
    fn reset(&mut self, camera: &CameraIntrinsics, depth: &DepthImage) -> Option<usize> {
        let (w, h) = (camera.width as usize, camera.height as usize);
        self.width = w;
        self.height = h;
        self.points.clear();
        self.points.resize(w * h, INVALID_POINT);
        let same_size = depth.width == w && depth.height == h && depth.data.len() == w * h;
        (w > 0 && same_size).then_some(w)
    }

    /// Whether pixel index `i` has a point.
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        is_valid_point(&self.points[i])
    }

    /// The point of pixel (u, v), `None` where there is no depth.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> Option<Point3<f32>> {
        let p = self.points[v * self.width + u];
        is_valid_point(&p).then_some(p)
    }

    /// Number of pixels with a point.
    pub fn valid_count(&self) -> usize {
        self.points.par_iter().filter(|p| is_valid_point(p)).count()
    }
}

/// Whether `p` is a real point (finite, in front of the camera).
#[inline]
pub fn is_valid_point(p: &Point3<f32>) -> bool {
    // `&`, not `&&`: four compares without branches (this runs several times per pixel)
    (p.z > 0.0) & p.z.is_finite() & p.x.is_finite() & p.y.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn back_projects_and_marks_holes_nan() {
        let cam = CameraIntrinsics {
            width: 4,
            height: 3,
            fx: 100.0,
            fy: 200.0,
            cx: 1.5,
            cy: 1.0,
            distortion: crate::frame::LensDistortion::NONE,
        };
        let mut depth = DepthImage::new(4, 3);
        depth.data.iter_mut().for_each(|z| *z = 2.0);
        depth.data[5] = 0.0; // (u=1, v=1)
        depth.data[6] = f32::NAN;
        let c = OrganizedCloud::from_depth(&cam, &depth);
        assert_eq!(c.points.len(), 12);
        assert_eq!(c.valid_count(), 10);
        let p = c.get(3, 2).unwrap();
        assert!((p.x - (3.0 - 1.5) / 100.0 * 2.0).abs() < 1e-6);
        assert!((p.y - (2.0 - 1.0) / 200.0 * 2.0).abs() < 1e-6);
        assert_eq!(p.z, 2.0);
        assert!(c.get(1, 1).is_none() && c.get(2, 1).is_none());
        // an invalid pixel is NaN, never the camera centre
        assert!(c.points[5].x.is_nan() && c.points[5].z.is_nan());
        // agrees with CameraIntrinsics::back_project
        let q = cam.back_project(0.0, 0.0, 2.0);
        let p0 = c.get(0, 0).unwrap();
        assert!((p0.x as f64 - q.x).abs() < 1e-6 && (p0.y as f64 - q.y).abs() < 1e-6);
    }

    #[test]
    fn a_distorted_camera_back_projects_through_its_lens() {
        use crate::frame::LensDistortion;
        let cam = CameraIntrinsics::centred(64, 48, 40.0)
            .with_distortion(LensDistortion::plumb_bob([-0.25, 0.06, 0.001, -0.002, 0.0]));
        let mut depth = DepthImage::new(64, 48);
        depth.data.iter_mut().for_each(|z| *z = 0.9);
        let c = OrganizedCloud::from_depth(&cam, &depth);
        assert_eq!(c.valid_count(), 64 * 48);
        for (u, v) in [(0, 0), (63, 0), (10, 40), (32, 24)] {
            let p = c.get(u, v).unwrap();
            let q = cam.back_project(u as f64, v as f64, 0.9);
            assert!((p.x as f64 - q.x).abs() < 1e-6 && (p.y as f64 - q.y).abs() < 1e-6);
            // and the point projects back onto its pixel
            let (pu, pv) = cam.project(&q).unwrap();
            assert!((pu - u as f64).abs() < 1e-6 && (pv - v as f64).abs() < 1e-6);
        }
        // a barrel lens seen as pinhole would put the corner point too close to the axis
        let pin = CameraIntrinsics::centred(64, 48, 40.0).back_project(0.0, 0.0, 0.9);
        assert!(c.get(0, 0).unwrap().x < pin.x as f32 - 1e-3);
    }

    #[test]
    fn mismatched_depth_gives_no_points() {
        let cam = CameraIntrinsics::centred(4, 3, 100.0);
        let depth = DepthImage::new(3, 3);
        let c = OrganizedCloud::from_depth(&cam, &depth);
        assert_eq!(c.points.len(), 12);
        assert_eq!(c.valid_count(), 0);
    }
}
