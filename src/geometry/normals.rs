//! PCA surface normals of an organised point cloud (paper 1, section II.C, ref. [19]): the normal
//! of a pixel is the eigenvector of the smallest eigenvalue of the covariance of the points in a
//! square pixel window around it, turned towards the camera, with the surface variation
//! `λ0 / (λ0 + λ1 + λ2)` as its curvature value.
//!
//! The moments of every window (count, Σp, Σppᵀ: ten numbers) come from integral images, so a
//! window of any size costs the same O(1) per pixel. Sums are in f64 and about the centroid of the
//! cloud, which keeps the `Σppᵀ/n − p̄p̄ᵀ` cancellation harmless. A window must not straddle a
//! depth jump: two neighbouring points p, q are on one surface when
//! `|z_q − z_p| ≤ max_slope · min(z) · |ray_q − ray_p| + depth_noise · z²` (ray = (x/z, y/z), so
//! the first term is the depth change of a surface inclined by up to atan(max_slope) to the image
//! plane, the second the sensor's noise); every pixel whose next valid neighbour to the right or
//! below (within a gap of [`MAX_GAP`] pixels) is not on its surface is flagged, flags are counted
//! by a further integral image, and the largest window in
//! `window_radius, ⅔·window_radius, …` without a flag is used; pixels next to a jump fall back to
//! an exact covariance over the `exact_radius` window from the neighbours whose depth agrees with
//! the centre's. Units: metres, camera optical frame (x right, y down, z forward).

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::cloud::{is_valid_point, OrganizedCloud};
use super::eigen::SymMat3;

/// Largest hole (in pixels) across which the depth-jump test still compares neighbours.
pub const MAX_GAP: usize = 3;

/// Channels of the moment integral image: n, x, y, z, xx, xy, xz, yy, yz, zz, jump flags.
const CH: usize = 11;
type Moments = [f64; CH];

/// Settings of the organised normal estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalParams {
    /// Half-size of the PCA window in pixels: the window is `(2r+1)²` pixels.
    pub window_radius: usize,
    /// Half-size of the exact window used next to depth jumps.
    pub exact_radius: usize,
    /// Steepest depth slope `|Δz| / lateral distance` of one surface (6 ≈ 80° from frontal).
    pub max_slope: f32,
    /// Depth noise allowance between neighbours, metres per m² of depth (× z²).
    pub depth_noise: f32,
    /// Fewest points in a window for a normal.
    pub min_neighbours: usize,
}

impl Default for NormalParams {
    fn default() -> Self {
        NormalParams {
            window_radius: 12,
            exact_radius: 3,
            max_slope: 6.0,
            depth_noise: 0.01,
            min_neighbours: 8,
        }
    }
}

/// Unit normals (towards the camera) and curvature per pixel; NaN where undefined.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NormalImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` unit normals in the optical frame, NaN where there is no normal.
    pub normals: Vec<Vector3<f32>>,
    /// `width × height` surface variations in [0, 1/3], NaN where there is no normal.
    pub curvature: Vec<f32>,
}

impl NormalImage {
    /// Normals of `cloud` (a one-off; use [`NormalEstimator`] to reuse buffers across frames).
    pub fn compute(cloud: &OrganizedCloud, params: &NormalParams) -> Self {
        let mut out = NormalImage::default();
        NormalEstimator::new(*params).estimate(cloud, &mut out);
        out
    }

    /// The normal of pixel index `i`, `None` where undefined.
    #[inline]
    pub fn get(&self, i: usize) -> Option<Vector3<f32>> {
        let n = self.normals[i];
        n.x.is_finite().then_some(n)
    }
}

/// The organised normal estimator with its reusable work buffers (integral images).
#[derive(Debug, Clone, Default)]
pub struct NormalEstimator {
    /// Settings.
    pub params: NormalParams,
    integral: Vec<Moments>,
    flags: Vec<u8>,
    carries: Vec<Moments>,
}

