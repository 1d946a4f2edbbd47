//! Logs with image_transport's compressed topics, through the real binary: a simulated sweep
//! written raw and written with PNG colour + compressedDepth PNG depth fuses to the same map
//! (PNG is lossless: every surfel's belief bit for bit); a JPEG sweep fuses and `surfmap log`
//! and `surfmap fuse` name the compressed topics, the fallback from the default raw topics and
//! the JPEG caveat; hand-made logs with RVL and 32FC1 inverse-depth compressedDepth, and a 16UC1
//! depth topic in the plain "compressed" transport's PNG, read back as written.

mod common;

use std::path::Path;
use std::process::Command;

use common::{
    fuse_args, images, model_and_light, succeeds, succeeds_json, surfmap, SMALL_CAMERA, T0,
};
use surfmap::frame::CameraIntrinsics;
use surfmap::log::compressed_depth::{DepthCodec, InverseDepthQuantisation};
use surfmap::log::{read_frames, DepthEncoding, LogWriter, SyncOptions, Topics};
use surfmap::map::SurfelMap;

/// A small sweep of the bridge channel written with `--image-transport transport`.
fn sweep(out: &Path, transport: &[&str]) {
    let mut c = surfmap();
    c.args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
        .args(["--structure", "maps/bridge_channel.json", "--out"])
        .arg(out)
        .args(["--columns", "3", "--rows", "1"])
        .args(SMALL_CAMERA)
        .args(["--seed", "7", "--image-transport"])
        .args(transport);
    succeeds(&mut c);
}

fn fuse(log: &Path, model: &Path, light: &Path, out: &Path) -> String {
    let args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    // one thread: the classifier's lookup-grid cache then fills in the same order in both runs
    let out = succeeds(
        Command::new(env!("CARGO_BIN_EXE_surfmap"))
            .args(&args)
            .env("RAYON_NUM_THREADS", "1"),
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn png_sweep_fuses_to_the_raw_sweeps_map() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let (raw, png) = (dir.path().join("raw.mcap"), dir.path().join("png.mcap"));
    sweep(&raw, &["raw"]);
    sweep(&png, &["png"]);
    // the topics image_transport names, with CompressedImage schemas
    let info = succeeds_json(surfmap().args(["log", "info", "--json", png.to_str().unwrap()]));
    let topic = |name: &str| {
        info["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == name)
            .unwrap_or_else(|| panic!("no {name} in {info}"))
            .clone()
    };
    for name in [
        "/camera/color/image_raw/compressed",
        "/camera/depth/image_raw/compressedDepth",
    ] {
        assert_eq!(topic(name)["schema"], "sensor_msgs/msg/CompressedImage");
    }
    assert_eq!(
        info["color_source"]["formats"][0],
        "rgb8; png compressed bgr8"
    );
    assert_eq!(
        info["depth_source"]["formats"][0],
        "16UC1; compressedDepth png"
    );
    assert_eq!(
        info["color_source"]["fallback_from"],
        "/camera/color/image_raw"
    );
    assert_eq!(info["color_source"]["lossy"], false);
    assert_eq!(info["dropped_frames"], 0);
    assert!(info["synchronised_frames"].as_u64().unwrap() >= 2, "{info}");

    let (map_raw, map_png) = (dir.path().join("raw.map"), dir.path().join("png.map"));
    fuse(&raw, &model, &light, &map_raw);
    let said = fuse(&png, &model, &light, &map_png);
    assert!(
        said.contains("colour: /camera/color/image_raw/compressed (sensor_msgs/msg/CompressedImage, 'rgb8; png compressed bgr8'); the log has no message on '/camera/color/image_raw'"),
        "{said}"
    );
    assert!(!said.contains("lossy"), "{said}");
    let (a, b) = (
        SurfelMap::read(&map_raw).unwrap(),
        SurfelMap::read(&map_png).unwrap(),
    );
    assert!(a.len() > 100, "{} surfels", a.len());
    assert_eq!(a.len(), b.len());
    assert_eq!(a.frames().len(), b.frames().len());
    for (i, j) in a.sorted_indices().into_iter().zip(b.sorted_indices()) {
        assert_eq!(a.surfels()[i].key, b.surfels()[j].key);
        assert_eq!(a.log_belief(i), b.log_belief(j), "surfel {i}");
    }
}

#[test]
fn jpeg_sweep_fuses_and_the_reports_name_the_compressed_topics() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let log = dir.path().join("jpeg.mcap");
    sweep(&log, &["jpeg", "--jpeg-quality", "80"]);
    let out = succeeds(surfmap().args(["log", "info", log.to_str().unwrap()]));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("colour: /camera/color/image_raw/compressed (sensor_msgs/msg/CompressedImage, 'rgb8; jpeg compressed bgr8')"),
        "{text}"
    );
    assert!(text.contains("JPEG is lossy"), "{text}");
    assert!(
        text.contains("depth: /camera/depth/image_raw/compressedDepth (sensor_msgs/msg/CompressedImage, '16UC1; compressedDepth png'); the log has no message on '/camera/depth/image_raw'"),
        "{text}"
    );
    assert!(text.contains("dropped frames: 0"), "{text}");
    // the compressed topics asked for by name: no fallback
    let info = succeeds_json(surfmap().args([
        "log",
        "info",
        "--json",
        log.to_str().unwrap(),
        "--color-topic",
        "/camera/color/image_raw/compressed",
        "--depth-topic",
        "/camera/depth/image_raw/compressedDepth",
    ]));
    assert_eq!(
        info["color_source"]["fallback_from"],
        serde_json::Value::Null
    );
    assert_eq!(info["color_source"]["lossy"], true);
    let map = dir.path().join("jpeg.map");
    let said = fuse(&log, &model, &light, &map);
    assert!(said.contains("JPEG is lossy"), "{said}");
    let m = SurfelMap::read(&map).unwrap();
    assert!(
        m.len() > 100 && !m.frames().is_empty(),
        "{} surfels",
        m.len()
    );
}

