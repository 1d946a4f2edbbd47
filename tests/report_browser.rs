//! The HTML report opened in a real browser (headless Chromium, Debian's `chromium` package, which
//! `.ci/run` installs): no console errors, the WebGL canvas is drawn (non-blank pixels), the area
//! table shows exactly the report's values; a screenshot is kept under the target directory. A
//! second test builds the report of a 1-million-surfel map and measures file size, load time and
//! orbit frame time (printed; run with `--nocapture` to see them).
//!
//! If Chromium is missing these tests FAIL (they never pass silently): install it with
//! `apt-get install chromium`, or point `SURFMAP_CHROMIUM` at a Chromium binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use surfmap::report::{
    self, ClassArea, ClassInfo, DisplayPoint, DisplayPoints, LightInfo, ModelInfo, Picture,
    PlannedView, Provenance, RegionSurfel, ReportData, Run, Summary,
};

const CLASSES: [&str; 4] = ["painted", "timber", "rusted", "blasted"];
const THRESHOLD: f64 = 0.6;

/// A synthetic surfel map of an I-beam (web and two flanges, 4 m long) under a timber deck, on a
/// square grid chosen so that there are about `n` surfels: painted steel with rust patches and a
/// grit-blasted stretch, lower confidence near class boundaries.
struct SyntheticMap {
    points: DisplayPoints,
    areas_m2: Vec<f64>,
    cell_m: f64,
}

fn synthetic_map(n: usize) -> SyntheticMap {
    let length = 4.0f64;
    let total_area = length * (0.4 + 2.0 * 0.2 + 1.0);
    let s = (total_area / n as f64).sqrt();
    let mut pts = DisplayPoints::new(4, ["R_s", "R_d", "n_x", "n_y"].map(String::from).to_vec());
    let mut areas = Vec::new();
    let mut hash = 0x1234_5678_9abc_def0u64;
    let mut rnd = move || {
        hash ^= hash << 13;
        hash ^= hash >> 7;
        hash ^= hash << 17;
        (hash >> 11) as f64 / (1u64 << 53) as f64
    };
    // (plane, u extent, v extent): web (x,z) at y=0, flanges (x,y) at z=±0.2, deck (x,y) at z=0.25
    let planes: [(u8, f64, f64); 4] = [
        (0, length, 0.4),
        (1, length, 0.2),
        (2, length, 0.2),
        (3, length, 1.0),
    ];
    for (plane, ue, ve) in planes {
        let nu = (ue / s).floor() as usize;
        let nv = (ve / s).floor() as usize;
        for i in 0..nu {
            for j in 0..nv {
                let u = (i as f64 + 0.5) * s;
                let v = (j as f64 + 0.5) * s - ve / 2.0;
                let (p, nrm) = match plane {
                    0 => ([u, 0.0, v], [0.0, -1.0, 0.0]),
                    1 => ([u, v, 0.2], [0.0, 0.0, 1.0]),
                    2 => ([u, v, -0.2], [0.0, 0.0, -1.0]),
                    _ => ([u, v, 0.26], [0.0, 0.0, -1.0]),
                };
                // class layout and distance to the nearest class boundary (metres)
                let (class, edge) = match plane {
                    3 => (1u8, 1.0),
                    1 | 2 if (1.2..2.0).contains(&u) => (3u8, (u - 1.2).min(2.0 - u)),
                    1 | 2 => (0u8, (u - 1.2).abs().min((u - 2.0).abs())),
                    _ => {
                        let d1 = ((u - 0.8).powi(2) + v.powi(2)).sqrt() - 0.12;
                        let d2 = ((u - 2.9).powi(2) + (v - 0.05).powi(2)).sqrt() - 0.09;
                        let d = d1.min(d2);
                        (if d < 0.0 { 2u8 } else { 0u8 }, d.abs())
                    }
                };
                let dark_corner = plane == 0 && u > 3.6 && v < -0.1;
                let confidence = if edge < 0.03 || dark_corner {
                    0.38 + 0.2 * rnd()
                } else {
                    0.85 + 0.14 * rnd()
                };
                let mut post = [0.0f32; 4];
                let rest = 1.0 - confidence;
                let mut shares = [rnd() + 0.05, rnd() + 0.05, rnd() + 0.05];
                let total: f64 = shares.iter().sum();
                shares.iter_mut().for_each(|x| *x *= rest / total);
                let mut k = 0;
                for (c, slot) in post.iter_mut().enumerate() {
                    if c as u8 == class {
                        *slot = confidence as f32;
                    } else {
                        *slot = shares[k] as f32;
                        k += 1;
                    }
                }
                let observations = 1 + (rnd() * 40.0) as u32;
                let reflectance = (observations >= 8).then(|| {
                    let rd = [0.35f32, 0.45, 0.3, 0.5][class as usize];
                    vec![
                        0.05 + 0.1 * rnd() as f32,
                        rd,
                        10.0 + 90.0 * rnd() as f32,
                        10.0 + 90.0 * rnd() as f32,
                    ]
                });
                pts.push(&DisplayPoint {
                    position_m: p.map(|x| x as f32),
                    normal: nrm,
                    class,
                    confidence: confidence as f32,
                    posteriors: post.to_vec(),
                    observations,
                    reflectance,
                })
                .unwrap();
                areas.push(s * s);
            }
        }
    }
    SyntheticMap {
        points: pts,
        areas_m2: areas,
        cell_m: s,
    }
}

