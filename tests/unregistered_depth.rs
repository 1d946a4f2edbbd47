//! Depth that is not registered to colour (a RealSense D435 run without `align_depth`: depth in
//! `camera_depth_optical_frame`, 15 mm beside colour, other intrinsics), through the real binary
//! on real MCAP files:
//! - `simulate sweep --depth-camera d435` writes such a log; the reader registers its depth back
//!   to colour, close to the depth the colour camera itself renders (noise-free sweeps compared
//!   pixel by pixel), and `fuse` + `evaluate` of it give the registered sweep's map within the
//!   measured bounds, while `--assume-registered` (the old behaviour) does not;
//! - a log whose depth frame differs from colour but has no depth camera info, or no tf between
//!   the frames, drops every frame as `unregistered_depth` (`log info`), and `fuse` fails with
//!   one line naming the file and what is missing, exit 2, no map written;
//! - `--assume-registered` fuses such a log exactly as the same log with depth in the colour
//!   frame is fused (the behaviour before registration).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{fuse_args, images, joints_at, model_and_light, run_surfmap, succeeds, surfmap_1, T0};
use surfmap::frame::{CameraIntrinsics, RegistrationModel};
use surfmap::log::header::Time;
use surfmap::log::tf::TransformStampedMsg;
use surfmap::log::{read_frames, DepthEncoding, LogWriter, SyncOptions, Topics};
use surfmap::map::SurfelMap;

const COLOR_FRAME: &str = "camera_color_optical_frame";
const DEPTH_FRAME: &str = "camera_depth_optical_frame";
/// The sweeps' camera: 320×240 at f = 262.5 px (the default 640×480 camera's field of view).
const SWEEP_CAMERA: [&str; 6] = ["--width", "320", "--height", "240", "--focal-px", "262.5"];

/// The same field of view at half the size: 160×120 at f = 131.25 px.
const SMALL_CAMERA: [&str; 6] = ["--width", "160", "--height", "120", "--focal-px", "131.25"];

/// A small sweep of the bridge channel (4 views), `extra` options added.
fn sweep(out: &Path, extra: &[&str]) {
    sweep_with(out, &SWEEP_CAMERA, extra)
}

/// [`sweep`] with another camera.
fn sweep_with(out: &Path, camera: &[&str], extra: &[&str]) {
    let mut c = common::surfmap();
    c.args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
        .args(["--structure", "maps/bridge_channel.json", "--out"])
        .arg(out)
        .args(["--columns", "4", "--rows", "1", "--seed", "3"])
        .args(camera)
        .args(extra);
    succeeds(&mut c);
}

/// A K_d model trained by the real binary on four simulated single-material frames of the
/// sweeps' camera (every 6th pixel).
fn train_model(dir: &Path) -> (String, String) {
    common::train_simulated_model(dir, &SWEEP_CAMERA, 6)
}

/// Point accuracy per surfel and median geometric error (mm) of `log` fused with `model`.
fn fuse_and_evaluate(log: &Path, model: &str, light: &str, extra: &[&str]) -> (f64, f64, String) {
    let map = log.with_extension("surfmap");
    let eval = log.with_extension("evaluation.json");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (log_s, map_s) = (s(log), s(&map));
    let mut args = fuse_args(&log_s, model, light, &map_s);
    args.extend(extra);
    let printed = surfmap_1(&args);
    surfmap_1(&[
        "evaluate",
        "--map",
        &map_s,
        "--truth",
        "maps/bridge_channel.json",
        "--json",
        &s(&eval),
    ]);
    let e: serde_json::Value = surfmap::atomic::read_json(&eval).unwrap();
    (
        e["point_accuracy"].as_f64().unwrap(),
        e["median_geometric_error_m"].as_f64().unwrap() * 1e3,
        printed,
    )
}

