//! PCA surface normals of an organised point cloud (paper 1, section II.C, ref. \[19\]): the normal
//! of a pixel is the eigenvector of the smallest eigenvalue of the covariance of the points in a
//! square pixel window around it, turned towards the camera, with the surface variation
//! `λ0 / (λ0 + λ1 + λ2)` as its curvature value.
//!
//! The moments of every window (count, Σp, Σppᵀ and a count of depth-jump flags: eleven numbers)
//! come from separable sliding sums, so a window of any size costs the same O(1) per pixel: the
//! image is cut into bands of rows processed in parallel; in each band the column sums over the
//! window's rows slide down one row at a time (add the entering row, subtract the leaving one)
//! and the window sums slide along each row over those column sums. Sums are in f64 about a
//! point of the band (local centring), so the `Σppᵀ/n − p̄p̄ᵀ` cancellation is harmless, and
//! each band only ever adds and subtracts the same few hundred values (no drift over the frame).
//! A window must not straddle a depth jump: two neighbouring points p, q are on one surface when
//! `|z_q − z_p| ≤ max_slope · min(z) · |ray_q − ray_p| + depth_noise · z²` (ray = (x/z, y/z), so
//! the first term is the depth change of a surface inclined by up to atan(max_slope) to the image
//! plane, the second the sensor's noise); every pixel whose next valid neighbour to the right or
//! below (within a gap of [`MAX_GAP`] pixels) is not on its surface is flagged, the flags are
//! summed like the moments, and the largest window in `window_radius, ⅔·window_radius, …`
//! without a flag is used (the smaller windows' column sums are only kept in bands that have
//! flags); pixels next to a jump fall back to an exact covariance over the `exact_radius` window
//! from the neighbours whose depth agrees with the centre's. The 3×3 eigenproblem is solved in
//! closed form per pixel ([`SymMat3::normal_and_variation`]). Units: metres, camera optical
//! frame (x right, y down, z forward).

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::cloud::{is_valid_point, OrganizedCloud};
use super::eigen::{normals_batch, CovarianceBatch, SymMat3};

/// Largest hole (in pixels) across which the depth-jump test still compares neighbours.
pub const MAX_GAP: usize = 3;

/// Channels of the moment sums: n, x, y, z, xx, xy, xz, yy, yz, zz, jump flags, and a pad (so
/// that a pixel's moments are six pairs of f64 for the vector unit).
const CH: usize = 12;
/// The channel holding the count of depth-jump flags.
const FLAG: usize = 10;
type Moments = [f64; CH];

/// Fewest rows per parallel band (each band also sums `2 · window_radius` rows of apron).
const MIN_BAND_ROWS: usize = 32;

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

