//! `surfmap report` on bad input: a missing map, a file that is not a map, a broken views.json, a
//! threshold out of range — each a one-line error naming the file or flag, exit status 2, and no
//! report written (an existing one is left as it was).

use std::path::Path;
use std::process::Command;

use surfmap::map::{MapConfig, SurfelMap};

fn report(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .arg("report")
        .args(args)
        .output()
        .unwrap()
}

fn assert_fails(out: &std::process::Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "error should name {needle:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn bad_inputs_are_one_line_errors_and_leave_the_output_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report.html");
    std::fs::write(&out, "previous report").unwrap();

    let missing = dir.path().join("missing.map");
    assert_fails(
        &report(&["--map", s(&missing), "--out", s(&out)]),
        "missing.map",
    );

    let foreign = dir.path().join("foreign.map");
    std::fs::write(&foreign, b"not a surfmap map at all").unwrap();
    assert_fails(
        &report(&["--map", s(&foreign), "--out", s(&out)]),
        "foreign.map",
    );

    let map_path = dir.path().join("empty.map");
    SurfelMap::new(
        MapConfig::default(),
        vec!["painted".into(), "rusted".into()],
    )
    .unwrap()
    .write(&map_path)
    .unwrap();
    let views = dir.path().join("views.json");
    std::fs::write(&views, "[{\"joint_positions\": 3}]").unwrap();
    assert_fails(
        &report(&[
            "--map",
            s(&map_path),
            "--out",
            s(&out),
            "--views",
            s(&views),
        ]),
        "views.json",
    );
    assert_fails(
        &report(&[
            "--map",
            s(&map_path),
            "--out",
            s(&out),
            "--uncertain-below",
            "1.5",
        ]),
        "--uncertain-below",
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous report");
}

#[test]
fn an_empty_map_still_gives_a_whole_page() {
    let dir = tempfile::tempdir().unwrap();
    let map_path = dir.path().join("empty.map");
    SurfelMap::new(
        MapConfig::default(),
        vec!["painted".into(), "rusted".into()],
    )
    .unwrap()
    .write(&map_path)
    .unwrap();
    let out = dir.path().join("report.html");
    let o = report(&["--map", s(&map_path), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(html.contains("id=\"area-table\"") && html.contains("data-class=\"rusted\""));
    assert!(html.contains("No uncertain surfels"));
}
