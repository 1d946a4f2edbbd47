//! Helpers shared by the integration tests: running the real binary (one-line errors, success
//! with its stderr shown otherwise), the UR5e joint names, and for the log tests synthetic frames
//! and a small inspection log written with the crate's own writer.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

use surfmap::frame::{CameraIntrinsics, DepthImage, LabelImage, RgbImage};
use surfmap::log::{ChunkCompression, ColorEncoding, DepthEncoding, LogWriter, Topics};
use surfmap::robot::JointPositions;

pub const JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

pub const T0: i64 = 1_700_000_000_000_000_000;

/// A deterministic xorshift64 stream (Marsaglia 2003, shifts 13, 7, 17) for generated test
/// inputs; the state must not be 0.
pub struct Xorshift64(pub u64);

impl Xorshift64 {
    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// An index in `0..n` (`0..1` for n = 0), by the remainder.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    /// Uniform in [0, 1) from the top 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Colour, depth (mm-exact) and labels of frame `k`, all different per frame and pixel.
pub fn images(k: usize, w: usize, h: usize) -> (RgbImage, DepthImage, LabelImage) {
    let mut rgb = RgbImage::new(w, h);
    for (i, b) in rgb.data.iter_mut().enumerate() {
        *b = ((i * 31 + k * 17) % 251) as u8;
    }
    let mut depth = DepthImage::new(w, h);
    for (i, z) in depth.data.iter_mut().enumerate() {
        let mm = if (i + k).is_multiple_of(13) {
            0
        } else {
            500 + (i * 7 + k * 3) % 500
        };
        *z = mm as f32 * 1e-3;
    }
    let mut labels = LabelImage::new(w, h);
    for (i, l) in labels.data.iter_mut().enumerate() {
        *l = if i.is_multiple_of(9) {
            255
        } else {
            ((i + k) % 4) as u8
        };
    }
    (rgb, depth, labels)
}

/// Joint positions at time `t` seconds: still during each image's dwell, moving between.
pub fn joints_at(t: f64) -> JointPositions {
    JointPositions::from_pairs(
        JOINTS
            .iter()
            .enumerate()
            .map(|(j, n)| (*n, 0.1 * j as f64 + 0.05 * (t.floor()))),
    )
}

/// Joint state `step` of [`write_log`]'s 50 Hz stream (stamp, positions): still between 0.2 and
/// 0.8 of each second, ramping to the next second's pose otherwise.
pub fn joint_sample(step: usize) -> (i64, JointPositions) {
    let t = step as f64 * 0.02;
    let frac = t - t.floor();
    let q = if (0.2..=0.8).contains(&frac) {
        joints_at(t)
    } else {
        // Linear move from the previous dwell pose to the next over 0.4 s.
        let (a, b, s) = if frac > 0.8 {
            (joints_at(t), joints_at(t + 1.0), (frac - 0.8) / 0.4)
        } else {
            (joints_at(t - 1.0), joints_at(t), (frac + 0.2) / 0.4)
        };
        JointPositions::from_pairs(
            a.iter()
                .map(|(k, v)| (k.to_string(), v + s * (b.get(k).unwrap() - v))),
        )
    };
    (T0 + (t * 1e9).round() as i64, q)
}

/// Stamp of frame `k` of [`write_log`] (colour, camera info, labels; depth 3 ms later).
pub fn frame_stamp(k: usize) -> i64 {
    T0 + (k as i64) * 1_000_000_000 + 500_000_000
}

/// The robot base 0.8 m along −y in `world`, as the test logs' static tf at [`T0`].
fn write_base_pose(wr: &mut LogWriter) {
    let base = nalgebra::Isometry3::translation(0.0, -0.8, 0.0);
    wr.write_tf(
        T0,
        vec![surfmap::log::tf::TransformStampedMsg::new(
            "world",
            "base_link",
            &base,
            surfmap::log::header::Time::from_nanos(T0),
        )],
        true,
    )
    .unwrap();
}

/// [`write_log`]'s messages (raw rgb8, 16UC1 depth) in time order, as a recorder writes them
/// when they arrive — the frame `k` right after joint state `50 k + 25` (same stamp) — in
/// chunks of `chunk_bytes`.
pub fn write_log_in_time_order(
    path: &Path,
    n: usize,
    w: usize,
    h: usize,
    compression: ChunkCompression,
    chunk_bytes: u64,
) {
    let mut wr =
        LogWriter::create_with_chunk_size(path, &Topics::default(), compression, chunk_bytes)
            .unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 0.8 * w as f64);
    write_base_pose(&mut wr);
    let frame = "camera_color_optical_frame";
    for step in 0..(n * 50 + 1) {
        let (t, q) = joint_sample(step);
        wr.write_joint_state(t, &q).unwrap();
        if step % 50 == 25 && step / 50 < n {
            let k = step / 50;
            let t = frame_stamp(k);
            let (rgb, d, l) = images(k, w, h);
            wr.write_camera_info(t, &cam, frame).unwrap();
            wr.write_raw_color(t, &rgb, ColorEncoding::Rgb8, frame)
                .unwrap();
            wr.write_labels(t, &l, frame).unwrap();
            wr.write_depth(t + 3_000_000, &d, DepthEncoding::Millimetres16, frame)
                .unwrap();
        }
    }
    wr.finish().unwrap();
}

