//! Registration of a depth image to the colour camera: the depth image of a separate depth camera
//! (its own optical frame `D`, intrinsics `K_d` and lens model) is resampled into the colour
//! camera's pixels (optical frame `C`, intrinsics `K_c`), as a RealSense driver's
//! `aligned_depth_to_color` topic does, so that the single-view core can treat it as registered
//! pixel for pixel (DESIGN.md, "Frame folder").
//!
//! Frames are ROS optical frames (x right, y down, z forward), lengths in metres, and
//! `depth_to_color` = `T_CD` is the pose of the depth optical frame in the colour optical frame
//! (`p_C = R p_D + t`; tf's transform from the depth frame to the colour frame). `ray_d(u, v)`
//! and `ray_c(i, j)` are the undistorted rays (x, y, 1) of a depth and a colour pixel (through
//! the lens models, [`super::lens`]). Two models of what a depth pixel (u, v) with z-depth `z_d`
//! stands for ([`RegistrationModel`]):
//!
//! **Mesh** (the default). The depth image is a surface mesh through the depth pixel *centres*
//! `P_D = z_d · ray_d(u, v)`: each 2 × 2 block of neighbouring centres a = (u, v),
//! b = (u + 1, v), c = (u, v + 1), d = (u + 1, v + 1) is two triangles, split along a–d
//! ((a, b, d), (a, d, c)) or b–c ((a, b, c), (b, d, c)). The corners are moved into `C`
//! (`P_C = R P_D + t`) and taken to the undistorted normalised colour image,
//! `q = (X_C / Z_C, Y_C / Z_C)`, where a triangle stays a triangle (central projection). A
//! colour pixel (i, j) whose ray `ray_c(i, j) = (x, y, 1)` has barycentric coordinates
//! λ₀, λ₁, λ₂ ≥ 0 in the triangle (q₀, q₁, q₂) sees the triangle's point with
//! `1 / z_C = λ₀ / Z₀ + λ₁ / Z₁ + λ₂ / Z₂`: inverse depth is affine in the normalised image on
//! any plane (`n · P = d` with `P = z (x, y, 1)` gives `1/z = (n_x x + n_y y + n_z) / d`), so a
//! plane is registered exactly, whatever its incidence. Candidate colour pixels are those in
//! the bounding box of the corners' colour pixels (through the colour lens, grown by 0.05 px
//! for the curvature of a side's image); the z-buffer keeps the nearest.
//!
//! *Discontinuity rule.* Two neighbouring centres i, j (rays θ_ij apart; ranges
//! `ρ = z_d |ray_d|`) are connected when a plane seen at an incidence of at most
//! φ_max = [`MESH_MAX_INCIDENCE_DEG`] could give both ranges:
//! `|ρ_i − ρ_j| ≤ g(θ_ij) · max(ρ_i, ρ_j) + δ`, `g(θ) = 1 − cos φ_max / cos(φ_max − θ)`
//! (≈ θ tan φ_max; on a plane ρ = p / cos ψ for the angle ψ between ray and normal, and two
//! rays θ apart both within φ_max differ in range by at most that fraction of the larger),
//! with δ = [`MESH_NOISE_ALLOWANCE_M`] for noise and 1 mm quantisation. At 0.5 m and the
//! D435's 0.0027 rad per pixel (640 px wide) that is 7.8 + 4 mm. A triangle is drawn only
//! when its three corners have depth (≠ 0) and are pairwise connected, so no depth is
//! invented between a foreground and a background (the occlusion shadow stays a hole). Of the
//! two splits of a block the one with more drawable triangles is taken, then the one whose
//! diagonal's ranges differ less (it folds along a crease).
//!
//! *Surface borders.* The mesh reaches only to the outermost centres: half a depth pixel along
//! the image border and along each discontinuity or hole, and all of a lone depth pixel or a
//! one-pixel line (no triangle), would be lost. So a depth pixel whose pixel square the drawn
//! triangles do not cover (a quarter of its square in each of its four blocks: both triangles,
//! or the one that leaves out the corner opposite it) also writes its fronto-parallel patch
//! (below) into a second z-buffer, used only where the mesh wrote nothing: the mesh's exact
//! depth is never overwritten by a patch, and a border keeps the patch model's coverage. Both
//! choices were measured while the mesh was built (the variant with holes is not kept): with
//! holes instead the noise-free pixel comparison of `tests/unregistered_depth.rs` lost 0.79 %
//! of the colour camera's depth pixels at 320×240 (0.14 % with the border patches, as the test
//! prints now) for 0.14 % instead of 0.19 % more than 5 mm off, the demo's
//! D435-like sweep (640×480) fuses 0.3 points better, but a 320×240 sweep 1.5 points worse
//! per surfel (96.40 % against 97.91 %, and below the patch model's 97.69 %): each hole and
//! edge of a noisy depth image costs a border band, and fewer pixels around a normal.
//!
//! **Fronto-parallel patch** (`patch`, the model before the mesh). A depth pixel stands for
//! the patch of the plane `Z_D = z_d` that its pixel square [u − ½, u + ½] × [v − ½, v + ½]
//! sees. Each depth pixel is
//!
//! 1. back-projected at its four corners, `P_D = z_d · ray_d(u ± ½, v ± ½)`, moved into `C` by
//!    `T_CD` and projected with `K_c` (and the colour lens model): the bounding box of the four
//!    colour pixels, grown by ½ px, holds the candidate colour pixels;
//! 2. for each candidate colour pixel (i, j) the colour ray `r_C = ray_c(i, j)` meets the
//!    patch's plane `n · P_C = z_d + n · t`, with `n = R e_z` (the depth optical axis in `C`), at
//!    `P_C = s r_C`, `s = (z_d + n · t) / (n · r_C)`; the candidate is accepted only when `P_C`
//!    lies inside this depth pixel's square: `P_D = Rᵀ (P_C − t)` projects with `K_d` to within
//!    ½ px of (u, v) in both axes;
//! 3. an accepted pixel gets `z_C = s`, the z-depth of `P_C` along the colour optical axis, and
//!    a z-buffer keeps the nearest of the depths written to one colour pixel (the occluder).
//!
//! On an oblique face a patch is off by up to ½ depth pixel × tan(incidence) near its sides,
//! and beside a depth edge a colour pixel up to 0.7 px beyond the edge gets the other side's
//! depth; between two neighbouring depth pixels whose depths differ (noise, 1 mm steps) the
//! patches leave a thin crack, `f_c · |t_xy| · Δz / z²` px wide.
//!
//! Both models give a colour pixel depth only where its ray meets the modelled surface: no
//! depth is invented, a depth image of another resolution or focal length is resampled without
//! gaps on smooth surfaces, holes stay 0, the occlusion shadow behind an edge (about
//! `f_c · |t| · (1/z_near − 1/z_far)` pixels wide) is a hole, and sensor flying pixels are
//! moved as they are. The transform and the intrinsics are fixed per [`DepthRegistration`]
//! (ray tables and the rule's per-edge factors built once), the image work is parallel over
//! depth rows (rayon) with atomic z-buffers (`fetch_min` on the bits of positive f32 depths, so
//! the result does not depend on the thread count) and no allocation per pixel (one z-buffer
//! per image, for the mesh a second one, a byte per block and one row pair of vertices per
//! worker).