#[test]
fn an_unregistered_sweep_fuses_to_the_registered_sweeps_map() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = train_model(dir.path());
    let (registered, d435) = (dir.path().join("reg.mcap"), dir.path().join("d435.mcap"));
    sweep(&registered, &[]);
    sweep(&d435, &["--depth-camera", "d435"]);
    let info = common::succeeds_json(common::surfmap().args(["log", "info", "--json"]).arg(&d435));
    assert_eq!(info["depth_frame_ids"][0], DEPTH_FRAME, "{info}");
    assert_eq!(info["color_frame_ids"][0], COLOR_FRAME, "{info}");
    assert_eq!(info["dropped_frames"], 0, "{info}");
    let frames = info["synchronised_frames"].as_u64().unwrap();
    assert!(frames >= 3, "{info}");
    assert_eq!(info["registered_depth_frames"], frames, "{info}");
    assert_eq!(info["depth_camera_infos"], info["color_images"], "{info}");

    let (acc_r, geo_r, _) = fuse_and_evaluate(&registered, &model, &light, &[]);
    let (acc_u, geo_u, said) = fuse_and_evaluate(&d435, &model, &light, &[]);
    assert!(
        said.contains(&format!(
            "depth registered to colour (depth camera info on /camera/depth/camera_info, tf) in {frames} frames, mesh model (--depth-registration)"
        )),
        "{said}"
    );
    let patch = dir.path().join("patch.mcap");
    std::fs::copy(&d435, &patch).unwrap();
    let (acc_p, geo_p, said) =
        fuse_and_evaluate(&patch, &model, &light, &["--depth-registration", "patch"]);
    assert!(
        said.contains(", patch model (--depth-registration)"),
        "{said}"
    );
    let assumed = dir.path().join("assumed.mcap");
    std::fs::copy(&d435, &assumed).unwrap();
    let (acc_a, geo_a, _) = fuse_and_evaluate(&assumed, &model, &light, &["--assume-registered"]);
    eprintln!(
        "registered sweep: accuracy {:.2} %, median geometric error {geo_r:.3} mm; \
         d435 sweep registered by the reader, mesh: {:.2} %, {geo_u:.3} mm; \
         patch: {:.2} %, {geo_p:.3} mm; \
         d435 sweep fused as if registered: {:.2} %, {geo_a:.3} mm",
        100.0 * acc_r,
        100.0 * acc_u,
        100.0 * acc_p,
        100.0 * acc_a
    );
    // measured: 97.71 % and 0.983 mm registered; registered by the reader 97.91 % and
    // 0.600 mm as a mesh, 97.69 % and 1.000 mm as patches. The mesh's geometry is better than
    // the registered sweep's: each colour pixel interpolates between depth pixels (the depth
    // camera has 0.7 × the focal length) instead of taking one pixel's noise and 1 mm step.
    assert!((acc_u - acc_r).abs() <= 0.005, "{acc_u} vs {acc_r}");
    assert!(geo_u <= geo_r + 0.05, "{geo_u} vs {geo_r} mm");
    assert!((acc_p - acc_r).abs() <= 0.005, "{acc_p} vs {acc_r}");
    assert!((geo_p - geo_r).abs() <= 0.1, "{geo_p} vs {geo_r} mm");
    assert!(geo_u < geo_p - 0.2, "mesh {geo_u} mm vs patches {geo_p} mm");
    // fusing the offset depth of other intrinsics as if registered is far off (measured
    // 74.39 %, 5.41 mm): the test can tell
    assert!(acc_a < acc_r - 0.1, "{acc_a} vs {acc_r}");
    assert!(geo_a > 4.0 * geo_r, "{geo_a} vs {geo_r} mm");
}

/// The pixel comparison of a noise-free sweep's registered depth with the depth the colour
/// camera itself renders.
#[derive(Debug)]
struct PixelComparison {
    /// Pixels with depth in both.
    both: usize,
    /// Pixels with depth only in the colour camera's render (lost by the registration).
    only_colour: usize,
    /// Pixels with depth only in the registered image.
    only_registered: usize,
    /// Median |Δz|, mm.
    median_mm: f32,
    /// 95th percentile of |Δz|, mm.
    p95_mm: f32,
    /// Share of the pixels with depth in both that are more than 5 mm off.
    over_5mm: f64,
}

impl PixelComparison {
    /// Share of the colour camera's depth pixels the registration leaves without depth.
    fn lost(&self) -> f64 {
        self.only_colour as f64 / (self.both + self.only_colour) as f64
    }
}

