//! The multi-view surface-type map: sparse voxel-hashed surfels in the URDF root frame (metres),
//! each with a Bayesian class belief fused in log space from many observations (the first paper's
//! future work, §V). The map is the sum of its frames' contributions ([`FrameRecord`]): a frame is
//! added by [`integrate::integrate`] + [`SurfelMap::add_frame`], removed by
//! [`SurfelMap::remove_frame`] / [`SurfelMap::remove_source`], re-integrated after a pose
//! correction by [`SurfelMap::reintegrate_frame`], and maps merge exactly like fusing all their
//! frames ([`merge`]). Files: [`file`](mod@file). Accuracy: against a known structure per surfel
//! ([`evaluate`]), and per labelled pixel against the single view of the same pixels
//! ([`same_pixel`]). Logs are fused by [`fuse`], recordings still being written by [`follow`].
//!
//! ```
//! use surfmap::map::{MapConfig, SurfelMap};
//! let map = SurfelMap::new(MapConfig::default(), vec!["painted".into(), "timber".into()]).unwrap();
//! assert_eq!(map.len(), 0);
//! ```

pub mod belief;
pub mod contribution;
pub mod correct;
pub mod evaluate;
pub mod file;
pub mod follow;
pub mod fuse;
pub mod integrate;
pub mod map_frame;
pub mod merge;
pub mod record;
pub mod same_pixel;
pub mod surfel;
pub mod synthetic;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

pub use belief::FusionRule;
pub use contribution::{Contribution, ContributionValues};
pub use correct::CorrectionReport;
pub use integrate::{integrate, Association, Observation};
pub use record::{FrameId, FrameKeys, FrameRecord, FrameStats, SampleOrigin};
pub use surfel::{ReflectanceSample, Surfel, VoxelKey};

use crate::error::{Error, Result};
use surfel::{decode_octahedral, encode_octahedral};

/// Structural parameters of a map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapConfig {
    /// Voxel edge, metres (default 1 cm).
    pub cell_size_m: f64,
    /// Reflectance samples kept per surfel.
    pub max_samples: u32,
    /// The fusion rule its frames were integrated with.
    pub rule: FusionRule,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            cell_size_m: 0.01,
            max_samples: 16,
            rule: FusionRule::default(),
        }
    }
}

impl MapConfig {
    /// Check the values; the message names the wrong one.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.cell_size_m.is_finite() && self.cell_size_m >= 1e-4 && self.cell_size_m <= 10.0) {
            return Err(format!(
                "cell size {} m must be between 0.0001 and 10",
                self.cell_size_m
            ));
        }
        if self.max_samples > 1024 {
            return Err(format!(
                "{} samples per surfel is more than 1024",
                self.max_samples
            ));
        }
        self.rule.validate()
    }
}

/// One run (log) fused into the map, for the provenance of reports.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunInfo {
    /// The run's name (the frames' `FrameId::source`).
    pub source: String,
    /// Frames fused.
    pub frames_used: u32,
    /// Frames dropped, by reason.
    pub frames_dropped: BTreeMap<String, u32>,
    /// Free-form provenance: model, light, command line, date, ...
    pub provenance: BTreeMap<String, String>,
}

/// Hasher for packed voxel keys (already integers): one splitmix64 round.
#[derive(Default)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = surfel::mix64(self.0 ^ b as u64);
        }
    }
    fn write_u64(&mut self, k: u64) {
        self.0 = surfel::mix64(self.0 ^ k);
    }
}

pub(crate) type KeyMap = HashMap<u64, u32, BuildHasherDefault<KeyHasher>>;

/// Summary figures of a map, all measured from its surfels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSummary {
    /// Number of surfels.
    pub surfels: usize,
    /// Number of frames fused.
    pub frames: usize,
    /// Observed surface area, m² (see [`SurfelMap::surfel_areas`]).
    pub observed_area_m2: f64,
    /// Mean class entropy over surfels, nats.
    pub mean_entropy_nats: f64,
}

/// The surfel map.
#[derive(Debug, Clone)]
pub struct SurfelMap {
    config: MapConfig,
    classes: Vec<String>,
    runs: Vec<RunInfo>,
    frames: Vec<FrameRecord>,
    surfels: Vec<Surfel>,
    log_belief: Vec<f64>,
    index: KeyMap,
}