use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicU32, Ordering};

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rayon::prelude::*;

use super::{CameraIntrinsics, DepthImage};

/// Largest footprint of one depth pixel (or mesh triangle) in the colour image, pixels per side
/// beyond the focal ratio: a patch seen edge-on (grazing) or right in front of the lens would
/// otherwise write a huge block; such a pixel or triangle is skipped.
const MAX_FOOTPRINT_SLACK_PX: f64 = 8.0;

/// Grazing limit φ_max of the mesh's discontinuity rule, degrees: two neighbouring depth pixels
/// are connected when a plane seen at an incidence of at most φ_max could give both ranges. The
/// simulated D435 reports no depth beyond 78°, a real one little beyond 80°; fusion drops
/// pixels beyond 75°.
pub const MESH_MAX_INCIDENCE_DEG: f64 = 80.0;

/// Allowance of the mesh's discontinuity rule for depth noise and quantisation, metres (added
/// to the range difference a plane at φ_max allows; about 2.5 σ of the difference of two
/// neighbours' depths at σ = 1.2 mm, the simulated sensor's noise floor, plus 1 mm steps).
pub const MESH_NOISE_ALLOWANCE_M: f64 = 0.004;

/// Barycentric tolerance of the triangle inside test: a colour ray exactly on an edge that two
/// triangles share, or through a corner, is inside both, whatever the rounding (f64 rays).
const BARYCENTRIC_EPS: f64 = 1e-9;

/// Colour pixels this far beyond the bounding box of a triangle's projected corners are tested
/// too: through a lens model a triangle's sides project to slightly curved lines (for
/// |k1| = 0.1 and a 2 px triangle about 1e-4 px off the chord); the inside test itself is exact.
const PROJECTION_MARGIN_PX: f64 = 0.05;

/// How a depth pixel is modelled when it is resampled into the colour camera (module
/// documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RegistrationModel {
    /// The depth image as a surface mesh through the depth pixel centres, cut at depth
    /// discontinuities (`mesh`, the default: exact on planes); the depth pixels at a surface's
    /// border keep their fronto-parallel patch where the mesh does not reach.
    #[default]
    Mesh,
    /// Each depth pixel as the fronto-parallel patch of its pixel square (`patch`, the model
    /// before the mesh: off by up to ½ depth pixel × tan(incidence) on oblique faces).
    FrontoParallel,
}

impl RegistrationModel {
    /// The name on the command line (`mesh`, `patch`).
    pub fn name(self) -> &'static str {
        match self {
            RegistrationModel::Mesh => "mesh",
            RegistrationModel::FrontoParallel => "patch",
        }
    }
}

impl fmt::Display for RegistrationModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RegistrationModel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mesh" => Ok(RegistrationModel::Mesh),
            "patch" => Ok(RegistrationModel::FrontoParallel),
            _ => Err(format!(
                "unknown depth registration model '{s}' (mesh or patch)"
            )),
        }
    }
}

/// Block triangle bits: the block's first triangle is drawn.
const TRI_0: u8 = 1;
/// The block's second triangle is drawn.
const TRI_1: u8 = 2;
/// The block is split along its anti-diagonal b–c (else along a–d).
const SPLIT_BC: u8 = 4;

/// Corners (a = 0, b = 1, c = 2, d = 3) of a block's two triangles, per split.
const TRIANGLES: [[[usize; 3]; 2]; 2] = [[[0, 1, 3], [0, 3, 2]], [[0, 1, 2], [1, 3, 2]]];

/// Whether the block's drawn triangles cover the quarter of the block at corner `k` (the
/// quarter of corner k's pixel square that lies in the block): both triangles, or the one
/// triangle that leaves out the corner opposite k.
fn covers_quarter(bits: u8, k: usize) -> bool {
    if bits & (TRI_0 | TRI_1) == TRI_0 | TRI_1 {
        return true;
    }
    // the single triangle drawn leaves out one corner; it covers the quarter opposite that one
    let omitted = match (bits & SPLIT_BC != 0, bits & TRI_0 != 0, bits & TRI_1 != 0) {
        (false, true, _) => 2, // (a, b, d)
        (false, _, true) => 1, // (a, d, c)
        (true, true, _) => 3,  // (a, b, c)
        (true, _, true) => 0,  // (b, d, c)
        _ => return false,
    };
    k == 3 - omitted
}

/// A depth pixel centre moved into the colour frame: its undistorted normalised colour image
/// coordinates, its inverse colour z-depth and its colour pixel coordinates (through the lens).
#[derive(Debug, Clone, Copy)]
struct Vertex {
    q: [f64; 2],
    inv_z: f64,
    px: [f64; 2],
}

impl Vertex {
    const NONE: Vertex = Vertex {
        q: [f64::NAN; 2],
        inv_z: f64::NAN,
        px: [f64::NAN; 2],
    };
}

/// The rigid motion and the colour rays shared by the image work of one [`DepthRegistration::register`].
struct Geometry<'a> {
    r: Matrix3<f64>,
    t: Vector3<f64>,
    zbuf_width: usize,
    zbuf_height: usize,
    rays: &'a [[f64; 2]],
}

/// The registration of one depth camera to one colour camera (see the module documentation).
#[derive(Debug, Clone)]
pub struct DepthRegistration {
    depth_camera: CameraIntrinsics,
    color_camera: CameraIntrinsics,
    depth_to_color: Isometry3<f64>,
    model: RegistrationModel,
    /// Mesh model: write the patches of the depth pixels at a surface's border (always, but
    /// in the unit tests that look at the mesh alone).
    border_patches: bool,
    /// Undistorted rays (x, y) of the depth pixel corners (u − ½, v − ½), (width + 1) × (height + 1).
    corner_rays: Vec<[f64; 2]>,
    /// Undistorted rays (x, y) of the depth pixel centres and the length of (x, y, 1), width × height.
    centre_rays: Vec<[f64; 3]>,
    /// Per depth pixel centre (u, v), the discontinuity rule's range factor
    /// g(θ) = 1 − cos φ_max / cos(φ_max − θ) of its mesh edges to (u + 1, v), (u, v + 1),
    /// (u + 1, v + 1), and of the edge from (u + 1, v) to (u, v + 1); NaN beyond the image.
    edge_factors: Vec<[f32; 4]>,
    /// Undistorted rays (x, y) of the colour pixel centres, row-major (f64: a colour ray through
    /// a depth pixel centre is then on that triangle corner to 1e-16, not to f32's 1e-8).
    color_rays: Vec<[f64; 2]>,
    /// Largest footprint side accepted, colour pixels.
    max_footprint_px: f64,
}

/// The undistorted rays (x, y) of every pixel centre of `camera`, row-major (parallel over rows).
fn ray_table(camera: &CameraIntrinsics) -> Vec<[f64; 2]> {
    let w = camera.width as usize;
    let mut rays = vec![[f64::NAN; 2]; camera.pixel_count()];
    if w > 0 {
        rays.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, r) in row.iter_mut().enumerate() {
                let ray = camera.ray(u as f64, v as f64);
                *r = [ray.x, ray.y];
            }
        });
    }
    rays
}