/// The per-class area rows of a map, computed the way `export --report` defines them.
fn area_rows(map: &SyntheticMap) -> (Vec<ClassArea>, f64) {
    let total: f64 = map.areas_m2.iter().sum();
    let rows = CLASSES
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let idx: Vec<usize> = (0..map.points.len())
                .filter(|&i| map.points.class[i] as usize == c)
                .collect();
            let area: f64 = idx.iter().map(|&i| map.areas_m2[i]).sum();
            let conf: f64 = idx
                .iter()
                .map(|&i| map.points.confidence[i] as f64)
                .sum::<f64>()
                / idx.len().max(1) as f64;
            let unc: f64 = idx
                .iter()
                .filter(|&&i| (map.points.confidence[i] as f64) < THRESHOLD)
                .map(|&i| map.areas_m2[i])
                .sum();
            ClassArea {
                class: name.to_string(),
                area_m2: area,
                share: area / total,
                mean_confidence: conf,
                uncertain_area_m2: unc,
            }
        })
        .collect();
    (rows, total)
}

/// A front view (looking along +y) of the map coloured by class, as a PNG.
fn front_picture(map: &SyntheticMap, colours: &[[u8; 3]]) -> Vec<u8> {
    let (w, h) = (480u32, 120u32);
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    for i in 0..map.points.len() {
        let p = map.points.positions_m[i];
        if p[1].abs() > 0.01 && p[2] < 0.25 {
            continue; // flanges are seen edge-on from the front
        }
        let x = (p[0] / 4.0 * w as f32) as i64;
        let y = ((0.3 - p[2]) / 0.6 * h as f32) as i64;
        if (0..w as i64).contains(&x) && (0..h as i64).contains(&y) {
            img.put_pixel(
                x as u32,
                y as u32,
                image::Rgb(colours[map.points.class[i] as usize]),
            );
        }
    }
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    png
}

fn report_data(n: usize) -> ReportData {
    let map = synthetic_map(n);
    let (rows, total) = area_rows(&map);
    let colours = report::palette::class_colours(&CLASSES);
    let region_input: Vec<RegionSurfel> = (0..map.points.len())
        .map(|i| RegionSurfel {
            position_m: map.points.positions_m[i].map(|x| x as f64),
            area_m2: map.areas_m2[i],
            class: map.points.class[i],
            confidence: map.points.confidence[i] as f64,
        })
        .collect();
    let regions = report::uncertain_regions(&region_input, map.cell_m * 1.01, THRESHOLD);
    let picture = front_picture(&map, &colours);
    let shown = report::display_order(map.points.len(), report::DEFAULT_MAX_DISPLAY_POINTS);
    ReportData {
        summary: Summary {
            structure: "synthetic I-beam under a timber deck".into(),
            runs: vec![
                Run {
                    log: "sweep_a.mcap".into(),
                    date: Some("2026-12-01T09:14:00Z".into()),
                    frames_used: 28,
                    frames_dropped: 2,
                },
                Run {
                    log: "sweep_b.mcap".into(),
                    date: Some("2026-12-02T10:02:00Z".into()),
                    frames_used: 30,
                    frames_dropped: 0,
                },
            ],
            surfel_count: map.points.len() as u64,
            observed_area_m2: total,
            cell_size_m: map.cell_m,
            uncertain_threshold: THRESHOLD,
        },
        classes: CLASSES
            .iter()
            .zip(&colours)
            .map(|(n, c)| ClassInfo {
                name: n.to_string(),
                colour: *c,
            })
            .collect(),
        area_rows: rows,
        reflectance_summary: report::reflectance_summary(&map.points, &CLASSES.map(String::from)),
        points: map.points.select(&shown),
        pictures: vec![Picture {
            title: "front — by class".into(),
            png: picture,
        }],
        regions,
        planned_views: vec![PlannedView {
            joint_positions: [("shoulder".to_string(), 0.4), ("elbow".to_string(), -1.1)]
                .into_iter()
                .collect(),
            camera_position_m: [3.8, -0.8, -0.05],
            // optical z along +y (towards the web), optical y down (−z): rotation x by −90°
            camera_quaternion_xyzw: [
                -std::f64::consts::FRAC_1_SQRT_2,
                0.0,
                0.0,
                std::f64::consts::FRAC_1_SQRT_2,
            ],
            expected_gain: 41.5,
            visible_surfels: 5230,
        }],
        provenance: Provenance {
            surfmap_version: env!("CARGO_PKG_VERSION").into(),
            model: Some(ModelInfo {
                feature_kind: "kd".into(),
                classes: CLASSES.map(String::from).to_vec(),
                training_accuracy: Some(0.962),
            }),
            light: Some(LightInfo {
                position_m: [0.05, -0.02, 0.0],
                note: Some("RMS residual 1.8 mm".into()),
            }),
            command_lines: vec!["surfmap report --map synthetic.map --out report.html".into()],
            extra: vec![],
        },
    }
}