/// The (start offset, length) of every chunk of a whole MCAP file's bytes, from its summary's
/// chunk indexes.
pub fn chunk_extents(bytes: &[u8]) -> Vec<(u64, u64)> {
    mcap::Summary::read(bytes)
        .unwrap()
        .unwrap()
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_length))
        .collect()
}

/// Every message of the MCAP file `log`, in file order.
pub fn messages(log: &Path) -> Vec<mcap::Message<'static>> {
    let bytes = std::fs::read(log).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            mcap::Message {
                channel: m.channel,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: std::borrow::Cow::Owned(m.data.into_owned()),
            }
        })
        .collect()
}

/// Split `log` into a rosbag2 folder `dir` of files of `per_file` messages, named as rosbag2
/// names them (`<folder>_<k>.mcap`, written with `options`), with its metadata.yaml when
/// `metadata`; the number of files.
pub fn split_with(
    log: &Path,
    dir: &Path,
    per_file: usize,
    metadata: bool,
    options: mcap::WriteOptions,
) -> usize {
    std::fs::create_dir(dir).unwrap();
    let all = messages(log);
    let stem = dir.file_name().unwrap().to_string_lossy().to_string();
    let mut names = Vec::new();
    for (k, part) in all.chunks(per_file).enumerate() {
        let name = format!("{stem}_{k}.mcap");
        let file = std::io::BufWriter::new(std::fs::File::create(dir.join(&name)).unwrap());
        let mut w = options.clone().create(file).unwrap();
        for m in part {
            w.write(m).unwrap();
        }
        w.finish().unwrap();
        names.push(name);
    }
    if metadata {
        let list: String = names.iter().map(|n| format!("    - {n}\n")).collect();
        let yaml = format!(
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  \
             relative_file_paths:\n{list}  message_count: {}\n  compression_format: \"\"\n  \
             compression_mode: \"\"\n",
            all.len()
        );
        std::fs::write(dir.join("metadata.yaml"), yaml).unwrap();
    }
    names.len()
}

/// [`split_with`] the mcap crate's default options (zstd chunks).
pub fn split(log: &Path, dir: &Path, per_file: usize, metadata: bool) -> usize {
    split_with(log, dir, per_file, metadata, mcap::WriteOptions::new())
}

/// Write `n` frames (one per second at t = k + 0.5 s, with the arm still from k + 0.2 to
/// k + 0.8 s), joint states at 50 Hz, camera info once per frame, a static base transform.
pub fn write_log(
    path: &Path,
    n: usize,
    w: usize,
    h: usize,
    compression: ChunkCompression,
    depth: DepthEncoding,
) {
    write_log_with_color(path, n, w, h, compression, depth, ColorEncoding::Rgb8)
}

/// [`write_log`] with the colour images in raw `color` encoding.
pub fn write_log_with_color(
    path: &Path,
    n: usize,
    w: usize,
    h: usize,
    compression: ChunkCompression,
    depth: DepthEncoding,
    color: ColorEncoding,
) {
    let topics = Topics::default();
    let mut wr = LogWriter::create_with(path, &topics, compression).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 0.8 * w as f64);
    write_base_pose(&mut wr);
    for step in 0..(n * 50 + 1) {
        let (t, q) = joint_sample(step);
        wr.write_joint_state(t, &q).unwrap();
    }
    for k in 0..n {
        let t = frame_stamp(k);
        let (rgb, d, l) = images(k, w, h);
        wr.write_camera_info(t, &cam, "camera_color_optical_frame")
            .unwrap();
        wr.write_raw_color(t, &rgb, color, "camera_color_optical_frame")
            .unwrap();
        wr.write_depth(t + 3_000_000, &d, depth, "camera_color_optical_frame")
            .unwrap();
        wr.write_labels(t, &l, "camera_color_optical_frame")
            .unwrap();
    }
    wr.finish().unwrap();
}

