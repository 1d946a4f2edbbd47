//! `surfmap brdf --truth` on a stack of one material (`simulate stack --regions 1`): the adjusted
//! Rand index of K-means classes against a single true region is 0 for any split into two or
//! more classes (its formula's value, scikit-learn's too) and so says nothing; it used to be
//! reported as 0.0000. Now report.json has `adjusted_rand_index: null` with a reason, and the
//! plain Rand index and the largest class's share beside it, which are recomputed here from the
//! written `clusters.png` and the simulator's `truth_regions.png` (read with `image`).

mod common;

use std::path::Path;

use common::{succeeds, surfmap};

const COLS: usize = 48;
const ROWS: usize = 36;

fn grey(path: &Path) -> Vec<u8> {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L8, "{}", path.display());
    img.into_luma8().into_raw()
}

/// Simulate one material, fit it with `--classes k --truth`; report.json's `truth`, stdout and
/// the class and region of every pixel that has both.
fn fit(dir: &Path, k: usize) -> (serde_json::Value, String, Vec<(u8, u8)>) {
    let stack = dir.join("stack");
    if !stack.exists() {
        succeeds(
            surfmap()
                .args(["simulate", "stack", "--regions", "1"])
                .args(["--material", "0.2,0.3,15,45", "--curvature-radius-mm", "0"])
                .args(["--width", &COLS.to_string(), "--height", &ROWS.to_string()])
                .args(["--seed", "5", "--out"])
                .arg(&stack),
        );
    }
    let out = dir.join(format!("fit_{k}"));
    let run = succeeds(
        surfmap()
            .args(["brdf", "--classes", &k.to_string(), "--stack"])
            .arg(&stack)
            .arg("--out")
            .arg(&out)
            .arg("--truth")
            .arg(&stack),
    );
    let stdout = String::from_utf8(run.stdout).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let regions = grey(&stack.join("truth_regions.png"));
    let classes = grey(&out.join("clusters.png"));
    assert_eq!(regions.len(), ROWS * COLS);
    let both = classes
        .into_iter()
        .zip(regions)
        .filter(|&(c, r)| c != 255 && r != 255)
        .collect();
    (report["truth"].clone(), stdout, both)
}

/// Pairs of pixels in the same class, all pairs, the largest class's size.
fn pair_counts(both: &[(u8, u8)]) -> (f64, f64, usize) {
    let mut size = [0usize; 256];
    for &(c, _) in both {
        size[c as usize] += 1;
    }
    let c2 = |n: usize| (n * n.saturating_sub(1) / 2) as f64;
    let together: f64 = size.iter().map(|&n| c2(n)).sum();
    (together, c2(both.len()), *size.iter().max().unwrap())
}

/// Hubert & Arabie's adjusted Rand index over the class × region table, written out again here:
/// its numerator and denominator.
fn hubert_arabie(both: &[(u8, u8)]) -> (f64, f64) {
    let c2 = |n: usize| (n * n.saturating_sub(1) / 2) as f64;
    let mut table = vec![0usize; 256 * 256];
    let (mut rows, mut cols) = (vec![0usize; 256], vec![0usize; 256]);
    for &(c, r) in both {
        table[c as usize * 256 + r as usize] += 1;
        rows[c as usize] += 1;
        cols[r as usize] += 1;
    }
    let index: f64 = table.iter().map(|&n| c2(n)).sum();
    let (a, b): (f64, f64) = (
        rows.iter().map(|&n| c2(n)).sum(),
        cols.iter().map(|&n| c2(n)).sum(),
    );
    let expected = a * b / c2(both.len());
    (index - expected, 0.5 * (a + b) - expected)
}

#[test]
fn one_region_reports_no_adjusted_rand_index_but_the_rand_index_and_largest_class() {
    let tmp = tempfile::tempdir().unwrap();
    let (t, stdout, both) = fit(tmp.path(), 4);
    println!("{stdout}");
    assert!(both.iter().all(|&(_, r)| r == 0), "one region");
    let classes: std::collections::BTreeSet<u8> = both.iter().map(|&(c, _)| c).collect();
    assert_eq!(
        classes.len(),
        4,
        "K-means split the one material into 4 classes"
    );
    let sizes: Vec<usize> = classes
        .iter()
        .map(|&c| both.iter().filter(|p| p.0 == c).count())
        .collect();
    println!("{} pixels in classes of {sizes:?}", both.len());
    // The sample disc covers about half of the 48 × 36 image; every pixel on it is classified.
    assert_eq!(t["pixels_compared"].as_u64().unwrap() as usize, both.len());

    // Why the adjusted index is withheld: Hubert & Arabie's formula is defined here (not 0/0)
    // and gives 0 — with one region Σ C(n_ij,2) = Σ C(a_i,2) = E whatever the split.
    let (num, den) = hubert_arabie(&both);
    println!("Hubert & Arabie: {num} / {den}");
    assert!(num.abs() < 1e-6 && den > 1.0, "{num} / {den}");
    let (together, all, largest) = pair_counts(&both);

    assert!(t["adjusted_rand_index"].is_null(), "{t}");
    let reason = t["adjusted_rand_index_reason"].as_str().unwrap();
    assert!(
        reason.contains(&format!(
            "single region over the {} classified pixels, which are in 4 class(es)",
            both.len()
        )),
        "{reason}"
    );
    let ri = t["rand_index"].as_f64().unwrap();
    assert!(
        (ri - together / all).abs() < 1e-12,
        "{ri} vs {}",
        together / all
    );
    let share = t["largest_class_fraction"].as_f64().unwrap();
    assert!((share - largest as f64 / both.len() as f64).abs() < 1e-12);
    assert!(ri < 1.0 && share < 1.0);

    // stdout says the same, in one line.
    let line = stdout.lines().find(|l| l.starts_with("truth:")).unwrap();
    assert!(line.contains("adjusted Rand index not given (the truth has a single region"));
    assert!(line.contains(&format!(
        "Rand index {ri:.4}, largest class {:.1} %",
        100.0 * share
    )));
    assert!(!line.contains("0.0000"), "{line}");
}

#[test]
fn one_region_in_one_class_is_a_full_agreement_without_an_adjusted_index() {
    let tmp = tempfile::tempdir().unwrap();
    let (t, stdout, both) = fit(tmp.path(), 1);
    assert!(!both.is_empty() && both.iter().all(|&p| p == (0, 0)));
    assert!(t["adjusted_rand_index"].is_null(), "{t}");
    assert!(t["adjusted_rand_index_reason"]
        .as_str()
        .unwrap()
        .contains("which are in 1 class(es)"));
    assert_eq!(t["rand_index"].as_f64(), Some(1.0));
    assert_eq!(t["largest_class_fraction"].as_f64(), Some(1.0));
    assert!(
        stdout.contains("Rand index 1.0000, largest class 100.0 %"),
        "{stdout}"
    );
}