#[test]
fn rvl_and_inverse_depth_read_back_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (16, 12);
    let (cd, c) = (
        "/camera/depth/image_raw/compressedDepth",
        "/camera/depth/image_raw/compressed",
    );
    for (name, encoding, codec, topic) in [
        (
            "rvl16.mcap",
            DepthEncoding::Millimetres16,
            DepthCodec::Rvl,
            cd,
        ),
        ("png32.mcap", DepthEncoding::Metres32, DepthCodec::Png, cd),
        ("rvl32.mcap", DepthEncoding::Metres32, DepthCodec::Rvl, cd),
        (
            "bare16.mcap",
            DepthEncoding::Millimetres16,
            DepthCodec::BarePng,
            c,
        ),
    ] {
        let path = dir.path().join(name);
        let topics = Topics {
            depth: topic.into(),
            ..Topics::default()
        };
        let mut wr = LogWriter::create(&path, &topics).unwrap();
        let cam = CameraIntrinsics::centred(w as u32, h as u32, 12.0);
        for s in 0..11 {
            wr.write_joint_state(T0 + s * 100_000_000, &common::joints_at(0.5))
                .unwrap();
        }
        let t = T0 + 500_000_000;
        let (rgb, depth, _) = images(0, w, h);
        wr.write_camera_info(t, &cam, "c").unwrap();
        wr.write_color(t, &rgb, "c").unwrap();
        wr.write_depth_compressed(t, &depth, encoding, codec, "c")
            .unwrap();
        wr.finish().unwrap();
        // compressedDepth through the default topic's fallback, the plain PNG by its name
        let read = if topic == cd {
            Topics::default()
        } else {
            topics
        };
        let (frames, plan) = read_frames(&path, &read, &SyncOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(plan.dropped.is_empty(), "{name}: {:?}", plan.dropped);
        let back = &frames[0].frame.depth;
        assert_eq!(frames[0].frame.rgb, rgb);
        match encoding {
            DepthEncoding::Millimetres16 => {
                assert_eq!(back.to_millimetres(), depth.to_millimetres(), "{name}")
            }
            DepthEncoding::Metres32 => {
                let q = InverseDepthQuantisation::publisher_default();
                for (a, z) in back.data.iter().zip(&depth.data) {
                    assert_eq!(*a, q.depth(q.quantise(*z)), "{name}");
                    assert!((a - z).abs() <= z * z / q.a * 1.001, "{name}: {a} vs {z}");
                }
            }
        }
    }
}
