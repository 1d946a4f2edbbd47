//! `surfmap roughness --brdf-params`: the fitted lobe's direction beside Std, on real files.
//! A sample brushed along one axis is simulated twice (`surfmap simulate stack`, one anisotropic
//! material, `n_x = 15, n_y = 45` and the swap), fitted by the real `surfmap brdf`, and its
//! `params.npy` compared with a height map of sinusoidal grooves on the same pixel grid. The
//! answer is known: grooves along the columns' normal (heights varying along x) have Std = 0°;
//! a lobe with `n_x < n_y` scatters widely along x, so its axis is 0° and agrees with Std, and
//! the swapped lobe's axis is 90°, agreeing with grooves turned by 90°. The medians and the
//! fitted fraction are recomputed here from `params.npy` (read with `npyz`). Wrong parameter
//! files (other grid, rank, dtype, values) are refused with one line naming the file and exit
//! status 2, writing nothing.

mod common;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use common::{run_surfmap, succeeds, succeeds_json, surfmap};

const ROWS: usize = 36;
const COLS: usize = 48;

/// Sinusoidal grooves of period 8 px (whole periods across the map): heights varying along x
/// (`along_x`) or along y.
fn grooves(path: &Path, along_x: bool) {
    let z: Vec<f32> = (0..ROWS * COLS)
        .map(|i| {
            let t = if along_x { i % COLS } else { i / COLS } as f64;
            (2.0 * PI * t / 8.0).cos() as f32
        })
        .collect();
    surfmap::npy::write_f32(path, &[ROWS, COLS], &z).unwrap();
}

