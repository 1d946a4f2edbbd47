//! Integration of one observation: the per-pixel output of the single-view core (points and PCA
//! normals in the camera optical frame, K_d, class posteriors, intensities) and the camera pose
//! from forward kinematics become one [`FrameRecord`] — per touched surfel, the frame's additive
//! contribution under the fusion rule of [`super::belief`].
//!
//! Association is by voxel only: pixel `i` belongs to the voxel `round(T p_i / cell)` of its
//! point transformed into the URDF root frame. It never depends on what is already in the map,
//! which is what makes fusion order-independent, mergeable and undoable. Pixels are keyed in
//! parallel (rayon), sorted by (voxel, pixel) and reduced per voxel in parallel; the result does
//! not depend on the thread count.

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use super::belief::FusionRule;
use super::record::{FrameId, FrameRecord, FrameStats};
use super::surfel::{mix64, Contribution, ReflectanceSample, VoxelKey};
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

/// A pixel that passed the checks: its voxel, its index and its view quality.
#[derive(Clone, Copy)]
struct KeyedPixel {
    key: u64,
    pixel: u32,
    quality: f32,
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
    let t = obs.camera_to_base;
    let rot = t.rotation.to_rotation_matrix().into_inner();
    let trans = t.translation.vector;
    let camera_origin = Point3::from(trans);
    let light_base = t * Point3::from(obs.light.position_m);

    // 1. Key every usable pixel (parallel).
    let mut keyed: Vec<KeyedPixel> = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            let p = obs.points[i];
            let nn = obs.normals[i];
            if !(p.iter().all(|v| v.is_finite()) && nn.iter().all(|v| v.is_finite())) {
                return None;
            }
            obs.posteriors.get(i)?;
            let po = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let dist = po.norm();
            if dist <= 0.0 {
                return None;
            }
            let no = Vector3::new(nn[0] as f64, nn[1] as f64, nn[2] as f64);
            let cos = (-no.dot(&po) / (dist * no.norm().max(1e-12))) as f32;
            let mut q = rule.view_quality(cos, dist as f32);
            if let Some(pq) = obs.pixel_quality {
                q *= pq[i].clamp(0.0, 1.0);
            }
            if q <= 0.0 || q.is_nan() {
                return None;
            }
            let pb = Point3::from(rot * po + trans);
            let key = VoxelKey::of(&pb, cell_size_m)?.pack();
            Some(KeyedPixel {
                key,
                pixel: i as u32,
                quality: q,
            })
        })
        .collect();
    let classified = (0..n)
        .into_par_iter()
        .filter(|&i| obs.posteriors.get(i).is_some())
        .count();
    keyed.par_sort_unstable_by_key(|k| (k.key, k.pixel));

    // 2. Runs of equal keys.
    let mut starts: Vec<usize> = Vec::new();
    for (j, k) in keyed.iter().enumerate() {
        if j == 0 || keyed[j - 1].key != k.key {
            starts.push(j);
        }
    }
    let runs = starts.len();
    starts.push(keyed.len());

    // 3. Reduce each run (parallel).
    let frame_hash = obs.id.hash64();
    let mut log_likelihood = vec![0f32; runs * classes];
    let contributions: Vec<Contribution> = log_likelihood
        .par_chunks_mut(classes.max(1))
        .enumerate()
        .map(|(r, ll)| {
            let run = &keyed[starts[r]..starts[r + 1]];
            reduce_run(
                obs,
                run,
                ll,
                rule,
                &rot,
                &trans,
                &camera_origin,
                &light_base,
                frame_hash,
            )
        })
        .collect();
    let keys = starts[..runs].iter().map(|&s| keyed[s].key).collect();
    Ok(FrameRecord {
        id: obs.id.clone(),
        camera_to_base: obs.camera_to_base,
        stats: FrameStats {
            pixels_total: n as u32,
            pixels_classified: classified as u32,
            pixels_fused: keyed.len() as u32,
        },
        keys,
        contributions,
        log_likelihood,
    })
}

