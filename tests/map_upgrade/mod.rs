//! The check shared by the map-file upgrade tests (`map_file_v1_upgrade.rs`,
//! `map_file_v2_upgrade.rs`): a map file of an older format version, made by an older build from
//! the tiny bridge sweep of `tests/fixtures/map_v1/README.md` (light at (0.06, −0.04, 0) m in the
//! optical frame), still reads; `surfmap export` of it gives the older build's PLY with the
//! beliefs and counts exactly and the geometry and K_d within the documented quantisation of the
//! compact contributions (`surfmap::map::contribution`); the light the old file did not store is
//! recovered; and `surfmap merge` of it alone writes a version-3 file, smaller by the bytes the
//! compact contributions save, that reads back as the same map, bit for bit.
#![allow(dead_code)]

use std::path::Path;

use surfmap::export::ply;
use surfmap::map::file::FORMAT_VERSION;
use surfmap::map::integrate::sample_hash;
use surfmap::map::SurfelMap;

use crate::common;

/// Run `surfmap args`, which must succeed; its standard output.
fn surfmap(args: &[&str]) -> String {
    String::from_utf8(common::succeeds(common::surfmap().args(args)).stdout).unwrap()
}

/// The format version in a map file's header.
pub fn version_of(path: &Path) -> u32 {
    let b = std::fs::read(path).unwrap();
    u32::from_le_bytes(b[8..12].try_into().unwrap())
}

/// Check the old map `map_path` of format `version` against its old export `ply_path`; bytes
/// saved per frame contribution and per file (header) by version 3 are `saved_per_contribution`
/// and `saved_per_file` (each frame now also stores its light, 24 bytes).
pub fn check_upgrade(
    map_path: &str,
    ply_path: &str,
    version: u32,
    saved_per_contribution: u64,
    saved_per_file: i64,
) {
    assert_eq!(version_of(Path::new(map_path)), version);
    let map = SurfelMap::read(Path::new(map_path)).unwrap();
    assert_eq!(map.frames().len(), 5);
    let cell = map.config().cell_size_m;
    assert_eq!(cell, 0.1);

    // 1. The export: beliefs and counts exactly, geometry and K_d within the quantisation.
    let dir = tempfile::tempdir().unwrap();
    let new_ply = dir.path().join("new.ply");
    surfmap(&[
        "export",
        "--map",
        map_path,
        "--ply",
        new_ply.to_str().unwrap(),
        "--no-brdf",
    ]);
    let old = ply::read(Path::new(ply_path)).unwrap();
    let new = ply::read(&new_ply).unwrap();
    assert_eq!(old.names, new.names);
    assert_eq!(old.rows.len(), 140);
    assert_eq!(new.rows.len(), 140);
    // documented worst cases (see the module doc of `surfmap::map::contribution`), plus the f32
    // rounding of the PLY: position cell/65536 per contribution, so of their weighted mean;
    // a normal's direction 0.005° (8.7e-5 rad) plus 7.7e-6 of length per contribution, at most
    // doubled by normalising a sum of agreeing normals (all |mean| ≥ 0.95 here); K_d relative
    // 2⁻¹¹ plus the 7.7e-6 of its weight; the best incidence 0.0009°, plus the f32 cosine's own
    // resolution near normal incidence (0.014°)
    let position_bound = cell / 65536.0 + 3e-7;
    let normal_bound = 2.0 * (8.7e-5 + 7.7e-6) / 0.95;
    let kd_bound = 1.0 / 2048.0 + 2e-5;
    let incidence_bound = 0.0009 + 0.014;
    let mut worst = std::collections::BTreeMap::<&str, f64>::new();
    for (r, (a, b)) in old.rows.iter().zip(&new.rows).enumerate() {
        for (j, name) in old.names.iter().enumerate() {
            let (x, y) = (a[j], b[j]);
            let (d, bound) = match name.as_str() {
                "x" | "y" | "z" => ((x - y).abs(), position_bound),
                "nx" | "ny" | "nz" => ((x - y).abs(), normal_bound),
                // c² / (|nx| + |ny| + |nz|): relative error at most 3 normal errors over |n|₁ ≥ 1
                "area" => (((x - y) / x).abs(), 3.0 * normal_bound),
                "kd_r" | "kd_g" | "kd_b" => (((x - y) / x).abs(), kd_bound),
                "incidence" => ((x - y).abs(), incidence_bound),
                _ => {
                    assert_eq!(x, y, "row {r}: {name} must be unchanged");
                    continue;
                }
            };
            assert!(
                d <= bound,
                "row {r}: {name} {x} became {y} ({d:e} > {bound:e})"
            );
            let w = worst.entry(name).or_default();
            *w = w.max(d);
        }
    }
    eprintln!("largest changes against the version-{version} export: {worst:?}");

    // 2. The light the old file did not store, recovered from its samples (within 0.5 mm:
    //    the f16 light distances are within 2⁻¹¹, ≤ 0.5 mm at 1 m, and average out).
    for f in map.frames() {
        let l = f.light.position_m;
        let e = ((l.x - 0.06).powi(2) + (l.y + 0.04).powi(2) + l.z.powi(2)).sqrt();
        assert!(e < 5e-4, "frame {}: light at {l:?}, {e} m off", f.id);
    }
    let max = map.config().max_samples as usize;
    let mut samples = 0;
    for s in map.surfels() {
        assert!(!s.samples.is_empty() && s.samples.len() <= max);
        assert!(s.samples.windows(2).all(|w| w[0].hash < w[1].hash));
        let key = s.key.pack();
        for r in &s.samples {
            samples += 1;
            assert!(map
                .frames()
                .iter()
                .any(|f| f.find(key).is_some() && sample_hash(f.id.hash64(), key) == r.hash));
            for d in [r.light_dir(), r.view_dir()] {
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                assert!((n - 1.0).abs() < 1e-5, "{d:?}");
            }
            assert!((0.2..3.0).contains(&r.light_distance_m()), "{r:?}");
            assert!(r.intensity().iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
    assert!(samples > 140);

    // 3. Written again: version 3, smaller, the same map bit for bit.
    let v3 = dir.path().join("v3.surfmap");
    surfmap(&["merge", map_path, "--out", v3.to_str().unwrap()]);
    assert_eq!(version_of(&v3), FORMAT_VERSION);
    let (old_bytes, new_bytes) = (
        std::fs::metadata(map_path).unwrap().len() as i64,
        std::fs::metadata(&v3).unwrap().len() as i64,
    );
    let contributions: usize = map.frames().iter().map(|f| f.len()).sum();
    eprintln!(
        "version {version}: {old_bytes} bytes, version 3: {new_bytes} bytes \
         ({contributions} frame contributions)"
    );
    let frames = map.frames().len() as i64;
    assert_eq!(
        old_bytes - new_bytes,
        saved_per_contribution as i64 * contributions as i64 - 24 * frames + saved_per_file
    );
    let back = SurfelMap::read(&v3).unwrap();
    assert_eq!(back.surfels(), map.surfels());
    assert_eq!(back.frames(), map.frames());
    for i in 0..map.len() {
        assert_eq!(back.log_belief(i), map.log_belief(i));
    }
}
