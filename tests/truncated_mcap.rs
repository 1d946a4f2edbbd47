//! A truncated MCAP (a recording cut off before the bag was closed) and a file that is not MCAP at
//! all: one-line errors naming the file, exit status 2, no panic — at every cut point.

mod common;

use common::*;
use surfmap::log::{read_frames, ChunkCompression, DepthEncoding, SyncOptions, Topics};

#[test]
fn truncated_log_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    write_log(
        &full,
        3,
        16,
        12,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (code, err) = run_surfmap(&["log", "info", cut.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("cut.mcap") && err.contains("truncated MCAP"),
        "{err}"
    );
}

#[test]
fn every_cut_point_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    write_log(
        &full,
        2,
        8,
        6,
        ChunkCompression::Lz4,
        DepthEncoding::Millimetres16,
    );
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    let mut n = 0;
    for len in (0..bytes.len()).step_by(97) {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let r = read_frames(&cut, &Topics::default(), &SyncOptions::default());
        let e = r
            .expect_err("a cut file must not read as complete")
            .to_string();
        assert!(e.contains("cut.mcap") && !e.contains('\n'), "{e}");
        n += 1;
    }
    assert!(n > 10);
}

#[test]
fn not_an_mcap_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.mcap");
    std::fs::write(&p, b"this is a text file, not a bag\n").unwrap();
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("notes.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
    let (code, err) = run_surfmap(&["log", "info", "/nonexistent/run.mcap"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/run.mcap"), "{err}");
}
