//! The geometry of an inspection sweep planned from scratch for a known structure: the
//! structure's surfels are split into faces, and over every face a *pass* is laid out — a
//! boustrophedon (lawnmower) grid of views at one standoff and one tilt, the way inspection sweeps
//! are flown by hand. [`super::coverage`] chooses which passes and views to fly; this module only
//! lays them out.
//!
//! Faces: surfels are grouped by normal (a surfel joins the first group whose mean normal is
//! within `face_angle_deg`), and each group is split by its plane offset `n·p` wherever two
//! consecutive offsets differ by more than `face_gap_m` (a web and the timber block in front of it
//! share a normal but are different faces). Per face, the in-plane axis `u` is its longest
//! extent (PCA of the projected positions), `v = n × u` (turned to point down when it has a
//! vertical component, so image rows run down the face). A pass at standoff `d` and tilt
//! `(t, φ)` looks at every grid cell of the face that holds surfels — aimed at their centroid —
//! from `d` along the normal tilted by `t` towards the in-plane direction `cos φ·u + sin φ·v`;
//! the grid step is the image footprint at `d` (head-on, minus the border) shrunk by the overlap,
//! and the rows are visited alternately forwards and backwards. Metres, the frame of the surfels
//! (the robot base frame for planning).

use nalgebra::{Matrix2, Point3, SymmetricEigen, Unit, UnitQuaternion, Vector2, Vector3};

use super::surfels::PlanSurfel;
use super::view::Sensor;

/// How faces are found and passes laid out.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// Camera distances from the face along the viewing direction, metres (inside the working
    /// range).
    pub standoffs_m: Vec<f64>,
    /// Tilts of the viewing direction from the face normal, degrees; each tilt above 0 is flown
    /// in 8 directions (every 45° around the normal).
    pub tilts_deg: Vec<f64>,
    /// Fraction of the image footprint shared by neighbouring views of a pass, 0–0.9.
    pub overlap: f64,
    /// Largest angle between a surfel's normal and its face's mean normal, degrees.
    pub face_angle_deg: f64,
    /// Plane-offset gap that splits surfels of one normal into two faces, metres.
    pub face_gap_m: f64,
    /// Faces with fewer surfels than this are ignored.
    pub min_face_surfels: usize,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            standoffs_m: vec![0.6, 0.75, 0.9],
            tilts_deg: vec![0.0, 20.0, 40.0],
            overlap: 0.2,
            face_angle_deg: 30.0,
            face_gap_m: 0.01,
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

/// Group surfels into faces by normal direction and plane offset (see the module doc), largest
/// face first.
pub fn faces(surfels: &[PlanSurfel], face_angle_deg: f64, face_gap_m: f64) -> Vec<Face> {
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
    let mut out = Vec::new();
    for (sum, mut m) in sums.into_iter().zip(members) {
        let n = sum.normalize();
        let offset = |i: usize| n.dot(&surfels[i].position.coords);
        m.sort_by(|&a, &b| offset(a).total_cmp(&offset(b)));
        let mut start = 0;
        for k in 1..=m.len() {
            if k == m.len() || offset(m[k]) - offset(m[k - 1]) > face_gap_m {
                let part: Vec<usize> = m[start..k].to_vec();
                let normal = part
                    .iter()
                    .map(|&i| surfels[i].normal)
                    .sum::<Vector3<f64>>()
                    .normalize();
                out.push(Face {
                    surfels: part,
                    normal,
                });
                start = k;
            }
        }
    }
    out.sort_by_key(|f| std::cmp::Reverse(f.surfels.len()));
    out
}

/// A face's in-plane frame and extent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceFrame {
    /// Centroid of the face's surfels.
    pub centroid: Point3<f64>,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
    /// In-plane unit axis along the longest extent (image x of a head-on view).
    pub u: Vector3<f64>,
    /// `normal × u`, turned downwards if it has a vertical component (image y).
    pub v: Vector3<f64>,
    /// Extent along `u` from the centroid: (min, max), metres.
    pub u_range: (f64, f64),
    /// Extent along `v` from the centroid: (min, max), metres.
    pub v_range: (f64, f64),
}

