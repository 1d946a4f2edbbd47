//! `surfmap simulate stack` + `surfmap brdf` end to end on a simulated 42-LED stack with known,
//! region-wise parameters: the accuracy is computed here, independently of the report, from the
//! written `params.npy` / `normals.npy` / `clusters.png` (read with `npyz` and `image`) against the
//! simulator's truth files.

mod common;

use std::path::Path;

/// Run `surfmap args`, which must succeed; its output.
fn surfmap(args: &[&str]) -> std::process::Output {
    common::succeeds(common::surfmap().args(args))
}

fn npy(path: &Path) -> (Vec<u64>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    let f = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = f.shape().to_vec();
    (shape, f.into_vec::<f32>().unwrap())
}

fn grey(path: &Path) -> Vec<u8> {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L8, "{}", path.display());
    img.into_luma8().into_raw()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Adjusted Rand index, written out again here so the test does not trust the library's.
fn ari(a: &[usize], b: &[usize]) -> f64 {
    let c2 = |x: f64| x * (x - 1.0) / 2.0;
    let (ka, kb) = (a.iter().max().unwrap() + 1, b.iter().max().unwrap() + 1);
    let mut t = vec![0f64; ka * kb];
    for (&x, &y) in a.iter().zip(b) {
        t[x * kb + y] += 1.0;
    }
    let sum_ij: f64 = t.iter().map(|&x| c2(x)).sum();
    let sa: f64 = (0..ka)
        .map(|i| c2((0..kb).map(|j| t[i * kb + j]).sum()))
        .sum();
    let sb: f64 = (0..kb)
        .map(|j| c2((0..ka).map(|i| t[i * kb + j]).sum()))
        .sum();
    let e = sa * sb / c2(a.len() as f64);
    (sum_ij - e) / (0.5 * (sa + sb) - e)
}

/// Rand index: the fraction of pairs together in both or apart in both, by enumerating pairs.
fn rand_index(a: &[usize], b: &[usize]) -> f64 {
    let (mut agree, mut all) = (0u64, 0u64);
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            all += 1;
            agree += u64::from((a[i] == a[j]) == (b[i] == b[j]));
        }
    }
    agree as f64 / all as f64
}

#[test]
fn recovers_normals_parameters_and_regions_of_a_simulated_stack() {
    let tmp = tempfile::tempdir().unwrap();
    let stack = tmp.path().join("stack");
    let out = tmp.path().join("out");
    let (s, o) = (stack.to_str().unwrap(), out.to_str().unwrap());
    surfmap(&["simulate", "stack", "--out", s, "--seed", "3"]);
    let lights: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stack.join("lights.json")).unwrap()).unwrap();
    assert_eq!(lights["images"].as_array().unwrap().len(), 42);
    surfmap(&[
        "brdf",
        "--stack",
        s,
        "--out",
        o,
        "--classes",
        "4",
        "--truth",
        s,
    ]);

    let (shape, params) = npy(&out.join("params.npy"));
    assert_eq!(shape, vec![72, 96, 4]);
    let (nshape, normals) = npy(&out.join("normals.npy"));
    assert_eq!(nshape, vec![72, 96, 3]);
    let (_, truth_p) = npy(&stack.join("truth_params.npy"));
    let (_, truth_n) = npy(&stack.join("truth_normals.npy"));
    let regions = grey(&stack.join("truth_regions.png"));
    let clusters = grey(&out.join("clusters.png"));
    let ndiff = image::open(out.join("ndiff.png")).unwrap();
    assert_eq!(ndiff.color(), image::ColorType::Rgb8);

    let mut normal_err = Vec::new();
    let mut rel: Vec<[Vec<f64>; 4]> = (0..4).map(|_| Default::default()).collect();
    let (mut la, mut lb) = (Vec::new(), Vec::new());
    for i in 0..72 * 96 {
        let fitted = !params[4 * i].is_nan();
        if regions[i] == 255 {
            // Off the sample: masked out, nothing fitted, no class.
            assert!(
                !fitted && clusters[i] == 255,
                "pixel {i} off the sample was fitted"
            );
            continue;
        }
        assert!(fitted, "pixel {i} on the sample was not fitted");
        let (n, t) = (&normals[3 * i..3 * i + 3], &truth_n[3 * i..3 * i + 3]);
        let dot: f64 = n
            .iter()
            .zip(t)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum();
        normal_err.push(dot.clamp(-1.0, 1.0).acos().to_degrees());
        let r = regions[i] as usize;
        for k in 0..4 {
            let (f, t) = (params[4 * i + k] as f64, truth_p[4 * i + k] as f64);
            rel[r][k].push((f - t).abs() / t);
        }
        la.push(clusters[i] as usize);
        lb.push(r);
    }
    let normal_median = median(normal_err);
    println!("normal error median {normal_median:.3}°");
    assert!(normal_median <= 1.0, "normal error median {normal_median}°");
    for (r, e) in rel.into_iter().enumerate() {
        let m: Vec<f64> = e.into_iter().map(median).collect();
        println!(
            "region {r}: median relative error R_s {:.3} R_d {:.3} n_x {:.3} n_y {:.3}",
            m[0], m[1], m[2], m[3]
        );
        assert!(m[1] <= 0.05, "region {r}: R_d error {}", m[1]);
        assert!(m[0] <= 0.10, "region {r}: R_s error {}", m[0]);
        assert!(
            m[2] <= 0.15 && m[3] <= 0.15,
            "region {r}: exponent errors {m:?}"
        );
    }
    let index = ari(&la, &lb);
    println!("adjusted Rand index {index:.4}");
    assert!(index >= 0.95, "adjusted Rand index {index}");

    // The report agrees with the independent computation and names what it did.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let t = &report["truth"];
    assert!((t["adjusted_rand_index"].as_f64().unwrap() - index).abs() < 1e-9);
    assert!(t["adjusted_rand_index_reason"].is_null(), "{t}");
    let ri = rand_index(&la, &lb);
    println!("Rand index {ri:.4}");
    assert!((t["rand_index"].as_f64().unwrap() - ri).abs() < 1e-9);
    let largest = (0..4).map(|c| la.iter().filter(|&&x| x == c).count()).max();
    let share = largest.unwrap() as f64 / la.len() as f64;
    assert!((t["largest_class_fraction"].as_f64().unwrap() - share).abs() < 1e-12);
    assert!((t["normal_error_deg"]["median"].as_f64().unwrap() - normal_median).abs() < 1e-3);
    assert_eq!(report["lights_used"], 42);
    assert_eq!(report["pixels_fitted"], report["pixels_illuminated"]);
    assert!(report["repeatability_mean"].as_f64().unwrap() > 0.5);
}

