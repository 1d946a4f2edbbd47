//! Integration of one observation: the per-pixel output of the single-view core (points and PCA
//! normals in the camera optical frame, K_d, class posteriors, intensities) and the camera pose
//! from forward kinematics become one [`FrameRecord`] — per touched surfel, the frame's additive
//! contribution under the fusion rule of [`super::belief`].
//!
//! Association is by voxel only ([`Association`]): pixel `i` belongs to the voxel
//! `round(T p_i / cell)` of its point transformed into the URDF root frame. It never depends on what is already in the map,
//! which is what makes fusion order-independent, mergeable and undoable. Pixels are keyed in
//! blocks of rows in parallel (rayon), each block summing its pixels into per-voxel partial sums
//! (a small hash map with a last-voxel cache: neighbouring pixels mostly share a voxel); the
//! blocks' sums are then gathered by voxel and combined in block order, in parallel over voxels.
//! Blocks are fixed by the image, so the result does not depend on the thread count.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rayon::prelude::*;

use super::belief::FusionRule;
use super::contribution::{Contribution, ContributionValues};
use super::record::{FrameId, FrameKeys, FrameRecord, FrameStats};
use super::surfel::{mix64, VoxelKey};
use super::KeyMap;
use crate::classify::PosteriorImage;
use crate::error::{Error, Result};
use crate::features::FeatureImage;
use crate::frame::RgbImage;
use crate::reflectance::LightSource;

/// One frame's per-pixel inputs to fusion, all row-major `width × height`, in the camera optical
/// frame (x right, y down, z forward, metres). Points or normals with a NaN component, and pixels
/// without a posterior, are skipped.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Which frame.
    pub id: &'a FrameId,
    /// Camera optical frame → URDF root frame.
    pub camera_to_base: Isometry3<f64>,
    /// Points per pixel, optical frame, metres (as `geometry::OrganizedCloud::points`).
    pub points: &'a [Point3<f32>],
    /// Unit normals per pixel, optical frame, oriented towards the camera (as
    /// `geometry::NormalImage::normals`).
    pub normals: &'a [Vector3<f32>],
    /// Class posteriors per pixel.
    pub posteriors: &'a PosteriorImage,
    /// K_d per pixel (3 channels), if computed.
    pub kd: Option<&'a FeatureImage>,
    /// The linear colour image (intensities for the reflectance samples).
    pub rgb: &'a RgbImage,
    /// The light, optical frame.
    pub light: LightSource,
    /// Optional extra per-pixel quality factor in [0, 1] (e.g. normal planarity).
    pub pixel_quality: Option<&'a [f32]>,
}

impl Observation<'_> {
    fn check(&self) -> Result<usize> {
        let n = self.posteriors.width * self.posteriors.height;
        let bad = |what: &str, len: usize, per: usize| {
            Error::InvalidInput(format!(
                "observation {}: {what} has {len} values, expected {} ({}x{} pixels)",
                self.id,
                n * per,
                self.posteriors.width,
                self.posteriors.height
            ))
        };
        if self.points.len() != n {
            return Err(bad("points", self.points.len(), 1));
        }
        if self.normals.len() != n {
            return Err(bad("normals", self.normals.len(), 1));
        }
        if self.rgb.data.len() != 3 * n {
            return Err(bad("rgb", self.rgb.data.len(), 3));
        }
        if let Some(kd) = self.kd {
            if kd.channels != 3 || kd.data.len() != 3 * n {
                return Err(bad("K_d", kd.data.len(), 3));
            }
        }
        if let Some(q) = self.pixel_quality {
            if q.len() != n {
                return Err(bad("pixel quality", q.len(), 1));
            }
        }
        if self.posteriors.data.len() != n * self.posteriors.classes {
            return Err(bad(
                "posteriors",
                self.posteriors.data.len(),
                self.posteriors.classes,
            ));
        }
        Ok(n)
    }
}

/// The association rule of integration: a pixel's point in the camera optical frame (metres)
/// belongs to the voxel `round(T p / cell)` of the URDF root frame, `T = camera_to_base`. Used by
/// [`integrate`] and by everything that must find the surfel a pixel went into (e.g.
/// [`super::same_pixel`]), so that the rule exists once.
#[derive(Debug, Clone, Copy)]
pub struct Association {
    rot: Matrix3<f64>,
    trans: Vector3<f64>,
    cell_size_m: f64,
}

