//! The organised point cloud of a depth image: one 3-D point per pixel in the camera optical frame
//! (ROS: x right, y down, z forward; metres), `p = z · ((u − cx)/fx, (v − cy)/fy, 1)`. Pixels
//! without depth hold a point whose coordinates are all NaN — never (0, 0, 0) — so that no later
//! step can mistake them for a surface at the camera centre.

use nalgebra::Point3;
use rayon::prelude::*;

use crate::frame::{CameraIntrinsics, DepthImage, Frame};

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

    /// Back-project into this cloud's storage, reusing its allocation (for per-frame loops).
    pub fn fill_from_depth(&mut self, camera: &CameraIntrinsics, depth: &DepthImage) {
        let (w, h) = (camera.width as usize, camera.height as usize);
        self.width = w;
        self.height = h;
        self.points.clear();
        self.points.resize(w * h, INVALID_POINT);
        if w == 0 {
            return;
        }
        let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
        let same_size = depth.width == w && depth.height == h && depth.data.len() == w * h;
        self.points
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(v, row)| {
                if !same_size {
                    return;
                }
                let ry = ((v as f64 - cy) / fy) as f32;
                let drow = &depth.data[v * w..(v + 1) * w];
                for (u, (p, &z)) in row.iter_mut().zip(drow).enumerate() {
                    if z.is_finite() && z > 0.0 {
                        let rx = ((u as f64 - cx) / fx) as f32;
                        *p = Point3::new(rx * z, ry * z, z);
                    }
                }
            });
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
    fn mismatched_depth_gives_no_points() {
        let cam = CameraIntrinsics::centred(4, 3, 100.0);
        let depth = DepthImage::new(3, 3);
        let c = OrganizedCloud::from_depth(&cam, &depth);
        assert_eq!(c.points.len(), 12);
        assert_eq!(c.valid_count(), 0);
    }
}
