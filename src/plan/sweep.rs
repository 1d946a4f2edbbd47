//! A fixed inspection sweep planned from scratch for a known structure: a boustrophedon
//! (lawnmower) pass over every face at a constant standoff, the way inspection sweeps are flown
//! by hand. It is the baseline the next-best-view planner is measured against.
//!
//! Surfels are grouped into faces by their normal (a surfel joins the first face whose mean
//! normal is within `face_angle_deg`). For each face the camera looks along the face's inverted
//! mean normal from `standoff_m`, its image x axis along the face's longest extent (PCA of the
//! projected positions). The image footprint at the standoff, shrunk by `overlap`, sets the step
//! of a grid over the face; a view is placed at every grid cell that holds surfels of the face,
//! aimed at their centroid, and the rows are visited alternately forwards and backwards.

use nalgebra::{Matrix2, Point3, SymmetricEigen, Vector2, Vector3};

use super::surfels::PlanSurfel;
use super::view::{look_at, Sensor};
use nalgebra::Isometry3;

/// Options of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    /// Camera distance from the face along its normal, metres.
    pub standoff_m: f64,
    /// Fraction of the image footprint shared by neighbouring views, 0–0.9.
    pub overlap: f64,
    /// Largest angle between a surfel's normal and its face's mean normal, degrees.
    pub face_angle_deg: f64,
    /// Faces with fewer surfels than this are ignored.
    pub min_face_surfels: usize,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            standoff_m: 0.75,
            overlap: 0.2,
            face_angle_deg: 30.0,
            min_face_surfels: 10,
        }
    }
}

/// One face of the structure: its surfels and mean normal.
#[derive(Debug, Clone)]
pub struct Face {
    /// Indices of the face's surfels.
    pub surfels: Vec<usize>,
    /// Unit mean normal.
    pub normal: Vector3<f64>,
}

/// Group surfels into faces by normal direction, largest face first.
pub fn faces(surfels: &[PlanSurfel], face_angle_deg: f64) -> Vec<Face> {
    let cos_max = face_angle_deg.to_radians().cos();
    let mut sums: Vec<Vector3<f64>> = Vec::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    for (i, s) in surfels.iter().enumerate() {
        match sums
            .iter()
            .position(|m| m.normalize().dot(&s.normal) >= cos_max)
        {
            Some(f) => {
                sums[f] += s.normal;
                members[f].push(i);
            }
            None => {
                sums.push(s.normal);
                members.push(vec![i]);
            }
        }
    }
    let mut out: Vec<Face> = sums
        .into_iter()
        .zip(members)
        .map(|(n, m)| Face {
            surfels: m,
            normal: n.normalize(),
        })
        .collect();
    out.sort_by_key(|f| std::cmp::Reverse(f.surfels.len()));
    out
}