/// g(θ) = 1 − cos φ_max / cos(φ_max − θ) for the angle θ between two rays (module documentation).
fn range_factor(a: &Vector3<f64>, b: &Vector3<f64>, cos_max: f64, phi_max: f64) -> f32 {
    let theta = a.cross(b).norm().atan2(a.dot(b));
    if theta.is_nan() {
        return f32::NAN;
    }
    if theta >= phi_max {
        return 1.0;
    }
    (1.0 - cos_max / (phi_max - theta).cos()) as f32
}

impl DepthRegistration {
    /// The registration of `depth_camera` (its optical frame's pose in the colour optical frame:
    /// `depth_to_color`) to `color_camera`, with the default model ([`RegistrationModel::Mesh`]).
    /// Builds the ray tables (parallel over rows).
    pub fn new(
        depth_camera: &CameraIntrinsics,
        color_camera: &CameraIntrinsics,
        depth_to_color: &Isometry3<f64>,
    ) -> Self {
        let (w, h) = (depth_camera.width as usize, depth_camera.height as usize);
        let mut corner_rays = vec![[f64::NAN; 2]; (w + 1) * (h + 1)];
        corner_rays
            .par_chunks_mut(w + 1)
            .enumerate()
            .for_each(|(v, row)| {
                for (u, r) in row.iter_mut().enumerate() {
                    let ray = depth_camera.ray(u as f64 - 0.5, v as f64 - 0.5);
                    *r = [ray.x, ray.y];
                }
            });
        let mut centre_rays = vec![[f64::NAN; 3]; w * h];
        let mut edge_factors = vec![[f32::NAN; 4]; w * h];
        if w > 0 {
            centre_rays
                .par_chunks_mut(w)
                .enumerate()
                .for_each(|(v, row)| {
                    for (u, r) in row.iter_mut().enumerate() {
                        let ray = depth_camera.ray(u as f64, v as f64);
                        *r = [ray.x, ray.y, ray.norm()];
                    }
                });
            let phi_max = MESH_MAX_INCIDENCE_DEG.to_radians();
            let cos_max = phi_max.cos();
            let ray = |u: usize, v: usize| -> Option<Vector3<f64>> {
                (u < w && v < h).then(|| {
                    let [x, y, _] = centre_rays[v * w + u];
                    Vector3::new(x, y, 1.0)
                })
            };
            edge_factors
                .par_chunks_mut(w)
                .enumerate()
                .for_each(|(v, row)| {
                    for (u, e) in row.iter_mut().enumerate() {
                        let a = ray(u, v).expect("inside");
                        let g = |p: Option<Vector3<f64>>, q: Option<Vector3<f64>>| match (p, q) {
                            (Some(p), Some(q)) => range_factor(&p, &q, cos_max, phi_max),
                            _ => f32::NAN,
                        };
                        *e = [
                            g(Some(a), ray(u + 1, v)),
                            g(Some(a), ray(u, v + 1)),
                            g(Some(a), ray(u + 1, v + 1)),
                            g(ray(u + 1, v), ray(u, v + 1)),
                        ];
                    }
                });
        }
        let ratio = (color_camera.fx / depth_camera.fx).max(color_camera.fy / depth_camera.fy);
        DepthRegistration {
            depth_camera: *depth_camera,
            color_camera: *color_camera,
            depth_to_color: *depth_to_color,
            model: RegistrationModel::default(),
            border_patches: true,
            corner_rays,
            centre_rays,
            edge_factors,
            color_rays: ray_table(color_camera),
            max_footprint_px: 4.0 * ratio.max(1.0) + MAX_FOOTPRINT_SLACK_PX,
        }
    }

    /// The same registration with another model of the depth pixels.
    pub fn with_model(mut self, model: RegistrationModel) -> Self {
        self.model = model;
        self
    }

    /// The model of the depth pixels.
    pub fn model(&self) -> RegistrationModel {
        self.model
    }

    /// The depth camera.
    pub fn depth_camera(&self) -> &CameraIntrinsics {
        &self.depth_camera
    }

    /// The colour camera.
    pub fn color_camera(&self) -> &CameraIntrinsics {
        &self.color_camera
    }

    /// The depth optical frame's pose in the colour optical frame.
    pub fn depth_to_color(&self) -> &Isometry3<f64> {
        &self.depth_to_color
    }

    /// True when this registration was built for these cameras and this transform.
    pub fn is_for(
        &self,
        depth_camera: &CameraIntrinsics,
        color_camera: &CameraIntrinsics,
        depth_to_color: &Isometry3<f64>,
    ) -> bool {
        self.depth_camera == *depth_camera
            && self.color_camera == *color_camera
            && self.depth_to_color == *depth_to_color
    }

    /// `depth` (z-depth of the depth camera, metres, 0 = none) registered to the colour camera
    /// with [`Self::model`]: an image of the colour camera's size with z along the colour
    /// optical axis, 0 where no depth is seen. Fails when `depth` is not the depth camera's size.
    pub fn register(&self, depth: &DepthImage) -> Result<DepthImage, String> {
        let (w, h) = (
            self.depth_camera.width as usize,
            self.depth_camera.height as usize,
        );
        if (depth.width, depth.height) != (w, h) || depth.data.len() != w * h {
            return Err(format!(
                "the depth image is {}x{} pixels, its camera info {w}x{h}",
                depth.width, depth.height
            ));
        }
        let (cw, ch) = (
            self.color_camera.width as usize,
            self.color_camera.height as usize,
        );
        let geo = Geometry {
            r: *self.depth_to_color.rotation.to_rotation_matrix().matrix(),
            t: self.depth_to_color.translation.vector,
            zbuf_width: cw,
            zbuf_height: ch,
            rays: &self.color_rays,
        };
        let new_zbuf =
            || -> Vec<AtomicU32> { (0..cw * ch).map(|_| AtomicU32::new(u32::MAX)).collect() };
        let patches = new_zbuf();
        let data = match self.model {
            RegistrationModel::FrontoParallel => {
                if w > 0 {
                    depth.data.par_chunks(w).enumerate().for_each(|(v, row)| {
                        for (u, &z) in row.iter().enumerate() {
                            self.draw_patch(&geo, &patches, u, v, z);
                        }
                    });
                }
                patches
                    .into_iter()
                    .map(|a| depth_of(a.into_inner()))
                    .collect()
            }
            RegistrationModel::Mesh => {
                let mesh = new_zbuf();
                self.draw_mesh(&geo, depth, &mesh, &patches);
                mesh.into_iter()
                    .zip(patches)
                    .map(|(m, p)| {
                        let m = m.into_inner();
                        depth_of(if m == u32::MAX { p.into_inner() } else { m })
                    })
                    .collect()
            }
        };
        Ok(DepthImage {
            width: cw,
            height: ch,
            data,
        })
    }

