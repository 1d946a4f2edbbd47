//! One surfel of the map (a frame's contribution to it: [`super::contribution`]). A surfel is the surface inside one
//! voxel of the hash grid (cell edge `cell_size_m`, URDF root frame, metres): running position
//! and normal kept as weighted sums and finalised on read (so they do not depend on the order of
//! the frames), observation count and weight, the best incidence and distance seen, the mean
//! diffuse reflectance K_d (paper 1, eq. 10), and a bounded set of reflectance samples for the
//! per-surfel BRDF fit (paper 2) chosen order-independently (the samples with the smallest hash).

use nalgebra::{Point3, Vector3};

use super::contribution::Contribution;

/// Integer coordinates of a voxel of the hash grid: `round(p / cell)` per axis, i.e. voxel `i`
/// spans `[(i − ½) c, (i + ½) c)`. Voxels are centred on the multiples of the cell size so that
/// faces at round coordinates (common in structures built to drawings) run through voxel centres
/// instead of along voxel boundaries, where depth noise would split them into two layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VoxelKey {
    /// Cell index along x.
    pub x: i32,
    /// Cell index along y.
    pub y: i32,
    /// Cell index along z.
    pub z: i32,
}

const KEY_BITS: u32 = 21;
const KEY_OFFSET: i64 = 1 << (KEY_BITS - 1);
const KEY_MASK: u64 = (1 << KEY_BITS) - 1;

impl VoxelKey {
    /// Largest |index| a key can hold (±1,048,575 cells: ±10 km at 1 cm).
    pub const MAX_INDEX: i64 = KEY_OFFSET - 1;

    /// The voxel holding `p` (metres), `None` if outside the representable grid or not finite.
    #[inline]
    pub fn of(p: &Point3<f64>, cell_size_m: f64) -> Option<Self> {
        let f = |v: f64| -> Option<i32> {
            // floor by truncation (exact for |t| < 2^53; `f64::floor` is a libm call on the
            // x86-64 baseline, which made it a visible share of integration)
            let t = v / cell_size_m + 0.5;
            if t.is_nan() || t.abs() >= (Self::MAX_INDEX + 2) as f64 {
                return None; // NaN, infinite or far outside the grid
            }
            let i = t as i64;
            let i = if (i as f64) > t { i - 1 } else { i };
            (i.abs() <= Self::MAX_INDEX).then_some(i as i32)
        };
        Some(VoxelKey {
            x: f(p.x)?,
            y: f(p.y)?,
            z: f(p.z)?,
        })
    }

    /// The key packed into 63 bits (21 per axis), ordered like `(x, y, z)`.
    #[inline]
    pub fn pack(self) -> u64 {
        let c = |i: i32| ((i as i64 + KEY_OFFSET) as u64) & KEY_MASK;
        (c(self.x) << (2 * KEY_BITS)) | (c(self.y) << KEY_BITS) | c(self.z)
    }

    /// Inverse of [`VoxelKey::pack`].
    #[inline]
    pub fn unpack(k: u64) -> Self {
        let d = |b: u64| ((b & KEY_MASK) as i64 - KEY_OFFSET) as i32;
        VoxelKey {
            x: d(k >> (2 * KEY_BITS)),
            y: d(k >> KEY_BITS),
            z: d(k),
        }
    }

    /// Centre of the voxel in metres.
    pub fn centre(self, cell_size_m: f64) -> Point3<f64> {
        Point3::new(
            self.x as f64 * cell_size_m,
            self.y as f64 * cell_size_m,
            self.z as f64 * cell_size_m,
        )
    }
}

/// The 64-bit mixing hash of voxel keys and frame identities: the simulator's splitmix64
/// finaliser, stable across runs and machines.
pub use crate::sim::rng::mix64;

