//! A rosbag2 bag folder as `ros2 bag record --max-bag-size` leaves it (metadata.yaml and split
//! MCAP files), through the real binary: `log info` and `fuse` read the folder as one log — the
//! same messages, frames and map as the single file it was split from, also when a frame's
//! colour, depth and joint states fall on both sides of the split, and without metadata.yaml;
//! a folder that is not an MCAP bag is a one-line error naming it.

mod common;

use std::path::{Path, PathBuf};

use common::{
    assert_same_map, fuse_1, messages, model_and_light, run_surfmap, split, succeeds_json, surfmap,
    write_log,
};
use surfmap::log::{ChunkCompression, DepthEncoding};
use surfmap::map::SurfelMap;

/// `log` fused on one thread under one run name (the default is the file or folder name).
fn fuse(log: &Path, model: &Path, light: &Path, map: &Path) -> SurfelMap {
    fuse_1(log, model, light, map, &["--run-name", "run"])
}

fn info(log: &Path) -> serde_json::Value {
    succeeds_json(surfmap().args(["log", "info", "--json", log.to_str().unwrap()]))
}

#[test]
fn a_split_bag_folder_reads_as_the_file_it_was_split_from() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let one = dir.path().join("run.mcap");
    write_log(
        &one,
        4,
        64,
        48,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let total = messages(&one).len();
    // 53 messages a file: the joint states at 50 Hz plus a frame's images straddle the splits
    let bag: PathBuf = dir.path().join("run");
    let files = split(&one, &bag, 53, true);
    assert!(files >= 4, "{files} files");
    let bare = dir.path().join("bare").join("run");
    std::fs::create_dir(bare.parent().unwrap()).unwrap();
    split(&one, &bare, 53, false);

    let want = info(&one);
    assert_eq!(want["synchronised_frames"], 4, "{want}");
    for log in [&bag, &bare] {
        let got = info(log);
        for key in [
            "messages",
            "color_images",
            "depth_images",
            "synchronised_frames",
            "dropped_frames",
            "start_ns",
            "end_ns",
            "topics",
        ] {
            assert_eq!(got[key], want[key], "{key} of {}", log.display());
        }
    }
    assert_eq!(want["messages"], total);

    let m_one = fuse(&one, &model, &light, &dir.path().join("one.surfmap"));
    assert!(m_one.len() > 100, "{} surfels", m_one.len());
    let m_bag = fuse(&bag, &model, &light, &dir.path().join("bag.surfmap"));
    assert_same_map(&m_one, &m_bag, "bag folder");
    let m_bare = fuse(&bare, &model, &light, &dir.path().join("bare.surfmap"));
    assert_same_map(&m_one, &m_bare, "folder without metadata.yaml");
}

#[test]
fn folders_that_are_not_mcap_bags_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("x.mcap");
    write_log(
        &one,
        1,
        16,
        12,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let fails = |log: &Path| {
        let (code, err) = run_surfmap(&["log", "info", log.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        err
    };
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = fails(&empty);
    assert!(
        err.contains("empty") && err.contains("no .mcap file"),
        "{err}"
    );

    let sqlite = dir.path().join("sq");
    std::fs::create_dir(&sqlite).unwrap();
    std::fs::write(
        sqlite.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n  relative_file_paths:\n    - sq_0.db3\n",
    )
    .unwrap();
    let err = fails(&sqlite);
    assert!(
        err.contains("metadata.yaml")
            && err.contains("'sqlite3'")
            && err.contains("ros2 bag convert"),
        "{err}"
    );

    // a sqlite3 bag without its metadata.yaml, and one of its files given as the log
    let bare = dir.path().join("bare");
    std::fs::create_dir(&bare).unwrap();
    std::fs::write(bare.join("bare_0.db3"), b"SQLite format 3\0pages").unwrap();
    let err = fails(&bare);
    assert!(
        err.contains("rosbag2 sqlite3 files (bare_0.db3)") && err.contains("ros2 bag convert"),
        "{err}"
    );
    let err = fails(&bare.join("bare_0.db3"));
    assert!(
        err.contains("bare_0.db3: an SQLite database, not an MCAP file"),
        "{err}"
    );

    let missing = dir.path().join("gone");
    split(&one, &missing, 1000, true);
    std::fs::remove_file(missing.join("gone_0.mcap")).unwrap();
    let err = fails(&missing);
    assert!(
        err.contains("gone") && err.contains("'gone_0.mcap' is not a file"),
        "{err}"
    );

    // a cut second file: the error names that file, not the folder
    let cut = dir.path().join("cut");
    split(&one, &cut, 20, true);
    let second = cut.join("cut_1.mcap");
    let bytes = std::fs::read(&second).unwrap();
    std::fs::write(&second, &bytes[..bytes.len() / 2]).unwrap();
    let err = fails(&cut);
    assert!(
        err.contains("cut_1.mcap") && err.contains("truncated MCAP"),
        "{err}"
    );
}