    /// Write depth pixel (u, v)'s fronto-parallel patch into `zbuf` (steps 1–3 of the patch
    /// model in the module documentation).
    fn draw_patch(&self, geo: &Geometry, zbuf: &[AtomicU32], u: usize, v: usize, z: f32) {
        if !(z.is_finite() && z > 0.0) {
            return;
        }
        let w = self.depth_camera.width as usize;
        let (cw, ch) = (geo.zbuf_width, geo.zbuf_height);
        let (r, t) = (&geo.r, &geo.t);
        let cc = &self.color_camera;
        let z = z as f64;
        // 1. the footprint's bounding box in the colour image
        let (mut umin, mut umax) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (du, dv) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let [x, y] = self.corner_rays[(v + dv) * (w + 1) + u + du];
            let p = r * Vector3::new(x * z, y * z, z) + t;
            match cc.project(&Point3::from(p)) {
                Some((pu, pv)) if pu.is_finite() && pv.is_finite() => {
                    umin = umin.min(pu);
                    umax = umax.max(pu);
                    vmin = vmin.min(pv);
                    vmax = vmax.max(pv);
                }
                _ => return,
            }
        }
        if umax - umin > self.max_footprint_px || vmax - vmin > self.max_footprint_px {
            return;
        }
        let i0 = (umin - 0.5).ceil().max(0.0);
        let i1 = (umax + 0.5).floor().min(cw as f64 - 1.0);
        let j0 = (vmin - 0.5).ceil().max(0.0);
        let j1 = (vmax + 0.5).floor().min(ch as f64 - 1.0);
        if i0 > i1 || j0 > j1 {
            return;
        }
        let n = r * Vector3::z();
        let c = z + n.dot(t);
        for j in j0 as usize..=j1 as usize {
            for i in i0 as usize..=i1 as usize {
                // 2. the colour ray meets the patch's plane
                let [rx, ry] = geo.rays[j * cw + i];
                let rc = Vector3::new(rx, ry, 1.0);
                let denom = n.dot(&rc);
                if denom.is_nan() || denom <= 1e-9 {
                    continue;
                }
                let s = c / denom;
                if s.is_nan() || s <= 0.0 {
                    continue;
                }
                let pd = r.transpose() * (rc * s - t);
                let Some((ud, vd)) = self.depth_camera.project(&Point3::from(pd)) else {
                    continue;
                };
                if (ud - u as f64).abs() > 0.5 || (vd - v as f64).abs() > 0.5 {
                    continue;
                }
                // 3. z along the colour optical axis, nearest wins
                write_min(zbuf, j * cw + i, s);
            }
        }
    }

    /// The triangles (bits [`TRI_0`], [`TRI_1`], [`SPLIT_BC`]) drawn in the block of depth
    /// pixel centres a = (u, v), b = (u + 1, v), c = (u, v + 1), d = (u + 1, v + 1) by the
    /// discontinuity rule (module documentation).
    fn block_triangles(&self, depth: &[f32], u: usize, v: usize) -> u8 {
        let w = self.depth_camera.width as usize;
        let idx = [
            v * w + u,
            v * w + u + 1,
            (v + 1) * w + u,
            (v + 1) * w + u + 1,
        ];
        let mut rho = [0.0f64; 4];
        for (k, &i) in idx.iter().enumerate() {
            let z = depth[i];
            if !(z.is_finite() && z > 0.0) {
                rho[k] = f64::NAN;
            } else {
                rho[k] = z as f64 * self.centre_rays[i][2];
            }
        }
        let connected = |i: usize, j: usize, g: f32| {
            let (a, b) = (rho[i], rho[j]);
            (a - b).abs() <= g as f64 * a.max(b) + MESH_NOISE_ALLOWANCE_M
        };
        let (ea, eb, ec) = (
            &self.edge_factors[idx[0]],
            &self.edge_factors[idx[1]],
            &self.edge_factors[idx[2]],
        );
        let ab = connected(0, 1, ea[0]);
        let ac = connected(0, 2, ea[1]);
        let ad = connected(0, 3, ea[2]);
        let bc = connected(1, 2, ea[3]);
        let bd = connected(1, 3, eb[1]);
        let cd = connected(2, 3, ec[0]);
        let s0 = [ab && bd && ad, ad && cd && ac];
        let s1 = [ab && bc && ac, bd && cd && bc];
        let count = |s: [bool; 2]| s[0] as u8 + s[1] as u8;
        let (n0, n1) = (count(s0), count(s1));
        let split_bc =
            n1 > n0 || (n1 == n0 && n0 > 0 && (rho[1] - rho[2]).abs() < (rho[0] - rho[3]).abs());
        let s = if split_bc { s1 } else { s0 };
        (if split_bc { SPLIT_BC } else { 0 }) | (s[0] as u8 * TRI_0) | (s[1] as u8 * TRI_1)
    }

    /// The mesh model: triangles into `mesh`, the patches of the depth pixels at a surface's
    /// border (whose pixel square the drawn triangles do not cover) into `patches`.
    fn draw_mesh(
        &self,
        geo: &Geometry,
        depth: &DepthImage,
        mesh: &[AtomicU32],
        patches: &[AtomicU32],
    ) {
        let (w, h) = (depth.width, depth.height);
        if w == 0 || h == 0 {
            return;
        }
        // the triangles of every block (u, v), u < w − 1, v < h − 1, at index v × w + u
        let mut blocks = vec![0u8; w * h];
        blocks
            .par_chunks_mut(w)
            .enumerate()
            .take(h - 1)
            .for_each(|(v, row)| {
                for (u, b) in row.iter_mut().take(w - 1).enumerate() {
                    *b = self.block_triangles(&depth.data, u, v);
                }
            });
        // the triangles, one block row at a time, its two rows of vertices computed once
        (0..h - 1).into_par_iter().for_each_init(
            || vec![Vertex::NONE; 2 * w],
            |vertices, v| {
                let brow = &blocks[v * w..(v + 1) * w];
                if brow.iter().all(|&b| b & (TRI_0 | TRI_1) == 0) {
                    return;
                }
                for (k, vert) in vertices.iter_mut().enumerate() {
                    let (u, vv) = (k % w, v + k / w);
                    *vert = self.vertex(geo, u, vv, depth.data[vv * w + u]);
                }
                for (u, &bits) in brow.iter().enumerate() {
                    if bits & (TRI_0 | TRI_1) == 0 {
                        continue;
                    }
                    let corners = [
                        &vertices[u],
                        &vertices[u + 1],
                        &vertices[w + u],
                        &vertices[w + u + 1],
                    ];
                    let split = &TRIANGLES[(bits & SPLIT_BC != 0) as usize];
                    for (tri, bit) in split.iter().zip([TRI_0, TRI_1]) {
                        if bits & bit != 0 {
                            self.draw_triangle(
                                geo,
                                mesh,
                                [corners[tri[0]], corners[tri[1]], corners[tri[2]]],
                            );
                        }
                    }
                }
            },
        );

        // the patch of every depth pixel whose square the drawn triangles do not cover
        if !self.border_patches {
            return;
        }
        depth.data.par_chunks(w).enumerate().for_each(|(v, row)| {
            for (u, &z) in row.iter().enumerate() {
                if !(z.is_finite() && z > 0.0) {
                    continue;
                }
                let block = |bu: usize, bv: usize| blocks[bv * w + bu];
                let inside = u > 0
                    && v > 0
                    && u + 1 < w
                    && v + 1 < h
                    && covers_quarter(block(u - 1, v - 1), 3)
                    && covers_quarter(block(u, v - 1), 2)
                    && covers_quarter(block(u - 1, v), 1)
                    && covers_quarter(block(u, v), 0);
                if !inside {
                    self.draw_patch(geo, patches, u, v, z);
                }
            }
        });
    }

    /// Depth pixel centre (u, v) at z-depth `z` moved into the colour frame.
    fn vertex(&self, geo: &Geometry, u: usize, v: usize, z: f32) -> Vertex {
        if !(z.is_finite() && z > 0.0) {
            return Vertex::NONE;
        }
        let w = self.depth_camera.width as usize;
        let [x, y, _] = self.centre_rays[v * w + u];
        let z = z as f64;
        let p = geo.r * Vector3::new(x * z, y * z, z) + geo.t;
        if p.z.is_nan() || p.z <= 0.0 {
            return Vertex::NONE;
        }
        match self.color_camera.project(&Point3::from(p)) {
            Some((pu, pv)) if pu.is_finite() && pv.is_finite() => Vertex {
                q: [p.x / p.z, p.y / p.z],
                inv_z: 1.0 / p.z,
                px: [pu, pv],
            },
            _ => Vertex::NONE,
        }
    }

    /// Rasterise one mesh triangle into `zbuf`: every colour pixel whose ray passes through it
    /// gets the z-depth of that point (inverse depth interpolated barycentrically in the
    /// undistorted normalised colour image, exact for the triangle's plane).
    fn draw_triangle(&self, geo: &Geometry, zbuf: &[AtomicU32], tri: [&Vertex; 3]) {
        let [a, b, c] = tri;
        if !(a.inv_z > 0.0 && b.inv_z > 0.0 && c.inv_z > 0.0) {
            return;
        }
        let umin = a.px[0].min(b.px[0]).min(c.px[0]);
        let umax = a.px[0].max(b.px[0]).max(c.px[0]);
        let vmin = a.px[1].min(b.px[1]).min(c.px[1]);
        let vmax = a.px[1].max(b.px[1]).max(c.px[1]);
        if umax - umin > self.max_footprint_px || vmax - vmin > self.max_footprint_px {
            return;
        }
        let (cw, ch) = (geo.zbuf_width, geo.zbuf_height);
        let i0 = (umin - PROJECTION_MARGIN_PX).ceil().max(0.0);
        let i1 = (umax + PROJECTION_MARGIN_PX).floor().min(cw as f64 - 1.0);
        let j0 = (vmin - PROJECTION_MARGIN_PX).ceil().max(0.0);
        let j1 = (vmax + PROJECTION_MARGIN_PX).floor().min(ch as f64 - 1.0);
        if i0 > i1 || j0 > j1 {
            return;
        }
        let e1 = [b.q[0] - a.q[0], b.q[1] - a.q[1]];
        let e2 = [c.q[0] - a.q[0], c.q[1] - a.q[1]];
        let den = e1[0] * e2[1] - e1[1] * e2[0];
        let scale = e1[0] * e1[0] + e1[1] * e1[1] + e2[0] * e2[0] + e2[1] * e2[1];
        if den.is_nan() || den.abs() <= 1e-12 * scale {
            return; // edge-on to the colour camera
        }
        let inv_den = 1.0 / den;
        for j in j0 as usize..=j1 as usize {
            for i in i0 as usize..=i1 as usize {
                let [rx, ry] = geo.rays[j * cw + i];
                let (wx, wy) = (rx - a.q[0], ry - a.q[1]);
                let l1 = (wx * e2[1] - wy * e2[0]) * inv_den;
                let l2 = (e1[0] * wy - e1[1] * wx) * inv_den;
                let l0 = 1.0 - l1 - l2;
                if l0 >= -BARYCENTRIC_EPS && l1 >= -BARYCENTRIC_EPS && l2 >= -BARYCENTRIC_EPS {
                    let inv_z = l0 * a.inv_z + l1 * b.inv_z + l2 * c.inv_z;
                    if inv_z > 0.0 {
                        write_min(zbuf, j * cw + i, 1.0 / inv_z);
                    }
                }
            }
        }
    }
}

