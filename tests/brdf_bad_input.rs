//! Wrong stack folders and height maps: the real binary must fail with exit status 2 and one
//! line on stderr that names the file and what is wrong, and write no output.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_line_error(code: i32, stderr: &str, must_contain: &[&str]) {
    assert_eq!(code, 2, "exit status; stderr: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for m in must_contain {
        assert!(stderr.contains(m), "'{m}' missing from: {stderr}");
    }
}

/// A fresh small simulated stack.
fn stack(dir: &Path) -> String {
    let s = dir.join("stack");
    let (code, err) = run(&[
        "simulate",
        "stack",
        "--out",
        s.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "12",
    ]);
    assert_eq!(code, 0, "{err}");
    s.to_str().unwrap().to_string()
}

fn edit_lights(stack: &str, f: impl FnOnce(&mut serde_json::Value)) {
    let p = Path::new(stack).join("lights.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
}

fn brdf(stack: &str, out: &Path) -> (i32, String) {
    let r = run(&["brdf", "--stack", stack, "--out", out.to_str().unwrap()]);
    assert!(!out.join("report.json").exists(), "no output on error");
    r
}

#[test]
fn missing_image_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    std::fs::remove_file(Path::new(&s).join("led_c2.png")).unwrap();
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(code, &err, &["led_c2.png"]);
}

#[test]
fn lights_json_missing_key_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    edit_lights(&s, |v| {
        v["images"][4].as_object_mut().unwrap().remove("direction");
    });
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(
        code,
        &err,
        &["lights.json", "images[4]", "missing key \"direction\""],
    );
    edit_lights(&s, |v| {
        v.as_object_mut().unwrap().remove("images");
    });
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(code, &err, &["lights.json", "missing key \"images\""]);
}

#[test]
fn non_unit_direction_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    edit_lights(&s, |v| {
        v["images"][0]["direction"] = serde_json::json!([0.0, 0.5, -1.5])
    });
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(code, &err, &["lights.json", "led_a1.png", "unit vector"]);
}

#[test]
fn fewer_than_three_usable_lights_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    edit_lights(&s, |v| {
        let names: Vec<serde_json::Value> = v["images"].as_array().unwrap()[2..]
            .iter()
            .map(|e| e["file"].clone())
            .collect();
        v["exclude"] = serde_json::Value::Array(names);
    });
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(code, &err, &["lights.json", "at least 3"]);
}

#[test]
fn excluding_an_unknown_image_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    let out = tmp.path().join("out");
    let (code, err) = run(&[
        "brdf",
        "--stack",
        &s,
        "--out",
        out.to_str().unwrap(),
        "--exclude",
        "led_z9.png",
    ]);
    assert_one_line_error(code, &err, &["lights.json", "led_z9.png"]);
}

#[test]
fn image_of_the_wrong_size_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let s = stack(tmp.path());
    image::GrayImage::new(5, 5)
        .save(Path::new(&s).join("led_d1.png"))
        .unwrap();
    let (code, err) = brdf(&s, &tmp.path().join("out"));
    assert_one_line_error(code, &err, &["led_d1.png", "5x5", "16x12"]);
}

#[test]
fn height_map_of_wrong_shape_or_dtype_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let three_d = tmp.path().join("cube.npy");
    surfmap::npy::write_f32(&three_d, &[2, 3, 4], &[0.0; 24]).unwrap();
    let out = tmp.path().join("r.json");
    let args = |h: &Path| {
        vec![
            "roughness".to_string(),
            "--height".into(),
            h.to_str().unwrap().into(),
            "--spacing-um".into(),
            "1.0".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let a = args(&three_d);
    let (code, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_one_line_error(code, &err, &["cube.npy", "2-D", "[2, 3, 4]"]);

    // An int32 array (NumPy header written by hand).
    let ints = tmp.path().join("ints.npy");
    let mut header = "{'descr': '<i4', 'fortran_order': False, 'shape': (2, 2), }".to_string();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(&[0u8; 16]);
    std::fs::write(&ints, bytes).unwrap();
    let a = args(&ints);
    let (code, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_one_line_error(code, &err, &["ints.npy", "dtype"]);

    let ragged = tmp.path().join("ragged.csv");
    std::fs::write(&ragged, "1,2,3\n4,5\n").unwrap();
    let a = args(&ragged);
    let (code, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_one_line_error(code, &err, &["ragged.csv", "line 2"]);

    let missing = tmp.path().join("nope.npy");
    let a = args(&missing);
    let (code, err) = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_one_line_error(code, &err, &["nope.npy"]);
    assert!(!out.exists(), "no output on error");
}

#[test]
fn bad_spacing_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let h = tmp.path().join("h.csv");
    std::fs::write(&h, "1,2\n3,5\n").unwrap();
    let (code, err) = run(&[
        "roughness",
        "--height",
        h.to_str().unwrap(),
        "--spacing-um",
        "0",
    ]);
    assert_one_line_error(code, &err, &["--spacing-um"]);
}
