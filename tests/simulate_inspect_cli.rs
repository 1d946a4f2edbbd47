//! `surfmap simulate inspect` end to end, small: two views of NBV (with the coverage passes'
//! views and aimed proposals) and of the sweep on a coarse grid of the bundled structure; the
//! table it writes reads back with one row per policy and view, in the readable progress format;
//! wrong planner options (shared with `surfmap plan`) fail with one line, exit status 2, before
//! anything is written.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn inspect(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .current_dir(root())
        .args([
            "simulate",
            "inspect",
            "--views",
            "2",
            "--policy",
            "nbv,sweep",
        ])
        .args(["--cell", "0.05", "--pool", "150", "--candidates", "60"])
        .args(["--sweep-layers", "1", "--sweep-standoffs", "0.75"])
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn two_views_per_policy_are_scored_and_tabled() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("inspect");
    let run = inspect(&out, &["--tail-at", "2"]);
    let err = String::from_utf8_lossy(&run.stderr);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{err}\n{stdout}");
    // Progress: the sweep in a few short lines, NBV's candidate sources named.
    assert!(err.lines().all(|l| l.chars().count() <= 200), "{err}");
    assert!(err.contains("coverage sweep:"), "{err}");
    assert!(err.contains("feasible coverage-pass views"), "{err}");
    let csv = std::fs::read_to_string(out.join("inspect.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "{csv}");
    for (row, (policy, view)) in
        rows.iter()
            .zip([("nbv", "1"), ("nbv", "2"), ("sweep", "1"), ("sweep", "2")])
    {
        assert_eq!((row[0], row[1]), (policy, view), "{csv}");
        let coverage: f64 = row[3].parse().unwrap();
        let entropy: f64 = row[4].parse().unwrap();
        assert!((0.0..=1.0).contains(&coverage), "{csv}");
        assert!(entropy > 0.0 && entropy <= 2.0, "{csv}");
        // Every printed step is a table row of the same numbers.
        let printed = stdout
            .lines()
            .find(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                f.first() == Some(&policy) && f.get(1) == Some(&view)
            })
            .unwrap_or_else(|| panic!("{stdout}"));
        let f: Vec<&str> = printed.split_whitespace().collect();
        let shown: f64 = f[3].parse().unwrap();
        assert!(
            (shown - coverage * 100.0).abs() < 0.006,
            "{printed} vs {csv}"
        );
    }
    // NBV's views carry their expected gain, the sweep's do not.
    assert!(rows[0][6].parse::<f64>().unwrap() > 0.0, "{csv}");
    assert!(rows[2][6].is_empty(), "{csv}");
    // The last column counts the views passed over for want of a clear move: a count for NBV,
    // empty for the sweep, which flies its views in order.
    let last = rows[0].len() - 1;
    assert!(
        csv.lines().next().unwrap().ends_with(",moves_refused"),
        "{csv}"
    );
    for row in &rows[..2] {
        row[last]
            .parse::<usize>()
            .unwrap_or_else(|_| panic!("{csv}"));
    }
    assert!(
        rows[2][last].is_empty() && rows[3][last].is_empty(),
        "{csv}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("inspect.json")).unwrap()).unwrap();
    assert_eq!(json["steps"].as_array().unwrap().len(), 4);
    assert!(out.join("inspect.png").exists());
    // Robot time: each move's time is its route's (a via point only lengthens it), and the
    // summary's robot time is the views' fixed time (1 s) plus those moves.
    for policy in ["nbv", "sweep"] {
        let steps: Vec<&serde_json::Value> = json["steps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["policy"] == policy)
            .collect();
        for s in &steps {
            let (routed, straight) = (
                s["travel_s"].as_f64().unwrap(),
                s["travel_straight_s"].as_f64().unwrap(),
            );
            match s["via_points"].as_u64().unwrap() {
                0 => assert_eq!(routed, straight, "{s}"),
                _ => assert!(routed >= straight - 1e-12, "{s}"),
            }
        }
        let n = json["summary"][format!("{policy}_views_to_target")]
            .as_u64()
            .map_or(steps.len(), |n| n as usize);
        let want: f64 = steps[..n]
            .iter()
            .map(|s| 1.0 + s["travel_s"].as_f64().unwrap())
            .sum();
        let got = json["summary"][format!("{policy}_robot_time_to_target_s")]
            .as_f64()
            .unwrap();
        assert!((got - want).abs() < 1e-9, "{policy}: {got} vs {want}");
        assert!(
            stdout.contains(&format!("robot time {got:.1} s")),
            "{stdout}"
        );
    }
    // --tail-at 2: the per-surfel dump of each policy after view 2, one row per inspectable
    // surfel, and its summary table printed; the kinds add up to the coverage of view 2.
    let inspectable = json["summary"]["inspectable_surfels"].as_u64().unwrap() as usize;
    for (policy, row) in [("nbv", &rows[1]), ("sweep", &rows[3])] {
        assert!(
            stdout.contains(&format!("tail of {policy} after 2 views")),
            "{stdout}"
        );
        let dump = std::fs::read_to_string(out.join(format!("tail_{policy}_2.csv"))).unwrap();
        let header: Vec<&str> = dump.lines().next().unwrap().split(',').collect();
        let kind = header.iter().position(|&h| h == "kind").unwrap();
        let kinds: Vec<&str> = dump
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(kind).unwrap())
            .collect();
        assert_eq!(kinds.len(), inspectable, "{dump}");
        let sure = kinds.iter().filter(|&&k| k == "confident_correct").count();
        let coverage: f64 = row[3].parse().unwrap(); // 5 decimals in inspect.csv
        assert!(
            (sure as f64 / inspectable as f64 - coverage).abs() <= 5e-6,
            "{policy}: {sure} of {inspectable} vs {coverage}"
        );
    }
}

#[test]
fn wrong_planner_options_are_one_line_errors_before_any_output() {
    for (flag, value) in [
        ("--nbv-candidates", "sweep,psychic"),
        ("--explore-fraction", "1.5"),
        ("--view-time", "0"),
        ("--sweep-standoffs", "1.4"),
        ("--max-incidence", "95"),
        ("--nbv-standoffs", "1.4"),
        ("--nbv-standoffs", "far"),
        ("--gain", "psychic"),
        ("--single-frame-belief", "psychic"),
        ("--edge-channels", "psychic"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("inspect");
        let run = inspect(&out, &[flag, value]);
        assert_eq!(run.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{flag} {value}: {err}");
        assert!(
            err.contains(flag.trim_start_matches('-')) || err.contains(value),
            "{flag} {value}: {err}"
        );
        assert!(
            !out.exists(),
            "{flag} {value}: {} was created",
            out.display()
        );
    }
}

#[test]
fn measuring_the_model_counts_edge_samples_apart() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("inspect");
    let file = dir.path().join("observation_model.json");
    let run = inspect(
        &out,
        &[
            "--measure-model",
            file.to_str().unwrap(),
            "--measure-frames",
            "3",
        ],
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("interior vs structure edge"), "{stdout}");
    assert!(
        stdout.contains("within the working range: interior"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    // The edge samples are a part of all samples, counted in the same shape.
    let flat = |v: &serde_json::Value| -> Vec<u64> {
        fn walk(v: &serde_json::Value, out: &mut Vec<u64>) {
            match v {
                serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
                x => out.push(x.as_u64().unwrap()),
            }
        }
        let mut out = Vec::new();
        walk(v, &mut out);
        out
    };
    let all = flat(&json["counts"]);
    let edge = flat(&json["edge"]["counts"]);
    assert_eq!(all.len(), edge.len());
    assert!(all.iter().zip(&edge).all(|(a, e)| e <= a));
    let (n, ne) = (all.iter().sum::<u64>(), edge.iter().sum::<u64>());
    assert!(ne > 0 && ne < n, "{ne} of {n} samples at an edge");
    assert!(json["edge"]["rule"].as_str().unwrap().contains("face"));
    let model = surfmap::plan::ObservationModel::read(&file).unwrap();
    assert!(model.splits_edges());
}
