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

/// Write an empty map of two classes (painted, rusted) to `path`.
fn write_empty_map(path: &Path) {
    SurfelMap::new(
        MapConfig::default(),
        vec!["painted".into(), "rusted".into()],
    )
    .unwrap()
    .write(path)
    .unwrap();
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
    write_empty_map(&map_path);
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
    write_empty_map(&map_path);
    let out = dir.path().join("report.html");
    let o = report(&["--map", s(&map_path), "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(html.contains("id=\"area-table\"") && html.contains("data-class=\"rusted\""));
    assert!(html.contains("No uncertain surfels"));
}

/// A map of `frames` synthetic views of a striped plane (enough samples per surfel to fit).
fn fused_map(frames: i64) -> SurfelMap {
    let classes: Vec<String> = surfmap::sim::CLASS_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect();
    surfmap::map::synthetic::fused_orbit_map("r", 0..frames, classes).unwrap()
}

#[test]
fn report_shows_the_brdf_fit_per_class_as_export_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let map_path = dir.path().join("m.map");
    fused_map(10).write(&map_path).unwrap();
    let html = dir.path().join("r.html");
    let out = report(&[
        "--map",
        s(&map_path),
        "--out",
        s(&html),
        "--light-intensity",
        "0.35",
        "--picture-width",
        "0",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = std::fs::read_to_string(&html).unwrap();
    let json = dir.path().join("e.json");
    let ex = Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args(["export", "--map", s(&map_path), "--report", s(&json)])
        .args(["--light-intensity", "0.35"])
        .output()
        .unwrap();
    assert_eq!(ex.status.code(), Some(0));
    let export: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let b = &export["brdf"];
    assert!(b["fitted"].as_u64().unwrap() > 0);
    let section = &page[page.find("<section id=\"brdf\"").expect("BRDF section")..];
    let section = &section[..section.find("</section>").unwrap()];
    assert!(section.contains(&format!(
        "{} of {} surfels fitted",
        b["fitted"], b["surfels"]
    )));
    for c in b["classes"].as_array().unwrap() {
        let name = c["class"].as_str().unwrap();
        let row = &section[section
            .find(&format!("<tr data-class=\"{name}\">"))
            .unwrap_or_else(|| panic!("row of {name}"))..];
        let row = &row[..row.find("</tr>").unwrap()];
        assert!(
            row.contains(&format!("<td class=\"num\">{}</td>", c["fitted"])),
            "{row}"
        );
        for p in c["parameters"].as_array().unwrap() {
            if ["R_d", "R_s", "n_x", "n_y"].contains(&p["parameter"].as_str().unwrap()) {
                // the median shown is the export's, exactly
                let want = format!(
                    "data-parameter=\"{}\" data-median=\"{}\"",
                    p["parameter"].as_str().unwrap(),
                    p["median"].as_f64().unwrap()
                );
                assert!(row.contains(&want), "{want} in {row}");
                assert!(row.contains("<svg class=\"hist\""));
            }
        }
    }
    // the 3D view's click details carry the fitted parameters
    assert!(page.contains("\"R_d\",\"R_s\",\"n_x\",\"n_y\""));
    // switched off: no section
    let out = report(&[
        "--map",
        s(&map_path),
        "--out",
        s(&html),
        "--no-brdf",
        "--picture-width",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(0));
    assert!(!std::fs::read_to_string(&html)
        .unwrap()
        .contains("<section id=\"brdf\""));
}