impl SurfelMap {
    /// An empty map of `classes` with `config`.
    pub fn new(config: MapConfig, classes: Vec<String>) -> Result<Self> {
        config.validate().map_err(Error::InvalidInput)?;
        if classes.is_empty() || classes.len() > 255 {
            return Err(Error::InvalidInput(format!(
                "a map needs 1 to 255 classes, got {}",
                classes.len()
            )));
        }
        let unique: HashSet<&String> = classes.iter().collect();
        if unique.len() != classes.len() {
            return Err(Error::InvalidInput(format!(
                "class names must be distinct: {classes:?}"
            )));
        }
        Ok(SurfelMap {
            config,
            classes,
            runs: Vec::new(),
            frames: Vec::new(),
            surfels: Vec::new(),
            log_belief: Vec::new(),
            index: KeyMap::default(),
        })
    }

    /// The map's configuration.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }
    /// Class names, in belief order.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }
    /// Number of classes.
    pub fn class_count(&self) -> usize {
        self.classes.len()
    }
    /// Runs fused.
    pub fn runs(&self) -> &[RunInfo] {
        &self.runs
    }
    /// Record (or replace) the provenance of a run.
    pub fn set_run_info(&mut self, info: RunInfo) {
        match self.runs.iter_mut().find(|r| r.source == info.source) {
            Some(r) => *r = info,
            None => self.runs.push(info),
        }
    }
    /// The frame records, in the order they were added.
    pub fn frames(&self) -> &[FrameRecord] {
        &self.frames
    }
    /// Number of surfels.
    pub fn len(&self) -> usize {
        self.surfels.len()
    }
    /// Whether the map has no surfel.
    pub fn is_empty(&self) -> bool {
        self.surfels.is_empty()
    }
    /// The surfels (in storage order; see [`SurfelMap::sorted_indices`] for a canonical order).
    pub fn surfels(&self) -> &[Surfel] {
        &self.surfels
    }
    /// Index of the surfel of `key`.
    pub fn find(&self, key: VoxelKey) -> Option<usize> {
        self.index.get(&key.pack()).map(|&i| i as usize)
    }
    /// Surfel indices ordered by voxel key: the same for the same frames whatever their order.
    pub fn sorted_indices(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.surfels.len()).collect();
        idx.sort_unstable_by_key(|&i| self.surfels[i].key.pack());
        idx
    }
    /// The log-weights of surfel `i`'s belief.
    pub fn log_belief(&self, i: usize) -> &[f64] {
        let k = self.classes.len();
        &self.log_belief[i * k..(i + 1) * k]
    }
    /// The class probabilities of surfel `i` written into `out` (length = classes).
    pub fn posterior(&self, i: usize, out: &mut [f64]) {
        belief::probabilities(self.log_belief(i), out);
    }
    /// The class probabilities of surfel `i`.
    pub fn posterior_vec(&self, i: usize) -> Vec<f64> {
        let mut p = vec![0.0; self.classes.len()];
        self.posterior(i, &mut p);
        p
    }

    /// Area of the surface inside one voxel, m², ignoring neighbours: a plane with unit normal n
    /// crosses on average `A (|n_x| + |n_y| + |n_z|) / c²` cells of edge c per area A, so each
    /// surfel stands for `c² / (|n_x| + |n_y| + |n_z|)` (c² for an axis-aligned face, c²/√3 at
    /// worst).
    pub fn surfel_area_m2(&self, i: usize) -> f64 {
        let n = self.surfels[i].normal();
        let c = self.config.cell_size_m;
        c * c / (n.x.abs() + n.y.abs() + n.z.abs()).max(1.0)
    }

    /// Area per surfel, m², aware of double layers: a surface lying near a voxel border is split
    /// by depth noise into two voxels stacked along its normal; such a pair (neighbours along the
    /// normal's dominant axis with normals within 37°) shares one surfel's area in proportion to
    /// their fused pixel counts, so it is not counted twice. The two faces of a thin plate have
    /// opposite normals and are not merged.
    pub fn surfel_areas(&self) -> Vec<f64> {
        use rayon::prelude::*;
        (0..self.surfels.len())
            .into_par_iter()
            .map(|i| {
                let s = &self.surfels[i];
                let n = s.normal();
                let a = n.iamax();
                let mut total = s.pixels as f64;
                for d in [-1, 1] {
                    let mut k = s.key;
                    match a {
                        0 => k.x += d,
                        1 => k.y += d,
                        _ => k.z += d,
                    }
                    if let Some(j) = self.find(k) {
                        let o = &self.surfels[j];
                        if o.normal().dot(&n) > 0.8 {
                            total += o.pixels as f64;
                        }
                    }
                }
                self.surfel_area_m2(i) * s.pixels as f64 / total.max(1.0)
            })
            .collect()
    }

    /// Surfel count, frame count, observed area and mean entropy.
    pub fn summary(&self) -> MapSummary {
        let mut p = vec![0.0; self.classes.len()];
        // fold from +0.0: `Sum for f64` starts at -0.0, so an empty map printed "-0.000 m²".
        let area = self.surfel_areas().iter().fold(0.0, |a, b| a + b);
        let mut ent = 0.0;
        for i in 0..self.surfels.len() {
            self.posterior(i, &mut p);
            ent += belief::entropy_nats(&p);
        }
        MapSummary {
            surfels: self.surfels.len(),
            frames: self.frames.len(),
            observed_area_m2: area,
            mean_entropy_nats: if self.surfels.is_empty() {
                0.0
            } else {
                ent / self.surfels.len() as f64
            },
        }
    }

    /// Bytes held by the surfels and their beliefs and samples (without the frame records).
    pub fn surfel_memory_bytes(&self) -> usize {
        let k = self.classes.len();
        let per = std::mem::size_of::<Surfel>()
            + k * std::mem::size_of::<f64>()
            + std::mem::size_of::<(u64, u32)>() * 8 / 7; // hash index at its load factor
        let samples: usize = self
            .surfels
            .iter()
            .map(|s| s.samples.capacity() * std::mem::size_of::<ReflectanceSample>())
            .sum();
        self.surfels.len() * per + samples
    }

    /// Bytes held by the frame records (the cost of being able to remove frames).
    pub fn frame_memory_bytes(&self) -> usize {
        self.frames.iter().map(|f| f.memory_bytes()).sum()
    }

    /// Whether a frame of this identity is in the map.
    pub fn contains_frame(&self, id: &FrameId) -> bool {
        self.frames.iter().any(|f| &f.id == id)
    }

    /// Add a frame's contributions. A frame already in the map is an error (it would count twice).
    pub fn add_frame(&mut self, record: FrameRecord) -> Result<()> {
        self.check_frame(&record)?;
        self.add_checked(record);
        Ok(())
    }

    /// Add frames' contributions, in order, or none of them: every record is checked as
    /// [`SurfelMap::add_frame`] checks it (and two records of one identity are an error) before
    /// the map changes. The map is the one `add_frame` of each record in turn makes.
    pub fn add_frames(&mut self, records: Vec<FrameRecord>) -> Result<()> {
        let mut ids = HashSet::with_capacity(records.len());
        for record in &records {
            self.check_frame(record)?;
            if !ids.insert(&record.id) {
                return Err(Error::InvalidInput(format!(
                    "frame {} is twice among the frames to add (it would be counted twice)",
                    record.id
                )));
            }
        }
        for record in records {
            self.add_checked(record);
        }
        Ok(())
    }

    /// Why `record` cannot be added, if it cannot: its values do not fit the map's classes, or
    /// it is in the map already.
    fn check_frame(&self, record: &FrameRecord) -> Result<()> {
        let k = self.classes.len();
        if record.keys.len() != record.contributions.len()
            || record.log_likelihood.len() != record.keys.len() * k
        {
            return Err(Error::Model(format!(
                "frame {} has {} log-likelihood values for {} surfels; the map has {k} classes",
                record.id,
                record.log_likelihood.len(),
                record.keys.len()
            )));
        }
        if self.contains_frame(&record.id) {
            return Err(Error::InvalidInput(format!(
                "frame {} is already in the map (it would be counted twice)",
                record.id
            )));
        }
        Ok(())
    }

    /// Add a record [`SurfelMap::check_frame`] accepted.
    fn add_checked(&mut self, record: FrameRecord) {
        let k = self.classes.len();
        let max_samples = self.config.max_samples as usize;
        let cell = self.config.cell_size_m;
        let origin = record.sample_origin();
        for (j, (key, c)) in record.keys.iter().zip(&record.contributions).enumerate() {
            let i = match self.index.get(&key) {
                Some(&i) => i as usize,
                None => {
                    let i = self.surfels.len();
                    self.surfels.push(Surfel::empty(VoxelKey::unpack(key)));
                    self.log_belief.extend(std::iter::repeat_n(0.0, k));
                    self.index.insert(key, i as u32);
                    i
                }
            };
            let s = &mut self.surfels[i];
            s.accumulate(c, cell, 1.0);
            s.absorb_extremes(
                c,
                origin.hash(key),
                || origin.sample(key, c, cell),
                max_samples,
            );
            for (l, &d) in self.log_belief[i * k..(i + 1) * k]
                .iter_mut()
                .zip(&record.log_likelihood[j * k..(j + 1) * k])
            {
                *l += d as f64;
            }
        }
        self.frames.push(record);
    }

    /// Remove a frame: its contributions are subtracted, the best incidence/distance and the
    /// sample sets of the surfels it touched are recomputed from the remaining frames, and
    /// surfels no other frame saw disappear. Returns the removed record.
    pub fn remove_frame(&mut self, id: &FrameId) -> Result<FrameRecord> {
        let pos = self
            .frames
            .iter()
            .position(|f| &f.id == id)
            .ok_or_else(|| Error::InvalidInput(format!("frame {id} is not in the map")))?;
        let record = self.frames.remove(pos);
        self.subtract(std::slice::from_ref(&record));
        Ok(record)
    }

    /// Remove every frame of run `source` (and its run information); returns how many.
    pub fn remove_source(&mut self, source: &str) -> usize {
        let (gone, kept): (Vec<FrameRecord>, Vec<FrameRecord>) = std::mem::take(&mut self.frames)
            .into_iter()
            .partition(|f| f.id.source == source);
        self.frames = kept;
        self.subtract(&gone);
        self.runs.retain(|r| r.source != source);
        gone.len()
    }

    fn subtract(&mut self, gone: &[FrameRecord]) {
        let k = self.classes.len();
        let cell = self.config.cell_size_m;
        let mut touched: Vec<u64> = Vec::new();
        for record in gone {
            for (j, (key, c)) in record.keys.iter().zip(&record.contributions).enumerate() {
                let Some(&i) = self.index.get(&key) else {
                    continue;
                };
                let i = i as usize;
                self.surfels[i].accumulate(c, cell, -1.0);
                for (l, &d) in self.log_belief[i * k..(i + 1) * k]
                    .iter_mut()
                    .zip(&record.log_likelihood[j * k..(j + 1) * k])
                {
                    *l -= d as f64;
                }
                touched.push(key);
            }
        }
        touched.sort_unstable();
        touched.dedup();
        let max_samples = self.config.max_samples as usize;
        let origins: Vec<SampleOrigin> = self.frames.iter().map(|f| f.sample_origin()).collect();
        let mut dead = Vec::new();
        for &key in &touched {
            let i = self.index[&key] as usize;
            if self.surfels[i].frames == 0 {
                dead.push(key);
                continue;
            }
            // Recompute the non-additive parts from the frames that remain.
            self.surfels[i].clear_extremes();
            for (f, origin) in self.frames.iter().zip(&origins) {
                if let Some((c, _)) = f.find(key) {
                    self.surfels[i].absorb_extremes(
                        c,
                        origin.hash(key),
                        || origin.sample(key, c, cell),
                        max_samples,
                    );
                }
            }
            // A belief whose frames are gone except rounding: snap tiny residues.
            if self.surfels[i].weight < 0.0 {
                self.surfels[i].weight = 0.0;
            }
        }
        for key in dead {
            self.remove_surfel(key);
        }
    }

    fn remove_surfel(&mut self, key: u64) {
        let k = self.classes.len();
        let Some(i) = self.index.remove(&key) else {
            return;
        };
        let i = i as usize;
        let last = self.surfels.len() - 1;
        self.surfels.swap_remove(i);
        for c in 0..k {
            self.log_belief.swap(i * k + c, last * k + c);
        }
        self.log_belief.truncate(last * k);
        if i != last {
            self.index.insert(self.surfels[i].key.pack(), i as u32);
        }
    }

    /// Re-integrate a frame after a correction of its camera pose (hand-eye or localisation):
    /// every stored contribution moves rigidly with the camera by `new · old⁻¹` and is
    /// re-associated by its centroid (contributions landing in the same voxel combine). Exact for
    /// a correction that keeps each contribution in a voxel; otherwise the association is that of
    /// the contribution's centroid rather than of its pixels (re-fuse from the log for that).
    pub fn reintegrate_frame(
        &mut self,
        id: &FrameId,
        camera_to_base: Isometry3<f64>,
    ) -> Result<()> {
        let old = self.remove_frame(id)?;
        let moved = move_record(
            &old,
            camera_to_base,
            self.config.cell_size_m,
            self.classes.len(),
        );
        self.add_frame(moved)
    }
}

