//! The map file: a versioned little-endian binary format holding the map's configuration, classes,
//! runs and every frame record (the surfels are their sum and are rebuilt on load, so a file can
//! never hold surfels that disagree with its frames). Written atomically.
//!
//! ```text
//! magic    8 bytes  "SURFMAP\x1a"
//! version  u32      FORMAT_VERSION (3)
//! length   u64      payload bytes
//! payload  ...      config, sample encoding, classes, runs (JSON), frames
//! crc32    u32      CRC-32 (IEEE) of the payload
//! ```
//!
//! Config: cell size f64, max samples u32, fusion rule 4 f32. Sample encoding (since version 2):
//! the intensity step f32 ([`INTENSITY_SCALE`], 1/65535), checked on read. Classes: u32 count,
//! then each name (u32 length, UTF-8). Runs: JSON (u32 length). Frames: u32 count, then per
//! frame: source (u32 length, then UTF-8), stamp i64, pose (translation xyz, quaternion ijkw: 7
//! f64), light position in the camera optical frame (3 f64), stats (3 u32), n u32, n keys u64
//! (held as 32-bit offsets in memory, [`FrameKeys`]), n contributions of 38 bytes each (the compact [`Contribution`], see
//! [`contribution`](super::contribution) for each field's encoding, range and error):
//!
//! ```text
//! weight f32 · pixels u32 · position offset 3 i16 · normal octahedral 2 i16 · normal length u16 ·
//! K_d 3 f16 · K_d share u16 · incidence √(1 − cos) u16 · best distance f16 · intensities 3 u16
//! ```
//!
//! then n × classes log-likelihoods f32. The reflectance samples are not stored: they follow from
//! the contributions, the pose and the light ([`super::SampleOrigin`]).
//!
//! Older versions are still read, and writing such a map again stores version 3:
//! - Version 2 (until 2026-12-12, commit 2fce33c) stored each contribution as f32 fields (weight,
//!   pixels u32, position, normal, K_d 3 f32 each, K_d weight, best cosine, best distance; 56
//!   bytes) followed by its reflectance sample (hash u64, light and view directions octahedral 2
//!   i16 each, intensities 3 u16, light distance f16 bits; 24 bytes), and no light position.
//! - Version 1 (until 2026-12-12, commit 44eaaa7) stored the sample as 10 f32 (light direction,
//!   view direction, light distance, intensities) and the hash, and no intensity step.
//!
//! Their contributions are quantised exactly as integration now quantises them
//! ([`Contribution::quantise`]), so such a map reads as the map the same frames give when fused
//! with this version: beliefs and counts unchanged (the log-likelihoods and weights are the same
//! f32), geometry and K_d within the quantisation. The light position, which they did not store,
//! is the mean over the frame's contributions of `centroid + light distance × light direction`
//! (mapped into the optical frame), and the samples are made from it as for version 3 (their
//! selection hashes were already `sample_hash(frame, key)`; the stored ones are not needed). Any
//! other version is an error.

use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use nalgebra::{Point3, Vector3};

use super::contribution::{Contribution, ContributionValues};
use super::record::{FrameId, FrameKeys, FrameRecord, FrameStats};
use super::surfel::{ReflectanceSample, VoxelKey, INTENSITY_SCALE};
use super::{FusionRule, MapConfig, RunInfo, SurfelMap};
use crate::error::{Error, Result};
use crate::reflectance::LightSource;

/// The first eight bytes of every map file.
pub const MAGIC: &[u8; 8] = b"SURFMAP\x1a";
/// The format version this build writes (it also reads [`FORMAT_VERSION_V2`] and
/// [`FORMAT_VERSION_V1`]).
pub const FORMAT_VERSION: u32 = 3;
/// The previous format version, read and upgraded (contributions as f32, samples stored).
pub const FORMAT_VERSION_V2: u32 = 2;
/// The first format version, read and upgraded (contributions and samples as f32).
pub const FORMAT_VERSION_V1: u32 = 1;
/// Bytes of one contribution in a version-3 file.
pub const CONTRIBUTION_BYTES: usize = 38;
const HEADER: usize = 8 + 4 + 8;

impl SurfelMap {
    /// Write the map to `path` atomically (a failure leaves any previous file untouched).
    pub fn write(&self, path: &Path) -> Result<()> {
        let payload = self.encode_payload()?;
        let crc = crc32fast::hash(&payload);
        crate::atomic::write_with(path, |w| {
            w.write_all(MAGIC)?;
            w.write_all(&FORMAT_VERSION.to_le_bytes())?;
            w.write_all(&(payload.len() as u64).to_le_bytes())?;
            w.write_all(&payload)?;
            w.write_all(&crc.to_le_bytes())
        })
    }