impl Association {
    /// The rule for a camera at `camera_to_base` and a map with cells of `cell_size_m`.
    pub fn new(camera_to_base: &Isometry3<f64>, cell_size_m: f64) -> Self {
        Association {
            rot: camera_to_base.rotation.to_rotation_matrix().into_inner(),
            trans: camera_to_base.translation.vector,
            cell_size_m,
        }
    }

    /// The packed voxel key of a point in the optical frame (metres, already in f64), `None`
    /// when it is not finite or outside the representable grid.
    #[inline(always)]
    pub fn voxel_of(&self, point_camera: &Vector3<f64>) -> Option<u64> {
        let pb = Point3::from(self.rot * point_camera + self.trans);
        VoxelKey::of(&pb, self.cell_size_m).map(VoxelKey::pack)
    }

    /// The packed voxel key of an f32 point of the single-view core's cloud.
    #[inline(always)]
    pub fn voxel_of_point(&self, point_camera: &Point3<f32>) -> Option<u64> {
        let p = point_camera;
        self.voxel_of(&Vector3::new(p.x as f64, p.y as f64, p.z as f64))
    }
}

/// Image rows per block of the first pass. Blocks are fixed by the image, not by the thread
/// count, and their partial sums are combined in block order, so the record is the same bit for
/// bit on any number of threads.
const ROWS_PER_BLOCK: usize = 8;

/// The partial sums of one voxel over the pixels of one block (or, after the merge, of the
/// whole frame). Positions and normals are summed in the camera optical frame (the pose is
/// applied once per voxel: `Σ q (R p + t) = R Σ q p + t Σ q`).
#[derive(Clone, Copy)]
struct VoxelSums {
    key: u64,
    pixels: u32,
    qsum: f64,
    pos: [f64; 3],
    nrm: [f64; 3],
    kd: [f64; 3],
    kd_q: f64,
    rgb: [u32; 3],
    best_cos: f32,
    best_dist: f32,
}

impl VoxelSums {
    fn new(key: u64) -> Self {
        VoxelSums {
            key,
            pixels: 0,
            qsum: 0.0,
            pos: [0.0; 3],
            nrm: [0.0; 3],
            kd: [0.0; 3],
            kd_q: 0.0,
            rgb: [0; 3],
            best_cos: f32::NEG_INFINITY,
            best_dist: f32::INFINITY,
        }
    }

    fn add(&mut self, o: &VoxelSums) {
        self.pixels += o.pixels;
        self.qsum += o.qsum;
        for a in 0..3 {
            self.pos[a] += o.pos[a];
            self.nrm[a] += o.nrm[a];
            self.kd[a] += o.kd[a];
            self.rgb[a] += o.rgb[a];
        }
        self.kd_q += o.kd_q;
        self.best_cos = self.best_cos.max(o.best_cos);
        self.best_dist = self.best_dist.min(o.best_dist);
    }
}

/// The voxels one block of rows touched, in order of first touch, with their `Σ q ln p` rows.
#[derive(Default)]
struct BlockSums {
    voxels: Vec<VoxelSums>,
    log_sums: Vec<f64>,
    classified: u32,
}

