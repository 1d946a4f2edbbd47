//! What one frame contributed to the map, remembered so that the frame (or its whole log) can be
//! removed, or re-integrated after a pose correction, without fusing everything again. A record
//! holds the frame's identity, its camera pose (`camera_to_base`, URDF root frame), and per
//! touched surfel its additive [`Contribution`] and its row of class log-likelihoods (see
//! `belief`), sorted by packed voxel key.

use nalgebra::Isometry3;

use super::surfel::{mix64, Contribution, VoxelKey};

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