    /// Read a map file; every problem is an error naming the file and what is wrong.
    pub fn read(path: &Path) -> Result<SurfelMap> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::decode(&bytes).map_err(|m| Error::invalid_file(path, m))
    }

    /// Decode a map from the bytes of a file.
    pub fn decode(bytes: &[u8]) -> std::result::Result<SurfelMap, String> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err("not a surfmap map file (wrong magic number)".into());
        }
        if bytes.len() < HEADER {
            return Err(format!(
                "truncated map file: {} bytes, the header alone is {HEADER}",
                bytes.len()
            ));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if !(FORMAT_VERSION_V1..=FORMAT_VERSION).contains(&version) {
            return Err(format!(
                "map format version {version}, but this surfmap reads versions \
                 {FORMAT_VERSION_V1} to {FORMAT_VERSION}; fuse the logs again with this version"
            ));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        let expected = (HEADER as u64).saturating_add(len).saturating_add(4);
        if (bytes.len() as u64) < expected {
            return Err(format!(
                "truncated map file: {} bytes, the header announces {expected}",
                bytes.len()
            ));
        }
        if (bytes.len() as u64) > expected {
            return Err(format!(
                "{} unexpected bytes after the end of the map",
                bytes.len() as u64 - expected
            ));
        }
        let payload = &bytes[HEADER..HEADER + len as usize];
        let stored = u32::from_le_bytes(bytes[HEADER + len as usize..].try_into().unwrap());
        let crc = crc32fast::hash(payload);
        if crc != stored {
            return Err(format!(
                "checksum mismatch (stored {stored:08x}, computed {crc:08x}): the file is corrupt"
            ));
        }
        decode_payload(payload, version)
    }

    fn encode_payload(&self) -> Result<Vec<u8>> {
        let mut w = Out(Vec::with_capacity(1 << 16));
        let c = &self.config;
        w.f64(c.cell_size_m);
        w.u32(c.max_samples);
        w.f32(c.rule.clamp_epsilon);
        w.f32(c.rule.neighbour_correlation);
        w.f32(c.rule.reference_distance_m);
        w.f32(c.rule.max_incidence_deg);
        w.f32(INTENSITY_SCALE);
        w.u32(self.classes.len() as u32);
        for name in &self.classes {
            w.str(name);
        }
        let runs = serde_json::to_string(&self.runs)
            .map_err(|e| Error::InvalidInput(format!("cannot encode run information: {e}")))?;
        w.str(&runs);
        w.u32(self.frames.len() as u32);
        for f in &self.frames {
            w.str(&f.id.source);
            w.i64(f.id.stamp_ns);
            let t = f.camera_to_base.translation.vector;
            let q = f.camera_to_base.rotation.into_inner().coords; // i j k w
            for v in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
                w.f64(v);
            }
            let l = f.light.position_m;
            for v in [l.x, l.y, l.z] {
                w.f64(v);
            }
            w.u32(f.stats.pixels_total);
            w.u32(f.stats.pixels_classified);
            w.u32(f.stats.pixels_fused);
            w.u32(f.keys.len() as u32);
            for k in f.keys.iter() {
                w.u64(k);
            }
            for c in &f.contributions {
                let at = w.0.len();
                w.f32(c.weight);
                w.u32(c.pixels);
                for v in c.position_q.iter().chain(&c.normal_oct) {
                    w.0.extend_from_slice(&v.to_le_bytes());
                }
                w.u16(c.normal_length_q);
                for v in c.kd_f16 {
                    w.u16(v);
                }
                w.u16(c.kd_share_q);
                w.u16(c.incidence_q);
                w.u16(c.distance_f16);
                for v in c.intensity_q {
                    w.u16(v);
                }
                debug_assert_eq!(w.0.len() - at, CONTRIBUTION_BYTES);
            }
            for &l in &f.log_likelihood {
                w.f32(l);
            }
        }
        Ok(w.0)
    }
}