#[allow(clippy::needless_range_loop)]
fn reduce_run(
    obs: &Observation<'_>,
    run: &[KeyedPixel],
    ll: &mut [f32],
    rule: &FusionRule,
    rot: &nalgebra::Matrix3<f64>,
    trans: &Vector3<f64>,
    camera_origin: &Point3<f64>,
    light_base: &Point3<f64>,
    frame_hash: u64,
) -> Contribution {
    let k = ll.len();
    let mut acc = vec![0f64; k];
    let mut qsum = 0f64;
    let mut pos = Vector3::<f64>::zeros();
    let mut nrm = Vector3::<f64>::zeros();
    let mut kd = [0f64; 3];
    let mut kd_q = 0f64;
    let mut rgb = [0f64; 3];
    let mut best_cos = f32::NEG_INFINITY;
    let mut best_dist = f32::INFINITY;
    for px in run {
        let i = px.pixel as usize;
        let q = px.quality as f64;
        let p = obs.points[i];
        let nn = obs.normals[i];
        let po = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let no = Vector3::new(nn[0] as f64, nn[1] as f64, nn[2] as f64);
        let no = no / no.norm().max(1e-12);
        let dist = po.norm();
        let cos = -no.dot(&po) / dist;
        best_cos = best_cos.max(cos as f32);
        best_dist = best_dist.min(dist as f32);
        pos += q * (rot * po + trans);
        nrm += q * (rot * no);
        qsum += q;
        if let Some(post) = obs.posteriors.get(i) {
            for c in 0..k {
                acc[c] += q * rule.clamped_log(post[c]) as f64;
            }
        }
        if let Some(kdi) = obs.kd {
            let v = kdi.pixel(i);
            if v.iter().all(|x| x.is_finite()) {
                for c in 0..3 {
                    kd[c] += q * v[c] as f64;
                }
                kd_q += q;
            }
        }
        for c in 0..3 {
            rgb[c] += obs.rgb.data[3 * i + c] as f64;
        }
    }
    let scale = rule.effective_count(run.len()) / run.len() as f64;
    for c in 0..k {
        ll[c] = (scale * acc[c]) as f32;
    }
    let centroid = Point3::from(pos / qsum);
    let mean_n = nrm / qsum;
    let to_light = light_base - centroid;
    let light_distance = to_light.norm();
    let to_cam = camera_origin - centroid;
    let unit = |v: Vector3<f64>| {
        let l = v.norm().max(1e-12);
        [(v.x / l) as f32, (v.y / l) as f32, (v.z / l) as f32]
    };
    let key = run[0].key;
    let n = run.len() as f64;
    Contribution {
        weight: (scale * qsum) as f32,
        pixels: run.len() as u32,
        position: [centroid.x as f32, centroid.y as f32, centroid.z as f32],
        normal: [mean_n.x as f32, mean_n.y as f32, mean_n.z as f32],
        kd: if kd_q > 0.0 {
            [
                (kd[0] / kd_q) as f32,
                (kd[1] / kd_q) as f32,
                (kd[2] / kd_q) as f32,
            ]
        } else {
            [0.0; 3]
        },
        kd_weight: (scale * kd_q) as f32,
        best_cos_incidence: best_cos,
        best_distance_m: best_dist,
        sample: ReflectanceSample {
            light_dir: unit(to_light),
            view_dir: unit(to_cam),
            light_distance_m: light_distance as f32,
            intensity: [
                (rgb[0] / n / 255.0) as f32,
                (rgb[1] / n / 255.0) as f32,
                (rgb[2] / n / 255.0) as f32,
            ],
            hash: sample_hash(frame_hash, key),
        },
    }
}

/// The selection hash of the sample of frame `frame_hash` in voxel `key`.
#[inline]
pub fn sample_hash(frame_hash: u64, key: u64) -> u64 {
    mix64(frame_hash ^ mix64(key))
}
