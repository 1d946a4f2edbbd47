//! What one frame contributed to the map, remembered so that the frame (or its whole log) can be
//! removed, or re-integrated after a pose correction, without fusing everything again. A record
//! holds the frame's identity, its camera pose (`camera_to_base`, URDF root frame), the light
//! (camera optical frame), and per touched surfel its compact additive [`Contribution`] and its
//! row of class log-likelihoods (f32, see `belief`), sorted by packed voxel key. The reflectance
//! sample of a surfel is not stored: [`SampleOrigin`] makes it from the contribution's centroid,
//! the camera position and the light position, as integration always did.

use nalgebra::{Isometry3, Point3};

use super::contribution::Contribution;
use super::integrate::sample_hash;
use super::surfel::{mix64, ReflectanceSample, VoxelKey};
use crate::reflectance::LightSource;

/// Identity of a frame: the run (log) it came from and its time stamp.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId {
    /// Name of the run, e.g. the log's file name.
    pub source: String,
    /// Time stamp of the colour image, nanoseconds.
    pub stamp_ns: i64,
}

impl FrameId {
    /// A frame of run `source` at `stamp_ns`.
    pub fn new(source: impl Into<String>, stamp_ns: i64) -> Self {
        FrameId {
            source: source.into(),
            stamp_ns,
        }
    }

    /// A stable 64-bit hash of the identity (for the order-independent sample selection).
    pub fn hash64(&self) -> u64 {
        let c = crc32fast::hash(self.source.as_bytes()) as u64;
        mix64(c ^ mix64(self.stamp_ns as u64))
    }
}

impl std::fmt::Display for FrameId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}ns", self.source, self.stamp_ns)
    }
}

/// Counts of one frame's pixels, for the per-frame statistics of `fuse`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStats {
    /// Pixels in the image.
    pub pixels_total: u32,
    /// Pixels with a point, a normal and a posterior.
    pub pixels_classified: u32,
    /// Pixels fused (classified and within the incidence limit).
    pub pixels_fused: u32,
}

/// One frame's contributions to the map.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    /// Which frame.
    pub id: FrameId,
    /// Camera optical frame to URDF root frame at the time of the frame.
    pub camera_to_base: Isometry3<f64>,
    /// The light, camera optical frame (for the reflectance samples, see [`SampleOrigin`]).
    pub light: LightSource,
    /// Pixel counts.
    pub stats: FrameStats,
    /// Packed voxel keys ([`VoxelKey::pack`]), strictly increasing.
    pub keys: Vec<u64>,
    /// One contribution per key.
    pub contributions: Vec<Contribution>,
    /// `keys.len() × classes` weighted clamped log-posteriors `Δℓ_k`.
    pub log_likelihood: Vec<f32>,
}

impl FrameRecord {
    /// Number of surfels the frame touched.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether the frame touched no surfel.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Number of classes of the log-likelihood rows.
    pub fn classes(&self) -> usize {
        self.log_likelihood
            .len()
            .checked_div(self.keys.len())
            .unwrap_or(0)
    }

    /// The contribution and log-likelihood row for `key`, if the frame touched it.
    pub fn find(&self, key: u64) -> Option<(&Contribution, &[f32])> {
        let i = self.keys.binary_search(&key).ok()?;
        let k = self.classes();
        Some((
            &self.contributions[i],
            &self.log_likelihood[i * k..(i + 1) * k],
        ))
    }

    /// Where this frame's reflectance samples come from (camera, light, frame hash).
    pub fn sample_origin(&self) -> SampleOrigin {
        SampleOrigin {
            camera_m: Point3::from(self.camera_to_base.translation.vector),
            light_m: self.camera_to_base * Point3::from(self.light.position_m),
            frame_hash: self.id.hash64(),
        }
    }

    /// The reflectance sample of contribution `j` (cells of `cell_size_m`).
    pub fn sample(&self, j: usize, cell_size_m: f64) -> ReflectanceSample {
        self.sample_origin()
            .sample(self.keys[j], &self.contributions[j], cell_size_m)
    }

    /// Voxel keys of the touched surfels.
    pub fn voxel_keys(&self) -> impl Iterator<Item = VoxelKey> + '_ {
        self.keys.iter().map(|&k| VoxelKey::unpack(k))
    }

    /// Memory held by the record's contributions, bytes.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.id.source.len()
            + self.keys.capacity() * std::mem::size_of::<u64>()
            + self.contributions.capacity() * std::mem::size_of::<Contribution>()
            + self.log_likelihood.capacity() * std::mem::size_of::<f32>()
    }
}

/// The camera and light positions of one frame in the URDF root frame and its identity hash: what,
/// with a contribution's stored centroid and intensities, makes the frame's reflectance sample of
/// a surfel — unit vectors from the centroid towards the light and the camera, the light
/// distance, the intensities, and the selection hash `sample_hash(frame, key)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleOrigin {
    /// Camera optical centre, root frame, metres.
    pub camera_m: Point3<f64>,
    /// Light position, root frame, metres.
    pub light_m: Point3<f64>,
    /// [`FrameId::hash64`] of the frame.
    pub frame_hash: u64,
}

impl SampleOrigin {
    /// The selection hash of the frame's sample in voxel `key` (packed).
    #[inline]
    pub fn hash(&self, key: u64) -> u64 {
        sample_hash(self.frame_hash, key)
    }

    /// The frame's reflectance sample of the contribution `c` to voxel `key` (packed; cells of
    /// `cell_size_m`).
    pub fn sample(&self, key: u64, c: &Contribution, cell_size_m: f64) -> ReflectanceSample {
        let p = c.position_m(VoxelKey::unpack(key), cell_size_m);
        let to_light = self.light_m - p;
        let unit = |v: nalgebra::Vector3<f64>| {
            let l = v.norm().max(1e-12);
            [(v.x / l) as f32, (v.y / l) as f32, (v.z / l) as f32]
        };
        ReflectanceSample::with_intensity_codes(
            unit(to_light),
            unit(self.camera_m - p),
            to_light.norm() as f32,
            c.intensity_q,
            self.hash(key),
        )
    }
}