/// Noise-free sweeps of `camera` registered and with a D435-like depth camera, the latter read
/// with each model, compared pixel by pixel with the former.
fn compare_pixels(
    dir: &Path,
    camera: &[&str],
    models: &[RegistrationModel],
) -> Vec<PixelComparison> {
    let (registered, d435) = (dir.join("reg.mcap"), dir.join("d435.mcap"));
    sweep_with(&registered, camera, &["--no-noise"]);
    sweep_with(&d435, camera, &["--no-noise", "--depth-camera", "d435"]);
    let (a, _) = read_frames(&registered, &Topics::default(), &SyncOptions::default()).unwrap();
    models
        .iter()
        .map(|&model| {
            let options = SyncOptions {
                depth_registration: model,
                ..SyncOptions::default()
            };
            let (b, plan) = read_frames(&d435, &Topics::default(), &options).unwrap();
            assert_eq!(a.len(), b.len());
            assert_eq!(plan.registered_depth_frames(), b.len());
            let (mut both, mut only_colour, mut only_registered) = (0usize, 0usize, 0usize);
            let mut errors_mm = Vec::new();
            for (fa, fb) in a.iter().zip(&b) {
                assert_eq!(fa.frame.rgb, fb.frame.rgb);
                assert_eq!(
                    (fb.frame.depth.width, fb.frame.depth.height),
                    (fa.frame.depth.width, fa.frame.depth.height),
                    "registered to the colour size"
                );
                for (&za, &zb) in fa.frame.depth.data.iter().zip(&fb.frame.depth.data) {
                    match (za > 0.0, zb > 0.0) {
                        (true, true) => {
                            both += 1;
                            errors_mm.push(((zb - za) * 1e3).abs());
                        }
                        (true, false) => only_colour += 1,
                        (false, true) => only_registered += 1,
                        _ => {}
                    }
                }
            }
            errors_mm.sort_by(f32::total_cmp);
            let over = errors_mm.iter().filter(|&&e| e > 5.0).count();
            let c = PixelComparison {
                both,
                only_colour,
                only_registered,
                median_mm: errors_mm[errors_mm.len() / 2],
                p95_mm: errors_mm[errors_mm.len() * 95 / 100],
                over_5mm: over as f64 / both as f64,
            };
            eprintln!(
                "{} {model}: {} frames, {both} px with depth in both, {only_colour} only in the \
                 colour camera's render ({:.2} %), {only_registered} only registered; |Δz| median \
                 {:.3} mm, p95 {:.3} mm, {over} px ({:.2} %) off by more than 5 mm",
                camera[1..4].join("x").replace("x--height", ""),
                a.len(),
                100.0 * c.lost(),
                c.median_mm,
                c.p95_mm,
                100.0 * c.over_5mm
            );
            c
        })
        .collect()
}

#[test]
fn registered_depth_is_the_colour_cameras_depth() {
    let models = [RegistrationModel::Mesh, RegistrationModel::FrontoParallel];
    for (camera, name) in [(&SWEEP_CAMERA, "320x240"), (&SMALL_CAMERA, "160x120")] {
        let dir = tempfile::tempdir().unwrap();
        let got = compare_pixels(dir.path(), camera, &models);
        let (mesh, patch) = (&got[0], &got[1]);
        // Measured (noise-free, 4 views), mesh / patch:
        //   320×240: median 0.087 / 0 mm, p95 0.765 / 4 mm, > 5 mm off 0.19 / 2.69 %, lost
        //            0.14 / 0.26 %, only registered 145 / 145 px of 250 261;
        //   160×120: median 0.158 / 0 mm, p95 1.231 / 8 mm, > 5 mm off 0.81 / 10.12 %, lost
        //            0.10 / 0.43 %, only registered 391 / 391 px of 62 584.
        // The colour camera's own depth is in whole millimetres, the mesh's is not: its median
        // is the rounding, not an error of the model. The patches are off by up to ½ depth
        // pixel × tan(incidence) on oblique faces (and scale with the depth pixel's size);
        // what remains of the mesh's is at depth edges and convex corners (a triangle across a
        // corner cuts it) and the border patches. "Only registered" are the border patches
        // (the mesh alone writes none) reaching past a face's edge.
        let (median, p95, over, lost) = match name {
            "320x240" => ([0.15, 0.5], [1.0, 4.001], [0.0025, 0.03], [0.002, 0.003]),
            _ => ([0.25, 0.5], [1.5, 8.001], [0.01, 0.11], [0.0015, 0.005]),
        };
        for (k, c) in [mesh, patch].into_iter().enumerate() {
            let which = ["mesh", "patch"][k];
            assert!(c.median_mm <= median[k], "{name} {which}: {c:?}");
            assert!(c.p95_mm <= p95[k], "{name} {which}: {c:?}"); // whole mm in f32
            assert!(c.over_5mm <= over[k], "{name} {which}: {c:?}");
            assert!(c.lost() <= lost[k], "{name} {which}: {c:?}");
            assert!(
                (c.only_registered as f64) < 0.007 * c.both as f64,
                "{name} {which}: {c:?}"
            );
        }
        assert!(mesh.over_5mm < patch.over_5mm / 10.0, "{name}: {got:?}");
    }
}

