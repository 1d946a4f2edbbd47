//! The map commands on real files: `surfmap merge` equals fusing every frame into one map,
//! `surfmap export` writes PLY / report / CSV / pictures that read back, and wrong map files
//! (other version, truncated, corrupt, foreign, other classes) give one-line errors, exit status 2
//! and leave existing outputs untouched.

use std::path::{Path, PathBuf};
use std::process::Command;

use surfmap::export::ply;
use surfmap::map::synthetic::fused_orbit_map;
use surfmap::map::{MapConfig, SurfelMap};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
}

fn classes() -> Vec<String> {
    ["painted", "timber", "rusted", "blasted"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// A map of frames `range` of run `source` (synthetic striped plane).
fn map_of(source: &str, range: std::ops::Range<i64>) -> SurfelMap {
    fused_orbit_map(source, range, classes()).unwrap()
}

fn run(cmd: &mut Command) -> (i32, String, String) {
    let o = cmd.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn assert_same_maps(a: &SurfelMap, b: &SurfelMap, tol: f64) {
    assert_eq!(a.len(), b.len());
    assert_eq!(a.frames().len(), b.frames().len());
    for i in 0..a.len() {
        let j = b.find(a.surfels()[i].key).expect("same surfels");
        for (x, y) in a.posterior_vec(i).iter().zip(b.posterior_vec(j)) {
            assert!((x - y).abs() < tol, "{x} vs {y}");
        }
        assert_eq!(a.surfels()[i].samples, b.surfels()[j].samples);
        assert!((a.surfels()[i].position() - b.surfels()[j].position()).norm() < tol);
    }
}

#[test]
fn merge_of_three_runs_equals_fusing_all_frames() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    map_of("run_a", 0..3).write(&p("a.map")).unwrap();
    map_of("run_b", 3..5).write(&p("b.map")).unwrap();
    map_of("run_c", 5..8).write(&p("c.map")).unwrap();
    let mut all = map_of("run_a", 0..3);
    all.absorb(map_of("run_b", 3..5)).unwrap();
    all.absorb(map_of("run_c", 5..8)).unwrap();
    for order in [["a", "b", "c"], ["c", "a", "b"], ["b", "c", "a"]] {
        let out = p(&format!("m_{}.map", order.concat()));
        let mut cmd = bin();
        cmd.arg("merge");
        for o in order {
            cmd.arg(p(&format!("{o}.map")));
        }
        let (code, stdout, stderr) = run(cmd.arg("--out").arg(&out));
        assert_eq!(code, 0, "{stderr}");
        assert!(stdout.contains("8 frames"), "{stdout}");
        let merged = SurfelMap::read(&out).unwrap();
        assert_same_maps(&merged, &all, 1e-6);
    }
    // dropping a run undoes it
    let out = p("without_b.map");
    let (code, _, stderr) = run(bin()
        .args(["merge"])
        .arg(p("m_abc.map"))
        .args(["--drop-log", "run_b", "--out"])
        .arg(&out));
    assert_eq!(code, 0, "{stderr}");
    let mut ac = map_of("run_a", 0..3);
    ac.absorb(map_of("run_c", 5..8)).unwrap();
    assert_same_maps(&SurfelMap::read(&out).unwrap(), &ac, 1e-6);
    // the same run twice would count its frames twice
    let keep = p("keep.map");
    std::fs::write(&keep, b"previous").unwrap();
    let (code, _, stderr) = run(bin()
        .arg("merge")
        .arg(p("a.map"))
        .arg(p("a.map"))
        .arg("--out")
        .arg(&keep));
    assert_eq!(code, 2);
    assert!(stderr.contains("both maps"), "{stderr}");
    assert_eq!(std::fs::read(&keep).unwrap(), b"previous");
}

fn corrupt_variants(good: &Path, dir: &Path) -> Vec<(PathBuf, &'static str)> {
    let bytes = std::fs::read(good).unwrap();
    let mut v = Vec::new();
    let w = |name: &str, b: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, b).unwrap();
        p
    };
    let mut other = bytes.clone();
    other[8..12].copy_from_slice(&99u32.to_le_bytes());
    v.push((w("other_version.map", &other), "version 99"));
    v.push((
        w("truncated.map", &bytes[..bytes.len() * 2 / 3]),
        "truncated",
    ));
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 1;
    v.push((w("corrupt.map", &flipped), "checksum"));
    v.push((w("foreign.map", b"PK\x03\x04 this is a zip"), "magic"));
    v
}