/// Whether neighbouring valid points `p` and `q` lie on one surface (see the module docs).
#[inline]
pub fn same_surface(p: &Point3<f32>, q: &Point3<f32>, params: &NormalParams) -> bool {
    // min(z) · |ray_q − ray_p| = |(q.xy · p.z − p.xy · q.z)| / max(z), without four divisions
    let ex = q.x * p.z - p.x * q.z;
    let ey = q.y * p.z - p.y * q.z;
    let zmax = p.z.max(q.z);
    let dz = (q.z - p.z).abs();
    dz * zmax
        <= params.max_slope * (ex * ex + ey * ey).sqrt() + params.depth_noise * zmax * zmax * zmax
}

impl NormalEstimator {
    /// An estimator with `params`.
    pub fn new(params: NormalParams) -> Self {
        NormalEstimator {
            params,
            ..Default::default()
        }
    }

    /// Estimate the normals of `cloud` into `out` (resized as needed).
    pub fn estimate(&mut self, cloud: &OrganizedCloud, out: &mut NormalImage) {
        let (w, h) = (cloud.width, cloud.height);
        out.width = w;
        out.height = h;
        out.normals.clear();
        out.normals.resize(w * h, Vector3::repeat(f32::NAN));
        out.curvature.clear();
        out.curvature.resize(w * h, f32::NAN);
        if w == 0 || h == 0 || cloud.points.len() != w * h {
            return;
        }
        let centre = centroid(&cloud.points);
        let Some(centre) = centre else {
            return;
        };
        self.flag_depth_jumps(cloud);
        self.build_integral(cloud, &centre);

        let p = self.params;
        let mut radii = Vec::new();
        let mut r = p.window_radius.max(1);
        while r > p.exact_radius {
            radii.push(r);
            r = (r * 2 / 3).min(r - 1);
        }
        let integral = &self.integral;
        let stride = w + 1;
        out.normals
            .par_chunks_mut(w)
            .zip(out.curvature.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (nrow, crow))| {
                for u in 0..w {
                    let i = v * w + u;
                    let pt = cloud.points[i];
                    if !is_valid_point(&pt) {
                        continue;
                    }
                    let mut result = None;
                    let mut sparse = false;
                    for &r in &radii {
                        let s = box_sum(integral, stride, w, h, u, v, r);
                        if s[10] > 0.0 {
                            continue;
                        }
                        if (s[0] as usize) < p.min_neighbours {
                            sparse = true;
                            break;
                        }
                        result = Some(normal_from_moments(&s));
                        break;
                    }
                    if result.is_none() && !sparse {
                        result = exact_normal(cloud, u, v, &centre, &p);
                    }
                    if let Some((n, curv)) = result {
                        let n = if n.dot(&Vector3::new(pt.x as f64, pt.y as f64, pt.z as f64)) > 0.0
                        {
                            -n
                        } else {
                            n
                        };
                        nrow[u] = Vector3::new(n.x as f32, n.y as f32, n.z as f32);
                        crow[u] = curv as f32;
                    }
                }
            });
    }

    /// Mark pixels whose right or lower next valid neighbour is across a depth jump.
    fn flag_depth_jumps(&mut self, cloud: &OrganizedCloud) {
        let (w, h) = (cloud.width, cloud.height);
        let params = self.params;
        self.flags.clear();
        self.flags.resize(w * h, 0);
        let pts = &cloud.points;
        self.flags
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(v, row)| {
                for (u, f) in row.iter_mut().enumerate() {
                    let p = pts[v * w + u];
                    if !is_valid_point(&p) {
                        continue;
                    }
                    let jump = |du: usize, dv: usize| -> bool {
                        for g in 1..=MAX_GAP {
                            let (uu, vv) = (u + du * g, v + dv * g);
                            if uu >= w || vv >= h {
                                return false;
                            }
                            let q = pts[vv * w + uu];
                            if is_valid_point(&q) {
                                return !same_surface(&p, &q, &params);
                            }
                        }
                        false
                    };
                    if jump(1, 0) || jump(0, 1) {
                        *f = 1;
                    }
                }
            });
    }

    /// Integral image of the centred moments and the jump flags, built in parallel stripes.
    fn build_integral(&mut self, cloud: &OrganizedCloud, centre: &Vector3<f64>) {
        let (w, h) = (cloud.width, cloud.height);
        let stride = w + 1;
        self.integral.clear();
        self.integral.resize(stride * (h + 1), [0.0; CH]);
        let stripes = (rayon::current_num_threads() * 2).clamp(1, h);
        let rows_per = h.div_ceil(stripes);
        let pts = &cloud.points;
        let flags = &self.flags;
        // pass 1: each stripe integrates its own rows (row 0 of the image stays zero)
        self.integral[stride..]
            .par_chunks_mut(stride * rows_per)
            .enumerate()
            .for_each(|(k, block)| {
                let v0 = k * rows_per;
                let rows = block.len() / stride;
                for r in 0..rows {
                    let v = v0 + r;
                    let (prev, cur) = block.split_at_mut(r * stride);
                    let prev_row = if r > 0 {
                        Some(&prev[(r - 1) * stride..r * stride])
                    } else {
                        None
                    };
                    let cur = &mut cur[..stride];
                    let mut acc = [0.0f64; CH];
                    cur[0] = [0.0; CH];
                    for u in 0..w {
                        let p = pts[v * w + u];
                        if is_valid_point(&p) {
                            let x = p.x as f64 - centre.x;
                            let y = p.y as f64 - centre.y;
                            let z = p.z as f64 - centre.z;
                            add_point_moments(&mut acc[..10], x, y, z);
                            acc[10] += flags[v * w + u] as f64;
                        }
                        let cell = &mut cur[u + 1];
                        match prev_row {
                            Some(pr) => {
                                let above = &pr[u + 1];
                                for c in 0..CH {
                                    cell[c] = acc[c] + above[c];
                                }
                            }
                            None => *cell = acc,
                        }
                    }
                }
            });
        // pass 2: carry the last row of every stripe into the following stripes
        let nblocks = h.div_ceil(rows_per);
        self.carries.clear();
        self.carries.resize(stride * nblocks, [0.0; CH]);
        for k in 1..nblocks {
            let last_row_of_prev = k * rows_per; // image row index (1-based rows) of stripe k-1's end
            for u in 0..stride {
                let below = self.integral[last_row_of_prev * stride + u];
                let prev = self.carries[(k - 1) * stride + u];
                let c = &mut self.carries[k * stride + u];
                for ch in 0..CH {
                    c[ch] = prev[ch] + below[ch];
                }
            }
        }
        let carries = &self.carries;
        self.integral[stride..]
            .par_chunks_mut(stride * rows_per)
            .enumerate()
            .skip(1)
            .for_each(|(k, block)| {
                let carry = &carries[k * stride..(k + 1) * stride];
                for row in block.chunks_mut(stride) {
                    for (cell, c) in row.iter_mut().zip(carry) {
                        for ch in 0..CH {
                            cell[ch] += c[ch];
                        }
                    }
                }
            });
    }
}

