//! `surfmap roughness` against an independent implementation: the reference numbers in
//! `tests/fixtures/roughness/reference.json` were computed by the `surfalize` Python package
//! 0.19.2 (ISO 25178-2, least-squares levelling, Gaussian filters) with
//! `tests/fixtures/roughness/make_reference.py` on the height maps beside it, unfiltered and on
//! the SL-surface of an S- and L-filter per map.
//!
//! Tolerances and the differences measured (`python3`-free: the figures in the assertions'
//! messages; worst cases over the four maps, both unfiltered and filtered):
//! - Sa … Sku unfiltered: 0.5 %, the requirement; and, like Sdq, Sdr and Sa … Sku on
//!   the SL-surface, 1e-9 relative: both sides compute the same formulas in float64 on the
//!   float64 maps (`npy::read_f64`), so only the order of the sums (and the FFT's) differs.
//!   Measured worst: 3.2e-12 (Ssk = −0.044 of the unfiltered crossed sines, a value near 0),
//!   filtered 1.3e-14, Sdq/Sdr ≤ 1.2e-13. (When `surfmap` read the maps as float32, 6e-8
//!   rounding per height, the worst was 1.7e-6.)
//! - Std, on the maps with a dominant direction (crossed sines, 30° grating): one angular step,
//!   0.5°. surfalize sums the DFT into sectors `[k·0.5°, (k+1)·0.5°)` labelled by their lower
//!   edge, `surfmap` integrates along the line at `k·0.5°`, so the peak's label can differ by one
//!   step (measured: 0° = 0°, 28.0° = 28.0° unfiltered, 28.5° vs 28.0° filtered). On the two
//!   random maps surfalize's Std is 0.0°: its 0° sector holds a whole row of the DFT (80
//!   coefficients of a 60 × 80 map against a median of 12 per sector), so a map without a
//!   direction lands there; `surfmap`'s line integrals have no such axis bias and report the
//!   noise's maximum (88.5°, 42.5°). Not compared.
//! - Sal and Str (s = 0.2): surfalize samples each line from the zero lag to an edge lag at 1000
//!   points and takes the one closest to the threshold, so its decay distances are multiples of
//!   1/999 of the line's length `d` (its pitted Sal, 0.95015 µm, is 791/999 of 1.2 µm);
//!   `surfmap` interpolates the crossing. Both interpolate the ACF with cubic B-splines. The
//!   tolerance is one such step: `d/(999·L)` relative for a decay distance `L`, with
//!   `d ≤ L + √2·Δ` (the edge lag is within one diagonal lag of the crossing), and for Str the
//!   sum of the steps of its two distances (the longest taken as Sal/Str). Measured worst:
//!   Sal 0.062 % (pitted; allowed 0.28 %), Str 0.053 % (pitted, filtered). Both are
//!   undefined (null) on both sides for the crossed sines and the grating (the ACF does not
//!   decay along the ridges within the map). With bilinear interpolation instead, Sal was 4.5 %
//!   off on the filtered random map: the spline is needed, not a wider tolerance.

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
    run_filtered(height, spacing_um, &[], out)
}

fn run_filtered(height: &Path, spacing_um: f64, extra: &[String], out: &Path) -> serde_json::Value {
    let printed = succeeds_json(
        surfmap()
            .args(["roughness", "--height"])
            .arg(height)
            .args(["--spacing-um", &spacing_um.to_string()])
            .args(extra)
            .arg("--out")
            .arg(out),
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    assert_eq!(printed, written);
    written
}

#[test]
fn agrees_with_surfalize_within_half_a_percent() {
    let reference = reference();
    let tmp = tempfile::tempdir().unwrap();
    let maps = reference["maps"].as_object().unwrap();
    assert_eq!(maps.len(), 4);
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

fn reference() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixtures().join("reference.json")).unwrap())
        .unwrap()
}

