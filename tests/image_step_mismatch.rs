//! An image whose step × height is not its data length (a truncated or mislabelled image):
//! a one-line error giving both numbers, exit status 2.

mod common;

use common::*;

#[test]
fn step_times_height_must_equal_data_length() {
    // 8x6 rgb8 needs 144 bytes; only 100 are there.
    let err =
        log_info_fails_on_raw_color("short.mcap", &image_bytes("rgb8", 8, 6, 24, &[7u8; 100]));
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
    let err =
        log_info_fails_on_raw_color("narrow.mcap", &image_bytes("rgb8", 8, 6, 20, &[7u8; 120]));
    assert!(err.contains("step 20 is less than width 8"), "{err}");
}