/// The small camera the tests' simulated frames and sweeps use: 64×48 px at f = 52 px (about the
/// field of view of the default 640×480 at 525 px).
#[allow(dead_code)] // not every test binary uses it
pub const SMALL_CAMERA: [&str; 6] = ["--width", "64", "--height", "48", "--focal-px", "52"];

/// A command running the `surfmap` binary under test.
pub fn surfmap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_surfmap"))
}

/// `surfmap plan` run from the repository's top folder over `structure` (a scene under the
/// repository, relative path) with `robot` and its `camera_color_optical_frame`, from an empty map
/// of the scene's classes written to `dir/empty.map`, with `--out dir/views.json` and `args`.
pub fn plan_on_empty_map(dir: &Path, robot: &Path, structure: &str, args: &[&str]) -> Output {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = surfmap::sim::Scene::load(&root.join(structure)).unwrap();
    let map = surfmap::map::SurfelMap::new(
        surfmap::map::MapConfig::default(),
        scene.class_names().to_vec(),
    )
    .unwrap();
    let map_path = dir.join("empty.map");
    map.write(&map_path).unwrap();
    surfmap()
        .current_dir(root)
        .arg("plan")
        .arg("--map")
        .arg(&map_path)
        .arg("--robot")
        .arg(robot)
        .args(["--camera-frame", "camera_color_optical_frame"])
        .args(["--structure", structure])
        .arg("--out")
        .arg(dir.join("views.json"))
        .args(args)
        .output()
        .unwrap()
}

/// Run `cmd`; assert that it succeeded (showing the command and its stderr if not) and return its
/// output.
pub fn succeeds(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Run `cmd` as [`succeeds`] does and parse its standard output as JSON.
pub fn succeeds_json(cmd: &mut Command) -> serde_json::Value {
    serde_json::from_slice(&succeeds(cmd).stdout).unwrap()
}

/// Run the binary; return (exit code, stderr). Asserts it did not panic and, on failure, printed
/// exactly one line.
pub fn run_surfmap(args: &[&str]) -> (i32, String) {
    let out = surfmap().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "panic: {err}");
    let code = out.status.code().unwrap_or(-1);
    if code != 0 {
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    }
    (code, err)
}

/// A log with one colour image message given as raw CDR bytes, plus matching depth, camera info
/// and joint states.
pub fn write_log_with_raw_color(path: &Path, raw: &[u8]) {
    let mut wr = LogWriter::create(path, &Topics::default()).unwrap();
    let cam = CameraIntrinsics::centred(8, 6, 6.0);
    wr.write_camera_info(T0, &cam, "c").unwrap();
    for s in 0..3 {
        wr.write_joint_state(T0 + s * 500_000_000, &joints_at(0.5))
            .unwrap();
    }
    wr.write_raw(
        "/camera/color/image_raw",
        surfmap::log::schema::IMAGE,
        T0 + 500_000_000,
        raw,
    )
    .unwrap();
    let (_, d, _) = images(0, 8, 6);
    wr.write_depth(T0 + 500_000_000, &d, DepthEncoding::Millimetres16, "c")
        .unwrap();
    wr.finish().unwrap();
}

/// Write [`write_log_with_raw_color`]'s log with the colour message `raw` to the file `name` in a
/// fresh temporary folder and run `surfmap log info` on it, which must fail with exit status 2;
/// its one-line error.
pub fn log_info_fails_on_raw_color(name: &str, raw: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    write_log_with_raw_color(&p, raw);
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    err
}

/// CDR bytes of an image message with the given fields.
pub fn image_bytes(encoding: &str, width: u32, height: u32, step: u32, data: &[u8]) -> Vec<u8> {
    let msg = surfmap::log::image::ImageMsg {
        header: surfmap::log::header::Header {
            stamp: surfmap::log::header::Time::from_nanos(T0 + 500_000_000),
            frame_id: "c".into(),
        },
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data,
    };
    surfmap::log::cdr::encode(&msg).unwrap()
}

/// Run `surfmap args` on one thread (the classifier's lookup grid then fills in the same order
/// in every run, so equal inputs give equal beliefs), which must succeed; its standard output.
pub fn surfmap_1(args: &[&str]) -> String {
    let mut cmd = surfmap();
    cmd.args(args).env("RAYON_NUM_THREADS", "1");
    String::from_utf8(succeeds(&mut cmd).stdout).unwrap()
}

