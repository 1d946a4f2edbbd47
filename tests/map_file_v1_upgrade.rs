//! A map file of format version 1 (contributions and reflectance samples as f32, written by
//! surfmap before the compact samples; fixture and its making in `tests/fixtures/map_v1/README.md`)
//! still reads and upgrades to version 3: the check of `map_upgrade/mod.rs`.

mod common;
mod map_upgrade;

use surfmap::map::file::FORMAT_VERSION_V1;

#[test]
fn version_1_map_reads_exports_the_same_and_upgrades_to_version_3() {
    // per contribution: 56 + 48 bytes of f32 contribution and sample become 38; the file gains
    // the 4-byte intensity step
    map_upgrade::check_upgrade(
        "tests/fixtures/map_v1/bridge_v1.surfmap",
        "tests/fixtures/map_v1/bridge_v1.ply",
        FORMAT_VERSION_V1,
        56 + 48 - 38,
        -4,
    );
}
