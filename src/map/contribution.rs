//! What one frame adds to one surfel, stored compactly (38 bytes in memory and in the map file,
//! instead of 80): a map remembers every frame's contributions so that a frame can be removed or
//! re-integrated, and these records are most of a map's memory. A contribution is quantised once,
//! when integration finishes it ([`Contribution::quantise`]); the frame record, the surfels summed
//! from it, merged maps and the map file all hold and add these same quantised values, so fusion
//! stays exactly order-independent, merge equals fuse-all, removal restores the map without the
//! frame, and a file round trip changes nothing.
//!
//! | field | encoding | range | worst-case error |
//! |---|---|---|---|
//! | weight `W_f` | f32 (as before: it enters the belief) | ≥ 0 | none |
//! | pixels | u32 | 0 … 2³²−1 | none |
//! | position | offset from the voxel centre, i16 per axis in steps of cell/65536 | the voxel, [−½, ½) cell per axis; clamped onto its faces | cell/131072 (0.076 µm at 1 cm), cell/65536 within one step of the upper face |
//! | normal (weighted mean of unit normals, not renormalised) | direction octahedral snorm16 × 2 ([`encode_octahedral`]), length u16 in steps of 1/65535 | length [0, 1] | direction 0.005°, length 7.7e-6 |
//! | K_d mean per channel | IEEE half float (u16 bits) | ±65504 (clamped) | relative 2⁻¹¹ (4.9e-4), absolute 3e-8 below 6.1e-5 |
//! | K_d weight | share of `W_f`, u16 in steps of 1/65535 (65535 = all of it, exactly) | [0, `W_f`] | 7.7e-6 `W_f` |
//! | best incidence | `u = √(1 − cos θ)` as u16 in steps of 1/65535 (fine near normal incidence, where cos θ is not) | θ ∈ [0°, 90°] (cos clamped to [0, 1]) | θ: 0.0009° (half a step times dθ/du ≤ 2); cos θ: 1.6e-5 |
//! | best distance | IEEE half float | [0, 65504] m | relative 2⁻¹¹ (0.29 mm at 0.6 m) |
//! | sample intensities (R, G, B) | u16 in steps of [`INTENSITY_SCALE`](super::surfel::INTENSITY_SCALE) (1/65535), 65535 = saturated | [0, 1] | 7.7e-6; 1.5e-5 within one step below 1 (kept apart from the saturated code) |
//!
//! The class log-likelihood row stays f32 beside the contribution in the frame record (the
//! belief must not lose precision). The reflectance sample's other parts are not stored: its
//! light and view directions and light distance follow from the stored centroid and the frame's
//! camera pose and light position (see `record::SampleOrigin`), its selection hash from the
//! frame identity and the voxel key.

use nalgebra::Point3;

use super::surfel::{decode_octahedral, encode_octahedral, quantise_intensity, VoxelKey};

/// Position steps per cell edge: a coordinate is stored as `round(65536 (p − centre) / cell)`.
pub const POSITION_STEPS_PER_CELL: f64 = 65536.0;
/// Steps of the unit-interval fields (normal length, K_d share, incidence): `round(65535 x)`.
pub const UNIT_STEPS: f64 = 65535.0;

/// A contribution's values before quantisation (what integration computes, or a version-1/2 map
/// file stored), or after decoding ([`Contribution::values`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContributionValues {
    /// Observation weight `W_f = (n_eff/n) Σ q_i` (see `belief`).
    pub weight: f32,
    /// Number of pixels of the frame inside the surfel.
    pub pixels: u32,
    /// Quality-weighted mean position, root frame, metres.
    pub position_m: [f64; 3],
    /// Quality-weighted mean of the unit normals (not renormalised, length ≤ 1), root frame.
    pub normal: [f64; 3],
    /// Weighted mean K_d per channel over the pixels where it is defined (0 when none).
    pub kd: [f32; 3],
    /// Weight of the K_d mean (0 when no pixel had K_d; at most `weight`).
    pub kd_weight: f32,
    /// Largest cosine of the incidence angle (view ray vs. normal) among the pixels.
    pub best_cos_incidence: f32,
    /// Smallest camera distance among the pixels, metres.
    pub best_distance_m: f32,
    /// Mean linear intensity per colour channel (R, G, B) in [0, 1], for the reflectance sample.
    pub intensity: [f32; 3],
}

