//! `surfmap roughness` against an independent implementation: the reference numbers in
//! `tests/fixtures/roughness/reference.json` were computed by the `surfalize` Python package
//! (ISO 25178-2, least-squares levelling) with `tests/fixtures/roughness/make_reference.py` on the
//! height maps beside it. Agreement within 0.5 % is required for every parameter.

mod common;

use std::path::Path;

use common::{succeeds_json, surfmap};

fn fixtures() -> &'static Path {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/roughness"
    ))
}

fn run_roughness(height: &Path, spacing_um: f64, out: &Path) -> serde_json::Value {
    let printed = succeeds_json(
        surfmap()
            .args(["roughness", "--height"])
            .arg(height)
            .args(["--spacing-um", &spacing_um.to_string(), "--out"])
            .arg(out),
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    assert_eq!(printed, written);
    written
}

#[test]
fn agrees_with_surfalize_within_half_a_percent() {
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("reference.json")).unwrap())
            .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let maps = reference["maps"].as_object().unwrap();
    assert_eq!(maps.len(), 3);
    for (name, entry) in maps {
        let got = run_roughness(
            &fixtures().join(entry["file"].as_str().unwrap()),
            entry["spacing_um"].as_f64().unwrap(),
            &tmp.path().join(format!("{name}.json")),
        );
        for key in ["Sa", "Sq", "Sp", "Sv", "Sz", "Ssk", "Sku"] {
            let want = entry["params"][key].as_f64().unwrap();
            let have = got[key].as_f64().unwrap();
            let rel = (have - want).abs() / want.abs();
            assert!(
                rel <= 0.005,
                "{name} {key}: surfmap {have} vs surfalize {want} ({:.3} %)",
                rel * 100.0
            );
        }
    }
}

#[test]
fn csv_input_gives_the_same_numbers_as_npy() {
    let tmp = tempfile::tempdir().unwrap();
    // A 3×4 map with a tilt, written both ways.
    let rows = [
        [1.0, 2.5, 0.5, 3.0],
        [2.0, 0.0, 4.0, 1.5],
        [3.5, 1.0, 2.0, 5.0],
    ];
    let csv: String = rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
                + "\n"
        })
        .collect();
    std::fs::write(tmp.path().join("h.csv"), csv).unwrap();
    let flat: Vec<f32> = rows.iter().flatten().map(|&v| v as f32).collect();
    surfmap::npy::write_f32(&tmp.path().join("h.npy"), &[3, 4], &flat).unwrap();
    let a = run_roughness(&tmp.path().join("h.csv"), 2.0, &tmp.path().join("a.json"));
    let b = run_roughness(&tmp.path().join("h.npy"), 2.0, &tmp.path().join("b.json"));
    for key in ["Sa", "Sq", "Sp", "Sv", "Sz", "Ssk", "Sku"] {
        let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
        assert!(
            (x - y).abs() <= 1e-6 * x.abs().max(1.0),
            "{key}: {x} vs {y}"
        );
    }
    assert!(a["Sq"].as_f64().unwrap() > 0.5);
}