impl NormalParams {
    /// The window radii tried in turn, largest first: `window_radius, ⅔·window_radius, …` while
    /// larger than `exact_radius` (empty when `window_radius ≤ exact_radius`: exact windows only).
    pub fn window_radii(&self) -> Vec<usize> {
        let mut radii = Vec::new();
        let mut r = self.window_radius.max(1);
        while r > self.exact_radius {
            radii.push(r);
            r = (r * 2 / 3).min(r - 1);
        }
        radii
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

/// The organised normal estimator with its reusable work buffers (depth-jump flags and the
/// column sums of every band).
#[derive(Debug, Clone, Default)]
pub struct NormalEstimator {
    /// Settings.
    pub params: NormalParams,
    /// Per pixel: 0 no point, [`HAS_POINT`], or `HAS_POINT | JUMP`.
    state: Vec<u8>,
    bands: Vec<BandSums>,
}

/// Pixel state bit: the pixel has a point.
const HAS_POINT: u8 = 1;
/// Pixel state bit: the pixel's right or lower neighbour is across a depth jump.
const JUMP: u8 = 2;

/// The column sums of one band: per window radius, the moments of the `2r + 1` rows around the
/// current row in every column.
#[derive(Debug, Clone, Default)]
struct BandSums {
    columns: Vec<Vec<Moments>>,
    /// The covariances of one row's windows, solved together.
    batch: CovarianceBatch,
    /// The column of each covariance in `batch`.
    pending: Vec<usize>,
}

/// Whether neighbouring valid points `p` and `q` lie on one surface (see the module docs).
#[inline]
pub fn same_surface(p: &Point3<f32>, q: &Point3<f32>, params: &NormalParams) -> bool {
    // min(z) · |ray_q − ray_p| = |(q.xy · p.z − p.xy · q.z)| / max(z), without four divisions;
    // both sides of `dz·zmax − noise·zmax³ ≤ slope·|e|` squared, without the square root
    let ex = q.x * p.z - p.x * q.z;
    let ey = q.y * p.z - p.y * q.z;
    let zmax = p.z.max(q.z);
    let dz = (q.z - p.z).abs();
    let excess = dz * zmax - params.depth_noise * zmax * zmax * zmax;
    excess <= 0.0 || excess * excess <= params.max_slope * params.max_slope * (ex * ex + ey * ey)
}

impl NormalEstimator {
    /// An estimator with `params`.
    pub fn new(params: NormalParams) -> Self {
        NormalEstimator {
            params,
            ..Default::default()
        }
    }

    /// Estimate the normals of `cloud` into `out` (resized as needed; every pixel is written).
    pub fn estimate(&mut self, cloud: &OrganizedCloud, out: &mut NormalImage) {
        let (w, h) = (cloud.width, cloud.height);
        out.width = w;
        out.height = h;
        if out.normals.len() != w * h || out.curvature.len() != w * h {
            out.normals.clear();
            out.normals.resize(w * h, Vector3::repeat(f32::NAN));
            out.curvature.clear();
            out.curvature.resize(w * h, f32::NAN);
        }
        if w == 0 || h == 0 {
            return;
        }
        if cloud.points.len() != w * h {
            out.normals.fill(Vector3::repeat(f32::NAN));
            out.curvature.fill(f32::NAN);
            return;
        }
        self.flag_depth_jumps(cloud);
        let params = self.params;
        let radii = params.window_radii();
        let band_rows = h
            .div_ceil(4 * rayon::current_num_threads())
            .max(MIN_BAND_ROWS)
            .min(h);
        let nbands = h.div_ceil(band_rows);
        self.bands.resize_with(nbands, BandSums::default);
        let state = &self.state;
        out.normals
            .par_chunks_mut(w * band_rows)
            .zip(out.curvature.par_chunks_mut(w * band_rows))
            .zip(self.bands.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((normals, curvature), sums))| {
                let band = Band {
                    cloud,
                    state,
                    params: &params,
                    radii: &radii,
                    v0: b * band_rows,
                    v1: (b * band_rows + band_rows).min(h),
                };
                band.estimate(sums, normals, curvature);
            });
    }

    /// The state of every pixel: whether it has a point, and whether its right or lower next
    /// valid neighbour is across a depth jump.
    fn flag_depth_jumps(&mut self, cloud: &OrganizedCloud) {
        let (w, h) = (cloud.width, cloud.height);
        let params = self.params;
        self.state.clear();
        self.state.resize(w * h, 0);
        let pts = &cloud.points;
        self.state
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(v, row)| {
                for (u, f) in row.iter_mut().enumerate() {
                    let p = pts[v * w + u];
                    if !is_valid_point(&p) {
                        continue;
                    }
                    *f = HAS_POINT;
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
                        *f = HAS_POINT | JUMP;
                    }
                }
            });
    }
}

/// One band of rows `v0..v1` of the image, with what its windows read.
struct Band<'a> {
    cloud: &'a OrganizedCloud,
    state: &'a [u8],
    params: &'a NormalParams,
    radii: &'a [usize],
    v0: usize,
    v1: usize,
}

