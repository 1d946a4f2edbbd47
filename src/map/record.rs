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
    /// Packed voxel keys ([`VoxelKey::pack`]), strictly increasing (held compactly, see
    /// [`FrameKeys`]).
    pub keys: FrameKeys,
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
        let i = self.keys.position(key)?;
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
            .sample(self.keys.get(j), &self.contributions[j], cell_size_m)
    }

    /// Voxel keys of the touched surfels.
    pub fn voxel_keys(&self) -> impl Iterator<Item = VoxelKey> + '_ {
        self.keys.iter().map(VoxelKey::unpack)
    }

    /// Memory held by the record's contributions, bytes.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.id.source.len()
            + self.keys.heap_bytes()
            + self.contributions.capacity() * std::mem::size_of::<Contribution>()
            + self.log_likelihood.capacity() * std::mem::size_of::<f32>()
    }
}

/// The packed voxel keys of one frame's contributions, strictly increasing. A frame sees a small
/// box of the grid, so they are held as 32-bit offsets from the box's lowest corner — `dx`, `dy`,
/// `dz` packed as `dx << (b_y + b_z) | dy << b_z | dz` with just enough bits per axis for the
/// box — which keeps the order of the packed keys (4 bytes per key instead of 8). A frame whose
/// box needs more than 32 bits (over 2³² cells, e.g. 1 mm cells across 1.6 km) keeps full 64-bit
/// keys. Either way the keys read back exactly.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameKeys(KeyStore);

#[derive(Debug, Clone, PartialEq, Eq)]
enum KeyStore {
    Offsets {
        base: [i64; 3],
        y_bits: u32,
        z_bits: u32,
        codes: Vec<u32>,
    },
    Full(Vec<u64>),
}

/// Bits for offsets `0..=span`.
fn bits_for(span: i64) -> u32 {
    64 - (span as u64).leading_zeros()
}

impl Default for FrameKeys {
    fn default() -> Self {
        FrameKeys(KeyStore::Full(Vec::new()))
    }
}

impl FrameKeys {
    /// The keys `keys` (packed), which must be strictly increasing; the message says why not.
    pub fn new(keys: Vec<u64>) -> std::result::Result<Self, String> {
        if !keys.windows(2).all(|w| w[0] < w[1]) {
            return Err("voxel keys are not strictly increasing".into());
        }
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for &k in &keys {
            let v = VoxelKey::unpack(k);
            for (a, c) in [v.x, v.y, v.z].into_iter().enumerate() {
                lo[a] = lo[a].min(c as i64);
                hi[a] = hi[a].max(c as i64);
            }
        }
        if keys.is_empty() {
            return Ok(FrameKeys::default());
        }
        let bits = [0, 1, 2].map(|a| bits_for(hi[a] - lo[a]));
        if bits.iter().sum::<u32>() > 32 {
            return Ok(FrameKeys(KeyStore::Full(keys)));
        }
        let (y_bits, z_bits) = (bits[1], bits[2]);
        let codes = keys
            .iter()
            .map(|&k| {
                let v = VoxelKey::unpack(k);
                let d = |c: i32, a: usize| (c as i64 - lo[a]) as u64;
                ((d(v.x, 0) << (y_bits + z_bits)) | (d(v.y, 1) << z_bits) | d(v.z, 2)) as u32
            })
            .collect();
        Ok(FrameKeys(KeyStore::Offsets {
            base: lo,
            y_bits,
            z_bits,
            codes,
        }))
    }

    /// Number of keys.
    pub fn len(&self) -> usize {
        match &self.0 {
            KeyStore::Offsets { codes, .. } => codes.len(),
            KeyStore::Full(k) => k.len(),
        }
    }

    /// Whether there is no key.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the keys are held as 32-bit offsets.
    pub fn is_compact(&self) -> bool {
        matches!(self.0, KeyStore::Offsets { .. })
    }

    /// Key `j` (packed).
    #[inline]
    pub fn get(&self, j: usize) -> u64 {
        match &self.0 {
            KeyStore::Offsets {
                base,
                y_bits,
                z_bits,
                codes,
            } => decode_offset(codes[j], base, *y_bits, *z_bits),
            KeyStore::Full(k) => k[j],
        }
    }