/// The Chromium binary: `SURFMAP_CHROMIUM`, else `chromium` on the PATH. Panics (fails the test)
/// when there is none: CI installs it, so a missing browser is an error, never a skip.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("SURFMAP_CHROMIUM") {
        return PathBuf::from(p);
    }
    for name in ["chromium", "chromium-browser"] {
        for dir in std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()) {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!("headless Chromium not found: install it (`apt-get install -y chromium`; .ci/run does) or set SURFMAP_CHROMIUM");
}

struct BrowserRun {
    stdout: String,
    stderr: String,
    wall: Duration,
}

/// Run headless Chromium with software WebGL (SwiftShader) on `url`, killing it after `timeout`.
fn run_chromium(extra: &[String], url: &str, timeout: Duration) -> BrowserRun {
    let profile = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(chromium());
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--enable-logging=stderr",
        "--v=0",
        "--no-first-run",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .args(extra)
    .arg(url)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let start = Instant::now();
    let mut child = cmd.spawn().expect("cannot start chromium");
    let out_pipe = child.stdout.take().unwrap();
    let err_pipe = child.stderr.take().unwrap();
    let out_t = std::thread::spawn(move || std::io::read_to_string(out_pipe).unwrap_or_default());
    let err_t = std::thread::spawn(move || std::io::read_to_string(err_pipe).unwrap_or_default());
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within {timeout:?} on {url}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let wall = start.elapsed();
    BrowserRun {
        stdout: out_t.join().unwrap(),
        stderr: err_t.join().unwrap(),
        wall,
    }
}

fn unescape_html(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// The page's own self-check (JSON in `<pre id="selfcheck">`) from Chromium's `--dump-dom`.
fn self_check(dom: &str) -> serde_json::Value {
    let start = dom
        .find("id=\"selfcheck\"")
        .expect("no #selfcheck element in the dumped DOM");
    let body = &dom[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</pre>").unwrap();
    let text = unescape_html(&body[open..close]);
    assert!(
        !text.is_empty(),
        "the page's script did not write its self-check (it did not run to the end)"
    );
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("self-check is not JSON ({e}): {text}"))
}

fn artifact_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report_browser");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn file_url(p: &Path) -> String {
    format!("file://{}", p.canonicalize().unwrap().display())
}

/// Open `html` in Chromium; return the self-check, after asserting no console error and a drawn canvas.
fn open_and_check(html: &Path, bench: bool) -> (serde_json::Value, BrowserRun) {
    let url = file_url(html) + if bench { "#bench" } else { "" };
    let run = run_chromium(
        &["--window-size=1280,900".into(), "--dump-dom".into()],
        &url,
        Duration::from_secs(240),
    );
    let check = self_check(&run.stdout);
    assert_eq!(
        check["console_errors"], 0,
        "console errors in the page: {}",
        check["errors"]
    );
    let uncaught: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE") && l.contains("Uncaught"))
        .collect();
    assert!(
        uncaught.is_empty(),
        "uncaught errors in Chromium's log: {uncaught:?}"
    );
    assert_eq!(
        check["webgl"], true,
        "WebGL was not available: {}",
        run.stderr
    );
    let drawn = check["canvas_pixels_drawn"].as_f64().unwrap();
    let all = check["canvas_pixels"].as_f64().unwrap();
    assert!(
        all > 0.0 && drawn / all > 0.03,
        "3D canvas looks blank: {drawn} of {all} pixels drawn"
    );
    (check, run)
}