/// What one frame adds to one surfel, quantised as the module documentation's table says
/// (additive parts as weighted means with their weight; the class log-likelihood row is stored
/// beside it in the frame record). Read it through the decoding methods. Packed to 2-byte
/// alignment, so that the 38 bytes of fields are not padded to 40 (fields are read by value).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, packed(2))]
pub struct Contribution {
    /// Observation weight `W_f = (n_eff/n) Σ q_i` (see `belief`), unquantised.
    pub weight: f32,
    /// Number of pixels of the frame inside the surfel.
    pub pixels: u32,
    /// Offset of the mean position from the voxel centre, steps of cell/65536 per axis.
    pub(crate) position_q: [i16; 3],
    /// Direction of the mean normal, octahedral snorm16.
    pub(crate) normal_oct: [i16; 2],
    /// Length of the mean normal, steps of 1/65535.
    pub(crate) normal_length_q: u16,
    /// K_d mean per channel, IEEE half-float bits.
    pub(crate) kd_f16: [u16; 3],
    /// K_d weight as a share of `weight`, steps of 1/65535.
    pub(crate) kd_share_q: u16,
    /// `√(1 − best cos θ)`, steps of 1/65535.
    pub(crate) incidence_q: u16,
    /// Best camera distance, IEEE half-float bits.
    pub(crate) distance_f16: u16,
    /// Sample intensities, steps of [`super::surfel::INTENSITY_SCALE`]; 65535 = saturated.
    pub(crate) intensity_q: [u16; 3],
}

/// `round(65535 x)` of `x` clamped to [0, 1]; NaN gives 0.
#[inline]
pub(crate) fn unit_u16(x: f64) -> u16 {
    if x > 0.0 {
        (x.min(1.0) * UNIT_STEPS).round() as u16
    } else {
        0
    }
}

/// Inverse of [`unit_u16`].
#[inline]
pub(crate) fn unit_f64(q: u16) -> f64 {
    q as f64 / UNIT_STEPS
}

/// Half-float bits of `x` (clamped to ±65504 so that it stays finite; NaN gives 0).
#[inline]
pub(crate) fn f16_bits(x: f64) -> u16 {
    let x = if x.is_nan() {
        0.0
    } else {
        x.clamp(-65504.0, 65504.0)
    };
    half::f16::from_f64(x).to_bits()
}

/// The value of half-float bits.
#[inline]
pub(crate) fn f16_value(bits: u16) -> f32 {
    half::f16::from_bits(bits).to_f32()
}

/// The position offset code of coordinate `p` in the voxel centred on `centre` (metres).
#[inline]
fn offset_q(p: f64, centre: f64, cell_size_m: f64) -> i16 {
    let t = ((p - centre) / cell_size_m * POSITION_STEPS_PER_CELL).round();
    if t.is_nan() {
        0
    } else {
        t.clamp(i16::MIN as f64, i16::MAX as f64) as i16
    }
}

/// The incidence code of `cos θ` (clamped to [0, 1]; NaN counts as 90°).
#[inline]
pub(crate) fn incidence_code(cos_incidence: f32) -> u16 {
    let c = if cos_incidence.is_nan() {
        0.0
    } else {
        (cos_incidence as f64).clamp(0.0, 1.0)
    };
    unit_u16((1.0 - c).sqrt())
}

/// `cos θ` of an incidence code: `1 − u²`, `u = q / 65535`.
#[inline]
pub(crate) fn incidence_cos(q: u16) -> f32 {
    let u = unit_f64(q);
    (1.0 - u * u) as f32
}

impl Contribution {
    /// Quantise `v` for the voxel `key` of a map with cells of `cell_size_m` metres (the one
    /// place where a contribution is quantised: integration and the upgrade of old map files).
    pub fn quantise(v: &ContributionValues, key: VoxelKey, cell_size_m: f64) -> Self {
        let n = v.normal;
        let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let share = if v.weight > 0.0 {
            v.kd_weight as f64 / v.weight as f64
        } else {
            0.0
        };
        let mut c = Contribution {
            weight: v.weight,
            pixels: v.pixels,
            position_q: [0; 3],
            normal_oct: encode_octahedral([n[0] as f32, n[1] as f32, n[2] as f32]),
            normal_length_q: unit_u16(length),
            kd_f16: v.kd.map(|x| f16_bits(x as f64)),
            kd_share_q: unit_u16(share),
            incidence_q: incidence_code(v.best_cos_incidence),
            distance_f16: f16_bits((v.best_distance_m as f64).max(0.0)),
            intensity_q: v.intensity.map(quantise_intensity),
        };
        c.set_position(&Point3::from(v.position_m), key, cell_size_m);
        c
    }