/// A log of `n` frames, the arm still, colour in the colour frame and depth in `depth_frame`;
/// with a depth camera info (same intrinsics as colour) and with the static colour → depth
/// transform (15 mm along x) when asked.
fn write_log(path: &Path, n: usize, depth_frame: &str, depth_info: bool, tf: bool) {
    write_log_on(path, &Topics::default(), n, depth_frame, depth_info, tf)
}

/// [`write_log`] on `topics` (e.g. a robot's namespaced tf).
fn write_log_on(
    path: &Path,
    topics: &Topics,
    n: usize,
    depth_frame: &str,
    depth_info: bool,
    tf: bool,
) {
    let (w, h) = (32, 24);
    let mut wr = LogWriter::create(path, topics).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 0.8 * w as f64);
    if tf {
        wr.write_tf(
            T0,
            vec![TransformStampedMsg::new(
                COLOR_FRAME,
                depth_frame,
                &nalgebra::Isometry3::translation(0.015, 0.0, 0.0),
                Time::from_nanos(T0),
            )],
            true,
        )
        .unwrap();
    }
    for step in 0..(n * 50 + 1) {
        let t = T0 + step as i64 * 20_000_000;
        wr.write_joint_state(t, &joints_at(0.5)).unwrap();
    }
    for k in 0..n {
        let t = T0 + (k as i64) * 1_000_000_000 + 500_000_000;
        let (rgb, d, _) = images(k, w, h);
        wr.write_camera_info(t, &cam, COLOR_FRAME).unwrap();
        if depth_info {
            wr.write_camera_info_on("/camera/depth/camera_info", t, &cam, depth_frame)
                .unwrap();
        }
        wr.write_color(t, &rgb, COLOR_FRAME).unwrap();
        wr.write_depth(t, &d, DepthEncoding::Millimetres16, depth_frame)
            .unwrap();
    }
    wr.finish().unwrap();
}

fn log_info_json(log: &Path, extra: &[&str]) -> serde_json::Value {
    common::succeeds_json(
        common::surfmap()
            .args(["log", "info", "--json"])
            .arg(log)
            .args(extra),
    )
}

#[test]
fn depth_without_camera_info_or_tf_is_dropped_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let (model, light) = (model.to_str().unwrap(), light.to_str().unwrap());
    let out = dir.path().join("out.surfmap");
    for (name, depth_info, tf, missing, says) in [
        (
            "no_info.mcap",
            false,
            true,
            "depth_camera_info",
            "the log has no depth camera info on '/camera/depth/camera_info' (--depth-camera-info-topic) to register depth to colour",
        ),
        (
            "no_tf.mcap",
            true,
            false,
            "transform",
            "tf ('/tf', '/tf_static') has no transform between them (--tf-topic, --tf-static-topic) to register depth to colour",
        ),
    ] {
        let log = dir.path().join(name);
        write_log(&log, 3, DEPTH_FRAME, depth_info, tf);
        let info = log_info_json(&log, &[]);
        assert_eq!(info["synchronised_frames"], 0, "{info}");
        assert_eq!(info["dropped_by_reason"]["unregistered_depth"], 3, "{info}");
        assert_eq!(info["dropped"][0]["missing"], missing, "{info}");
        assert_eq!(info["dropped"][0]["depth_frame"], DEPTH_FRAME, "{info}");
        let text = String::from_utf8(
            succeeds(common::surfmap().args(["log", "info"]).arg(&log)).stdout,
        )
        .unwrap();
        assert!(
            text.contains("dropped frames: 3 (unregistered_depth: 3)"),
            "{text}"
        );
        assert!(
            text.contains(&format!(
                "image frames: colour '{COLOR_FRAME}', depth '{DEPTH_FRAME}'"
            )),
            "{text}"
        );
        let (code, err) = run_surfmap(&fuse_args(
            log.to_str().unwrap(),
            model,
            light,
            out.to_str().unwrap(),
        ));
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(log.to_str().unwrap()), "names the file: {err}");
        assert!(
            err.contains(&format!(
                "the depth images are in frame '{DEPTH_FRAME}', the colour images in '{COLOR_FRAME}'"
            )) && err.contains(says)
                && err.contains("--assume-registered"),
            "{err}"
        );
        assert!(!out.exists(), "no map may be written");
    }
    // with both, the frames are registered and fused
    let log = dir.path().join("both.mcap");
    write_log(&log, 3, DEPTH_FRAME, true, true);
    let info = log_info_json(&log, &[]);
    assert_eq!(info["registered_depth_frames"], 3, "{info}");
    // the override: log info keeps every frame, unregistered
    let no_info = dir.path().join("no_info.mcap");
    let info = log_info_json(&no_info, &["--assume-registered"]);
    assert_eq!(info["synchronised_frames"], 3, "{info}");
    assert_eq!(info["registered_depth_frames"], 0, "{info}");
}