fn screenshot(html: &Path, png: &Path, height: u32) {
    let _ = std::fs::remove_file(png);
    run_chromium(
        &[
            format!("--window-size=1280,{height}"),
            format!("--screenshot={}", png.display()),
        ],
        &file_url(html),
        Duration::from_secs(240),
    );
    let bytes =
        std::fs::read(png).unwrap_or_else(|e| panic!("no screenshot at {}: {e}", png.display()));
    assert!(
        bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
        "screenshot {} looks empty",
        png.display()
    );
    println!("screenshot: {}", png.display());
}

#[test]
fn report_renders_in_chromium_without_errors_and_shows_the_exact_table() {
    let data = report_data(40_000);
    let dir = artifact_dir();
    let html = dir.join("report.html");
    report::write_report(&html, &data).unwrap();
    let (check, _) = open_and_check(&html, false);

    // The table, as the page shows it, is exactly the report's rows (bit-equal f64).
    let table = check["table"].as_array().unwrap();
    assert_eq!(table.len(), data.area_rows.len());
    for (shown, row) in table.iter().zip(&data.area_rows) {
        assert_eq!(shown["class"], row.class.as_str());
        for (key, exact) in [
            ("area_m2", row.area_m2),
            ("share", row.share),
            ("mean_confidence", row.mean_confidence),
            ("uncertain_area_m2", row.uncertain_area_m2),
        ] {
            let v = shown[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{key} missing for {}", row.class));
            // exact equality (0.0 == -0.0: JavaScript writes -0 as 0)
            assert!(
                v == exact,
                "{} {key}: page {v} vs report {exact}",
                row.class
            );
        }
    }
    assert!(check["observed_area_m2"].as_f64().unwrap() == data.summary.observed_area_m2);
    assert_eq!(check["points_displayed"], data.points.len());
    // A click on a drawn point opens its details: one posterior bar per class.
    assert!(
        check["pick"]["picked"].as_i64().unwrap() >= 0,
        "{}",
        check["pick"]
    );
    assert_eq!(check["pick"]["info_shown"], true);
    assert_eq!(check["pick"]["posterior_bars"], CLASSES.len());

    screenshot(&html, &dir.join("report.png"), 2900);
}

#[test]
fn million_surfel_map_opens_decimated_and_orbits() {
    let t = Instant::now();
    let data = report_data(1_000_000);
    assert!(
        data.summary.surfel_count >= 990_000,
        "{}",
        data.summary.surfel_count
    );
    assert_eq!(data.points.len(), report::DEFAULT_MAX_DISPLAY_POINTS);
    let dir = artifact_dir();
    let html = dir.join("report_1m.html");
    report::write_report(&html, &data).unwrap();
    let build = t.elapsed();
    let size = std::fs::metadata(&html).unwrap().len();
    let (check, run) = open_and_check(&html, true);
    let load_ms = check["load_ms"].as_f64().unwrap();
    let orbit_ms = check["orbit_ms_per_frame"].as_f64().unwrap();
    let interactive_ms = check["orbit_interactive_ms_per_frame"].as_f64().unwrap();
    println!(
        "1M-surfel report: {} surfels, {} displayed, file {:.1} MB, build+write {:.2} s, \
         page load to first frame {:.0} ms (decode {:.0} ms), orbit {:.1} ms/frame drawing all (SwiftShader, CPU), \
         {:.1} ms/frame while dragging ({} points), chromium wall {:.2} s",
        data.summary.surfel_count,
        check["points_displayed"],
        size as f64 / 1e6,
        build.as_secs_f64(),
        load_ms,
        check["decode_ms"].as_f64().unwrap(),
        orbit_ms,
        interactive_ms,
        check["orbit_interactive_points"],
        run.wall.as_secs_f64()
    );
    // The table still covers every surfel, not the displayed subset.
    let sum: f64 = data.area_rows.iter().map(|r| r.area_m2).sum();
    assert!((sum - data.summary.observed_area_m2).abs() < 1e-9 * sum);
    assert!(
        size < 16_000_000,
        "report of a 1M-surfel map is {size} bytes"
    );
    // Opens in seconds and orbits at ≥ 20 frames/s even with software (CPU) WebGL.
    assert!(
        load_ms < 10_000.0,
        "1M-surfel report took {load_ms} ms to its first frame"
    );
    assert!(
        interactive_ms < 50.0,
        "orbiting the 1M-surfel report takes {interactive_ms} ms/frame"
    );
    screenshot(&html, &dir.join("report_1m.png"), 1400);
}