    /// Store `p` (metres) as the mean position in voxel `key` (cells of `cell_size_m`).
    pub(crate) fn set_position(&mut self, p: &Point3<f64>, key: VoxelKey, cell_size_m: f64) {
        let centre = key.centre(cell_size_m);
        self.position_q = [
            offset_q(p.x, centre.x, cell_size_m),
            offset_q(p.y, centre.y, cell_size_m),
            offset_q(p.z, centre.z, cell_size_m),
        ];
    }

    /// Mean position, root frame, metres, in the voxel `key` of cells of `cell_size_m`.
    #[inline]
    pub fn position_m(&self, key: VoxelKey, cell_size_m: f64) -> Point3<f64> {
        let c = key.centre(cell_size_m);
        let step = cell_size_m / POSITION_STEPS_PER_CELL;
        let q = self.position_q;
        Point3::new(
            c.x + q[0] as f64 * step,
            c.y + q[1] as f64 * step,
            c.z + q[2] as f64 * step,
        )
    }

    /// Mean of the unit normals (length ≤ 1), root frame.
    #[inline]
    pub fn normal(&self) -> [f32; 3] {
        let d = decode_octahedral(self.normal_oct);
        let l = unit_f64(self.normal_length_q) as f32;
        [d[0] * l, d[1] * l, d[2] * l]
    }

    /// Mean K_d per channel (0 when no pixel had K_d).
    #[inline]
    pub fn kd(&self) -> [f32; 3] {
        self.kd_f16.map(f16_value)
    }

    /// Weight of the K_d mean (exactly `weight` when every pixel had K_d).
    #[inline]
    pub fn kd_weight(&self) -> f32 {
        self.weight * (self.kd_share_q as f32 / UNIT_STEPS as f32)
    }

    /// Largest cosine of the incidence angle among the pixels.
    #[inline]
    pub fn best_cos_incidence(&self) -> f32 {
        incidence_cos(self.incidence_q)
    }

    /// Smallest camera distance among the pixels, metres.
    #[inline]
    pub fn best_distance_m(&self) -> f32 {
        f16_value(self.distance_f16)
    }

    /// Mean linear intensity per colour channel (R, G, B) in [0, 1] (1 = saturated).
    pub fn intensity(&self) -> [f32; 3] {
        super::surfel::intensity_values(self.intensity_q)
    }

    /// All values decoded (the contribution of voxel `key`, cells of `cell_size_m`).
    pub fn values(&self, key: VoxelKey, cell_size_m: f64) -> ContributionValues {
        let p = self.position_m(key, cell_size_m);
        let n = self.normal();
        ContributionValues {
            weight: self.weight,
            pixels: self.pixels,
            position_m: [p.x, p.y, p.z],
            normal: n.map(|x| x as f64),
            kd: self.kd(),
            kd_weight: self.kd_weight(),
            best_cos_incidence: self.best_cos_incidence(),
            best_distance_m: self.best_distance_m(),
            intensity: self.intensity(),
        }
    }