impl FaceFrame {
    /// The frame of `face`.
    pub fn of(face: &Face, surfels: &[PlanSurfel]) -> FaceFrame {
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
        let mut cov = Matrix2::zeros();
        for p in &pts {
            let d = p - centroid;
            let q = Vector2::new(d.dot(&e1), d.dot(&e2));
            cov += q * q.transpose();
        }
        let eig = SymmetricEigen::new(cov);
        let major = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
            eig.eigenvectors.column(0).into_owned()
        } else {
            eig.eigenvectors.column(1).into_owned()
        };
        let mut u = (e1 * major.x + e2 * major.y).normalize();
        let mut v = n.cross(&u);
        if v.z > 1e-9 {
            // Keep the frame right-handed (u × v = n) while turning v downwards.
            u = -u;
            v = -v;
        }
        let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &pts {
            let d = p - centroid;
            umin = umin.min(d.dot(&u));
            umax = umax.max(d.dot(&u));
            vmin = vmin.min(d.dot(&v));
            vmax = vmax.max(d.dot(&v));
        }
        FaceFrame {
            centroid,
            normal: n,
            u,
            v,
            u_range: (umin, umax),
            v_range: (vmin, vmax),
        }
    }

    /// The unit direction from a surface point to the camera: the normal tilted by `tilt_deg`
    /// towards `cos φ·u + sin φ·v`.
    pub fn direction(&self, tilt_deg: f64, azimuth_deg: f64) -> Vector3<f64> {
        if tilt_deg == 0.0 {
            return self.normal;
        }
        let phi = azimuth_deg.to_radians();
        let towards = self.u * phi.cos() + self.v * phi.sin();
        let axis = Unit::new_normalize(self.normal.cross(&towards));
        UnitQuaternion::from_axis_angle(&axis, tilt_deg.to_radians()) * self.normal
    }
}

/// One view of a pass: what it looks at, from where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassView {
    /// Centroid of the surfels of the grid cell, metres.
    pub target: Point3<f64>,
    /// Camera centre, metres.
    pub eye: Point3<f64>,
    /// Image "down" hint (the face's `v`).
    pub down: Vector3<f64>,
}

/// A pass over one face at one standoff and tilt, views in boustrophedon order.
#[derive(Debug, Clone, PartialEq)]
pub struct Pass {
    /// Index of the face in the list of [`faces`].
    pub face: usize,
    /// Standoff, metres.
    pub standoff_m: f64,
    /// Tilt from the normal, degrees.
    pub tilt_deg: f64,
    /// Direction of the tilt around the normal, degrees (0 = along `u`, 90 = along `v`).
    pub azimuth_deg: f64,
    /// The views in visiting order.
    pub views: Vec<PassView>,
}

/// The cell centroids of a grid of step `(step_u, step_v)` over `face`, in boustrophedon order
/// (rows along `u`, alternately forwards and backwards; empty cells skipped).
pub fn grid_targets(
    face: &Face,
    frame: &FaceFrame,
    surfels: &[PlanSurfel],
    step_u: f64,
    step_v: f64,
) -> Vec<Point3<f64>> {
    let (umin, umax) = frame.u_range;
    let (vmin, vmax) = frame.v_range;
    let cols = (((umax - umin) / step_u).ceil() as usize).max(1);
    let rows = (((vmax - vmin) / step_v).ceil() as usize).max(1);
    // Centre the grid on the face's extent.
    let u0 = 0.5 * (umin + umax) - 0.5 * cols as f64 * step_u;
    let v0 = 0.5 * (vmin + vmax) - 0.5 * rows as f64 * step_v;
    let mut cells: Vec<(Vector3<f64>, usize)> = vec![(Vector3::zeros(), 0); rows * cols];
    for &i in &face.surfels {
        let d = surfels[i].position - frame.centroid;
        let c = ((((d.dot(&frame.u) - u0) / step_u).max(0.0)) as usize).min(cols - 1);
        let r = ((((d.dot(&frame.v) - v0) / step_v).max(0.0)) as usize).min(rows - 1);
        cells[r * cols + c].0 += surfels[i].position.coords;
        cells[r * cols + c].1 += 1;
    }
    let mut out = Vec::new();
    for r in 0..rows {
        for k in 0..cols {
            let c = if r % 2 == 0 { k } else { cols - 1 - k };
            let (sum, count) = cells[r * cols + c];
            if count > 0 {
                out.push(Point3::from(sum / count as f64));
            }
        }
    }
    out
}