/// Keep the nearer of `z` and what `zbuf[k]` holds (the bits of positive f32 depths order as
/// the depths do, so `fetch_min` keeps the nearest whatever the order of the writes).
#[inline]
fn write_min(zbuf: &[AtomicU32], k: usize, z: f64) {
    let z = z as f32;
    if z.is_finite() && z > 0.0 {
        zbuf[k].fetch_min(z.to_bits(), Ordering::Relaxed);
    }
}

/// The depth a z-buffer entry holds (0: none written).
#[inline]
fn depth_of(bits: u32) -> f32 {
    if bits == u32::MAX {
        0.0
    } else {
        f32::from_bits(bits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::LensDistortion;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    const PATCH: RegistrationModel = RegistrationModel::FrontoParallel;
    const MESH: RegistrationModel = RegistrationModel::Mesh;
    const MODELS: [RegistrationModel; 2] = [MESH, PATCH];

    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> DepthImage {
        let mut d = DepthImage::new(w, h);
        for v in 0..h {
            for u in 0..w {
                d.data[v * w + u] = f(u, v);
            }
        }
        d
    }

    fn register(
        depth_cam: &CameraIntrinsics,
        color: &CameraIntrinsics,
        t: &Isometry3<f64>,
        model: RegistrationModel,
        d: &DepthImage,
    ) -> DepthImage {
        DepthRegistration::new(depth_cam, color, t)
            .with_model(model)
            .register(d)
            .unwrap()
    }

    #[test]
    fn the_model_names_parse_back() {
        assert_eq!(RegistrationModel::default(), MESH);
        for m in MODELS {
            assert_eq!(m.name().parse::<RegistrationModel>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
        }
        let e = "fronto".parse::<RegistrationModel>().unwrap_err();
        assert!(e.contains("'fronto'") && e.contains("mesh or patch"), "{e}");
    }

    #[test]
    fn identity_with_the_same_camera_is_the_same_image() {
        // every valid pixel is a corner of a drawn triangle (a ramp, holes on anti-diagonals),
        // and with the identity each colour ray passes through its own depth pixel's centre
        let cam = CameraIntrinsics::centred(40, 30, 35.0);
        let d = image(40, 30, |u, v| {
            if (u + v) % 7 == 0 {
                0.0
            } else {
                0.5 + 0.013 * u as f32 + 0.007 * v as f32
            }
        });
        let lens = cam.with_distortion(LensDistortion::plumb_bob([-0.1, 0.02, 0.0005, 0.0, 0.0]));
        for model in MODELS {
            let got = register(&cam, &cam, &Isometry3::identity(), model, &d);
            if model == PATCH {
                assert_eq!(got, d);
            }
            // through a lens too (to the lens model's Newton inversion)
            let lensed = register(&lens, &lens, &Isometry3::identity(), model, &d);
            for got in [got, lensed] {
                for (a, b) in got.data.iter().zip(&d.data) {
                    assert!((a - b).abs() <= 1e-6 * b, "{model}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn an_x_translation_shifts_by_f_t_over_z_pixels() {
        // f = 100 px, t = 5 cm, z = 1 m: the colour camera sees the depth camera's pixel u at
        // u + f t / z = u + 5 (the depth camera sits 5 cm right of the colour camera, so a
        // point straight ahead of it is right of the colour axis).
        let cam = CameraIntrinsics::centred(30, 10, 100.0);
        let t = Isometry3::translation(0.05, 0.0, 0.0);
        // a one-pixel column: its patches land on column 17 (the mesh has no triangle there)
        let d = image(30, 10, |u, _| if u == 12 { 1.0 } else { 0.0 });
        for model in MODELS {
            let got = register(&cam, &cam, &t, model, &d);
            for v in 0..10 {
                for u in 0..30 {
                    let want = if u == 17 { 1.0 } else { 0.0 };
                    assert_eq!(got.data[v * 30 + u], want, "{model} ({u}, {v})");
                }
            }
        }
        // a plane at 1 m: shifted by 5 columns, the 5 columns the depth camera cannot see empty
        let plane = image(30, 10, |_, _| 1.0);
        for model in MODELS {
            let got = register(&cam, &cam, &t, model, &plane);
            for v in 0..10 {
                for u in 0..30 {
                    let want = if u >= 5 { 1.0 } else { 0.0 };
                    assert_eq!(got.data[v * 30 + u], want, "{model} ({u}, {v})");
                }
            }
        }
    }

    #[test]
    fn a_lone_depth_pixel_or_line_keeps_its_patch_and_a_2x2_block_is_two_triangles() {
        // Hand-worked: identity, same camera. A lone pixel or a one-pixel line spans no
        // triangle, so the mesh model writes their fronto-parallel patches: each covers its own
        // colour pixel. With a 5 cm baseline (f = 100 px, 1 m: shift 5 px) the lone pixel
        // (5, 4) lands on colour (10, 4) only. A 2 × 2 block is two triangles whose corners are
        // its four centres: the 4 colour pixels (each colour ray through a centre) at the
        // block's depths; its pixels' patches reach only where the mesh is not.
        let cam = CameraIntrinsics::centred(12, 10, 20.0);
        let id = Isometry3::identity();
        let lone = image(12, 10, |u, v| if (u, v) == (5, 4) { 0.8 } else { 0.0 });
        let line = image(12, 10, |u, v| if v == 4 && u > 2 { 0.8 } else { 0.0 });
        for model in MODELS {
            assert_eq!(register(&cam, &cam, &id, model, &lone), lone, "{model}");
            assert_eq!(register(&cam, &cam, &id, model, &line), line, "{model}");
        }
        let wide = CameraIntrinsics::centred(12, 10, 100.0);
        let one = image(12, 10, |u, v| if (u, v) == (5, 4) { 1.0 } else { 0.0 });
        let shifted = register(
            &wide,
            &wide,
            &Isometry3::translation(0.05, 0.0, 0.0),
            MESH,
            &one,
        );
        let want = image(12, 10, |u, v| if (u, v) == (10, 4) { 1.0 } else { 0.0 });
        assert_eq!(shifted, want);
        let block = image(12, 10, |u, v| match (u, v) {
            (5, 4) => 0.8,
            (6, 4) => 0.81,
            (5, 5) => 0.82,
            (6, 5) => 0.83,
            _ => 0.0,
        });
        let got = register(&cam, &cam, &id, MESH, &block);
        for (k, (&a, &b)) in got.data.iter().zip(&block.data).enumerate() {
            assert!((a - b).abs() <= 1e-6, "pixel {k}: {a} vs {b}");
        }
    }

    #[test]
    fn a_depth_camera_further_forward_reports_larger_colour_depth() {
        // depth camera 2 cm in front of the colour camera: z_C = z_D + 0.02 on the axis
        let cam = CameraIntrinsics::centred(21, 21, 50.0);
        let d = image(21, 21, |_, _| 0.8);
        let t = Isometry3::translation(0.0, 0.0, 0.02);
        for model in MODELS {
            let got = register(&cam, &cam, &t, model, &d);
            assert!((got.data[10 * 21 + 10] - 0.82).abs() < 1e-6, "{model}");
            // the plane Z_D = 0.8 is Z_C = 0.82 everywhere it is seen
            assert!(got
                .data
                .iter()
                .all(|&z| z == 0.0 || (z - 0.82).abs() < 1e-6));
        }
    }

    #[test]
    fn occlusion_keeps_the_nearer_point() {
        // t = 5 cm, f = 100 px: a point at 1 m in depth column 10 and one at 0.5 m in column 5
        // both land on colour column 15 (10 + 5, 5 + 10); the nearer one wins.
        let cam = CameraIntrinsics::centred(30, 3, 100.0);
        let d = image(30, 3, |u, v| match (u, v) {
            (10, 1) => 1.0,
            (5, 1) => 0.5,
            _ => 0.0,
        });
        let t = Isometry3::translation(0.05, 0.0, 0.0);
        for model in MODELS {
            let got = register(&cam, &cam, &t, model, &d);
            assert_eq!(got.data[30 + 15], 0.5, "{model}");
            assert_eq!(got.data.iter().filter(|&&z| z > 0.0).count(), 1);
        }
        // the same with surfaces for the mesh: a plane at 1 m (columns 8–12) and one at 0.5 m
        // (columns 3–7): colour columns 13–17 and 13–17 again; the nearer plane is kept
        let d = image(30, 3, |u, _| match u {
            8..=12 => 1.0,
            3..=7 => 0.5,
            _ => 0.0,
        });
        let got = register(&cam, &cam, &t, MESH, &d);
        for v in 0..3 {
            for u in 0..30 {
                let want = if (13..=17).contains(&u) { 0.5 } else { 0.0 };
                assert_eq!(got.data[v * 30 + u], want, "({u}, {v})");
            }
        }
    }

    #[test]
    fn a_step_edge_leaves_the_occlusion_shadow_a_hole_and_invents_nothing_between() {
        // Hand-worked: f = 100 px for both, the depth camera 5 cm right of colour. Background
        // at 1 m in depth columns 0–14 lands on colour columns 5–19 (shift f t / z = 5), the
        // foreground at 0.5 m in columns 15–29 on 25–39 (shift 10). Colour columns 20–24 see
        // the background the depth camera cannot see behind the foreground: the occlusion
        // shadow, f t (1/z_near − 1/z_far) = 5 px wide. The blocks between depth columns 14
        // and 15 (0.5 m apart, far beyond g(θ) ρ + δ ≈ 6 cm) are cut, so the shadow stays a
        // hole and no depth between 0.5 and 1 m is written.
        let (w, h) = (30usize, 8usize);
        let depth_cam = CameraIntrinsics::centred(w as u32, h as u32, 100.0);
        let color = CameraIntrinsics::centred(40, h as u32, 100.0);
        let color = CameraIntrinsics {
            cx: depth_cam.cx,
            ..color
        };
        let d = image(w, h, |u, _| if u < 15 { 1.0 } else { 0.5 });
        let t = Isometry3::translation(0.05, 0.0, 0.0);
        for model in MODELS {
            let got = register(&depth_cam, &color, &t, model, &d);
            for v in 0..h {
                for u in 0..40 {
                    let want = match u {
                        5..=19 => 1.0,
                        25..=39 => 0.5,
                        _ => 0.0,
                    };
                    let z = got.data[v * 40 + u];
                    assert!(
                        (z - want).abs() <= 1e-6,
                        "{model} ({u}, {v}): {z} vs {want}"
                    );
                }
            }
        }
    }

    /// A plane `n · P = d` of the colour frame (n unit, pointing at the camera).
    struct Plane {
        n: Vector3<f64>,
        d: f64,
    }

    impl Plane {
        /// z-depth of the point where the ray (x, y, 1) meets the plane.
        fn z_of_ray(&self, r: &Vector3<f64>) -> f64 {
            self.d / self.n.dot(r)
        }
    }

    /// The depth image a depth camera at `t_cd` sees of `plane` (exact up to f32), with holes
    /// where the ray misses it in front of the camera.
    fn depth_of_plane(
        depth_cam: &CameraIntrinsics,
        t_cd: &Isometry3<f64>,
        plane: &Plane,
    ) -> DepthImage {
        // in D: (Rᵀ n) · P_D = d − n · t
        let n_d = t_cd.rotation.inverse() * plane.n;
        let d_d = plane.d - plane.n.dot(&t_cd.translation.vector);
        let (w, h) = (depth_cam.width as usize, depth_cam.height as usize);
        image(w, h, |u, v| {
            let z = d_d / n_d.dot(&depth_cam.ray(u as f64, v as f64));
            if z > 0.0 {
                z as f32
            } else {
                0.0
            }
        })
    }

    #[test]
    fn a_tilted_plane_registers_to_the_colour_rays_intersection_with_it() {
        // A plane at 64° to the colour axis (from 0.37 m on the left to 1.5 m on the right),
        // a depth camera of another focal length, principal point and pose (15 mm baseline,
        // a small rotation), with and without lens models: the mesh gives each colour pixel
        // the z-depth of its ray's intersection with the plane within float error, while
        // the fronto-parallel patches are off by up to ½ depth pixel × tan(incidence).
        let n = Vector3::new(0.85, 0.1, -0.42).normalize();
        let plane = Plane {
            n,
            d: n.dot(&Vector3::new(0.0, 0.0, 0.6)),
        };
        let color = CameraIntrinsics::centred(40, 30, 60.0);
        let mut depth_cam = CameraIntrinsics::centred(36, 28, 45.0);
        depth_cam.cx += 2.0;
        depth_cam.cy -= 1.5;
        let t_cd = pose([0.015, 0.002, -0.001], [0.01, -0.02, 0.015]);
        let lenses = [
            LensDistortion::default(),
            LensDistortion::plumb_bob([-0.08, 0.01, 0.0004, -0.0003, 0.0]),
        ];
        for lens in lenses {
            let (color, depth_cam) = (color.with_distortion(lens), depth_cam.with_distortion(lens));
            let d = depth_of_plane(&depth_cam, &t_cd, &plane);
            let mut worst = [0.0f64; 3];
            let mut counts = [0usize; 3];
            let reg = DepthRegistration::new(&depth_cam, &color, &t_cd);
            let mesh_alone = DepthRegistration {
                border_patches: false,
                ..reg.clone()
            }
            .register(&d)
            .unwrap();
            let mesh = reg.register(&d).unwrap();
            let patch = reg.with_model(PATCH).register(&d).unwrap();
            for (k, got) in [&mesh_alone, &mesh, &patch].into_iter().enumerate() {
                for j in 0..30 {
                    for i in 0..40 {
                        let z = got.data[j * 40 + i];
                        if z == 0.0 {
                            continue;
                        }
                        counts[k] += 1;
                        let want = plane.z_of_ray(&color.ray(i as f64, j as f64));
                        worst[k] = worst[k].max((z as f64 - want).abs());
                    }
                }
            }
            eprintln!(
                "{lens:?}: {counts:?} px registered (mesh alone, mesh, patch), worst |Δz| {:.2e} / {:.2e} / {:.2e} m", worst[0], worst[1], worst[2]
            );
            // where the mesh reaches, the border patches change nothing
            for (a, b) in mesh_alone.data.iter().zip(&mesh.data) {
                assert!(*a == 0.0 || a == b, "{a} vs {b}");
            }
            // measured: the mesh alone 1131 (1126 with the lens) of the 1200 px (its half depth
            // pixel at the image border, and the far right where the plane is seen at 82°,
            // beyond φ_max, are not reached), worst |Δz| 1.1e-7 m; with the border patches and
            // the patch model 1200 px, worst 8.9 cm (9.5 cm): ½ depth px at 1.5 m is 17 mm,
            // × tan 82° ≈ 7.
            assert!(counts[0] >= 30 * 36, "{lens:?}: {counts:?}");
            assert!(worst[0] <= 1e-6, "mesh off by {} m ({lens:?})", worst[0]);
            assert_eq!(
                counts[1], counts[2],
                "the border patches fill what the mesh misses"
            );
            assert!(worst[2] > 0.05, "patch off by only {} m", worst[2]);
        }
    }

    #[test]
    fn a_wider_depth_camera_fills_the_colour_image_without_gaps() {
        // depth at half the colour focal length: each depth pixel covers 2 × 2 colour pixels
        let color = CameraIntrinsics::centred(40, 30, 60.0);
        let depth_cam = CameraIntrinsics::centred(40, 30, 30.0);
        let d = image(40, 30, |_, _| 0.7);
        for model in MODELS {
            let got = register(&depth_cam, &color, &Isometry3::identity(), model, &d);
            assert!(
                got.data.iter().all(|&z| (z - 0.7).abs() < 1e-6),
                "{model}: a hole in a plane"
            );
        }
        // and a depth image of another size than the depth camera's is refused
        let e = DepthRegistration::new(&depth_cam, &color, &Isometry3::identity())
            .register(&DepthImage::new(8, 6))
            .unwrap_err();
        assert!(e.contains("8x6") && e.contains("40x30"), "{e}");
    }

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() {
        let color = CameraIntrinsics::centred(64, 48, 60.0);
        let depth_cam = CameraIntrinsics::centred(56, 44, 42.0);
        let t_cd = pose([0.015, 0.0, 0.001], [0.0, 0.01, 0.0]);
        let d = image(56, 44, |u, v| {
            let k = crate::sim::rng::mix64((v * 56 + u) as u64);
            match (u / 14 + v / 11) % 3 {
                _ if k.is_multiple_of(13) => 0.0,
                0 => 0.5 + 0.004 * u as f32,
                1 => 0.9 - 0.003 * v as f32,
                _ => 0.7 + (k % 5) as f32 * 1e-3,
            }
        });
        for model in MODELS {
            let reg = DepthRegistration::new(&depth_cam, &color, &t_cd).with_model(model);
            let on = |n: usize| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(|| reg.register(&d).unwrap())
            };
            let one = on(1);
            assert!(one.data.iter().filter(|&&z| z > 0.0).count() > 1000);
            assert_eq!(one, on(3), "{model}");
        }
    }

    /// Whether the depth-frame point at depth pixel coordinates (`ud`, `vd`) and z-depth `z`
    /// lies on the fronto-parallel patch of a source pixel of `d` (`w` wide): within ½ px of a
    /// pixel whose depth is `z`. A point on the side two patches share (a coordinate at a
    /// half-pixel, where either neighbour may have won the z-buffer) is on either.
    fn on_a_source_patch(d: &DepthImage, w: usize, ud: f64, vd: f64, z: f64) -> bool {
        let h = d.data.len() / w;
        let near = |c: f64| [(c - 0.5 - 1e-6).ceil(), (c + 0.5 + 1e-6).floor()];
        near(ud).into_iter().any(|u| {
            near(vd).into_iter().any(|v| {
                (u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h)
                    && ((d.data[v as usize * w + u as usize] as f64) - z).abs() < 1e-5
            })
        })
    }

    fn pose(t: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Patch model: every registered colour pixel's 3D point (its ray at the registered
        /// depth) lies on a source depth pixel's patch: it projects into the depth image within
        /// ½ px of a pixel whose depth is its z in the depth frame.
        #[test]
        fn every_registered_point_lies_on_a_source_pixel(
            t in prop::array::uniform3(-0.05f64..0.05),
            rpy in prop::array::uniform3(-0.03f64..0.03),
            fd in 18.0f64..40.0,
            seed in 0u64..1000,
        ) {
            let color = CameraIntrinsics::centred(32, 24, 30.0);
            let mut depth_cam = CameraIntrinsics::centred(28, 20, fd);
            depth_cam.cx += 0.7;
            let d = image(28, 20, |u, v| {
                let k = crate::sim::rng::mix64(seed * 10_007 + (v * 28 + u) as u64);
                if k.is_multiple_of(11) { 0.0 } else { 0.4 + (k % 800) as f32 * 1e-3 }
            });
            let t_cd = pose(t, rpy);
            let got = register(&depth_cam, &color, &t_cd, PATCH, &d);
            let mut n = 0;
            for j in 0..24 {
                for i in 0..32 {
                    let z = got.data[j * 32 + i];
                    if z == 0.0 {
                        continue;
                    }
                    n += 1;
                    let pc = color.back_project(i as f64, j as f64, z as f64);
                    let pd = t_cd.inverse() * pc;
                    let (ud, vd) = depth_cam.project(&pd).unwrap();
                    prop_assert!(
                        on_a_source_patch(&d, 28, ud, vd, pd.z),
                        "({ud}, {vd}) at z {} is on no source pixel's patch", pd.z
                    );
                }
            }
            prop_assert!(n > 0, "nothing registered");
        }

        /// Mesh model: every registered colour pixel's 3D point lies on a triangle of
        /// connected depth pixel centres (it projects into the depth image inside a block of
        /// which at least three corners have depth, and its z in the depth frame is a convex
        /// combination of those corners' depths, all of one region: no point between a
        /// foreground and a background, the regions being ≥ 0.2 m apart), or on the patch of a
        /// source pixel at a surface's border (within ½ px of a pixel whose depth is its z).
        /// The depth camera has 1/35 to 1/60 rad per pixel: the rule allows two diagonal
        /// neighbours at 1 m to differ by `g(√2 θ) · ρ + δ` = 0.20 m at θ = 1/35 rad, but by
        /// 0.32 m at 1/18 rad, where a plane at 80° could join the regions (≈ 0.22 m apart).
        #[test]
        fn every_mesh_point_lies_between_connected_source_pixels(
            t in prop::array::uniform3(-0.05f64..0.05),
            rpy in prop::array::uniform3(-0.03f64..0.03),
            fd in 35.0f64..60.0,
            seed in 0u64..1000,
        ) {
            let color = CameraIntrinsics::centred(32, 24, 30.0);
            let mut depth_cam = CameraIntrinsics::centred(28, 20, fd);
            depth_cam.cx += 0.7;
            // three slanted regions 0.2–0.3 m apart, random holes
            let level = |u: usize, v: usize| (u / 7 + 2 * (v / 6) + seed as usize) % 3;
            let d = image(28, 20, |u, v| {
                let k = crate::sim::rng::mix64(seed * 10_007 + (v * 28 + u) as u64);
                if k.is_multiple_of(9) {
                    0.0
                } else {
                    0.5 + 0.25 * level(u, v) as f32 + 0.004 * u as f32 - 0.002 * v as f32
                }
            });
            let t_cd = pose(t, rpy);
            let got = register(&depth_cam, &color, &t_cd, MESH, &d);
            let (mut on_mesh, mut on_patch) = (0, 0);
            for j in 0..24 {
                for i in 0..32 {
                    let z = got.data[j * 32 + i];
                    if z == 0.0 {
                        continue;
                    }
                    let pd = t_cd.inverse() * color.back_project(i as f64, j as f64, z as f64);
                    let (ud, vd) = depth_cam.project(&pd).unwrap();
                    prop_assert!(ud >= -0.5 - 1e-6 && vd >= -0.5 - 1e-6
                        && ud <= 27.5 + 1e-6 && vd <= 19.5 + 1e-6, "({ud}, {vd})");
                    if on_a_source_patch(&d, 28, ud, vd, pd.z) {
                        on_patch += 1; // (a mesh corner's point is on its patch as well)
                        continue;
                    }
                    on_mesh += 1;
                    prop_assert!(ud >= -1e-6 && vd >= -1e-6 && ud <= 27.0 + 1e-6 && vd <= 19.0 + 1e-6,
                        "({ud}, {vd}) outside the centres");
                    // the blocks the point lies in (two or four when it is on a shared side)
                    let blocks = |c: f64, last: usize| {
                        let lo = ((c - 1e-6).floor().max(0.0) as usize).min(last);
                        let hi = ((c + 1e-6).floor().max(0.0) as usize).min(last);
                        [lo, hi]
                    };
                    let mut why = Vec::new();
                    let in_a_triangle = blocks(ud, 26).into_iter().any(|u0| {
                        blocks(vd, 18).into_iter().any(|v0| {
                            let corners: Vec<f64> =
                                [(u0, v0), (u0 + 1, v0), (u0, v0 + 1), (u0 + 1, v0 + 1)]
                                    .iter()
                                    .map(|&(u, v)| d.data[v * 28 + u] as f64)
                                    .filter(|&z| z > 0.0)
                                    .collect();
                            // the triangle's corners are of one region (its three connected
                            // corners), and the point's depth between theirs
                            let of_region: Vec<f64> =
                                corners.iter().cloned().filter(|&c| (c - pd.z).abs() < 0.1).collect();
                            let lo = of_region.iter().cloned().fold(f64::INFINITY, f64::min);
                            let hi = of_region.iter().cloned().fold(0.0, f64::max);
                            why.push(format!("block ({u0}, {v0}): {corners:?}"));
                            of_region.len() >= 3 && pd.z >= lo - 1e-5 && pd.z <= hi + 1e-5
                        })
                    });
                    prop_assert!(in_a_triangle, "({ud}, {vd}) at z {} in no triangle: {why:?}", pd.z);
                }
            }
            prop_assert!(on_mesh > 0 && on_patch > 0, "{on_mesh} on the mesh, {on_patch} on patches");
        }

        /// Registering with the identity and the same camera changes nothing (patch model; the
        /// mesh on random depths leaves the pixels without a connected neighbour holes).
        #[test]
        fn identity_registration_is_a_no_op(seed in 0u64..10_000, f in 10.0f64..80.0) {
            let cam = CameraIntrinsics::centred(24, 18, f);
            let d = image(24, 18, |u, v| {
                let k = crate::sim::rng::mix64(seed + (v * 24 + u) as u64);
                if k.is_multiple_of(5) { 0.0 } else { 0.3 + (k % 4000) as f32 * 1e-3 }
            });
            let got = register(&cam, &cam, &Isometry3::identity(), PATCH, &d);
            prop_assert_eq!(got, d);
        }
    }
}