/// Turn one observation into the frame's contributions to a map with cells of `cell_size_m`,
/// `classes` classes and fusion `rule`.
pub fn integrate(
    obs: &Observation<'_>,
    cell_size_m: f64,
    classes: usize,
    rule: &FusionRule,
) -> Result<FrameRecord> {
    let n = obs.check()?;
    if obs.posteriors.classes != classes {
        return Err(Error::Model(format!(
            "the posteriors of frame {} have {} classes, the map has {classes}",
            obs.id, obs.posteriors.classes
        )));
    }
    let k = classes;
    let width = obs.posteriors.width.max(1);
    let t = obs.camera_to_base;
    let association = Association::new(&t, cell_size_m);
    let (rot, trans) = (association.rot, association.trans);
    let quality = rule.view_quality_fn();

    // 1. Per block of rows (parallel): key every usable pixel and sum it into its voxel.
    let blocks = n.div_ceil(width * ROWS_PER_BLOCK);
    let block_sums: Vec<BlockSums> = (0..blocks)
        .into_par_iter()
        .map_init(KeyMap::default, |slots, b| {
            slots.clear();
            let mut out = BlockSums::default();
            let mut last: Option<(u64, usize)> = None;
            let range = b * width * ROWS_PER_BLOCK..((b + 1) * width * ROWS_PER_BLOCK).min(n);
            for i in range {
                let Some(post) = obs.posteriors.get(i) else {
                    continue;
                };
                out.classified += 1;
                let p = obs.points[i];
                let nn = obs.normals[i];
                if !(p.iter().all(|v| v.is_finite()) && nn.iter().all(|v| v.is_finite())) {
                    continue;
                }
                let po = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                let dist = po.norm();
                if dist <= 0.0 {
                    continue;
                }
                let no = Vector3::new(nn[0] as f64, nn[1] as f64, nn[2] as f64);
                let no = no / no.norm().max(1e-12);
                let cos = -no.dot(&po) / dist;
                let mut q = quality(cos as f32, dist as f32);
                if let Some(pq) = obs.pixel_quality {
                    q *= pq[i].clamp(0.0, 1.0);
                }
                if q <= 0.0 || q.is_nan() {
                    continue;
                }
                let Some(key) = association.voxel_of(&po) else {
                    continue;
                };
                let slot = match last {
                    Some((lk, s)) if lk == key => s,
                    _ => {
                        let s = *slots.entry(key).or_insert_with(|| {
                            out.voxels.push(VoxelSums::new(key));
                            out.log_sums.extend(std::iter::repeat_n(0.0, k));
                            (out.voxels.len() - 1) as u32
                        }) as usize;
                        last = Some((key, s));
                        s
                    }
                };
                let q = q as f64;
                let v = &mut out.voxels[slot];
                v.pixels += 1;
                v.qsum += q;
                for a in 0..3 {
                    v.pos[a] += q * po[a];
                    v.nrm[a] += q * no[a];
                    v.rgb[a] += obs.rgb.data[3 * i + a] as u32;
                }
                v.best_cos = v.best_cos.max(cos as f32);
                v.best_dist = v.best_dist.min(dist as f32);
                if let Some(kdi) = obs.kd {
                    let x = &kdi.data[3 * i..3 * i + 3];
                    if x.iter().all(|x| x.is_finite()) {
                        for (s, &x) in v.kd.iter_mut().zip(x) {
                            *s += q * x as f64;
                        }
                        v.kd_q += q;
                    }
                }
                let dst = &mut out.log_sums[slot * k..(slot + 1) * k];
                match k {
                    2 => add_logs::<2>(dst, post, q, rule),
                    3 => add_logs::<3>(dst, post, q, rule),
                    4 => add_logs::<4>(dst, post, q, rule),
                    5 => add_logs::<5>(dst, post, q, rule),
                    6 => add_logs::<6>(dst, post, q, rule),
                    _ => {
                        for (l, &pc) in dst.iter_mut().zip(post) {
                            *l += q * rule.clamped_log_f64(pc);
                        }
                    }
                }
            }
            out
        })
        .collect();

    // 2. Gather the blocks' voxels by key; a stable sort keeps block order within a key.
    let classified: u32 = block_sums.iter().map(|b| b.classified).sum();
    let mut entries: Vec<(u64, u32, u32)> = Vec::new();
    for (b, bs) in block_sums.iter().enumerate() {
        entries.extend(
            bs.voxels
                .iter()
                .enumerate()
                .map(|(j, v)| (v.key, b as u32, j as u32)),
        );
    }
    entries.sort_by_key(|e| e.0);
    let mut starts: Vec<usize> = Vec::new();
    for (j, e) in entries.iter().enumerate() {
        if j == 0 || entries[j - 1].0 != e.0 {
            starts.push(j);
        }
    }
    let runs = starts.len();
    starts.push(entries.len());

    // 3. Combine each voxel's block sums in block order and finish its contribution (parallel).
    let mut log_likelihood = vec![0f32; runs * k];
    let contributions: Vec<Contribution> = log_likelihood
        .par_chunks_mut(k.max(1))
        .enumerate()
        .map(|(r, ll)| {
            let run = &entries[starts[r]..starts[r + 1]];
            let mut sums = VoxelSums::new(run[0].0);
            let mut acc = [0f64; 16];
            let mut acc_vec = Vec::new();
            let acc: &mut [f64] = if k <= acc.len() {
                &mut acc[..k]
            } else {
                acc_vec.resize(k, 0.0);
                &mut acc_vec
            };
            for &(_, b, j) in run {
                let bs = &block_sums[b as usize];
                let j = j as usize;
                sums.add(&bs.voxels[j]);
                for (a, &x) in acc.iter_mut().zip(&bs.log_sums[j * k..(j + 1) * k]) {
                    *a += x;
                }
            }
            finish_voxel(&sums, acc, ll, rule, &rot, &trans, cell_size_m)
        })
        .collect();
    let keys = FrameKeys::new(starts[..runs].iter().map(|&s| entries[s].0).collect())
        .expect("sorted by key, one run per key");
    let fused: u32 = contributions.iter().map(|c| c.pixels).sum();
    Ok(FrameRecord {
        id: obs.id.clone(),
        camera_to_base: obs.camera_to_base,
        light: obs.light,
        stats: FrameStats {
            pixels_total: n as u32,
            pixels_classified: classified,
            pixels_fused: fused,
        },
        keys,
        contributions,
        log_likelihood,
    })
}

