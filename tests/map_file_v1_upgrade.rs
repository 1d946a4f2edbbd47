//! A map file of format version 1 (reflectance samples as f32, written by surfmap before the
//! compact samples; fixture and its making in `tests/fixtures/map_v1/README.md`) still reads:
//! `surfmap export` of it gives the very PLY columns the version-1 build exported (beliefs,
//! geometry, counts, K_d unchanged), its samples are valid, and `surfmap merge` of it alone writes
//! a version-2 file that is smaller and reads back as the same map, bit for bit.

mod common;

use std::path::Path;

use surfmap::export::ply;
use surfmap::map::file::{FORMAT_VERSION, FORMAT_VERSION_V1};
use surfmap::map::SurfelMap;

const V1_MAP: &str = "tests/fixtures/map_v1/bridge_v1.surfmap";
const V1_PLY: &str = "tests/fixtures/map_v1/bridge_v1.ply";

/// Run `surfmap args`, which must succeed; its standard output.
fn surfmap(args: &[&str]) -> String {
    String::from_utf8(common::succeeds(common::surfmap().args(args)).stdout).unwrap()
}

fn version_of(path: &Path) -> u32 {
    let b = std::fs::read(path).unwrap();
    u32::from_le_bytes(b[8..12].try_into().unwrap())
}

#[test]
fn version_1_map_reads_exports_the_same_and_upgrades_to_version_2() {
    assert_eq!(version_of(Path::new(V1_MAP)), FORMAT_VERSION_V1);
    let dir = tempfile::tempdir().unwrap();
    let ply_path = dir.path().join("new.ply");
    let ply_str = ply_path.to_str().unwrap();
    surfmap(&["export", "--map", V1_MAP, "--ply", ply_str, "--no-brdf"]);
    let old = ply::read(Path::new(V1_PLY)).unwrap();
    let new = ply::read(&ply_path).unwrap();
    assert_eq!(old.names, new.names);
    assert_eq!(old.rows.len(), 140);
    assert_eq!(
        old.rows, new.rows,
        "every exported value equal to version 1's"
    );

    let map = SurfelMap::read(Path::new(V1_MAP)).unwrap();
    assert_eq!(map.frames().len(), 5);
    let max = map.config().max_samples as usize;
    let mut samples = 0;
    for s in map.surfels() {
        assert!(!s.samples.is_empty() && s.samples.len() <= max);
        assert!(s.samples.windows(2).all(|w| w[0].hash < w[1].hash));
        for r in &s.samples {
            samples += 1;
            for d in [r.light_dir(), r.view_dir()] {
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                assert!((n - 1.0).abs() < 1e-5, "{d:?}");
            }
            assert!((0.2..3.0).contains(&r.light_distance_m()), "{r:?}");
            assert!(r.intensity().iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
    assert!(samples > 140);

    let v2 = dir.path().join("v2.surfmap");
    surfmap(&["merge", V1_MAP, "--out", v2.to_str().unwrap()]);
    assert_eq!(version_of(&v2), FORMAT_VERSION);
    let (old_bytes, new_bytes) = (
        std::fs::metadata(V1_MAP).unwrap().len(),
        std::fs::metadata(&v2).unwrap().len(),
    );
    eprintln!("version 1: {old_bytes} bytes, version 2: {new_bytes} bytes");
    // 24 bytes less per frame contribution, 4 more for the recorded intensity step
    let contributions: usize = map.frames().iter().map(|f| f.len()).sum();
    assert_eq!(old_bytes - new_bytes, 24 * contributions as u64 - 4);
    let back = SurfelMap::read(&v2).unwrap();
    assert_eq!(back.surfels(), map.surfels());
    assert_eq!(back.frames(), map.frames());
    for i in 0..map.len() {
        assert_eq!(back.log_belief(i), map.log_belief(i));
    }
}