/// The record of a frame moved to a corrected pose (see [`SurfelMap::reintegrate_frame`]): each
/// contribution's centroid and normal direction move rigidly and are quantised again in the voxel
/// the centroid lands in; the other fields (weight, counts, K_d, the best incidence and distance,
/// intensities) do not change under a rigid motion and are kept as they are. The light moves with
/// the camera, so the samples follow from the new pose.
pub fn move_record(
    old: &FrameRecord,
    camera_to_base: Isometry3<f64>,
    cell_size_m: f64,
    classes: usize,
) -> FrameRecord {
    let delta = camera_to_base * old.camera_to_base.inverse();
    let rot = |v: [f32; 3]| -> [f32; 3] {
        let r = delta.rotation * Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        [r.x as f32, r.y as f32, r.z as f32]
    };
    let mut moved: Vec<(u64, Contribution, Vec<f32>)> = old
        .contributions
        .iter()
        .zip(old.keys.iter())
        .enumerate()
        .filter_map(|(j, (c, old_key))| {
            let p = delta * c.position_m(VoxelKey::unpack(old_key), cell_size_m);
            let key = VoxelKey::of(&p, cell_size_m)?;
            let mut c = *c;
            c.set_position(&p, key, cell_size_m);
            c.normal_oct = encode_octahedral(rot(decode_octahedral(c.normal_oct)));
            Some((
                key.pack(),
                c,
                old.log_likelihood[j * classes..(j + 1) * classes].to_vec(),
            ))
        })
        .collect();
    moved.sort_by_key(|m| m.0);
    let mut keys: Vec<u64> = Vec::with_capacity(moved.len());
    let mut contributions: Vec<Contribution> = Vec::with_capacity(moved.len());
    let mut log_likelihood: Vec<f32> = Vec::with_capacity(moved.len() * classes);
    for (key, c, ll) in moved {
        if keys.last() == Some(&key) {
            let a = contributions.last_mut().unwrap();
            *a = combine(a, &c, VoxelKey::unpack(key), cell_size_m);
            let n = log_likelihood.len();
            for (l, d) in log_likelihood[n - classes..].iter_mut().zip(ll) {
                *l += d;
            }
        } else {
            keys.push(key);
            contributions.push(c);
            log_likelihood.extend(ll);
        }
    }
    FrameRecord {
        id: old.id.clone(),
        camera_to_base,
        light: old.light,
        stats: old.stats,
        keys: FrameKeys::new(keys).expect("sorted and merged: strictly increasing"),
        contributions,
        log_likelihood,
    }
}

