//! A map file of format version 2 (contributions as f32, compact reflectance samples stored;
//! written by the release build of 2fce33c, fixture and its making in
//! `tests/fixtures/map_v2/README.md`) still reads and upgrades to version 3: the check of
//! `map_upgrade/mod.rs`.

mod common;
mod map_upgrade;

use surfmap::map::file::FORMAT_VERSION_V2;

#[test]
fn version_2_map_reads_exports_the_same_and_upgrades_to_version_3() {
    // per contribution: 56 bytes of f32 contribution and the 24-byte sample become 38
    map_upgrade::check_upgrade(
        "tests/fixtures/map_v2/bridge_v2.surfmap",
        "tests/fixtures/map_v2/bridge_v2.ply",
        FORMAT_VERSION_V2,
        56 + 24 - 38,
        0,
    );
}
