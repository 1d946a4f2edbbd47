//! Wrong compressed image data in a log, through the real binary: every case is a one-line error
//! on stderr naming the log, the topic and what is wrong, exit status 2, no panic, and no map
//! written. Errors in the file headers (format string, signature, PNG header, ConfigHeader, bit
//! depth, quantisation) and cut files (a PNG without IEND, a JPEG without its end marker) are
//! found by the first pass (`surfmap log info`); errors inside the pixel data (corrupt PNG data,
//! a cut RVL stream) by the second (`surfmap fuse`). A compressed image whose
//! size differs from the camera info's is dropped with its reason, as a raw one is, and a log
//! left without a frame is the fuse error. A broken `<topic>/compressed` beside a good raw topic
//! is not read at all.

mod common;

use std::path::{Path, PathBuf};

use common::{fuse_args, images, joints_at, model_and_light, run_surfmap, T0};
use image::{ExtendedColorType, ImageEncoder};
use surfmap::frame::{CameraIntrinsics, RgbImage};
use surfmap::log::compressed::encode_png;
use surfmap::log::compressed_depth::CompressedDepth;
use surfmap::log::{DepthEncoding, LogWriter, Topics};

const COLOR: &str = "/camera/color/image_raw/compressed";
const DEPTH: &str = "/camera/depth/image_raw/compressedDepth";
const LABELS: &str = "/surfmap/labels";
const W: usize = 16;
const H: usize = 12;

/// A compressed message to put on a topic: its format string and data.
struct Payload(String, Vec<u8>);

fn png_color() -> Payload {
    let (rgb, _, _) = images(0, W, H);
    Payload(
        "rgb8; png compressed bgr8".into(),
        encode_png(&rgb).unwrap(),
    )
}

fn png_depth() -> Payload {
    let (_, d, _) = images(0, W, H);
    let f = CompressedDepth::parse("16UC1; compressedDepth png").unwrap();
    Payload(f.format_string().into(), f.encode(&d).unwrap())
}

fn rvl_depth() -> Vec<u8> {
    let (_, d, _) = images(0, W, H);
    CompressedDepth::parse("16UC1; compressedDepth rvl")
        .unwrap()
        .encode(&d)
        .unwrap()
}

/// A log of one frame: compressed colour and depth as given, camera info, still joint states.
fn write(path: &Path, color: Payload, depth: Payload) {
    let mut wr = LogWriter::create(path, &Topics::default()).unwrap();
    let cam = CameraIntrinsics::centred(W as u32, H as u32, 12.0);
    for s in 0..11 {
        wr.write_joint_state(T0 + s * 100_000_000, &joints_at(0.5))
            .unwrap();
    }
    let t = T0 + 500_000_000;
    wr.write_camera_info(t, &cam, "c").unwrap();
    wr.write_compressed_image(COLOR, t, &color.0, &color.1, "c")
        .unwrap();
    wr.write_compressed_image(DEPTH, t, &depth.0, &depth.1, "c")
        .unwrap();
    wr.finish().unwrap();
}

struct Case {
    name: &'static str,
    color: Payload,
    depth: Payload,
    /// `log` (first pass) or `fuse` (second pass) must fail.
    command: &'static str,
    /// What stderr's one line must say besides the log's path.
    says: Vec<&'static str>,
}