/// One reflectance observation of a surfel by one frame, in the URDF root frame: the means over
/// the frame's pixels in the surfel, stored compactly (24 bytes instead of 48) because a surfel
/// keeps up to `max_samples` of them:
/// - the unit vectors towards the light and the camera in octahedral encoding (Cigolle et al.,
///   "A survey of efficient representations for independent unit vectors", JCGT 2014), two
///   signed 16-bit components each (largest angular error 0.005°, see the tests);
/// - the distance to the light as an IEEE half float (relative error ≤ 2⁻¹¹);
/// - the intensities as u16 with scale [`INTENSITY_SCALE`] (1/65535, absolute error ≤ 7.7e-6,
///   1.5e-5 within one step below 1: exactly 1, saturated, is kept apart from everything below 1);
/// - the 64-bit selection hash.
///
/// Samples are quantised once, when integration makes them, so a frame record, the surfels built
/// from it and the map file all hold the same values: fusion, merge, removal and file round trips
/// stay exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReflectanceSample {
    /// Selection hash of (frame, voxel): the map keeps the samples with the smallest hashes.
    pub hash: u64,
    /// Octahedral light direction, snorm16 (stored as is in the map file).
    pub(crate) light_oct: [i16; 2],
    /// Octahedral view direction, snorm16.
    pub(crate) view_oct: [i16; 2],
    /// Intensities in steps of [`INTENSITY_SCALE`]; `u16::MAX` = saturated.
    pub(crate) intensity_q: [u16; 3],
    /// Light distance, IEEE half-float bits.
    pub(crate) light_distance_f16: u16,
}

/// Value of one intensity step of a [`ReflectanceSample`] (`intensity = q · INTENSITY_SCALE`).
pub const INTENSITY_SCALE: f32 = 1.0 / 65535.0;

/// Octahedral encoding of a unit vector into two snorm16 components. A zero or non-finite vector
/// encodes as (0, 0), which decodes to +z.
pub fn encode_octahedral(v: [f32; 3]) -> [i16; 2] {
    let l1 = v[0].abs() + v[1].abs() + v[2].abs();
    if !(l1.is_finite() && l1 > 0.0) {
        return [0, 0];
    }
    let (mut x, mut y) = (v[0] / l1, v[1] / l1);
    if v[2] < 0.0 {
        let sign = |a: f32| if a >= 0.0 { 1.0 } else { -1.0 };
        (x, y) = ((1.0 - y.abs()) * sign(x), (1.0 - x.abs()) * sign(y));
    }
    let q = |a: f32| (a.clamp(-1.0, 1.0) * 32767.0).round() as i16;
    [q(x), q(y)]
}

/// The intensities of quantised intensity codes (`u16::MAX` = saturated = 1).
pub(crate) fn intensity_values(q: [u16; 3]) -> [f32; 3] {
    q.map(|q| {
        if q == u16::MAX {
            1.0
        } else {
            q as f32 / 65535.0
        }
    })
}

/// Inverse of [`encode_octahedral`]: a unit vector.
pub fn decode_octahedral(e: [i16; 2]) -> [f32; 3] {
    let (mut x, mut y) = (e[0] as f32 / 32767.0, e[1] as f32 / 32767.0);
    let z = 1.0 - x.abs() - y.abs();
    if z < 0.0 {
        let sign = |a: f32| if a >= 0.0 { 1.0 } else { -1.0 };
        (x, y) = ((1.0 - y.abs()) * sign(x), (1.0 - x.abs()) * sign(y));
    }
    let l = (x * x + y * y + z * z).sqrt();
    [x / l, y / l, z / l]
}

pub(crate) fn quantise_intensity(c: f32) -> u16 {
    if c >= 1.0 {
        u16::MAX // saturated: only an exact 1 (or above) maps here
    } else if c > 0.0 {
        ((c * 65535.0).round() as u32).min(u16::MAX as u32 - 1) as u16
    } else {
        0 // also NaN
    }
}

impl ReflectanceSample {
    /// A sample from its values: unit vectors towards the light and the camera, the light
    /// distance (metres) and the linear intensity per channel (R, G, B) in [0, 1] (1 =
    /// saturated), quantised as the type doc says.
    pub fn new(
        light_dir: [f32; 3],
        view_dir: [f32; 3],
        light_distance_m: f32,
        intensity: [f32; 3],
        hash: u64,
    ) -> Self {
        ReflectanceSample {
            hash,
            light_oct: encode_octahedral(light_dir),
            view_oct: encode_octahedral(view_dir),
            intensity_q: intensity.map(quantise_intensity),
            light_distance_f16: half::f16::from_f32(light_distance_m.max(0.0)).to_bits(),
        }
    }

