//! `surfmap experiment` end to end (paper 1's Experiments 1 and 2 on the simulator, issue #3's
//! "must show"): the real binary writes experiment.json, experiment.md and
//! observation_model.json, and the measured figures hold the claims — K_d ≥ 95 % on
//! every Experiment 1 test sample (timber at 1000 mm/45° was 94.6 % with the brightest-channel
//! dark limit), K_d above a*b* and RGB on the mean, Experiment 2 overall ≥ 85 % for K_d. Bad
//! arguments are one-line errors with exit status 2.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
}

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn kd_is_at_least_95_percent_on_every_experiment1_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("results");
    // `--out results/` as the README writes it: the trailing slash must not double in the message
    let o = bin()
        .arg("experiment")
        .arg("--maps")
        .arg(maps())
        .arg("--out")
        .arg(format!("{}/", out.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Table I analogue"), "{stdout}");
    let wrote = format!(
        "wrote {}, experiment.md",
        out.join("experiment.json").display()
    );
    assert!(stdout.contains(&wrote), "{wrote:?} not in {stdout}");
    assert!(std::fs::read_to_string(out.join("experiment.md"))
        .unwrap()
        .contains("| **Mean of test samples** |"));
    let model = read_json(&out.join("observation_model.json"));
    assert_eq!(model.as_array().unwrap().len(), 16 * 3);

    let r = read_json(&out.join("experiment.json"));
    let rows = r["experiment1"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    let mut tests = 0;
    for row in rows.iter().filter(|r| r["sample"] != "Training") {
        tests += 1;
        let kd = row["accuracy"][2].as_f64().unwrap();
        let coverage = row["coverage"][2].as_f64().unwrap();
        println!(
            "{} {} {} mm {}°: K_d {:.2} % (coverage {:.2} %)",
            row["class"],
            row["sample"],
            row["distance_mm"],
            row["incidence_deg"],
            kd * 100.0,
            coverage * 100.0
        );
        assert!(kd >= 0.95, "K_d below 95 %: {row}");
        // the dark limit leaves the dim far side unclassified; the accuracy must not come from
        // classifying almost nothing (lowest measured: rusted at 1000 mm/45°, 47.9 %)
        assert!(coverage > 0.4, "K_d coverage: {row}");
    }
    assert_eq!(tests, 12);
    let mean: Vec<f64> = (0..3)
        .map(|f| r["experiment1_mean"][f].as_f64().unwrap())
        .collect();
    assert!(mean[2] > mean[0] && mean[2] > mean[1], "means {mean:?}");
    let kd2 = r["experiment2"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["feature"] == "kd")
        .unwrap();
    assert!(kd2["accuracy"].as_f64().unwrap() >= 0.85, "{kd2}");
    assert!(kd2["average_accuracy"].as_f64().unwrap() >= 0.85, "{kd2}");
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (vec!["--stride", "0"], "--stride"),
        (
            vec!["--maps", tmp.path().join("nowhere").to_str().unwrap()],
            "nowhere",
        ),
    ] {
        let o = bin().arg("experiment").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(err.contains(needle), "'{needle}' not in: {err}");
    }
}