    /// Whether the stored values are usable (finite non-negative weight, K_d and distance).
    pub fn is_valid(&self) -> bool {
        let d = self.best_distance_m();
        self.weight.is_finite()
            && self.weight >= 0.0
            && self.kd().iter().all(|x| x.is_finite())
            && d.is_finite()
            && d >= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn values() -> ContributionValues {
        ContributionValues {
            weight: 0.75,
            pixels: 12,
            position_m: [0.101, -0.2049, 0.5],
            normal: [0.0, 0.6, 0.8],
            kd: [0.25, 0.3, 1.5],
            kd_weight: 0.75,
            best_cos_incidence: 1.0,
            best_distance_m: 0.5,
            intensity: [0.0, 0.5, 1.0],
        }
    }

    fn key(p: [f64; 3], cell: f64) -> VoxelKey {
        VoxelKey::of(&Point3::from(p), cell).unwrap()
    }

    #[test]
    fn compact_contribution_is_38_bytes() {
        assert_eq!(std::mem::size_of::<Contribution>(), 38);
    }

    #[test]
    fn hand_worked_codes() {
        let v = values();
        let k = key(v.position_m, 0.01);
        assert_eq!(
            k,
            VoxelKey {
                x: 10,
                y: -20,
                z: 50
            }
        );
        let c = Contribution::quantise(&v, k, 0.01);
        // x: 0.101 − 0.100 = 0.1 cell = 6553.6 steps → 6554 (error 0.4 steps = 0.06 µm);
        // y: −0.2049 + 0.2000 = −0.49 cell = −32112.64 → −32113; z: the centre → 0
        assert_eq!(c.position_q, [6554, -32113, 0]);
        let p = c.position_m(k, 0.01);
        assert!((p.x - 0.101).abs() < 0.01 / 131072.0 + 1e-15);
        assert!((p.y + 0.2049).abs() < 0.01 / 131072.0 + 1e-15);
        assert_eq!(p.z, 0.5);
        // normal (0, 0.6, 0.8), length 1: octahedral (0, 0.6/1.4 = 0.428571) → 14043 (0.42857 · 32767
        // = 14043.0), length 65535
        assert_eq!(c.normal_oct, [0, 14043]);
        assert_eq!(c.normal_length_q, 65535);
        let n = c.normal();
        assert!(
            (n[1] - 0.6).abs() < 1e-4 && (n[2] - 0.8).abs() < 1e-4,
            "{n:?}"
        );
        // K_d 0.25, 0.3, 1.5 as half floats: 0.25 and 1.5 exact, 0.3 → 0.2999268 (1229 / 4096)
        assert_eq!(c.kd(), [0.25, 1229.0 / 4096.0, 1.5]);
        // every pixel had K_d: the K_d weight is the weight exactly
        assert_eq!(c.kd_share_q, 65535);
        assert_eq!(c.kd_weight(), 0.75);
        // normal incidence exact; 0.5 m exact in f16
        assert_eq!((c.incidence_q, c.best_cos_incidence()), (0, 1.0));
        assert_eq!(c.best_distance_m(), 0.5);
        assert_eq!(c.intensity_q, [0, 32768, 65535]);
        assert_eq!(c.intensity(), [0.0, 32768.0 / 65535.0, 1.0]);
    }

    #[test]
    fn incidence_and_distance_codes() {
        // cos 60° = 0.5: u = √0.5 = 0.7071068, 46340.24 steps → 46340, cos = 1 − (46340/65535)² =
        // 0.5000052 (θ 59.99966°)
        assert_eq!(incidence_code(0.5), 46340);
        let c = incidence_cos(46340) as f64;
        assert!((c - 0.500_005_2).abs() < 1e-7, "{c}");
        // grazing 90° and below: code 65535, cos 0; NaN counts as 90°
        assert_eq!(incidence_code(0.0), 65535);
        assert_eq!(incidence_code(-0.3), 65535);
        assert_eq!(incidence_code(f32::NAN), 65535);
        assert_eq!(incidence_cos(65535), 0.0);
        // 1° off normal: u = √(1 − cos 1°) = 0.0123413, 808.79 steps → 809 → θ = 1.000264°
        let q = incidence_code(1f32.to_radians().cos());
        assert_eq!(q, 809);
        let theta = (incidence_cos(q) as f64).acos().to_degrees();
        assert!((theta - 1.0).abs() < 0.001, "{theta}");
        // distance 0.6 m: half float 0.60009766 (2458/4096), relative error 1.6e-4 ≤ 2⁻¹¹
        let v = ContributionValues {
            best_distance_m: 0.6,
            ..values()
        };
        let c = Contribution::quantise(&v, key(v.position_m, 0.01), 0.01);
        assert_eq!(c.best_distance_m(), 2458.0 / 4096.0);
    }

    #[test]
    fn clamping_and_degenerate_values() {
        let cell = 0.01;
        let k = VoxelKey { x: 0, y: 0, z: 0 };
        let v = ContributionValues {
            // just below the upper face, on the lower face, outside the voxel
            position_m: [0.004_999_999, -0.005, 0.02],
            normal: [0.0; 3],
            kd: [f32::NAN, 1e6, -0.1],
            kd_weight: 0.0,
            weight: 0.0,
            best_cos_incidence: 2.0,
            best_distance_m: f32::NAN,
            ..values()
        };
        let c = Contribution::quantise(&v, k, cell);
        assert_eq!(c.position_q, [32767, -32768, 32767]);
        // the upper face: within one step (cell/65536)
        assert!((c.position_m(k, cell).x - 0.005).abs() <= cell / 65536.0);
        assert_eq!(c.normal(), [0.0, 0.0, 0.0]);
        assert_eq!(c.kd()[0], 0.0);
        assert_eq!(c.kd()[1], 65504.0);
        assert!((c.kd()[2] + 0.1).abs() < 0.1 / 2048.0);
        assert_eq!(c.kd_weight(), 0.0);
        assert_eq!(c.best_cos_incidence(), 1.0);
        assert_eq!(c.best_distance_m(), 0.0);
        assert!(c.is_valid());
    }

    fn angle_deg(a: [f32; 3], b: [f64; 3]) -> f64 {
        let a = Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        let b = Vector3::from(b);
        (a.dot(&b) / (a.norm() * b.norm()))
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    proptest::proptest! {
        /// Every field comes back within the bound of the module documentation's table.
        #[test]
        fn round_trip_within_the_documented_bounds(
            cell in 0.001f64..0.5,
            p in proptest::array::uniform3(-3.0f64..3.0),
            theta in 0.0f64..std::f64::consts::PI,
            phi in 0.0f64..std::f64::consts::TAU,
            length in 0.0f64..1.0,
            kd in proptest::array::uniform3(0.0f32..4.0),
            share in 0.0f32..1.0,
            weight in 0.001f32..10.0,
            incidence_deg in 0.0f64..90.0,
            distance in 0.05f32..20.0,
            intensity in proptest::array::uniform3(0.0f32..1.0),
        ) {
            let n = [
                length * theta.sin() * phi.cos(),
                length * theta.sin() * phi.sin(),
                length * theta.cos(),
            ];
            let v = ContributionValues {
                weight,
                pixels: 7,
                position_m: p,
                normal: n,
                kd,
                kd_weight: weight * share,
                best_cos_incidence: incidence_deg.to_radians().cos() as f32,
                best_distance_m: distance,
                intensity,
            };
            let k = key(p, cell);
            let c = Contribution::quantise(&v, k, cell);
            let d = c.values(k, cell);
            for a in 0..3 {
                // inside the voxel: half a step, one step at the upper face
                proptest::prop_assert!((d.position_m[a] - p[a]).abs() <= cell / 65536.0 * 1.0001);
                proptest::prop_assert!(
                    (d.kd[a] - kd[a]).abs() <= kd[a] / 2048.0 + 3e-8,
                    "{} vs {}", d.kd[a], kd[a]
                );
                // within one step below 1 the code stays below saturation: one step
                let bound = if intensity[a] > 65534.5 / 65535.0 { 1.53e-5 } else { 7.7e-6 };
                proptest::prop_assert!((d.intensity[a] - intensity[a]).abs() <= bound);
            }
            let dl = (d.normal[0].powi(2) + d.normal[1].powi(2) + d.normal[2].powi(2)).sqrt();
            proptest::prop_assert!((dl - length).abs() <= 7.7e-6 + 1e-6 * length, "{} vs {}", dl, length);
            if length > 1e-3 {
                proptest::prop_assert!(angle_deg(c.normal(), n) < 0.005);
            }
            proptest::prop_assert!((d.kd_weight - weight * share).abs() <= 7.7e-6 * weight + 1e-6 * weight);
            let theta_back = (d.best_cos_incidence as f64).clamp(-1.0, 1.0).acos().to_degrees();
            // the code: 0.0009°; the decoded f32 cosine itself resolves only 0.014° at normal
            // incidence (f32 steps of 6e-8 near 1), 1e-4° from 1° on
            let f32_limit = if incidence_deg < 1.0 { 0.014 } else { 1e-4 };
            proptest::prop_assert!(
                (theta_back - incidence_deg).abs() <= 0.0009 + f32_limit,
                "{} vs {}", theta_back, incidence_deg
            );
            proptest::prop_assert!((d.best_cos_incidence as f64 - incidence_deg.to_radians().cos()).abs() <= 1.6e-5);
            proptest::prop_assert!(((d.best_distance_m - distance) / distance).abs() <= 1.0 / 2048.0);
            // quantising the decoded values again changes nothing (integration's codes are a
            // fixed point: an upgraded or moved contribution is not quantised twice over)
            let again = Contribution::quantise(&d, k, cell);
            proptest::prop_assert_eq!(again.position_q, c.position_q);
            proptest::prop_assert_eq!(again.kd_f16, c.kd_f16);
            proptest::prop_assert_eq!(again.intensity_q, c.intensity_q);
            proptest::prop_assert_eq!(again.distance_f16, c.distance_f16);
        }
    }
}