/// Every pass of every face (faces with at least `min_face_surfels` surfels), for each standoff
/// and each tilt direction of `options` (see the module doc). Returns the faces too.
pub fn plan_passes(
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    options: &SweepOptions,
) -> (Vec<Face>, Vec<Pass>) {
    let shrink = 1.0 - options.overlap.clamp(0.0, 0.9);
    let all = faces(surfels, options.face_angle_deg, options.face_gap_m);
    let mut passes = Vec::new();
    for (fi, face) in all.iter().enumerate() {
        if face.surfels.len() < options.min_face_surfels {
            continue;
        }
        let frame = FaceFrame::of(face, surfels);
        for &d in &options.standoffs_m {
            let foot = sensor.footprint_m(d);
            let targets = grid_targets(
                face,
                &frame,
                surfels,
                foot.across_m * shrink,
                foot.down_m * shrink,
            );
            for &t in &options.tilts_deg {
                let azimuths: &[f64] = if t == 0.0 {
                    &[0.0]
                } else {
                    &[0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
                };
                for &phi in azimuths {
                    let dir = frame.direction(t, phi);
                    passes.push(Pass {
                        face: fi,
                        standoff_m: d,
                        tilt_deg: t,
                        azimuth_deg: phi,
                        views: targets
                            .iter()
                            .map(|&target| PassView {
                                target,
                                eye: target + dir * d,
                                down: frame.v,
                            })
                            .collect(),
                    });
                }
            }
        }
    }
    (all, passes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::model::WorkingRange;
    use crate::plan::view::{look_at, surfel_in_view};

    fn sensor() -> Sensor {
        Sensor::test_640x480(0.05)
    }

    /// A 2 m × 0.6 m plate facing +z, a 2 m × 0.3 m plate facing +y, and a 0.2 m × 0.2 m plate
    /// facing +z 10 cm above the first: 1 cm surfels.
    fn three_faces() -> Vec<PlanSurfel> {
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
        for i in 0..20 {
            for j in 0..20 {
                s.push(PlanSurfel::unobserved(
                    Point3::new(1.0 + i as f64 * 0.01, j as f64 * 0.01, 0.1),
                    Vector3::z(),
                    4,
                ));
            }
        }
        s
    }

    #[test]
    fn faces_split_by_normal_and_by_plane_offset() {
        let f = faces(&three_faces(), 30.0, 0.01);
        assert_eq!(f.len(), 3);
        assert_eq!(f[0].surfels.len(), 12000);
        assert!((f[0].normal - Vector3::z()).norm() < 1e-12);
        assert_eq!(f[1].surfels.len(), 6000);
        assert!((f[1].normal - Vector3::y()).norm() < 1e-12);
        assert_eq!(f[2].surfels.len(), 400);
        // With a gap larger than 10 cm the raised plate joins the big one.
        assert_eq!(faces(&three_faces(), 30.0, 0.2).len(), 2);
    }

    #[test]
    fn the_face_frame_is_right_handed_with_v_pointing_down() {
        let s = three_faces();
        let f = faces(&s, 30.0, 0.01);
        let side = FaceFrame::of(&f[1], &s);
        // The +y plate runs along x, 2 m long and 0.3 m tall.
        assert!(side.u.x.abs() > 1.0 - 1e-9, "{:?}", side.u);
        assert!((side.v - -Vector3::z()).norm() < 1e-9, "{:?}", side.v);
        assert!((side.u.cross(&side.v) - side.normal).norm() < 1e-9);
        assert!((side.u_range.1 - side.u_range.0 - 1.99).abs() < 1e-9);
        // Tilting by 40° keeps a unit direction 40° from the normal, leaning along u (φ = 0) or
        // v (φ = 90°).
        let d = side.direction(40.0, 0.0);
        assert!((d.norm() - 1.0).abs() < 1e-12);
        assert!((d.dot(&side.normal) - 40f64.to_radians().cos()).abs() < 1e-12);
        assert!((d.dot(&side.u) - 40f64.to_radians().sin()).abs() < 1e-12);
        let d = side.direction(40.0, 90.0);
        assert!((d.dot(&side.v) - 40f64.to_radians().sin()).abs() < 1e-12);
    }

    #[test]
    fn a_head_on_pass_covers_its_face_at_the_standoff() {
        let s = three_faces();
        let opts = SweepOptions {
            standoffs_m: vec![0.75],
            tilts_deg: vec![0.0],
            ..Default::default()
        };
        let (f, passes) = plan_passes(&s, &sensor(), &opts);
        assert_eq!(passes.len(), 3);
        // Footprint at 0.75 m: (632 / 525) · 0.75 = 0.903 m × (472 / 525) · 0.75 = 0.674 m;
        // steps ×0.8 = 0.722 m × 0.539 m. The 1.99 m × 0.59 m face takes 3 × 2 views, the
        // 1.99 m × 0.29 m face 3 × 1, the small plate 1.
        let sizes: Vec<usize> = passes.iter().map(|p| p.views.len()).collect();
        assert_eq!(sizes, vec![6, 3, 1]);
        let range = WorkingRange::default();
        for pass in &passes {
            let poses: Vec<_> = pass
                .views
                .iter()
                .map(|v| look_at(&v.eye, &v.target, &v.down, 0.0).unwrap())
                .collect();
            for &i in &f[pass.face].surfels {
                let seen = poses
                    .iter()
                    .any(|p| surfel_in_view(p, &sensor(), &range, i, &s[i]).is_some());
                assert!(seen, "surfel {i} at {:?} not covered", s[i].position);
            }
            // Boustrophedon: consecutive views of a pass are one grid step apart.
            for w in pass.views.windows(2) {
                let d = (w[1].eye - w[0].eye).norm();
                assert!(d < 0.722 + 1e-6, "{d}");
            }
        }
    }

    #[test]
    fn tilted_passes_come_in_eight_directions_per_tilt() {
        let s = three_faces();
        let (_, passes) = plan_passes(&s, &sensor(), &SweepOptions::default());
        // 3 faces × 3 standoffs × (1 + 8 + 8) directions.
        assert_eq!(passes.len(), 3 * 3 * 17);
        for p in &passes {
            for v in &p.views {
                let d = v.eye - v.target;
                assert!((d.norm() - p.standoff_m).abs() < 1e-9);
            }
        }
    }
}