/// `dst += q · ln clamp(post)` for `K` classes (fixed length: unrolled and vectorised).
#[inline(always)]
fn add_logs<const K: usize>(dst: &mut [f64], post: &[f32], q: f64, rule: &FusionRule) {
    let (Ok(dst), Ok(post)) = (<&mut [f64; K]>::try_from(dst), <&[f32; K]>::try_from(post)) else {
        unreachable!("rows of the map's class count");
    };
    for c in 0..K {
        dst[c] += q * rule.clamped_log_f64(post[c]);
    }
}

/// One voxel's contribution from its summed pixels: the tempered log-likelihood row into `ll`.
#[allow(clippy::too_many_arguments)]
fn finish_voxel(
    sums: &VoxelSums,
    log_sums: &[f64],
    ll: &mut [f32],
    rule: &FusionRule,
    rot: &nalgebra::Matrix3<f64>,
    trans: &Vector3<f64>,
    cell_size_m: f64,
) -> Contribution {
    let n = sums.pixels as usize;
    let scale = rule.effective_count(n) / n as f64;
    for (l, &a) in ll.iter_mut().zip(log_sums) {
        *l = (scale * a) as f32;
    }
    let qsum = sums.qsum;
    let centroid = rot * (Vector3::from(sums.pos) / qsum) + trans;
    let mean_n = rot * (Vector3::from(sums.nrm) / qsum);
    let nf = n as f64;
    let values = ContributionValues {
        weight: (scale * qsum) as f32,
        pixels: sums.pixels,
        position_m: [centroid.x, centroid.y, centroid.z],
        normal: [mean_n.x, mean_n.y, mean_n.z],
        kd: if sums.kd_q > 0.0 {
            [
                (sums.kd[0] / sums.kd_q) as f32,
                (sums.kd[1] / sums.kd_q) as f32,
                (sums.kd[2] / sums.kd_q) as f32,
            ]
        } else {
            [0.0; 3]
        },
        kd_weight: (scale * sums.kd_q) as f32,
        best_cos_incidence: sums.best_cos,
        best_distance_m: sums.best_dist,
        intensity: [
            (sums.rgb[0] as f64 / nf / 255.0) as f32,
            (sums.rgb[1] as f64 / nf / 255.0) as f32,
            (sums.rgb[2] as f64 / nf / 255.0) as f32,
        ],
    };
    // the one quantisation of the frame's contribution: everything downstream adds these values
    Contribution::quantise(&values, VoxelKey::unpack(sums.key), cell_size_m)
}

/// The selection hash of the sample of frame `frame_hash` in voxel `key`.
#[inline]
pub fn sample_hash(frame_hash: u64, key: u64) -> u64 {
    mix64(frame_hash ^ mix64(key))
}