fn decode_payload(b: &[u8], version: u32) -> std::result::Result<SurfelMap, String> {
    let mut r = In { b, at: 0 };
    let config = MapConfig {
        cell_size_m: r.f64()?,
        max_samples: r.u32()?,
        rule: FusionRule {
            clamp_epsilon: r.f32()?,
            neighbour_correlation: r.f32()?,
            reference_distance_m: r.f32()?,
            max_incidence_deg: r.f32()?,
        },
    };
    config
        .validate()
        .map_err(|m| format!("invalid configuration: {m}"))?;
    if version >= FORMAT_VERSION_V2 {
        let scale = r.f32()?;
        if scale != INTENSITY_SCALE {
            return Err(format!(
                "reflectance intensities in steps of {scale:e}, this surfmap reads steps of \
                 {INTENSITY_SCALE:e} (1/65535)"
            ));
        }
    }
    // bytes per surfel of a frame: key, contribution (and sample)
    let per_surfel = 8 + match version {
        FORMAT_VERSION_V1 => 56 + 48,
        FORMAT_VERSION_V2 => 56 + 24,
        _ => CONTRIBUTION_BYTES,
    };
    let k = r.u32()? as usize;
    if k == 0 || k > 255 {
        return Err(format!("invalid class count {k}"));
    }
    let mut classes = Vec::with_capacity(k);
    for _ in 0..k {
        classes.push(r.str()?);
    }
    let runs_json = r.str()?;
    let runs: Vec<RunInfo> =
        serde_json::from_str(&runs_json).map_err(|e| format!("invalid run information: {e}"))?;
    let mut map = SurfelMap::new(config, classes).map_err(|e| e.to_string())?;
    map.runs = runs;
    let frames = r.u32()? as usize;
    for fi in 0..frames {
        let source = r.str()?;
        let stamp_ns = r.i64()?;
        let mut v = [0f64; 7];
        for x in v.iter_mut() {
            *x = r.f64()?;
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(format!("frame {fi}: non-finite camera pose"));
        }
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        if (q.norm() - 1.0).abs() > 1e-6 {
            return Err(format!(
                "frame {fi}: camera rotation is not a unit quaternion"
            ));
        }
        let camera_to_base = Isometry3::from_parts(
            Translation3::new(v[0], v[1], v[2]),
            UnitQuaternion::new_unchecked(q),
        );
        let stored_light = if version == FORMAT_VERSION {
            let l = [r.f64()?, r.f64()?, r.f64()?];
            if !l.iter().all(|x| x.is_finite()) {
                return Err(format!("frame {fi}: non-finite light position"));
            }
            Some(LightSource::at(l[0], l[1], l[2]))
        } else {
            None
        };
        let stats = FrameStats {
            pixels_total: r.u32()?,
            pixels_classified: r.u32()?,
            pixels_fused: r.u32()?,
        };
        let n = r.u32()? as usize;
        // each surfel takes per_surfel + 4k bytes: refuse absurd counts before allocating
        if n.saturating_mul(per_surfel + 4 * k) > r.remaining() {
            return Err(format!(
                "frame {fi}: {n} surfels announced but only {} bytes remain (truncated or corrupt)",
                r.remaining()
            ));
        }
        let mut keys = Vec::with_capacity(n);
        for _ in 0..n {
            keys.push(r.u64()?);
        }
        let (contributions, light) = match stored_light {
            Some(light) => (read_contributions(&mut r, n, fi)?, light),
            None => read_old_contributions(
                &mut r,
                version,
                &keys,
                config.cell_size_m,
                &camera_to_base,
                fi,
            )?,
        };
        let mut log_likelihood = Vec::with_capacity(n * k);
        for _ in 0..n * k {
            let l = r.f32()?;
            if !l.is_finite() {
                return Err(format!("frame {fi}: non-finite log-likelihood"));
            }
            log_likelihood.push(l);
        }
        let record = FrameRecord {
            id: FrameId::new(source, stamp_ns),
            camera_to_base,
            light,
            stats,
            keys: FrameKeys::new(keys).map_err(|m| format!("frame {fi}: {m}"))?,
            contributions,
            log_likelihood,
        };
        map.add_frame(record)
            .map_err(|e| format!("frame {fi}: {e}"))?;
    }
    if r.remaining() != 0 {
        return Err(format!(
            "{} stray bytes at the end of the payload",
            r.remaining()
        ));
    }
    Ok(map)
}