/// A K_d model trained by the real binary on four simulated single-material frames of the
/// plane (one per class, seeds 1–4) taken with `camera` (the `simulate frame` size options),
/// every `stride`-th pixel; the simulator's default light as `surfmap calibrate` writes it.
/// Returns the model and light file paths.
pub fn train_simulated_model(dir: &Path, camera: &[&str], stride: usize) -> (String, String) {
    let d = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let light = d("light.json");
    std::fs::write(&light, br#"{"position_m": [0.06, -0.04, 0.0]}"#).unwrap();
    let stride = stride.to_string();
    let mut train = vec![
        "train".to_string(),
        "--features".into(),
        "kd".into(),
        "--classes".into(),
        MODEL_CLASSES.join(","),
        "--light".into(),
        light.clone(),
        "--stride".into(),
        stride,
        "--out".into(),
        d("model.json"),
    ];
    for (seed, class) in MODEL_CLASSES.iter().enumerate() {
        let frame = d(class);
        let seed = (seed + 1).to_string();
        let mut args = vec!["simulate", "frame", "--scene", "maps/plane.json"];
        args.extend(["--material", class, "--out", &frame, "--seed", &seed]);
        args.extend(camera);
        surfmap_1(&args);
        train.push("--train".into());
        train.push(format!("{frame}:{class}"));
    }
    surfmap_1(&train.iter().map(String::as_str).collect::<Vec<_>>());
    (d("model.json"), light)
}

/// Fuse `log` into `map` on one thread with [`fuse_args`] plus `extra`, and read the map back.
pub fn fuse_1(
    log: &Path,
    model: &Path,
    light: &Path,
    map: &Path,
    extra: &[&str],
) -> surfmap::map::SurfelMap {
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        map.to_str().unwrap(),
    );
    args.extend_from_slice(extra);
    surfmap_1(&args);
    surfmap::map::SurfelMap::read(map).unwrap()
}

/// Assert that two maps hold the same frames and the same surfels with the same beliefs, bit for
/// bit (`what` names the case in the message).
pub fn assert_same_map(a: &surfmap::map::SurfelMap, b: &surfmap::map::SurfelMap, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    assert!(a.frames() == b.frames(), "{what}: the frame records differ");
    for (i, j) in a.sorted_indices().into_iter().zip(b.sorted_indices()) {
        assert_eq!(a.surfels()[i], b.surfels()[j], "{what}");
        assert_eq!(a.log_belief(i), b.log_belief(j), "{what}: surfel {i}");
    }
}

/// A K_d model of the four classes (trained on well separated synthetic K_d values, fixed C
/// and γ), and the light file, written with the crate's writers.
pub fn model_and_light(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let mut set = surfmap::classify::TrainingSet::new(3);
    for c in 0..MODEL_CLASSES.len() {
        let mut f = surfmap::features::FeatureImage::nan(8, 8, 3);
        for (i, v) in f.data.iter_mut().enumerate() {
            *v = 0.1 + 0.2 * c as f32 + 0.01 * ((i * 7) % 5) as f32;
        }
        set.add_frame(
            &f,
            surfmap::classify::PixelClasses::All(c),
            MODEL_CLASSES.len(),
            1,
        );
    }
    let classes: Vec<String> = MODEL_CLASSES.iter().map(|s| s.to_string()).collect();
    let options = surfmap::classify::TrainOptions {
        c: Some(1.0),
        gamma: Some(1.0),
        ..surfmap::classify::TrainOptions::default()
    };
    let model =
        surfmap::classify::train(&set, surfmap::features::FeatureKind::Kd, &classes, &options)
            .unwrap();
    let model_path = dir.join("model.json");
    model.write(&model_path).unwrap();
    let light_path = dir.join("light.json");
    // the light position as `surfmap calibrate` writes it (its other keys are not read)
    std::fs::write(&light_path, br#"{"position_m": [0.06, -0.04, 0.0]}"#).unwrap();
    (model_path, light_path)
}

/// The arguments of `surfmap fuse` of `log` (written by [`write_log`]) with the UR5e and its
/// camera frame, `model` and `light` (from [`model_and_light`]), into the map `out`.
pub fn fuse_args<'a>(log: &'a str, model: &'a str, light: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "fuse",
        "--log",
        log,
        "--robot",
        "robots/ur5e_camera.urdf",
        "--camera-frame",
        "camera_color_optical_frame",
        "--model",
        model,
        "--light",
        light,
        "--out",
        out,
    ]
}

/// The classes of [`model_and_light`]'s model.
pub const MODEL_CLASSES: [&str; 4] = ["painted", "timber", "rusted", "blasted"];