#[test]
fn bad_map_files_are_clear_errors_and_overwrite_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.map");
    map_of("g", 0..2).write(&good).unwrap();
    let out_ply = dir.path().join("out.ply");
    let out_map = dir.path().join("out.map");
    std::fs::write(&out_ply, b"old ply").unwrap();
    std::fs::write(&out_map, b"old map").unwrap();
    for (bad, what) in corrupt_variants(&good, dir.path()) {
        let (code, _, stderr) = run(bin()
            .args(["export", "--map"])
            .arg(&bad)
            .arg("--ply")
            .arg(&out_ply));
        assert_eq!(code, 2, "{stderr}");
        assert!(
            stderr.contains(bad.to_str().unwrap()) && stderr.contains(what),
            "{stderr}"
        );
        assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
        let (code, _, stderr) = run(bin()
            .arg("merge")
            .arg(&good)
            .arg(&bad)
            .arg("--out")
            .arg(&out_map));
        assert_eq!(code, 2, "{stderr}");
        assert!(stderr.contains(what), "{stderr}");
    }
    // a map with other classes
    let other = dir.path().join("other_classes.map");
    SurfelMap::new(MapConfig::default(), vec!["steel".into(), "wood".into()])
        .unwrap()
        .write(&other)
        .unwrap();
    let (code, _, stderr) = run(bin()
        .arg("merge")
        .arg(&good)
        .arg(&other)
        .arg("--out")
        .arg(&out_map));
    assert_eq!(code, 2);
    assert!(
        stderr.contains("other_classes.map") && stderr.contains("classes"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out_ply).unwrap(), b"old ply");
    assert_eq!(std::fs::read(&out_map).unwrap(), b"old map");
}

#[test]
fn export_writes_ply_report_csv_and_pictures_that_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let mp = dir.path().join("m.map");
    let map = map_of("e", 0..4);
    map.write(&mp).unwrap();
    let pics = dir.path().join("pics");
    let (code, stdout, stderr) = run(bin()
        .args(["export", "--map"])
        .arg(&mp)
        .arg("--ply")
        .arg(dir.path().join("m.ply"))
        .arg("--report")
        .arg(dir.path().join("r.json"))
        .arg("--pictures")
        .arg(&pics));
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("painted"), "{stdout}");
    let bin_ply = ply::read(&dir.path().join("m.ply")).unwrap();
    let (code, _, stderr) = run(bin()
        .args(["export", "--ascii", "--map"])
        .arg(&mp)
        .arg("--ply")
        .arg(dir.path().join("a.ply")));
    assert_eq!(code, 0, "{stderr}");
    let ascii_ply = ply::read(&dir.path().join("a.ply")).unwrap();
    assert_eq!(bin_ply.names, ascii_ply.names);
    assert_eq!(bin_ply.rows.len(), map.len());
    for want in [
        "x",
        "y",
        "z",
        "nx",
        "ny",
        "nz",
        "red",
        "green",
        "blue",
        "label",
        "confidence",
        "prob_painted",
        "prob_timber",
        "prob_rusted",
        "prob_blasted",
        "entropy",
        "observations",
    ] {
        assert!(bin_ply.names.iter().any(|n| n == want), "missing {want}");
    }
    assert!(bin_ply
        .comments
        .iter()
        .any(|c| c == "classes painted timber rusted blasted"));
    // values agree with the map (same canonical order), binary and ASCII alike
    let table = surfmap::export::surfel_table(&map);
    let (x, conf, label) = (
        bin_ply.column("x").unwrap(),
        bin_ply.column("confidence").unwrap(),
        bin_ply.column("label").unwrap(),
    );
    let probs: Vec<Vec<f64>> = ["painted", "timber", "rusted", "blasted"]
        .iter()
        .map(|c| bin_ply.column(&format!("prob_{c}")).unwrap())
        .collect();
    for (i, r) in table.iter().enumerate() {
        assert!((x[i] - r.position[0]).abs() < 1e-6);
        assert!((conf[i] - r.confidence).abs() < 1e-6);
        assert_eq!(label[i] as u8, r.label);
        let s: f64 = probs.iter().map(|p| p[i]).sum();
        assert!((s - 1.0).abs() < 1e-5, "probabilities sum to {s}");
    }
    for (a, b) in bin_ply.rows.iter().zip(&ascii_ply.rows) {
        for (u, v) in a.iter().zip(b) {
            assert!((u - v).abs() <= 1e-6 * u.abs().max(1.0) || (u.is_nan() && v.is_nan()));
        }
    }
    // report: shares sum to 1, areas to the total, CSV beside it
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    let cls = report["classes"].as_array().unwrap();
    let share: f64 = cls.iter().map(|c| c["share"].as_f64().unwrap()).sum();
    assert!((share - 1.0).abs() < 1e-9);
    let area: f64 = cls.iter().map(|c| c["area_m2"].as_f64().unwrap()).sum();
    assert!((area - report["observed_area_m2"].as_f64().unwrap()).abs() < 1e-9);
    let csv = std::fs::read_to_string(dir.path().join("r.csv")).unwrap();
    assert!(csv.starts_with("class,area_m2,share,mean_confidence,uncertain_area_m2"));
    assert_eq!(csv.lines().count(), 5);
    // six pictures that decode
    for c in ["class", "confidence"] {
        for v in ["front", "top", "side"] {
            let p = pics.join(format!("{c}_{v}.png"));
            let img = surfmap::frame::RgbImage::read_png(&p).unwrap();
            assert!(img.width >= 200 && img.height > 50);
        }
    }
}