    /// The keys in order (packed).
    pub fn iter(&self) -> impl ExactSizeIterator<Item = u64> + '_ {
        (0..self.len()).map(move |j| self.get(j))
    }

    /// The index of `key` (packed), if it is one of the keys.
    pub fn position(&self, key: u64) -> Option<usize> {
        match &self.0 {
            KeyStore::Offsets {
                base,
                y_bits,
                z_bits,
                codes,
            } => {
                let v = VoxelKey::unpack(key);
                let (yb, zb) = (*y_bits, *z_bits);
                let d = [v.x, v.y, v.z].map(|c| c as i64);
                let (dx, dy, dz) = (d[0] - base[0], d[1] - base[1], d[2] - base[2]);
                let fits = |o: i64, b: u32| o >= 0 && o < (1i64 << b);
                if !(fits(dx, 32 - yb - zb) && fits(dy, yb) && fits(dz, zb)) {
                    return None;
                }
                let code = ((dx << (yb + zb)) | (dy << zb) | dz) as u32;
                codes.binary_search(&code).ok()
            }
            KeyStore::Full(k) => k.binary_search(&key).ok(),
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        match &self.0 {
            KeyStore::Offsets { codes, .. } => codes.capacity() * 4,
            KeyStore::Full(k) => k.capacity() * 8,
        }
    }
}

#[inline]
fn decode_offset(code: u32, base: &[i64; 3], y_bits: u32, z_bits: u32) -> u64 {
    let c = code as u64;
    let mask = |b: u32| (1u64 << b) - 1;
    let dx = c >> (y_bits + z_bits);
    let dy = (c >> z_bits) & mask(y_bits);
    let dz = c & mask(z_bits);
    VoxelKey {
        x: (base[0] + dx as i64) as i32,
        y: (base[1] + dy as i64) as i32,
        z: (base[2] + dz as i64) as i32,
    }
    .pack()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn packed(k: [i32; 3]) -> u64 {
        VoxelKey {
            x: k[0],
            y: k[1],
            z: k[2],
        }
        .pack()
    }

    #[test]
    fn keys_are_offsets_in_the_frames_box_and_read_back_exactly() {
        // a box of 3 × 5 × 2 cells from (−1, 10, −4): 2 + 3 + 1 bits
        let keys: Vec<u64> = [[-1, 10, -4], [-1, 14, -3], [0, 10, -4], [1, 12, -3]]
            .map(packed)
            .to_vec();
        let k = FrameKeys::new(keys.clone()).unwrap();
        assert!(k.is_compact());
        assert_eq!(k.iter().collect::<Vec<_>>(), keys);
        assert_eq!(k.heap_bytes(), 4 * 4);
        // (1, 12, −3) − (−1, 10, −4) = (2, 2, 1) → 2 << 4 | 2 << 1 | 1 = 37
        match &k.0 {
            KeyStore::Offsets { codes, .. } => assert_eq!(codes[3], 37),
            KeyStore::Full(_) => unreachable!(),
        }
        for (j, &key) in keys.iter().enumerate() {
            assert_eq!(k.position(key), Some(j));
        }
        // inside the box but not a key, outside the box on every side
        for other in [
            [0, 11, -4],
            [-2, 10, -4],
            [2, 10, -4],
            [0, 9, -4],
            [0, 15, -4],
            [0, 10, -5],
            [0, 10, -2],
        ] {
            assert_eq!(k.position(packed(other)), None, "{other:?}");
        }
        // a box too large for 32 bits keeps full keys
        let wide: Vec<u64> = [
            [-1_000_000, 0, 0],
            [1_000_000, -1_000_000, 7],
            [1_000_000, 1_000_000, 9],
        ]
        .map(packed)
        .to_vec();
        let w = FrameKeys::new(wide.clone()).unwrap();
        assert!(!w.is_compact());
        assert_eq!(w.iter().collect::<Vec<_>>(), wide);
        assert_eq!(w.position(wide[2]), Some(2));
        assert_eq!(w.position(packed([0, 0, 0])), None);
        // one key, no key, unordered keys
        assert_eq!(FrameKeys::new(vec![keys[2]]).unwrap().get(0), keys[2]);
        assert!(FrameKeys::new(Vec::new()).unwrap().is_empty());
        assert!(FrameKeys::new(vec![keys[1], keys[0]]).is_err());
        assert!(FrameKeys::new(vec![keys[1], keys[1]]).is_err());
    }

    proptest::proptest! {
        /// Any strictly increasing key set reads back exactly, and finds each of its keys.
        #[test]
        fn any_keys_round_trip(
            raw in proptest::collection::btree_set(
                (-40i32..40, -40i32..40, -3000i32..3000), 1..60),
            offset in proptest::array::uniform3(-1_000_000i32..1_000_000),
        ) {
            let mut keys: Vec<u64> = raw
                .iter()
                .map(|&(x, y, z)| packed([x + offset[0], y + offset[1], z + offset[2]]))
                .collect();
            keys.sort_unstable();
            let k = FrameKeys::new(keys.clone()).unwrap();
            proptest::prop_assert!(k.is_compact());
            proptest::prop_assert_eq!(k.iter().collect::<Vec<_>>(), keys.clone());
            for (j, &key) in keys.iter().enumerate() {
                proptest::prop_assert_eq!(k.position(key), Some(j));
            }
        }
    }
}