/// Two contributions of one frame to voxel `key` as one: weighted means of the additive parts
/// quantised again, the better of the extremes (their codes are monotone), and the first one's
/// intensities (both have the same sample hash, that of the frame and the voxel, and the first
/// one was always kept).
fn combine(a: &Contribution, b: &Contribution, key: VoxelKey, cell_size_m: f64) -> Contribution {
    let (va, vb) = (a.values(key, cell_size_m), b.values(key, cell_size_m));
    let (wa, wb) = (a.weight as f64, b.weight as f64);
    let mean = |x: [f64; 3], wx: f64, y: [f64; 3], wy: f64| -> [f64; 3] {
        let s = (wx + wy).max(f64::MIN_POSITIVE);
        [
            (x[0] * wx + y[0] * wy) / s,
            (x[1] * wx + y[1] * wy) / s,
            (x[2] * wx + y[2] * wy) / s,
        ]
    };
    let (ka, kb) = (va.kd_weight as f64, vb.kd_weight as f64);
    let kd = mean(va.kd.map(f64::from), ka, vb.kd.map(f64::from), kb);
    let values = ContributionValues {
        weight: a.weight + b.weight,
        pixels: a.pixels + b.pixels,
        position_m: mean(va.position_m, wa, vb.position_m, wb),
        normal: mean(va.normal, wa, vb.normal, wb),
        kd: kd.map(|x| x as f32),
        kd_weight: va.kd_weight + vb.kd_weight,
        best_cos_incidence: va.best_cos_incidence,
        best_distance_m: va.best_distance_m,
        intensity: va.intensity,
    };
    Contribution {
        incidence_q: a.incidence_q.min(b.incidence_q),
        distance_f16: if vb.best_distance_m < va.best_distance_m {
            b.distance_f16
        } else {
            a.distance_f16
        },
        intensity_q: a.intensity_q,
        ..Contribution::quantise(&values, key, cell_size_m)
    }
}

#[cfg(test)]
mod tests;