impl Band<'_> {
    /// Normals and curvature of the band's rows into `normals`, `curvature` (the band's slices).
    fn estimate(&self, sums: &mut BandSums, normals: &mut [Vector3<f32>], curvature: &mut [f32]) {
        let (w, h) = (self.cloud.width, self.cloud.height);
        let Some(origin) = self.origin() else {
            normals.fill(Vector3::repeat(f32::NAN));
            curvature.fill(f32::NAN);
            return;
        };
        // the smaller windows are only needed where a largest window holds a flag
        let active = match self.radii.first() {
            None => 0,
            Some(&rmax) => {
                let lo = self.v0.saturating_sub(rmax);
                let hi = (self.v1 + rmax).min(h);
                if self.state[lo * w..hi * w].iter().any(|&s| s & JUMP != 0) {
                    self.radii.len()
                } else {
                    1
                }
            }
        };
        sums.columns.resize_with(active, Vec::new);
        for (k, col) in sums.columns.iter_mut().enumerate() {
            col.clear();
            col.resize(w, [0.0; CH]);
            let r = self.radii[k];
            for vv in self.v0.saturating_sub(r)..=(self.v0 + r).min(h - 1) {
                self.slide_columns(col, Some(vv), None, &origin);
            }
        }
        for v in self.v0..self.v1 {
            if v > self.v0 {
                for (k, col) in sums.columns.iter_mut().enumerate() {
                    let r = self.radii[k];
                    let enter = (v + r < h).then_some(v + r);
                    let leave = (v > r).then(|| v - r - 1);
                    self.slide_columns(col, enter, leave, &origin);
                }
            }
            let row = (v - self.v0) * w..(v - self.v0 + 1) * w;
            self.solve_row(
                v,
                &sums.columns,
                &mut sums.batch,
                &mut sums.pending,
                &origin,
                &mut normals[row.clone()],
                &mut curvature[row],
            );
        }
    }

    /// The centring point of the band: the mean of the valid points of its first row that has any.
    fn origin(&self) -> Option<Vector3<f64>> {
        let w = self.cloud.width;
        (self.v0..self.v1).find_map(|v| {
            let (n, s) = self.cloud.points[v * w..(v + 1) * w]
                .iter()
                .filter(|p| is_valid_point(p))
                .fold((0usize, Vector3::zeros()), |(n, s), p| {
                    (n + 1, s + Vector3::new(p.x as f64, p.y as f64, p.z as f64))
                });
            (n > 0).then(|| s / n as f64)
        })
    }

    /// Add the moments of row `enter` to the column sums and subtract those of row `leave`.
    fn slide_columns(
        &self,
        col: &mut [Moments],
        enter: Option<usize>,
        leave: Option<usize>,
        origin: &Vector3<f64>,
    ) {
        let w = self.cloud.width;
        let pts = &self.cloud.points;
        if let Some(vv) = enter {
            let row = vv * w..(vv + 1) * w;
            for ((c, p), &s) in col.iter_mut().zip(&pts[row.clone()]).zip(&self.state[row]) {
                if s != 0 {
                    add(c, &point_moments(p, s, origin));
                }
            }
        }
        if let Some(vv) = leave {
            let row = vv * w..(vv + 1) * w;
            for ((c, p), &s) in col.iter_mut().zip(&pts[row.clone()]).zip(&self.state[row]) {
                if s != 0 {
                    sub(c, &point_moments(p, s, origin));
                }
            }
        }
    }

    /// Solve every pixel of row `v` from the column sums (`columns[k]` for radius `radii[k]`):
    /// the windows' covariances are collected in `batch` and solved together.
    fn solve_row(
        &self,
        v: usize,
        columns: &[Vec<Moments>],
        batch: &mut CovarianceBatch,
        pending: &mut Vec<usize>,
        origin: &Vector3<f64>,
        normals: &mut [Vector3<f32>],
        curvature: &mut [f32],
    ) {
        let w = self.cloud.width;
        let p = self.params;
        let nan = Vector3::repeat(f32::NAN);
        let (r0, col0) = match (self.radii.first(), columns.first()) {
            (Some(&r), Some(c)) => (r, c.as_slice()),
            _ => (0, &[][..]),
        };
        batch.clear();
        pending.clear();
        // the window sum of the largest radius slides along the row
        let mut acc = [0.0f64; CH];
        for c in col0.iter().take(r0.min(w - 1) + 1) {
            add(&mut acc, c);
        }
        for u in 0..w {
            if u > 0 && !col0.is_empty() {
                if u + r0 < w {
                    add(&mut acc, &col0[u + r0]);
                }
                if u > r0 {
                    sub(&mut acc, &col0[u - r0 - 1]);
                }
            }
            if self.state[v * w + u] == 0 {
                normals[u] = nan;
                curvature[u] = f32::NAN;
                continue;
            }
            // the common case: the largest window has no jump and enough points
            if !col0.is_empty() && acc[FLAG] == 0.0 && acc[0] >= p.min_neighbours as f64 {
                batch.push(&covariance(&acc));
                pending.push(u);
                continue;
            }
            let pt = self.cloud.points[v * w + u];
            let mut deferred = false;
            let mut sparse = false;
            for (k, &r) in self.radii.iter().enumerate() {
                let window = if k == 0 {
                    acc
                } else {
                    let mut s = [0.0f64; CH];
                    for c in &columns[k][u.saturating_sub(r)..(u + r + 1).min(w)] {
                        add(&mut s, c);
                    }
                    s
                };
                if window[FLAG] > 0.0 {
                    continue;
                }
                if window[0] < p.min_neighbours as f64 {
                    sparse = true;
                    break;
                }
                batch.push(&covariance(&window));
                pending.push(u);
                deferred = true;
                break;
            }
            if deferred {
                continue;
            }
            let result = if sparse {
                None
            } else {
                exact_normal(self.cloud, u, v, origin, p)
            };
            match result {
                Some((n, curv)) => {
                    write_oriented(&pt, &n, curv, &mut normals[u], &mut curvature[u])
                }
                None => {
                    normals[u] = nan;
                    curvature[u] = f32::NAN;
                }
            }
        }
        normals_batch(batch);
        for (j, &u) in pending.iter().enumerate() {
            let n = Vector3::new(batch.nx[j], batch.ny[j], batch.nz[j]);
            let pt = self.cloud.points[v * w + u];
            write_oriented(
                &pt,
                &n,
                batch.variation[j],
                &mut normals[u],
                &mut curvature[u],
            );
        }
    }
}