    /// A sample whose intensities are already quantised (`intensity_q` in steps of
    /// [`INTENSITY_SCALE`], as a frame contribution stores them).
    pub(crate) fn with_intensity_codes(
        light_dir: [f32; 3],
        view_dir: [f32; 3],
        light_distance_m: f32,
        intensity_q: [u16; 3],
        hash: u64,
    ) -> Self {
        ReflectanceSample {
            intensity_q,
            ..Self::new(light_dir, view_dir, light_distance_m, [0.0; 3], hash)
        }
    }

    /// Unit vector from the surfel towards the light.
    pub fn light_dir(&self) -> [f32; 3] {
        decode_octahedral(self.light_oct)
    }
    /// Unit vector from the surfel towards the camera.
    pub fn view_dir(&self) -> [f32; 3] {
        decode_octahedral(self.view_oct)
    }
    /// Distance from the surfel to the light, metres (for the 1/r² fall-off).
    pub fn light_distance_m(&self) -> f32 {
        half::f16::from_bits(self.light_distance_f16).to_f32()
    }
    /// Linear intensity per colour channel (R, G, B) in [0, 1] (1 = saturated).
    pub fn intensity(&self) -> [f32; 3] {
        intensity_values(self.intensity_q)
    }
    /// The same sample with both directions rotated by `rotate` (re-quantised), e.g. after a
    /// pose correction.
    pub fn rotated(&self, rotate: impl Fn([f32; 3]) -> [f32; 3]) -> Self {
        ReflectanceSample {
            light_oct: encode_octahedral(rotate(self.light_dir())),
            view_oct: encode_octahedral(rotate(self.view_dir())),
            ..*self
        }
    }
}

/// The fused state of one surfel (without its class belief, which the map keeps in a flat array).
#[derive(Debug, Clone, PartialEq)]
pub struct Surfel {
    /// The voxel.
    pub key: VoxelKey,
    /// Sum of the frames' observation weights.
    pub weight: f64,
    /// Number of pixels fused.
    pub pixels: u64,
    /// Number of frames that saw the surfel.
    pub frames: u32,
    pub(crate) position_wsum: [f64; 3],
    pub(crate) normal_wsum: [f64; 3],
    pub(crate) kd_wsum: [f64; 3],
    pub(crate) kd_weight: f64,
    /// Largest cosine of the incidence angle seen (the best incidence).
    pub best_cos_incidence: f32,
    /// Smallest camera distance seen, metres.
    pub best_distance_m: f32,
    /// Up to the map's sample bound, sorted by hash.
    pub samples: Vec<ReflectanceSample>,
}

impl Surfel {
    /// An empty surfel of `key`.
    pub fn empty(key: VoxelKey) -> Self {
        Surfel {
            key,
            weight: 0.0,
            pixels: 0,
            frames: 0,
            position_wsum: [0.0; 3],
            normal_wsum: [0.0; 3],
            kd_wsum: [0.0; 3],
            kd_weight: 0.0,
            best_cos_incidence: f32::NEG_INFINITY,
            best_distance_m: f32::INFINITY,
            samples: Vec::new(),
        }
    }

    /// Fused position (weighted mean of the observed points), metres, root frame.
    pub fn position(&self) -> Point3<f64> {
        let w = self.weight.max(f64::MIN_POSITIVE);
        Point3::new(
            self.position_wsum[0] / w,
            self.position_wsum[1] / w,
            self.position_wsum[2] / w,
        )
    }

    /// Fused unit normal (normalised weighted sum of the observed normals), root frame.
    pub fn normal(&self) -> Vector3<f64> {
        let n = Vector3::from(self.normal_wsum);
        let l = n.norm();
        if l > 0.0 {
            n / l
        } else {
            Vector3::z()
        }
    }

    /// Mean K_d per channel, `None` if no observation had K_d.
    pub fn mean_kd(&self) -> Option<[f64; 3]> {
        (self.kd_weight > 0.0).then(|| {
            [
                self.kd_wsum[0] / self.kd_weight,
                self.kd_wsum[1] / self.kd_weight,
                self.kd_wsum[2] / self.kd_weight,
            ]
        })
    }

    /// The best (smallest) incidence angle seen, degrees.
    pub fn best_incidence_deg(&self) -> f64 {
        (self.best_cos_incidence.clamp(-1.0, 1.0) as f64)
            .acos()
            .to_degrees()
    }

