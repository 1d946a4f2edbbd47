//! The HTML report of a real map file, written by the real binary and opened in a real browser
//! (headless Chromium, Debian's `chromium` package, which `.ci/run` installs): no console errors,
//! the WebGL canvas is drawn (non-blank pixels), a click on a point opens its posteriors, and the
//! area table is exactly `surfmap export --report`'s JSON; a screenshot is kept under the target
//! directory. A second test does the same for a map of a million surfels and measures file size,
//! load time and orbit frame time (printed; `cargo test --test report_browser -- --nocapture`).
//!
//! If Chromium is missing these tests FAIL (they never pass silently): install it with
//! `apt-get install chromium`, or point `SURFMAP_CHROMIUM` at a Chromium binary.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::Xorshift64;
use nalgebra::{Isometry3, Point3};
use surfmap::map::{
    Contribution, ContributionValues, FrameId, FrameKeys, FrameRecord, FrameStats, MapConfig,
    RunInfo, SurfelMap, VoxelKey,
};
use surfmap::LightSource;

const CLASSES: [&str; 4] = ["painted", "timber", "rusted", "blasted"];

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_surfmap")
}

/// One surfel of the synthetic structure.
struct TrueSurfel {
    key: u64,
    centre: [f64; 3],
    normal: [f32; 3],
    posteriors: [f64; 4],
    kd: [f32; 3],
}

/// The surfels of an I-beam (web and two flanges, 4 m long) under a timber deck on a grid of
/// `cell` metres: painted steel with two rust patches and a grit-blasted stretch of the flanges,
/// confidence lower near class borders and in a dark corner.
fn structure(cell: f64) -> Vec<TrueSurfel> {
    let length = 4.0f64;
    let mut rng = Xorshift64(0x1234_5678_9abc_def0);
    let mut out: BTreeMap<u64, TrueSurfel> = BTreeMap::new();
    // (plane, v extent): web (x,z) at y=0, flanges (x,y) at z=±0.2, deck (x,y) at z=0.26
    for (plane, ve) in [(0u8, 0.4f64), (1, 0.2), (2, 0.2), (3, 1.0)] {
        let snap = |x: f64| (x / cell).round() * cell;
        let nu = (length / cell).floor() as i64;
        let nv = (ve / cell).floor() as i64;
        for i in 0..nu {
            for j in 0..nv {
                // on the voxel grid (centres at integer multiples of the cell): no gaps, no doubles
                let u = i as f64 * cell;
                let v = (j - nv / 2) as f64 * cell;
                let (p, normal) = match plane {
                    0 => ([u, 0.0, v], [0.0, -1.0, 0.0]),
                    1 => ([u, v, snap(0.2)], [0.0, 0.0, 1.0]),
                    2 => ([u, v, snap(-0.2)], [0.0, 0.0, -1.0]),
                    _ => ([u, v, snap(0.26)], [0.0, 0.0, -1.0]),
                };
                let (class, edge) = match plane {
                    3 => (1usize, 1.0),
                    1 | 2 if (1.2..2.0).contains(&u) => (3, (u - 1.2).min(2.0 - u)),
                    1 | 2 => (0, (u - 1.2).abs().min((u - 2.0).abs())),
                    _ => {
                        let d1 = ((u - 0.8).powi(2) + v.powi(2)).sqrt() - 0.12;
                        let d2 = ((u - 2.9).powi(2) + (v - 0.05).powi(2)).sqrt() - 0.09;
                        let d = d1.min(d2);
                        (if d < 0.0 { 2 } else { 0 }, d.abs())
                    }
                };
                let dark_corner = plane == 0 && u > 3.6 && v < -0.1;
                let confidence = if edge < 0.03 || dark_corner {
                    0.38 + 0.3 * rng.uniform()
                } else {
                    0.93 + 0.065 * rng.uniform()
                };
                let mut shares = [
                    rng.uniform() + 0.05,
                    rng.uniform() + 0.05,
                    rng.uniform() + 0.05,
                ];
                let total: f64 = shares.iter().sum();
                shares
                    .iter_mut()
                    .for_each(|x| *x *= (1.0 - confidence) / total);
                let mut posteriors = [0.0; 4];
                let mut k = 0;
                for (c, slot) in posteriors.iter_mut().enumerate() {
                    if c == class {
                        *slot = confidence;
                    } else {
                        *slot = shares[k];
                        k += 1;
                    }
                }
                let base = [
                    [0.2f32, 0.25, 0.45],
                    [0.45, 0.3, 0.2],
                    [0.5, 0.3, 0.1],
                    [0.4, 0.4, 0.42],
                ][class];
                let key = VoxelKey::of(&Point3::from(p), cell).unwrap();
                let c = key.centre(cell);
                out.entry(key.pack()).or_insert(TrueSurfel {
                    key: key.pack(),
                    centre: [c.x, c.y, c.z],
                    normal,
                    posteriors,
                    kd: base.map(|b| b * (0.9 + 0.2 * rng.uniform() as f32)),
                });
            }
        }
    }
    out.into_values().collect()
}