#[test]
fn assume_registered_fuses_as_before_registration() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let (model, light) = (model.to_str().unwrap(), light.to_str().unwrap());
    // the same images, depth labelled with the depth frame (no info, no tf) or the colour frame
    let (other, same) = (dir.path().join("other.mcap"), dir.path().join("same.mcap"));
    write_log(&other, 3, DEPTH_FRAME, false, false);
    write_log(&same, 3, COLOR_FRAME, false, false);
    let map = |log: &Path, extra: &[&str]| -> PathBuf {
        let out = log.with_extension("surfmap");
        let mut args = fuse_args(log.to_str().unwrap(), model, light, out.to_str().unwrap());
        args.extend(extra);
        succeeds(
            Command::new(env!("CARGO_BIN_EXE_surfmap"))
                .args(&args)
                .env("RAYON_NUM_THREADS", "1"),
        );
        out
    };
    let (a, b) = (
        SurfelMap::read(&map(&other, &["--assume-registered"])).unwrap(),
        SurfelMap::read(&map(&same, &[])).unwrap(),
    );
    assert!(!a.is_empty(), "nothing fused");
    assert_eq!(a.len(), b.len());
    assert_eq!(a.frames().len(), b.frames().len());
    for (i, j) in a.sorted_indices().into_iter().zip(b.sorted_indices()) {
        assert_eq!(a.surfels()[i].key, b.surfels()[j].key);
        assert_eq!(a.log_belief(i), b.log_belief(j), "surfel {i}");
    }
}

#[test]
fn tf_on_other_topics_is_read_with_the_tf_topic_options() {
    // A robot's namespaced tf (`/robot1/tf_static`): `fuse` and `log info` find the depth
    // camera's transform only when told the topic, as they find every other topic.
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let (model, light) = (model.to_str().unwrap(), light.to_str().unwrap());
    let topics = Topics {
        tf: "/robot1/tf".into(),
        tf_static: "/robot1/tf_static".into(),
        ..Topics::default()
    };
    let log = dir.path().join("ns.mcap");
    write_log_on(&log, &topics, 3, DEPTH_FRAME, true, true);
    let out = dir.path().join("out.surfmap");
    let (code, err) = run_surfmap(&fuse_args(
        log.to_str().unwrap(),
        model,
        light,
        out.to_str().unwrap(),
    ));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("tf ('/tf', '/tf_static') has no transform between them")
            && err.contains("--tf-static-topic"),
        "{err}"
    );
    assert!(!out.exists(), "no map may be written");
    let flags = [
        "--tf-topic",
        "/robot1/tf",
        "--tf-static-topic",
        "/robot1/tf_static",
    ];
    let info = log_info_json(&log, &flags);
    assert_eq!(info["registered_depth_frames"], 3, "{info}");
    let mut args = fuse_args(log.to_str().unwrap(), model, light, out.to_str().unwrap());
    args.extend(flags);
    args.extend(["--run-name", "run"]);
    let said = surfmap_1(&args);
    assert!(said.contains("depth registered to colour"), "{said}");
    let map = SurfelMap::read(&out).unwrap();
    assert_eq!(map.frames().len(), 3);
    // the same images with tf on the default topics fuse to the same map
    let plain = dir.path().join("plain.mcap");
    write_log(&plain, 3, DEPTH_FRAME, true, true);
    let plain_out = dir.path().join("plain.surfmap");
    let mut args = fuse_args(
        plain.to_str().unwrap(),
        model,
        light,
        plain_out.to_str().unwrap(),
    );
    args.extend(["--run-name", "run"]);
    surfmap_1(&args);
    assert!(!map.is_empty());
    common::assert_same_map(&map, &SurfelMap::read(&plain_out).unwrap(), "namespaced tf");
}