/// Store unit normal `n` turned towards the camera (away from the point `pt`) and `curv`.
#[inline]
fn write_oriented(
    pt: &Point3<f32>,
    n: &Vector3<f64>,
    curv: f64,
    normal: &mut Vector3<f32>,
    curvature: &mut f32,
) {
    let n = if n.dot(&Vector3::new(pt.x as f64, pt.y as f64, pt.z as f64)) > 0.0 {
        -n
    } else {
        *n
    };
    *normal = Vector3::new(n.x as f32, n.y as f32, n.z as f32);
    *curvature = curv as f32;
}

#[inline]
fn add(acc: &mut Moments, m: &Moments) {
    for k in 0..CH {
        acc[k] += m[k];
    }
}

#[inline]
fn sub(acc: &mut Moments, m: &Moments) {
    for k in 0..CH {
        acc[k] -= m[k];
    }
}

/// The moments `[1, x, y, z, xx, xy, xz, yy, yz, zz, flag, 0]` of the valid point `p` with
/// pixel state `state`, centred on `origin`.
#[inline]
fn point_moments(p: &Point3<f32>, state: u8, origin: &Vector3<f64>) -> Moments {
    let x = p.x as f64 - origin.x;
    let y = p.y as f64 - origin.y;
    let z = p.z as f64 - origin.z;
    [
        1.0,
        x,
        y,
        z,
        x * x,
        x * y,
        x * z,
        y * y,
        y * z,
        z * z,
        (state >> 1) as f64,
        0.0,
    ]
}

/// The covariance of the points of window moments `s`.
#[inline]
fn covariance(s: &Moments) -> SymMat3 {
    let inv = 1.0 / s[0];
    let (mx, my, mz) = (s[1] * inv, s[2] * inv, s[3] * inv);
    SymMat3 {
        xx: s[4] * inv - mx * mx,
        xy: s[5] * inv - mx * my,
        xz: s[6] * inv - mx * mz,
        yy: s[7] * inv - my * my,
        yz: s[8] * inv - my * mz,
        zz: s[9] * inv - mz * mz,
    }
}

