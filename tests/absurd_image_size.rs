//! Images that declare absurd sizes — 4294967295 × 4294967295, or 16000 × 16000 with 144 bytes of
//! data — are refused from their header before any pixel buffer is allocated (the run stays far
//! below the gigabytes such images would need), with a one-line error and exit status 2. A CDR
//! sequence length of 4 G elements in a tiny message is refused the same way.

mod common;

use common::*;

fn peak_rss_kb(pid_status: &str) -> Option<u64> {
    pid_status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[test]
fn huge_declared_size_is_refused() {
    let err = log_info_fails_on_raw_color(
        "huge.mcap",
        &image_bytes("rgb8", u32::MAX, u32::MAX, u32::MAX, &[0u8; 144]),
    );
    assert!(
        err.contains("huge.mcap") && err.contains("more than 16384 a side"),
        "{err}"
    );
}

#[test]
fn large_size_with_little_data_is_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.mcap");
    write_log_with_raw_color(&p, &image_bytes("rgb8", 16000, 16000, 48000, &[0u8; 144]));
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("= 768000000 bytes but the image has 144 bytes"),
        "{err}"
    );
    // In-process: decoding the whole log must not allocate anything like 768 MB.
    let r = surfmap::log::InspectionLog::open(&p, &surfmap::log::Topics::default());
    assert!(r.is_err());
    if let Ok(status) = std::fs::read_to_string("/proc/self/status") {
        if let Some(kb) = peak_rss_kb(&status) {
            assert!(kb < 400_000, "peak memory {kb} kB");
        }
    }
}

#[test]
fn huge_sequence_length_in_cdr_is_refused() {
    let mut b = image_bytes("rgb8", 8, 6, 24, &[1u8; 144]);
    // The data length field is the last u32 before the 144 data bytes.
    let at = b.len() - 144 - 4;
    b[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let err = log_info_fails_on_raw_color("seq.mcap", &b);
    assert!(
        err.contains("seq.mcap") && err.contains("CDR decoding failed"),
        "{err}"
    );
}

#[test]
fn xcdr2_encapsulation_is_refused_by_name() {
    let mut b = image_bytes("rgb8", 8, 6, 24, &[1u8; 144]);
    b[1] = 0x07; // CDR2_LE
    let err = log_info_fails_on_raw_color("xcdr2.mcap", &b);
    assert!(err.contains("XCDR2"), "{err}");
}