/// The camera poses of the sweep in visiting order (see the module doc).
pub fn plan_sweep(
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    options: &SweepOptions,
) -> Vec<Isometry3<f64>> {
    let cam = &sensor.camera;
    let shrink = 1.0 - options.overlap.clamp(0.0, 0.9);
    let foot_x = options.standoff_m * (cam.width as f64 - 2.0 * sensor.border_px) / cam.fx;
    let foot_y = options.standoff_m * (cam.height as f64 - 2.0 * sensor.border_px) / cam.fy;
    let (step_x, step_y) = (foot_x * shrink, foot_y * shrink);
    let mut poses = Vec::new();
    for face in faces(surfels, options.face_angle_deg) {
        if face.surfels.len() < options.min_face_surfels {
            continue;
        }
        let n = face.normal;
        let a = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = n.cross(&a).normalize();
        let e2 = n.cross(&e1);
        let pts: Vec<Point3<f64>> = face.surfels.iter().map(|&i| surfels[i].position).collect();
        let centroid =
            Point3::from(pts.iter().map(|p| p.coords).sum::<Vector3<f64>>() / pts.len() as f64);
        let proj: Vec<Vector2<f64>> = pts
            .iter()
            .map(|p| {
                let d = p - centroid;
                Vector2::new(d.dot(&e1), d.dot(&e2))
            })
            .collect();
        let mut cov = Matrix2::zeros();
        for q in &proj {
            cov += q * q.transpose();
        }
        let eig = SymmetricEigen::new(cov);
        let major = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
            eig.eigenvectors.column(0).into_owned()
        } else {
            eig.eigenvectors.column(1).into_owned()
        };
        // In-plane axes: u along the longest extent (image x), v across it (image y).
        let u3 = (e1 * major.x + e2 * major.y).normalize();
        let v3 = n.cross(&u3);
        let uv: Vec<(f64, f64)> = pts
            .iter()
            .map(|p| {
                let d = p - centroid;
                (d.dot(&u3), d.dot(&v3))
            })
            .collect();
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(u, v) in &uv {
            umin = umin.min(u);
            umax = umax.max(u);
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
        let cols = (((umax - umin) / step_x).ceil() as usize).max(1);
        let rows = (((vmax - vmin) / step_y).ceil() as usize).max(1);
        // Centre the grid on the face's extent.
        let u0 = 0.5 * (umin + umax) - 0.5 * cols as f64 * step_x;
        let v0 = 0.5 * (vmin + vmax) - 0.5 * rows as f64 * step_y;
        let mut cells: Vec<(Vector3<f64>, usize)> = vec![(Vector3::zeros(), 0); rows * cols];
        for (k, &(u, v)) in uv.iter().enumerate() {
            let c = (((u - u0) / step_x) as usize).min(cols - 1);
            let r = (((v - v0) / step_y) as usize).min(rows - 1);
            cells[r * cols + c].0 += pts[k].coords;
            cells[r * cols + c].1 += 1;
        }
        for r in 0..rows {
            let order: Vec<usize> = if r % 2 == 0 {
                (0..cols).collect()
            } else {
                (0..cols).rev().collect()
            };
            for c in order {
                let (sum, count) = cells[r * cols + c];
                if count == 0 {
                    continue;
                }
                let target = Point3::from(sum / count as f64);
                let eye = target + n * options.standoff_m;
                if let Some(p) = look_at(&eye, &target, &v3, 0.0) {
                    poses.push(p);
                }
            }
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::CameraIntrinsics;
    use crate::plan::model::WorkingRange;
    use crate::plan::view::surfel_in_view;
    use crate::reflectance::LightSource;

    fn sensor() -> Sensor {
        Sensor {
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            light: LightSource::at(0.0, -0.05, 0.0),
            border_px: 4.0,
        }
    }

    /// A 2 m × 0.6 m plate facing +z and a 2 m × 0.3 m plate facing +y, 1 cm surfels.
    fn two_faces() -> Vec<PlanSurfel> {
        let mut s = Vec::new();
        for i in 0..200 {
            for j in 0..60 {
                s.push(PlanSurfel::unobserved(
                    Point3::new(i as f64 * 0.01, j as f64 * 0.01, 0.0),
                    Vector3::z(),
                    4,
                ));
            }
            for k in 0..30 {
                s.push(PlanSurfel::unobserved(
                    Point3::new(i as f64 * 0.01, 0.6, -(k as f64) * 0.01 - 0.01),
                    Vector3::y(),
                    4,
                ));
            }
        }
        s
    }

    #[test]
    fn faces_split_by_normal() {
        let f = faces(&two_faces(), 30.0);
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].surfels.len(), 12000);
        assert!((f[0].normal - Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn sweep_covers_every_surfel_head_on_at_the_standoff() {
        let s = two_faces();
        let opts = SweepOptions::default();
        let poses = plan_sweep(&s, &sensor(), &opts);
        // Footprint at 0.75 m: (632 / 525) · 0.75 = 0.903 m × (472 / 525) · 0.75 = 0.674 m;
        // steps ×0.8 = 0.722 m × 0.539 m. The 1.99 m × 0.59 m face takes 3 × 2 views, the
        // 1.99 m × 0.29 m face 3 × 1.
        assert_eq!(poses.len(), 9, "{}", poses.len());
        let range = WorkingRange::default();
        for (i, surfel) in s.iter().enumerate() {
            let seen = poses
                .iter()
                .any(|p| surfel_in_view(p, &sensor(), &range, i, surfel).is_some());
            assert!(seen, "surfel {i} at {:?} not covered", surfel.position);
        }
        // Boustrophedon: consecutive views of a face are one step apart.
        let d = (poses[1].translation.vector - poses[0].translation.vector).norm();
        assert!(d < 0.903 * 0.8 + 1e-6, "{d}");
    }
}