/// Simulate a flat sample of one material `(n_x, n_y)` under the 42 LEDs and fit it with
/// `surfmap brdf`; the path of its `params.npy`.
fn fitted_params(dir: &Path, name: &str, nx: f64, ny: f64) -> PathBuf {
    let stack = dir.join(format!("{name}_stack"));
    let out = dir.join(format!("{name}_fit"));
    let material = format!("0.2,0.3,{nx},{ny}");
    succeeds(
        surfmap()
            .args(["simulate", "stack", "--regions", "1"])
            .args([
                "--material",
                &material,
                "--curvature-radius-mm",
                "0",
                "--width",
                &COLS.to_string(),
                "--height",
                &ROWS.to_string(),
                "--seed",
                "5",
                "--out",
                stack.to_str().unwrap(),
            ]),
    );
    succeeds(surfmap().args([
        "brdf",
        "--stack",
        stack.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    out.join("params.npy")
}

fn roughness(height: &Path, params: &Path, out: &Path) -> serde_json::Value {
    let printed = succeeds_json(
        surfmap()
            .args(["roughness", "--spacing-um", "1", "--height"])
            .arg(height)
            .arg("--brdf-params")
            .arg(params)
            .arg("--out")
            .arg(out),
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    assert_eq!(printed, written);
    printed
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// The medians of n_x, n_y, n_diff (clamped ±200) and the fitted count of a params.npy.
fn independent(params: &Path) -> (f64, f64, f64, usize) {
    let bytes = std::fs::read(params).unwrap();
    let f = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(f.shape(), &[ROWS as u64, COLS as u64, 4]);
    let v = f.into_vec::<f32>().unwrap();
    let (mut nx, mut ny, mut nd) = (Vec::new(), Vec::new(), Vec::new());
    for px in v.chunks_exact(4) {
        if px[2].is_nan() {
            continue;
        }
        let (x, y) = (px[2] as f64, px[3] as f64);
        nx.push(x);
        ny.push(y);
        nd.push((y - x).clamp(-200.0, 200.0));
    }
    let n = nx.len();
    (median(nx), median(ny), median(nd), n)
}

#[test]
fn lobe_axis_of_a_fitted_brushed_sample_agrees_with_std_and_swaps_with_the_exponents() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (across_x, across_y) = (d.join("across_x.npy"), d.join("across_y.npy"));
    grooves(&across_x, true);
    grooves(&across_y, false);
    let wide_x = fitted_params(d, "wide_x", 15.0, 45.0);
    let wide_y = fitted_params(d, "wide_y", 45.0, 15.0);

    let out = d.join("r.json");
    for (height, params, std, axis, angle, truth) in [
        (&across_x, &wide_x, 0.0, 0.0, 0.0, (15.0, 45.0)),
        (&across_x, &wide_y, 0.0, 90.0, 90.0, (45.0, 15.0)),
        (&across_y, &wide_y, 90.0, 90.0, 0.0, (45.0, 15.0)),
        (&across_y, &wide_x, 90.0, 0.0, 90.0, (15.0, 45.0)),
    ] {
        let what = format!("{} with {}", height.display(), params.display());
        let r = roughness(height, params, &out);
        assert_eq!(r["Std"].as_f64(), Some(std), "{what}: {r}");
        let lobe = &r["lobe"];
        println!("{what}: Std {std}, lobe {lobe}");
        assert_eq!(lobe["axis_deg"].as_f64(), Some(axis), "{what}: {lobe}");
        assert_eq!(lobe["angle_to_Std_deg"].as_f64(), Some(angle), "{what}");
        // the printed figures are those of params.npy
        let (nx, ny, nd, fitted) = independent(params);
        assert_eq!(lobe["pixels"], ROWS * COLS);
        assert_eq!(lobe["pixels_fitted"], fitted);
        let fraction = lobe["fitted_fraction"].as_f64().unwrap();
        assert!((fraction - fitted as f64 / (ROWS * COLS) as f64).abs() < 1e-12);
        // the sample disc covers π 0.95² / 4 · 36/48 ≈ 53 % of the image
        assert!(fraction > 0.45 && fraction < 0.6, "{what}: {fraction}");
        for (key, want) in [
            ("n_x_median", nx),
            ("n_y_median", ny),
            ("n_diff_median", nd),
        ] {
            let got = lobe[key].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-4 * want.abs().max(1.0),
                "{key} {got} {want}"
            );
        }
        // and near the simulated truth (the fit's accuracy: tests/brdf_simulated_stack.rs)
        assert!((nx - truth.0).abs() < 0.1 * truth.0, "{what}: n_x {nx}");
        assert!((ny - truth.1).abs() < 0.1 * truth.1, "{what}: n_y {ny}");
        assert!(
            ((nd - (truth.1 - truth.0)).abs()) < 6.0,
            "{what}: n_diff {nd}"
        );
    }
}

/// `.npy` bytes of an int32 array (a dtype `surfmap` does not read).
fn int32_npy(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    let mut header = format!(
        "{{'descr': '<i4', 'fortran_order': False, 'shape': ({}), }}",
        dims.join(", ")
    );
    let pad = (64 - (10 + header.len() + 1) % 64) % 64;
    header.extend(std::iter::repeat_n(' ', pad));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(
        0u8,
        4 * shape.iter().product::<usize>(),
    ));
    out
}

#[test]
fn wrong_parameter_files_are_refused_with_one_line_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let height = d.join("grooves.npy");
    grooves(&height, true);
    let good = |n: usize| -> Vec<f32> { [0.2f32, 0.3, 15.0, 45.0].repeat(n) };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "other_grid.npy",
            surfmap::npy::encode_f32(&[ROWS, COLS - 1, 4], &good(ROWS * (COLS - 1))),
            "does not fit the height map of 36 × 48",
        ),
        (
            "transposed.npy",
            surfmap::npy::encode_f32(&[COLS, ROWS, 4], &good(ROWS * COLS)),
            "does not fit",
        ),
        (
            "rank2.npy",
            surfmap::npy::encode_f32(&[ROWS, COLS], &vec![15.0; ROWS * COLS]),
            "does not fit",
        ),
        (
            "normals.npy",
            surfmap::npy::encode_f32(&[ROWS, COLS, 3], &vec![0.0; ROWS * COLS * 3]),
            "needs [36, 48, 4]",
        ),
        ("int32.npy", int32_npy(&[ROWS, COLS, 4]), "i4"),
        ("text.npy", b"R_s,R_d,n_x,n_y\n".to_vec(), "not a NumPy"),
        (
            "negative.npy",
            surfmap::npy::encode_f32(&[ROWS, COLS, 4], &{
                let mut v = good(ROWS * COLS);
                v[4 * (3 * COLS + 7) + 3] = -2.0;
                v
            }),
            "n_y = -2 at row 3, column 7",
        ),
    ];
    let out = d.join("r.json");
    let roughness = |params: &Path, out: &Path| {
        run_surfmap(&[
            "roughness",
            "--height",
            height.to_str().unwrap(),
            "--spacing-um",
            "1",
            "--brdf-params",
            params.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    for (name, bytes, needle) in cases {
        let path = d.join(name);
        std::fs::write(&path, bytes).unwrap();
        let (code, err) = roughness(&path, &out);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(name) && err.contains(needle), "{name}: {err}");
        assert!(!out.exists(), "{name}: wrote {}", out.display());
    }
    // --out naming the parameter file is refused before anything is read or written
    let params = d.join("params.npy");
    let bytes = surfmap::npy::encode_f32(&[ROWS, COLS, 4], &good(ROWS * COLS));
    std::fs::write(&params, &bytes).unwrap();
    let (code, err) = roughness(&params, &params);
    assert_eq!(code, 2);
    assert!(
        err.contains("would overwrite the input --brdf-params"),
        "{err}"
    );
    assert_eq!(std::fs::read(&params).unwrap(), bytes);
    // a missing file is named too
    let (code, err) = run_surfmap(&[
        "roughness",
        "--height",
        height.to_str().unwrap(),
        "--spacing-um",
        "1",
        "--brdf-params",
        d.join("missing.npy").to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("missing.npy"), "{err}");
    // without the flag the output has no lobe key and is unchanged
    let p = succeeds_json(
        surfmap()
            .args(["roughness", "--spacing-um", "1", "--height"])
            .arg(&height),
    );
    assert!(
        p.get("lobe").is_none() && p["Std"].as_f64() == Some(0.0),
        "{p}"
    );
}