/// Mean of the valid points, f64.
fn centroid(points: &[Point3<f32>]) -> Option<Vector3<f64>> {
    let (n, s) = points
        .par_iter()
        .filter(|p| is_valid_point(p))
        .map(|p| (1usize, Vector3::new(p.x as f64, p.y as f64, p.z as f64)))
        .reduce(|| (0, Vector3::zeros()), |a, b| (a.0 + b.0, a.1 + b.1));
    (n > 0).then(|| s / n as f64)
}

/// Sum of the moments over the window of radius `r` around (u, v), clipped to the image.
#[inline]
fn box_sum(
    integral: &[Moments],
    stride: usize,
    w: usize,
    h: usize,
    u: usize,
    v: usize,
    r: usize,
) -> Moments {
    let u0 = u.saturating_sub(r);
    let v0 = v.saturating_sub(r);
    let u1 = (u + r + 1).min(w);
    let v1 = (v + r + 1).min(h);
    let a = &integral[v1 * stride + u1];
    let b = &integral[v0 * stride + u1];
    let c = &integral[v1 * stride + u0];
    let d = &integral[v0 * stride + u0];
    let mut s = [0.0; CH];
    for k in 0..CH {
        s[k] = a[k] - b[k] - c[k] + d[k];
    }
    s
}