#[test]
fn export_adds_brdf_fit_properties_and_report_section() {
    let dir = tempfile::tempdir().unwrap();
    let mp = dir.path().join("m.map");
    let map = map_of("f", 0..10);
    map.write(&mp).unwrap();
    let light = dir.path().join("light.json");
    std::fs::write(&light, r#"{"position_m":[0.05,-0.05,0.0],"kd_grey":0.1}"#).unwrap();
    let export = |extra: &[&str], ply_name: &str| {
        let (code, stdout, stderr) = run(bin()
            .args(["export", "--map"])
            .arg(&mp)
            .arg("--ply")
            .arg(dir.path().join(ply_name))
            .arg("--report")
            .arg(dir.path().join(format!("{ply_name}.json")))
            .args(extra));
        assert_eq!(code, 0, "{stderr}");
        (ply::read(&dir.path().join(ply_name)).unwrap(), stdout)
    };
    let light_args = ["--light", light.to_str().unwrap(), "--light-albedo", "0.25"];
    let (bin_ply, stdout) = export(&light_args, "b.ply");
    assert!(stdout.contains("BRDF fit:"), "{stdout}");
    let mut ascii_args = light_args.to_vec();
    ascii_args.push("--ascii");
    let (ascii_ply, _) = export(&ascii_args, "a.ply");
    let (plain, _) = export(&["--no-brdf"], "n.ply");
    // without a light intensity the fit is in K_d units, which the header says in ASCII (a PLY
    // header must be ASCII: plyfile refused the `·m²` it once held)
    let (unit, _) = export(&[], "u.ply");
    let bytes = std::fs::read(dir.path().join("u.ply")).unwrap();
    let end = bytes
        .windows(10)
        .position(|w| w == b"end_header")
        .expect("a header");
    assert!(bytes[..end].is_ascii(), "non-ASCII PLY header");
    assert!(
        unit.comments
            .iter()
            .any(|c| c.starts_with("brdf light_intensity_source") && c.contains("intensity*m^2")),
        "{:?}",
        unit.comments
    );
    // the existing properties keep their names and order; the fit's follow them
    assert_eq!(bin_ply.names[..plain.names.len()], plain.names[..]);
    assert_eq!(
        bin_ply.names[plain.names.len()..],
        [
            "brdf_rs",
            "brdf_rd",
            "brdf_nx",
            "brdf_ny",
            "brdf_residual",
            "brdf_repeatability",
            "brdf_samples"
        ]
    );
    assert_eq!(ascii_ply.names, bin_ply.names);
    assert!(!plain.names.iter().any(|n| n.starts_with("brdf")));
    assert!(
        bin_ply
            .comments
            .iter()
            .any(|c| c.starts_with("brdf ashikhmin_shirley") && c.contains("light_intensity 0.4")),
        "{:?}",
        bin_ply.comments
    );
    // the values are the library's fit of the same map, in the same order, NaN where not fitted
    let settings = surfmap::export::BrdfSettings {
        scale: surfmap::brdf::surfel::LightScale::given(0.1 / 0.25).unwrap(),
        ..Default::default()
    };
    let fit = surfmap::export::MapBrdf::fit(&map, &settings);
    let (rd, nx, samples) = (
        bin_ply.column("brdf_rd").unwrap(),
        bin_ply.column("brdf_nx").unwrap(),
        bin_ply.column("brdf_samples").unwrap(),
    );
    let mut fitted = 0;
    for (i, f) in fit.fits.iter().enumerate() {
        assert_eq!(samples[i] as usize, f.usable_samples);
        match f.fit {
            Some(b) => {
                fitted += 1;
                assert!((rd[i] - b.params.rd).abs() <= 1e-6 * b.params.rd.abs().max(1.0));
                if f.lobe {
                    assert!((nx[i] - b.params.nx).abs() <= 1e-6 * b.params.nx.abs().max(1.0));
                } else {
                    assert!(
                        nx[i].is_nan() && b.params.rs == 0.0,
                        "no lobe: NaN exponents"
                    );
                }
                assert!(f.usable_samples >= 8 && f.spread_deg >= 10.0);
            }
            None => {
                assert!(rd[i].is_nan() && nx[i].is_nan());
                assert!(f.usable_samples < 8 || f.spread_deg < 10.0);
            }
        }
    }
    assert!(
        fitted > 50,
        "only {fitted} of {} surfels fitted",
        fit.fits.len()
    );
    assert!(
        fitted < fit.fits.len(),
        "the sparsely seen rim is not fitted"
    );
    for (a, b) in bin_ply.rows.iter().zip(&ascii_ply.rows) {
        for (u, v) in a.iter().zip(b) {
            assert!((u - v).abs() <= 1e-6 * u.abs().max(1.0) || (u.is_nan() && v.is_nan()));
        }
    }
    // report: per class the distribution of each parameter over the fitted surfels
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("b.ply.json")).unwrap())
            .unwrap();
    let b = &report["brdf"];
    assert_eq!(b["fitted"].as_u64().unwrap() as usize, fitted);
    assert!((b["light_intensity"].as_f64().unwrap() - 0.4).abs() < 1e-12);
    let per_class: u64 = b["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["fitted"].as_u64().unwrap())
        .sum();
    assert_eq!(per_class as usize, fitted);
    for c in b["classes"].as_array().unwrap() {
        if c["fitted"].as_u64().unwrap() == 0 {
            continue;
        }
        let rd = c["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["parameter"] == "R_d")
            .unwrap();
        let (q1, med, q3) = (
            rd["q1"].as_f64().unwrap(),
            rd["median"].as_f64().unwrap(),
            rd["q3"].as_f64().unwrap(),
        );
        assert!(q1 <= med && med <= q3);
        let hist: u64 = rd["histogram"]["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .sum();
        assert_eq!(hist, c["fitted"].as_u64().unwrap());
    }
    let csv = std::fs::read_to_string(dir.path().join("b.ply.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("class,area_m2,share,mean_confidence,uncertain_area_m2,surfels,brdf_fitted,rs_median,rs_q1,rs_q3,rd_median"), "{header}");
    assert_eq!(csv.lines().count(), 5);
    let plain_report = std::fs::read_to_string(dir.path().join("n.ply.json")).unwrap();
    assert!(!plain_report.contains("\"brdf\""));
}

#[test]
fn export_brdf_bad_options_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mp = dir.path().join("m.map");
    map_of("g", 0..2).write(&mp).unwrap();
    let out = dir.path().join("out.ply");
    std::fs::write(&out, b"old ply").unwrap();
    let no_kd = dir.path().join("light.json");
    std::fs::write(&no_kd, r#"{"position_m":[0.05,-0.05,0.0]}"#).unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (
            vec!["--light", no_kd.to_str().unwrap(), "--light-albedo", "0.3"],
            "kd_grey",
        ),
        (
            vec!["--light", no_kd.to_str().unwrap(), "--light-albedo", "0"],
            "albedo",
        ),
        (vec!["--light-intensity=-2"], "light intensity"),
        (vec!["--tangent-axis=0,0,0"], "--tangent-axis"),
    ];
    for (extra, what) in cases {
        let (code, _, stderr) = run(bin()
            .args(["export", "--map"])
            .arg(&mp)
            .arg("--ply")
            .arg(&out)
            .args(&extra));
        assert_eq!(code, 2, "{extra:?}: {stderr}");
        assert!(stderr.contains(what), "{extra:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    }
    // --light needs --light-albedo (clap)
    let (code, _, stderr) = run(bin()
        .args(["export", "--map"])
        .arg(&mp)
        .arg("--ply")
        .arg(&out)
        .arg("--light")
        .arg(&no_kd));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--light-albedo"), "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), b"old ply");
}