    /// Add (`sign` = 1) or remove (`sign` = −1) the additive parts of a contribution to this
    /// surfel's voxel (cells of `cell_size_m`).
    pub(crate) fn accumulate(&mut self, c: &Contribution, cell_size_m: f64, sign: f64) {
        let w = c.weight as f64;
        let p = c.position_m(self.key, cell_size_m);
        let n = c.normal();
        let kd = c.kd();
        let kd_weight = c.kd_weight() as f64;
        self.weight += sign * w;
        if sign > 0.0 {
            self.pixels += c.pixels as u64;
            self.frames += 1;
        } else {
            self.pixels -= c.pixels as u64;
            self.frames -= 1;
        }
        for a in 0..3 {
            self.position_wsum[a] += sign * w * p[a];
            self.normal_wsum[a] += sign * w * n[a] as f64;
            self.kd_wsum[a] += sign * kd_weight * kd[a] as f64;
        }
        self.kd_weight += sign * kd_weight;
    }

    /// Fold the order-independent extremes and the sample of a contribution in: the sample of
    /// selection hash `hash`, made by `sample` only if the surfel keeps it.
    pub(crate) fn absorb_extremes(
        &mut self,
        c: &Contribution,
        hash: u64,
        sample: impl FnOnce() -> ReflectanceSample,
        max_samples: usize,
    ) {
        self.best_cos_incidence = self.best_cos_incidence.max(c.best_cos_incidence());
        self.best_distance_m = self.best_distance_m.min(c.best_distance_m());
        insert_sample_with(&mut self.samples, hash, sample, max_samples);
    }

    /// Reset the extremes and samples (before recomputing them from the remaining frames).
    pub(crate) fn clear_extremes(&mut self) {
        self.best_cos_incidence = f32::NEG_INFINITY;
        self.best_distance_m = f32::INFINITY;
        self.samples.clear();
    }
}

/// Insert `s` into `samples` (sorted by hash, at most `max` long), keeping the smallest hashes.
/// The result is the same whatever order the samples arrive in.
pub fn insert_sample(samples: &mut Vec<ReflectanceSample>, s: ReflectanceSample, max: usize) {
    insert_sample_with(samples, s.hash, || s, max)
}