#[test]
fn excluding_a_faulty_light_lowers_the_residual() {
    let tmp = tempfile::tempdir().unwrap();
    let stack = tmp.path().join("stack");
    let s = stack.to_str().unwrap();
    surfmap(&[
        "simulate", "stack", "--out", s, "--width", "40", "--height", "30", "--faulty", "led_b3",
    ]);
    let run = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = tmp.path().join(name);
        let mut args = vec!["brdf", "--stack", s, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        surfmap(&args);
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
    };
    let with = run("with", &[]);
    let without = run("without", &["--exclude", "led_b3.png"]);
    assert_eq!(with["lights_used"], 42);
    assert_eq!(without["lights_used"], 41);
    assert_eq!(without["lights_excluded"][0], "led_b3.png");
    let (a, b) = (
        with["residual_rms"]["median"].as_f64().unwrap(),
        without["residual_rms"]["median"].as_f64().unwrap(),
    );
    println!("median residual with the faulty light {a:.2e}, without {b:.2e}");
    assert!(b < 0.8 * a, "{b} vs {a}");
}

#[test]
fn rgb_8_bit_near_field_stack_every_second_pixel() {
    let tmp = tempfile::tempdir().unwrap();
    let stack = tmp.path().join("stack");
    let out = tmp.path().join("out");
    let (s, o) = (stack.to_str().unwrap(), out.to_str().unwrap());
    surfmap(&[
        "simulate",
        "stack",
        "--out",
        s,
        "--width",
        "48",
        "--height",
        "36",
        "--rgb",
        "--bit-depth",
        "8",
        "--near-field",
    ]);
    let lights: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stack.join("lights.json")).unwrap()).unwrap();
    assert!(lights["images"][0]["position_m"].is_array());
    surfmap(&[
        "brdf", "--stack", s, "--out", o, "--every", "2", "--truth", s,
    ]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let fitted = report["pixels_fitted"].as_u64().unwrap();
    let lit = report["pixels_illuminated"].as_u64().unwrap();
    // Every second pixel in x and y: about a quarter of the illuminated ones.
    assert!(
        fitted * 4 <= lit + 2 * 48 && fitted * 4 + 2 * 48 >= lit,
        "{fitted} of {lit}"
    );
    let normal_median = report["truth"]["normal_error_deg"]["median"]
        .as_f64()
        .unwrap();
    assert!(normal_median < 1.0, "{normal_median}");
    let (_, params) = npy(&out.join("params.npy"));
    // Odd rows are not fitted.
    assert!(params[4 * 48..8 * 48].iter().all(|v| v.is_nan()));
}