/// Normal (unoriented) and surface variation from window moments.
#[inline]
fn normal_from_moments(s: &Moments) -> (Vector3<f64>, f64) {
    let inv = 1.0 / s[0];
    let (mx, my, mz) = (s[1] * inv, s[2] * inv, s[3] * inv);
    let cov = SymMat3 {
        xx: s[4] * inv - mx * mx,
        xy: s[5] * inv - mx * my,
        xz: s[6] * inv - mx * mz,
        yy: s[7] * inv - my * my,
        yz: s[8] * inv - my * mz,
        zz: s[9] * inv - mz * mz,
    };
    cov.normal_and_variation()
}

/// Exact covariance over the `exact_radius` window from the neighbours on the centre's surface.
fn exact_normal(
    cloud: &OrganizedCloud,
    u: usize,
    v: usize,
    centre: &Vector3<f64>,
    p: &NormalParams,
) -> Option<(Vector3<f64>, f64)> {
    let (w, h) = (cloud.width, cloud.height);
    let c = cloud.points[v * w + u];
    let r = p.exact_radius as isize;
    let mut s = [0.0f64; CH];
    for dv in -r..=r {
        let vv = v as isize + dv;
        if vv < 0 || vv >= h as isize {
            continue;
        }
        for du in -r..=r {
            let uu = u as isize + du;
            if uu < 0 || uu >= w as isize {
                continue;
            }
            let q = cloud.points[vv as usize * w + uu as usize];
            if !is_valid_point(&q) {
                continue;
            }
            if !same_surface(&c, &q, p) {
                continue;
            }
            let x = q.x as f64 - centre.x;
            let y = q.y as f64 - centre.y;
            let z = q.z as f64 - centre.z;
            s[0] += 1.0;
            s[1] += x;
            s[2] += y;
            s[3] += z;
            s[4] += x * x;
            s[5] += x * y;
            s[6] += x * z;
            s[7] += y * y;
            s[8] += y * z;
            s[9] += z * z;
        }
    }
    let need = p
        .min_neighbours
        .min(((2 * r + 1) * (2 * r + 1)) as usize / 2)
        .max(3);
    ((s[0] as usize) >= need).then(|| normal_from_moments(&s))
}