/// Normal (unoriented) and surface variation from window moments.
#[inline]
fn normal_from_moments(s: &Moments) -> (Vector3<f64>, f64) {
    covariance(s).normal_and_variation()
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
            add_point_moments(&mut s, x, y, z);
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

    /// The estimator's rule evaluated directly: every window summed point by point.
    fn brute_force(cloud: &OrganizedCloud, p: &NormalParams) -> NormalImage {
        let (w, h) = (cloud.width, cloud.height);
        let mut est = NormalEstimator::new(*p);
        est.flag_depth_jumps(cloud);
        let mut out = NormalImage {
            width: w,
            height: h,
            normals: vec![Vector3::repeat(f32::NAN); w * h],
            curvature: vec![f32::NAN; w * h],
        };
        for v in 0..h {
            for u in 0..w {
                let c = cloud.points[v * w + u];
                if !is_valid_point(&c) {
                    continue;
                }
                let origin = Vector3::new(c.x as f64, c.y as f64, c.z as f64);
                let mut result = None;
                let mut sparse = false;
                for r in p.window_radii() {
                    let mut s = [0.0f64; CH];
                    for vv in v.saturating_sub(r)..(v + r + 1).min(h) {
                        for uu in u.saturating_sub(r)..(u + r + 1).min(w) {
                            let i = vv * w + uu;
                            if est.state[i] != 0 {
                                add(
                                    &mut s,
                                    &point_moments(&cloud.points[i], est.state[i], &origin),
                                );
                            }
                        }
                    }
                    if s[FLAG] > 0.0 {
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
                    result = exact_normal(cloud, u, v, &origin, p);
                }
                if let Some((n, curv)) = result {
                    let n = if n.dot(&origin) > 0.0 { -n } else { n };
                    out.normals[v * w + u] = Vector3::new(n.x as f32, n.y as f32, n.z as f32);
                    out.curvature[v * w + u] = curv as f32;
                }
            }
        }
        out
    }

    #[test]
    fn sliding_sums_equal_brute_force_windows() {
        // three bands of a 90×75 frame: a noisy tilted plane, a box in front of it (depth jumps:
        // every window radius and the exact fallback are used), holes, and an empty top band
        let cam = CameraIntrinsics::centred(90, 75, 80.0);
        let mut g = Gaussian::new(5);
        let mut depth = plane_depth(
            &cam,
            Vector3::new(0.0, 0.0, 0.9),
            tilted(25.0, -15.0),
            Some(&mut g),
        );
        for v in 0..75 {
            for u in 0..90 {
                let i = v * 90 + u;
                if (30..55).contains(&u) && (40..62).contains(&v) {
                    depth.data[i] = 0.6 + 0.001 * u as f32;
                }
                if v < 32 || (u * 7 + v * 13) % 17 == 0 {
                    depth.data[i] = 0.0;
                }
            }
        }
        let cloud = OrganizedCloud::from_depth(&cam, &depth);
        for params in [
            NormalParams::default(),
            NormalParams {
                window_radius: 7,
                exact_radius: 2,
                ..Default::default()
            },
            NormalParams {
                window_radius: 3,
                ..Default::default()
            },
        ] {
            let fast = NormalImage::compute(&cloud, &params);
            let slow = brute_force(&cloud, &params);
            let mut defined = 0;
            for i in 0..cloud.points.len() {
                assert_eq!(fast.get(i).is_some(), slow.get(i).is_some(), "pixel {i}");
                if let (Some(a), Some(b)) = (fast.get(i), slow.get(i)) {
                    defined += 1;
                    assert!((a - b).norm() < 1e-5, "pixel {i}: {a:?} vs {b:?}");
                    assert!((fast.curvature[i] - slow.curvature[i]).abs() < 1e-6);
                }
            }
            assert!(defined > 1500, "{defined} normals");
        }
    }

    #[test]
    fn reused_estimator_rewrites_every_pixel() {
        let cam = CameraIntrinsics::centred(40, 70, 40.0);
        let n = tilted(10.0, 20.0);
        let full =
            OrganizedCloud::from_depth(&cam, &plane_depth(&cam, Vector3::z() * 0.7, n, None));
        let mut holes = plane_depth(&cam, Vector3::z() * 0.7, n, None);
        holes.data[40 * 40..].iter_mut().for_each(|z| *z = 0.0);
        let holes = OrganizedCloud::from_depth(&cam, &holes);
        let mut est = NormalEstimator::new(NormalParams::default());
        let mut out = NormalImage::default();
        est.estimate(&full, &mut out);
        est.estimate(&holes, &mut out);
        let fresh = NormalImage::compute(&holes, &NormalParams::default());
        let bits = |img: &NormalImage| -> Vec<u32> {
            img.normals
                .iter()
                .flat_map(|n| [n.x, n.y, n.z])
                .chain(img.curvature.iter().copied())
                .map(f32::to_bits)
                .collect()
        };
        assert_eq!(bits(&out), bits(&fresh));
        assert!(out.get(40 * 40).is_none() && out.get(40 * 40 - 1).is_some());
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