fn close(name: &str, key: &str, have: &serde_json::Value, want: &serde_json::Value, rel: f64) {
    let (have, want) = (have[key].as_f64().unwrap(), want[key].as_f64().unwrap());
    let d = (have - want).abs() / want.abs();
    assert!(
        d <= rel,
        "{name} {key}: surfmap {have} vs surfalize {want} (relative {d:.2e}, allowed {rel:.0e})"
    );
}

/// Whether a case is the map as measured or its SL-surface.
#[derive(Clone, Copy, PartialEq)]
enum Surface {
    Unfiltered,
    Filtered,
}

/// Run `surfmap roughness` on each reference map named in `names` (every map when empty),
/// unfiltered and with the map's S- and L-filters, and call `check(what, surface, got, want,
/// spacing)` with the printed parameters and surfalize's.
fn each_case(
    names: &[&str],
    mut check: impl FnMut(&str, Surface, &serde_json::Value, &serde_json::Value, f64),
) {
    let reference = reference();
    let tmp = tempfile::tempdir().unwrap();
    for (name, entry) in reference["maps"].as_object().unwrap() {
        if !names.is_empty() && !names.contains(&name.as_str()) {
            continue;
        }
        let file = fixtures().join(entry["file"].as_str().unwrap());
        let spacing = entry["spacing_um"].as_f64().unwrap();
        let f = &entry["filtered"];
        let extra = [
            "--s-filter-um".to_string(),
            f["s_filter_um"].to_string(),
            "--l-filter-um".to_string(),
            f["l_filter_um"].to_string(),
        ];
        for (surface, label, args, want) in [
            (Surface::Unfiltered, "unfiltered", &[][..], &entry["params"]),
            (Surface::Filtered, "filtered", &extra[..], &f["params"]),
        ] {
            let out = tmp.path().join(format!("{name}_{label}.json"));
            let got = run_filtered(&file, spacing, args, &out);
            check(&format!("{name} {label}"), surface, &got, want, spacing);
        }
    }
}

#[test]
fn hybrid_and_filtered_parameters_agree_with_surfalize() {
    each_case(&[], |what, surface, got, want, _| {
        let keys: &[&str] = match surface {
            Surface::Unfiltered => &["Sa", "Sq", "Sp", "Sv", "Sz", "Ssk", "Sku", "Sdq", "Sdr"],
            Surface::Filtered => &["Sa", "Sq", "Sp", "Sv", "Sz", "Ssk", "Sku", "Sdq", "Sdr"],
        };
        for key in keys {
            close(what, key, got, want, 1e-9);
        }
    });
}

/// One quantisation step of surfalize's line search, relative to a decay distance `l_um`.
fn surfalize_step(l_um: f64, spacing_um: f64) -> f64 {
    (l_um + 2f64.sqrt() * spacing_um) / (999.0 * l_um)
}

#[test]
fn spatial_parameters_agree_with_surfalize() {
    let mut compared = 0;
    each_case(&[], |what, _, got, want, spacing| {
        let sal = want["Sal"].as_f64().unwrap();
        close(what, "Sal", got, want, surfalize_step(sal, spacing));
        match want["Str"].as_f64() {
            Some(str_) => {
                let longest = sal / str_;
                let rel = surfalize_step(sal, spacing) + surfalize_step(longest, spacing);
                close(what, "Str", got, want, rel);
                compared += 1;
            }
            None => assert!(got["Str"].is_null(), "{what}: Str {} vs null", got["Str"]),
        }
    });
    assert_eq!(
        compared, 4,
        "Str compared on the two random maps, both ways"
    );
}

#[test]
fn texture_direction_agrees_with_surfalize_on_directional_maps() {
    let mut compared = 0;
    each_case(
        &["crossed_sines", "grating_30deg"],
        |what, _, got, want, _| {
            let (have, want) = (got["Std"].as_f64().unwrap(), want["Std"].as_f64().unwrap());
            assert!(
                (have - want).abs() <= 0.5,
                "{what} Std: surfmap {have}° vs surfalize {want}°"
            );
            compared += 1;
        },
    );
    assert_eq!(compared, 4, "both directional maps, both ways");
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