/// `n` version-3 contributions.
fn read_contributions(
    r: &mut In<'_>,
    n: usize,
    fi: usize,
) -> std::result::Result<Vec<Contribution>, String> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let c = Contribution {
            weight: r.f32()?,
            pixels: r.u32()?,
            position_q: [r.i16()?, r.i16()?, r.i16()?],
            normal_oct: [r.i16()?, r.i16()?],
            normal_length_q: r.u16()?,
            kd_f16: [r.u16()?, r.u16()?, r.u16()?],
            kd_share_q: r.u16()?,
            incidence_q: r.u16()?,
            distance_f16: r.u16()?,
            intensity_q: [r.u16()?, r.u16()?, r.u16()?],
        };
        if !c.is_valid() {
            return Err(format!("frame {fi}: invalid surfel contribution"));
        }
        out.push(c);
    }
    Ok(out)
}

/// `n` contributions of a version-1 or version-2 file, quantised as integration quantises them,
/// and the frame's light estimated from their samples (see the module documentation).
fn read_old_contributions(
    r: &mut In<'_>,
    version: u32,
    keys: &[u64],
    cell_size_m: f64,
    camera_to_base: &Isometry3<f64>,
    fi: usize,
) -> std::result::Result<(Vec<Contribution>, LightSource), String> {
    let mut out = Vec::with_capacity(keys.len());
    let mut light_sum = Vector3::zeros();
    for &key in keys {
        let (weight, pixels) = (r.f32()?, r.u32()?);
        let (position, normal, kd) = (r.f32x3()?, r.f32x3()?, r.f32x3()?);
        let (kd_weight, best_cos_incidence, best_distance_m) = (r.f32()?, r.f32()?, r.f32()?);
        let sample = if version == FORMAT_VERSION_V1 {
            let light_dir = r.f32x3()?;
            let view_dir = r.f32x3()?;
            let light_distance_m = r.f32()?;
            let intensity = r.f32x3()?;
            let hash = r.u64()?;
            ReflectanceSample::new(light_dir, view_dir, light_distance_m, intensity, hash)
        } else {
            ReflectanceSample {
                hash: r.u64()?,
                light_oct: [r.i16()?, r.i16()?],
                view_oct: [r.i16()?, r.i16()?],
                intensity_q: [r.u16()?, r.u16()?, r.u16()?],
                light_distance_f16: r.u16()?,
            }
        };
        let distance = sample.light_distance_m();
        if !(weight.is_finite()
            && weight >= 0.0
            && position.iter().all(|x| x.is_finite())
            && normal.iter().all(|x| x.is_finite())
            && kd.iter().all(|x| x.is_finite())
            && kd_weight.is_finite()
            && distance.is_finite()
            && distance >= 0.0)
        {
            return Err(format!("frame {fi}: invalid surfel contribution"));
        }
        let p = position.map(f64::from);
        let d = sample.light_dir();
        for a in 0..3 {
            light_sum[a] += p[a] + distance as f64 * d[a] as f64;
        }
        let values = ContributionValues {
            weight,
            pixels,
            position_m: p,
            normal: normal.map(f64::from),
            kd,
            kd_weight,
            best_cos_incidence,
            best_distance_m,
            intensity: sample.intensity(),
        };
        out.push(Contribution::quantise(
            &values,
            VoxelKey::unpack(key),
            cell_size_m,
        ));
    }
    let light_base = Point3::from(light_sum / keys.len().max(1) as f64);
    let light = camera_to_base.inverse() * light_base;
    Ok((out, LightSource::at(light.x, light.y, light.z)))
}

struct Out(Vec<u8>);

impl Out {
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i64(&mut self, v: i64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
}

struct In<'a> {
    b: &'a [u8],
    at: usize,
}

impl In<'_> {
    fn remaining(&self) -> usize {
        self.b.len() - self.at
    }
    fn take(&mut self, n: usize) -> std::result::Result<&[u8], String> {
        if self.remaining() < n {
            return Err(format!(
                "payload ends at byte {} but {n} more bytes are needed (truncated or corrupt)",
                self.at
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u16(&mut self) -> std::result::Result<u16, String> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().unwrap()))
    }
    fn i16(&mut self) -> std::result::Result<i16, String> {
        Ok(i16::from_le_bytes(self.take(2)?.try_into().unwrap()))
    }
    fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn i64(&mut self) -> std::result::Result<i64, String> {
        Ok(i64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> std::result::Result<f32, String> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> std::result::Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f32x3(&mut self) -> std::result::Result<[f32; 3], String> {
        Ok([self.f32()?, self.f32()?, self.f32()?])
    }
    fn str(&mut self) -> std::result::Result<String, String> {
        let n = self.u32()? as usize;
        let s = self.take(n)?;
        String::from_utf8(s.to_vec()).map_err(|_| "a name is not valid UTF-8".to_string())
    }
}