/// A map of the synthetic structure with about `n` surfels, fused from two runs of `frames / 2`
/// frames each: every frame sees a pseudo-random 60 % of the surfels (each surfel at least once) and
/// brings an equal share of its log-posterior, so the fused posterior is the designed one.
fn synthetic_map(n: usize, frames: usize) -> SurfelMap {
    let cell = (4.0 * (0.4 + 2.0 * 0.2 + 1.0) / n as f64).sqrt();
    let surfels = structure(cell);
    let config = MapConfig {
        cell_size_m: cell,
        ..MapConfig::default()
    };
    let mut map = SurfelMap::new(config, CLASSES.map(String::from).to_vec()).unwrap();
    let mut rng = Xorshift64(99);
    let seen: Vec<Vec<bool>> = surfels
        .iter()
        .map(|_| {
            let mut s: Vec<bool> = (0..frames).map(|_| rng.uniform() < 0.6).collect();
            if !s.iter().any(|&b| b) {
                s[(rng.uniform() * frames as f64) as usize] = true;
            }
            s
        })
        .collect();
    for f in 0..frames {
        let run = if f < 3 {
            "sweep_a.mcap"
        } else {
            "sweep_b.mcap"
        };
        let mut rec = FrameRecord {
            id: FrameId::new(run, 1_000_000_000 * f as i64),
            camera_to_base: Isometry3::identity(),
            light: LightSource::at(0.0, 0.0, 0.0),
            stats: FrameStats {
                pixels_total: 307_200,
                pixels_classified: 300_000,
                pixels_fused: 290_000,
            },
            keys: Default::default(),
            contributions: Vec::new(),
            log_likelihood: Vec::new(),
        };
        let mut keys = Vec::new();
        for (s, seen_by) in surfels.iter().zip(&seen) {
            if !seen_by[f] {
                continue;
            }
            let share = seen_by.iter().filter(|&&b| b).count() as f64;
            keys.push(s.key);
            let values = ContributionValues {
                weight: 1.0,
                pixels: 4,
                position_m: s.centre,
                normal: s.normal.map(f64::from),
                kd: s.kd,
                kd_weight: 1.0,
                best_cos_incidence: 0.9,
                best_distance_m: 0.6,
                intensity: s.kd,
            };
            rec.contributions.push(Contribution::quantise(
                &values,
                VoxelKey::unpack(s.key),
                cell,
            ));
            rec.log_likelihood
                .extend(s.posteriors.iter().map(|p| (p.ln() / share) as f32));
        }
        rec.keys = FrameKeys::new(keys).unwrap();
        map.add_frame(rec).unwrap();
    }
    for (run, date, dropped) in [
        ("sweep_a.mcap", "2026-12-01T09:14:00Z", 2u32),
        ("sweep_b.mcap", "2026-12-02T10:02:00Z", 0),
    ] {
        let provenance: BTreeMap<String, String> = [
            ("date", date.to_string()),
            ("model_feature", "kd".to_string()),
            ("training_accuracy", "0.962".to_string()),
            ("light_position_m", "[0.05, -0.02, 0.0]".to_string()),
            ("command", format!("surfmap fuse --log {run} --robot ur5e.urdf --camera-frame camera_optical --model model.json --light light.json --out {run}.map")),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        map.set_run_info(RunInfo {
            source: run.into(),
            frames_used: (frames / 2) as u32,
            frames_dropped: if dropped > 0 {
                [("no depth".to_string(), dropped)].into()
            } else {
                BTreeMap::new()
            },
            provenance,
        });
    }
    map
}

fn run_ok(args: &[&str]) -> String {
    let out = Command::new(bin()).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "surfmap {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Write the map, `export --report` it and `report` it; returns (html, export JSON, report stdout).
fn map_report(
    dir: &Path,
    name: &str,
    n: usize,
    frames: usize,
    views: bool,
) -> (PathBuf, serde_json::Value, String) {
    let map_path = dir.join(format!("{name}.map"));
    let t = Instant::now();
    let map = synthetic_map(n, frames);
    map.write(&map_path).unwrap();
    println!(
        "{name}: {} surfels, map written in {:.2} s",
        map.len(),
        t.elapsed().as_secs_f64()
    );
    let json = dir.join(format!("{name}_areas.json"));
    run_ok(&[
        "export",
        "--map",
        map_path.to_str().unwrap(),
        "--report",
        json.to_str().unwrap(),
    ]);
    let export: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let html = dir.join(format!("{name}.html"));
    let mut args = vec![
        "report",
        "--map",
        map_path.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
    ];
    let views_path = dir.join(format!("{name}_views.json"));
    if views {
        std::fs::write(&views_path, VIEWS).unwrap();
        args.extend(["--views", views_path.to_str().unwrap()]);
    }
    let stdout = run_ok(&args);
    (html, export, stdout)
}

/// Two planned views in the planner's format: cameras 0.8 m in front of the web looking at it.
const VIEWS: &str = r#"[
 {"joint_positions":{"shoulder_pan":0.4,"shoulder_lift":-1.1,"elbow":1.6},
  "camera_pose":{"position":[3.75,-0.8,-0.05],"quaternion_xyzw":[-0.7071067811865476,0,0,0.7071067811865476]},
  "expected_gain":41.5,"visible_surfels":5230},
 {"joint_positions":{"shoulder_pan":0.1,"shoulder_lift":-1.0,"elbow":1.5},
  "camera_pose":{"position":[0.8,-0.8,0.0],"quaternion_xyzw":[-0.7071067811865476,0,0,0.7071067811865476]},
  "expected_gain":17.25,"visible_surfels":4810}
]"#;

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

/// The page's table equals the export's JSON exactly (f64 equality; JavaScript writes −0 as 0).
fn assert_table_matches_export(check: &serde_json::Value, export: &serde_json::Value) {
    let table = check["table"].as_array().unwrap();
    let classes = export["classes"].as_array().unwrap();
    assert_eq!(table.len(), classes.len());
    for (shown, row) in table.iter().zip(classes) {
        assert_eq!(shown["class"], row["class"]);
        for key in ["area_m2", "share", "mean_confidence", "uncertain_area_m2"] {
            let page = shown[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{key} missing on the page"));
            let json = row[key].as_f64().unwrap();
            assert!(
                page == json,
                "{} {key}: page {page} vs export {json}",
                row["class"]
            );
        }
    }
    assert!(
        check["observed_area_m2"].as_f64().unwrap() == export["observed_area_m2"].as_f64().unwrap()
    );
}

#[test]
fn report_of_a_map_renders_in_chromium_and_shows_the_export_table_exactly() {
    let dir = artifact_dir();
    let (html, export, stdout) = map_report(&dir, "report", 40_000, 6, true);
    println!("{stdout}");
    let (check, _) = open_and_check(&html, false);
    assert_table_matches_export(&check, &export);
    let total = export["surfels"].as_u64().unwrap();
    assert_eq!(check["points_total"].as_u64().unwrap(), total);
    assert_eq!(
        check["points_displayed"].as_u64().unwrap(),
        total.min(200_000)
    );
    // A click on a drawn point opens its details: one posterior bar per class.
    assert!(
        check["pick"]["picked"].as_i64().unwrap() >= 0,
        "{}",
        check["pick"]
    );
    assert_eq!(check["pick"]["info_shown"], true);
    assert_eq!(check["pick"]["posterior_bars"], CLASSES.len());
    // The page lists the planned views and the uncertain regions.
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(text.contains("id=\"views-table\"") && text.contains("data-view=\"1\""));
    assert!(text.contains("id=\"regions-table\"") && text.contains("data-region=\"0\""));
    assert!(
        !text.contains("src=\"http") && !text.contains("href=\"http"),
        "the page must not load anything"
    );
    screenshot(&html, &dir.join("report.png"), 3400);
}

#[test]
fn million_surfel_map_opens_decimated_and_orbits() {
    let dir = artifact_dir();
    let t = Instant::now();
    let (html, export, stdout) = map_report(&dir, "report_1m", 1_060_000, 2, false);
    println!("{stdout}");
    let surfels = export["surfels"].as_u64().unwrap();
    assert!(surfels >= 1_000_000, "{surfels}");
    let size = std::fs::metadata(&html).unwrap().len();
    let (check, run) = open_and_check(&html, true);
    assert_table_matches_export(&check, &export);
    assert_eq!(check["points_displayed"], 200_000);
    let load_ms = check["load_ms"].as_f64().unwrap();
    let orbit_ms = check["orbit_ms_per_frame"].as_f64().unwrap();
    let interactive_ms = check["orbit_interactive_ms_per_frame"].as_f64().unwrap();
    println!(
        "1M-surfel report: {surfels} surfels, {} drawn, file {:.1} MB, map+export+report {:.1} s, \
         page load to first frame {:.0} ms (decode {:.0} ms), orbit {:.1} ms/frame drawing all \
         (SwiftShader, CPU), {:.1} ms/frame while dragging ({} points), chromium wall {:.2} s",
        check["points_displayed"],
        size as f64 / 1e6,
        t.elapsed().as_secs_f64(),
        load_ms,
        check["decode_ms"].as_f64().unwrap(),
        orbit_ms,
        interactive_ms,
        check["orbit_interactive_points"],
        run.wall.as_secs_f64()
    );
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