/// Add one centred point (x, y, z) to the moment sums `[n, Σx, Σy, Σz, Σxx, Σxy, Σxz, Σyy, Σyz, Σzz]`
/// from which the PCA covariance is formed (shared by the organised and the k-NN normals).
#[inline]
pub(crate) fn add_point_moments(acc: &mut [f64], x: f64, y: f64, z: f64) {
    acc[0] += 1.0;
    acc[1] += x;
    acc[2] += y;
    acc[3] += z;
    acc[4] += x * x;
    acc[5] += x * y;
    acc[6] += x * z;
    acc[7] += y * y;
    acc[8] += y * z;
    acc[9] += z * z;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{CameraIntrinsics, DepthImage};
    use crate::geometry::test_scene::{angle_deg, median, Gaussian};

    /// Depth image of the plane through `c` with unit normal `n` (towards the camera).
    fn plane_depth(
        cam: &CameraIntrinsics,
        c: Vector3<f64>,
        n: Vector3<f64>,
        noise: Option<&mut Gaussian>,
    ) -> DepthImage {
        let mut d = DepthImage::new(cam.width as usize, cam.height as usize);
        let mut noise = noise;
        for v in 0..cam.height as usize {
            for u in 0..cam.width as usize {
                let ray = cam.ray(u as f64, v as f64);
                let t = n.dot(&c) / n.dot(&ray);
                let mut z = t; // ray has z = 1
                if let Some(g) = noise.as_deref_mut() {
                    // Kinect-like axial noise (Nguyen et al. 2012) and 1 mm quantisation
                    let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
                    z += sigma * g.sample();
                    z = (z * 1e3).round() * 1e-3;
                }
                d.data[v * cam.width as usize + u] = z as f32;
            }
        }
        d
    }

    fn tilted(deg_x: f64, deg_y: f64) -> Vector3<f64> {
        let (ax, ay) = (deg_x.to_radians(), deg_y.to_radians());
        Vector3::new(ay.sin(), ax.sin() * ay.cos(), -ax.cos() * ay.cos()).normalize()
    }

    #[test]
    fn noise_free_plane_is_exact_and_flat() {
        let cam = CameraIntrinsics::centred(80, 60, 70.0);
        let n = tilted(20.0, -30.0);
        let depth = plane_depth(&cam, Vector3::new(0.0, 0.0, 0.8), n, None);
        let cloud = OrganizedCloud::from_depth(&cam, &depth);
        let img = NormalImage::compute(&cloud, &NormalParams::default());
        for i in 0..cloud.points.len() {
            let m = img.get(i).unwrap();
            let m = Vector3::new(m.x as f64, m.y as f64, m.z as f64);
            assert!(angle_deg(&m, &n) < 0.01, "pixel {i}: {m:?}");
            assert!(img.curvature[i] < 1e-4);
        }
    }

    #[test]
    fn noisy_plane_median_error_under_two_degrees() {
        // 640×480 at the Kinect's focal length, 0.5–1.0 m, tilted up to 45°
        let cam = CameraIntrinsics::centred(640, 480, 525.0);
        let mut g = Gaussian::new(11);
        for (z, tilt) in [(0.5, (0.0, 0.0)), (0.75, (30.0, 0.0)), (1.0, (0.0, 45.0))] {
            let n = tilted(tilt.0, tilt.1);
            let depth = plane_depth(&cam, Vector3::new(0.0, 0.0, z), n, Some(&mut g));
            let cloud = OrganizedCloud::from_depth(&cam, &depth);
            let img = NormalImage::compute(&cloud, &NormalParams::default());
            let errs: Vec<f64> = (0..cloud.points.len())
                .filter_map(|i| img.get(i))
                .map(|m| angle_deg(&Vector3::new(m.x as f64, m.y as f64, m.z as f64), &n))
                .collect();
            assert!(errs.len() > 300_000);
            let med = median(errs);
            eprintln!("plane at {z} m tilted {tilt:?}: median normal error {med:.3}°");
            assert!(med <= 2.0, "median {med}° at {z} m");
        }
    }

    #[test]
    fn window_does_not_cross_depth_jumps() {
        // a step: left half at 0.6 m, right half at 0.9 m, both facing the camera
        let cam = CameraIntrinsics::centred(60, 40, 60.0);
        let mut depth = DepthImage::new(60, 40);
        for v in 0..40 {
            for u in 0..60 {
                depth.data[v * 60 + u] = if u < 30 { 0.6 } else { 0.9 };
            }
        }
        // and a hole of two pixels in front of the jump on one row
        depth.data[10 * 60 + 29] = 0.0;
        depth.data[10 * 60 + 28] = 0.0;
        let cloud = OrganizedCloud::from_depth(&cam, &depth);
        let img = NormalImage::compute(&cloud, &NormalParams::default());
        let n = Vector3::new(0.0, 0.0, -1.0);
        for i in 0..cloud.points.len() {
            if let Some(m) = img.get(i) {
                let m = Vector3::new(m.x as f64, m.y as f64, m.z as f64);
                assert!(
                    angle_deg(&m, &n) < 1e-3,
                    "pixel {} {}: {m:?}",
                    i % 60,
                    i / 60
                );
            } else {
                assert!(!cloud.is_valid(i));
            }
        }
    }

    #[test]
    fn normals_face_the_camera_and_holes_stay_nan() {
        let cam = CameraIntrinsics::centred(30, 20, 30.0);
        let n = tilted(-40.0, 10.0);
        let mut depth = plane_depth(&cam, Vector3::new(0.0, 0.0, 0.7), n, None);
        depth.data[5] = 0.0;
        let cloud = OrganizedCloud::from_depth(&cam, &depth);
        let img = NormalImage::compute(&cloud, &NormalParams::default());
        assert!(img.get(5).is_none() && img.curvature[5].is_nan());
        for i in (0..600).filter(|&i| i != 5) {
            let m = img.get(i).unwrap();
            let p = cloud.points[i];
            assert!(m.dot(&p.coords) < 0.0);
        }
    }
}