/// [`insert_sample`] of the sample of selection hash `hash`, made by `make` only if it is kept.
pub fn insert_sample_with(
    samples: &mut Vec<ReflectanceSample>,
    hash: u64,
    make: impl FnOnce() -> ReflectanceSample,
    max: usize,
) {
    if max == 0 {
        return;
    }
    let pos = samples.partition_point(|x| x.hash < hash);
    if pos >= max {
        return;
    }
    if samples.get(pos).is_some_and(|x| x.hash == hash) {
        return;
    }
    let s = make();
    debug_assert_eq!(s.hash, hash);
    if samples.len() >= max {
        // drop the largest first, so the vector never grows past `max` (no doubling to 2·max)
        samples.truncate(max - 1);
    } else if samples.capacity() == samples.len() {
        // grow in small steps: a surfel seen by few frames keeps few samples
        samples.reserve_exact((samples.len().max(2)).min(max - samples.len()));
    }
    samples.insert(pos, s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_packs_and_orders() {
        for k in [
            VoxelKey { x: 0, y: 0, z: 0 },
            VoxelKey {
                x: -1,
                y: 5,
                z: -1_000_000,
            },
            VoxelKey {
                x: 1_048_575,
                y: -1_048_576,
                z: 7,
            },
        ] {
            assert_eq!(VoxelKey::unpack(k.pack()), k);
        }
        let a = VoxelKey { x: -2, y: 9, z: 9 };
        let b = VoxelKey { x: 1, y: -9, z: -9 };
        assert!(a.pack() < b.pack());
        assert_eq!(
            VoxelKey::of(&Point3::new(-0.0051, 0.0149, 0.5), 0.01),
            Some(VoxelKey { x: -1, y: 1, z: 50 })
        );
        assert_eq!(VoxelKey::of(&Point3::new(f64::NAN, 0.0, 0.0), 0.01), None);
        assert_eq!(VoxelKey::of(&Point3::new(1e5, 0.0, 0.0), 0.01), None);
    }

    fn sample(hash: u64) -> ReflectanceSample {
        ReflectanceSample::new(
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            1.0,
            [hash as f32 / 16.0; 3],
            hash,
        )
    }

    fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
        let v = |a: [f32; 3]| Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64).normalize();
        v(a).dot(&v(b)).clamp(-1.0, 1.0).acos().to_degrees()
    }

    #[test]
    fn sample_is_24_bytes() {
        assert_eq!(std::mem::size_of::<ReflectanceSample>(), 24);
    }

    #[test]
    fn octahedral_axes_and_octants_are_exact_or_close() {
        // the six axes encode exactly
        for a in 0..3 {
            for s in [-1.0f32, 1.0] {
                let mut v = [0.0; 3];
                v[a] = s;
                assert_eq!(decode_octahedral(encode_octahedral(v)), v, "{v:?}");
            }
        }
        // degenerate input decodes to +z instead of NaN
        assert_eq!(
            decode_octahedral(encode_octahedral([0.0; 3])),
            [0.0, 0.0, 1.0]
        );
        assert_eq!(
            decode_octahedral(encode_octahedral([f32::NAN, 0.0, 1.0])),
            [0.0, 0.0, 1.0]
        );
    }

    proptest::proptest! {
        /// Every unit vector (both hemispheres, the fold of the lower one included) comes back
        /// within 0.005°; the light distance within 2⁻¹¹ relative; intensities within 7.7e-6 (1.5e-5 just below 1), and
        /// only an exact 1 decodes as saturated.
        #[test]
        fn quantised_sample_is_close(
            theta in 0.0f64..std::f64::consts::PI,
            phi in 0.0f64..std::f64::consts::TAU,
            d in 0.05f32..50.0,
            c in 0.0f32..1.0,
        ) {
            let v = [
                (theta.sin() * phi.cos()) as f32,
                (theta.sin() * phi.sin()) as f32,
                theta.cos() as f32,
            ];
            let w = [-v[1], v[2], -v[0]];
            let s = ReflectanceSample::new(v, w, d, [c, 1.0, 0.0], 7);
            proptest::prop_assert!(angle_deg(s.light_dir(), v) < 0.005);
            proptest::prop_assert!(angle_deg(s.view_dir(), w) < 0.005);
            proptest::prop_assert!(((s.light_distance_m() - d) / d).abs() <= 1.0 / 2048.0);
            let i = s.intensity();
            // within one step below 1 the code stays below saturation: one step
            let bound = if c > 65534.5 / 65535.0 { 1.53e-5 } else { 7.7e-6 };
            proptest::prop_assert!((i[0] - c).abs() <= bound);
            proptest::prop_assert!(i[0] < 1.0, "{} below 1 stays below 1", c);
            proptest::prop_assert_eq!(i[1], 1.0);
            proptest::prop_assert_eq!(i[2], 0.0);
        }
    }

    #[test]
    fn sample_set_is_order_independent() {
        let hashes = [9u64, 3, 7, 1, 8, 2, 6, 5, 4, 0];
        let mut a = Vec::new();
        for &h in &hashes {
            insert_sample(&mut a, sample(h), 4);
        }
        let mut b = Vec::new();
        for &h in hashes.iter().rev() {
            insert_sample(&mut b, sample(h), 4);
        }
        assert_eq!(a, b);
        assert_eq!(a.iter().map(|s| s.hash).collect::<Vec<_>>(), [0, 1, 2, 3]);
    }

    #[test]
    fn accumulate_then_remove_restores() {
        let key = VoxelKey { x: 1, y: 2, z: 3 };
        let c = Contribution::quantise(
            &crate::map::contribution::ContributionValues {
                weight: 0.5,
                pixels: 10,
                position_m: [1.0, 2.0, 3.0],
                normal: [0.0, 0.0, 1.0],
                kd: [0.1, 0.2, 0.3],
                kd_weight: 0.5,
                best_cos_incidence: 0.9,
                best_distance_m: 0.7,
                intensity: [0.5; 3],
            },
            key,
            1.0,
        );
        let mut s = Surfel::empty(key);
        s.accumulate(&c, 1.0, 1.0);
        assert!((s.position() - Point3::new(1.0, 2.0, 3.0)).norm() < 1e-6);
        // the K_d mean is the f16 of 0.3 (relative error ≤ 2⁻¹¹)
        assert!((s.mean_kd().unwrap()[2] - 0.3).abs() < 0.3 / 2048.0);
        s.accumulate(&c, 1.0, -1.0);
        assert_eq!(s.frames, 0);
        assert_eq!(s.pixels, 0);
        assert!(s.weight.abs() < 1e-12);
    }
}
