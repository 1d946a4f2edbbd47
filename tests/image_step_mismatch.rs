//! An image whose step × height is not its data length (a truncated or mislabelled image):
//! a one-line error giving both numbers, exit status 2.

mod common;

use common::*;

#[test]
fn step_times_height_must_equal_data_length() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("short.mcap");
    // 8x6 rgb8 needs 144 bytes; only 100 are there.
    write_log_with_raw_color(&p, &image_bytes("rgb8", 8, 6, 24, &[7u8; 100]));
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("short.mcap") && err.contains("message 0"),
        "{err}"
    );
    assert!(
        err.contains("step 24 × height 6 = 144 bytes but the image has 100 bytes"),
        "{err}"
    );
}

#[test]
fn step_shorter_than_a_row_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("narrow.mcap");
    write_log_with_raw_color(&p, &image_bytes("rgb8", 8, 6, 20, &[7u8; 120]));
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("step 20 is less than width 8"), "{err}");
}