fn case(
    name: &'static str,
    color: Payload,
    depth: Payload,
    command: &'static str,
    says: &[&'static str],
) -> Case {
    Case {
        name,
        color,
        depth,
        command,
        says: says.to_vec(),
    }
}

#[test]
fn bad_compressed_images_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (model, light) = model_and_light(dir.path());
    let good_png = png_color().1;
    let good_depth = png_depth().1;
    let grey_png = {
        let mut v = Vec::new();
        image::codecs::png::PngEncoder::new(&mut v)
            .write_image(&[7u8; W * H], W as u32, H as u32, ExtendedColorType::L8)
            .unwrap();
        v
    };
    let mut bad_ihdr = good_png.clone();
    bad_ihdr[12..16].copy_from_slice(b"XXXX"); // the IHDR chunk's type
    let mut cut_png = good_png.clone();
    cut_png.truncate(good_png.len() - 30); // inside the pixel data, header intact
    let mut flipped_png = good_png.clone();
    let mid = good_png.len() / 2; // inside IDAT: the header reads, the pixels do not
    flipped_png[mid] ^= 0x55;
    let (rgb, _, _) = images(0, W, H);
    let jpg = surfmap::log::compressed::encode_jpeg(&rgb, 90).unwrap();
    let cut_jpg = jpg[..jpg.len() / 2].to_vec();
    let mut cut_rvl = rvl_depth();
    cut_rvl.truncate(30);
    let c = |f: &str, b: Vec<u8>| Payload(f.into(), b);
    let png_c = "rgb8; png compressed bgr8";
    let depth_f = "16UC1; compressedDepth png";
    let cases = vec![
        case(
            "tiff",
            c("rgb8; tiff compressed ", good_png.clone()),
            png_depth(),
            "log",
            &[COLOR, "message 0", "tiff is not supported"],
        ),
        case(
            "unknown colour format",
            c("h264", good_png.clone()),
            png_depth(),
            "log",
            &[COLOR, "unknown compressed colour format 'h264'"],
        ),
        case(
            "grey colour",
            c(png_c, grey_png.clone()),
            png_depth(),
            "log",
            &[COLOR, "grey image"],
        ),
        case(
            "signature",
            c("rgb8; jpeg compressed bgr8", good_png.clone()),
            png_depth(),
            "log",
            &[COLOR, "the format says JPEG", "89 50 4e 47"],
        ),
        case(
            "png header",
            c(png_c, bad_ihdr),
            png_depth(),
            "log",
            &[COLOR, "corrupt PNG"],
        ),
        case(
            "empty data",
            c(png_c, Vec::new()),
            png_depth(),
            "log",
            &[COLOR, "with nothing"],
        ),
        case(
            "cut colour png",
            c(png_c, cut_png),
            png_depth(),
            "log",
            &[COLOR, "message 0", "PNG of", "cut short"],
        ),
        case(
            "corrupt colour png data",
            c(png_c, flipped_png),
            png_depth(),
            "fuse",
            &[COLOR, "message 0", "corrupt PNG"],
        ),
        case(
            "cut jpeg",
            c("rgb8; jpeg compressed bgr8", cut_jpg),
            png_depth(),
            "log",
            &[COLOR, "end-of-image marker FF D9"],
        ),
        case(
            "8-bit depth png",
            png_color(),
            c(depth_f, [vec![0u8; 12], grey_png.clone()].concat()),
            "log",
            &[DEPTH, "16-bit grey"],
        ),
        case(
            "no ConfigHeader",
            png_color(),
            c(depth_f, good_depth[12..].to_vec()),
            "log",
            &[DEPTH, "bare PNG"],
        ),
        case(
            "short depth",
            png_color(),
            c(depth_f, vec![0; 12]),
            "log",
            &[DEPTH, "too short for its 12-byte ConfigHeader"],
        ),
        case(
            "unknown depth codec",
            png_color(),
            c("16UC1; compressedDepth zstd", good_depth.clone()),
            "log",
            &[DEPTH, "unknown compressed depth format"],
        ),
        case(
            "jpeg depth",
            png_color(),
            c("16UC1; jpeg compressed ", good_depth.clone()),
            "log",
            &[DEPTH, "JPEG cannot carry depth"],
        ),
        case(
            "8-bit depth encoding",
            png_color(),
            c("8UC1; compressedDepth png", good_depth.clone()),
            "log",
            &[DEPTH, "raw encoding '8UC1' is not depth"],
        ),
        case(
            "inverse depth parameters",
            png_color(),
            c("32FC1; compressedDepth png", good_depth.clone()),
            "log",
            &[DEPTH, "quantisation parameters A = 0"],
        ),
        case(
            "cut rvl",
            png_color(),
            c("16UC1; compressedDepth rvl", cut_rvl),
            "fuse",
            &[DEPTH, "RVL stream", "truncated or corrupt"],
        ),
        case(
            "size against camera info",
            c(png_c, encode_png(&RgbImage::new(W + 4, H)).unwrap()),
            c(
                depth_f,
                CompressedDepth::parse(depth_f)
                    .unwrap()
                    .encode(&{
                        let mut z = surfmap::frame::DepthImage::new(W + 4, H);
                        z.data.fill(0.8);
                        z
                    })
                    .unwrap(),
            ),
            "fuse",
            &["no usable frame", "camera_info_size 1"],
        ),
    ];
    let mut failures = Vec::new();
    for (k, c) in cases.into_iter().enumerate() {
        let log = dir.path().join(format!("case{k}.mcap"));
        write(&log, c.color, c.depth);
        let map = dir.path().join(format!("case{k}.map"));
        let l = log.to_str().unwrap();
        let args: Vec<&str> = match c.command {
            "log" => vec!["log", "info", l],
            _ => fuse_args(
                l,
                model.to_str().unwrap(),
                light.to_str().unwrap(),
                map.to_str().unwrap(),
            ),
        };
        let (code, err) = run_surfmap(&args);
        let mut wrong = Vec::new();
        if code != 2 {
            wrong.push(format!("exit status {code}"));
        }
        for s in std::iter::once(l).chain(c.says.iter().copied()) {
            if !err.contains(s) {
                wrong.push(format!("does not say '{s}'"));
            }
        }
        if c.command == "log" {
            // the first pass refuses it: so does fuse, before any frame is fused
            let f = fuse_args(
                l,
                model.to_str().unwrap(),
                light.to_str().unwrap(),
                map.to_str().unwrap(),
            );
            let (code, _) = run_surfmap(&f);
            if code != 2 {
                wrong.push(format!("fuse exit status {code}"));
            }
        }
        if map.exists() {
            wrong.push("a map was written".into());
        }
        eprintln!("{}: {}", c.name, err.trim_end());
        if !wrong.is_empty() {
            failures.push(format!(
                "{}: {} — stderr: {}",
                c.name,
                wrong.join(", "),
                err.trim_end()
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn a_broken_compressed_topic_beside_good_raw_images_is_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let log: PathBuf = dir.path().join("both.mcap");
    let mut wr = LogWriter::create(&log, &Topics::default()).unwrap();
    let cam = CameraIntrinsics::centred(W as u32, H as u32, 12.0);
    for s in 0..11 {
        wr.write_joint_state(T0 + s * 100_000_000, &joints_at(0.5))
            .unwrap();
    }
    let t = T0 + 500_000_000;
    let (rgb, d, _) = images(0, W, H);
    wr.write_camera_info(t, &cam, "c").unwrap();
    wr.write_color(t, &rgb, "c").unwrap();
    wr.write_depth(t, &d, DepthEncoding::Millimetres16, "c")
        .unwrap();
    wr.write_compressed_image(COLOR, t, "rgb8; png compressed bgr8", b"not a png", "c")
        .unwrap();
    wr.write_compressed_image(DEPTH, t, "bogus", b"", "c")
        .unwrap();
    // a label topic must be raw: a CompressedImage one is refused by its schema
    wr.write_compressed_image(LABELS, t, "png", &encode_png(&rgb).unwrap(), "c")
        .unwrap();
    wr.finish().unwrap();
    let (code, err) = run_surfmap(&["log", "info", log.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(LABELS) && err.contains("expected sensor_msgs/msg/Image"),
        "{err}"
    );
    let (code, err) = run_surfmap(&[
        "log",
        "info",
        log.to_str().unwrap(),
        "--labels-topic",
        "/none",
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn simulate_sweep_refuses_bad_image_transport_options() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.mcap");
    let o = out.to_str().unwrap();
    let base = [
        "simulate",
        "sweep",
        "--robot",
        "robots/ur5e_camera.urdf",
        "--structure",
        "maps/bridge_channel.json",
        "--columns",
        "1",
        "--rows",
        "1",
        "--width",
        "32",
        "--height",
        "24",
        "--focal-px",
        "26",
        "--out",
        o,
    ];
    for (extra, says) in [
        (
            &["--image-transport", "h264"][..],
            "--image-transport 'h264'",
        ),
        (
            &["--image-transport", "jpeg", "--jpeg-quality", "0"],
            "--jpeg-quality 0",
        ),
        (
            &["--image-transport", "png", "--jpeg-quality", "80"],
            "--jpeg-quality needs",
        ),
        (&["--jpeg-quality", "80"], "--jpeg-quality needs"),
        (
            &["--image-transport", "jpeg", "--jpeg-quality", "300"],
            "--jpeg-quality",
        ),
    ] {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let (code, err) = run_surfmap(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote the log");
    }
}
