//! Read and decode a 30-frame 640×480 colour + depth log (16UC1 depth, zstd chunks, joint states
//! at 100 Hz), both passes: index, synchronise, decode every frame. Goal ≤ 0.5 s.
//! The images are noisy (a hash per pixel), so zstd cannot shrink them much: a worst case.
//! The same images also as image_transport's compressed topics (PNG colour + compressedDepth PNG
//! depth; JPEG q95 colour + compressedDepth PNG depth), read through the default topics'
//! fallback: the cost of decoding PNG and JPEG.
//! `register_depth_640x480`: registering one 640×480 depth image of a D435-like depth camera
//! (focal length 0.7 × the colour camera's 525 px, 15 mm beside it) into the colour camera
//! (`frame::DepthRegistration::register`, the ray tables built once beforehand, as the reader
//! reuses them): a tilted plane at 0.6–0.9 m with 1 mm quantisation and a few holes; with the
//! fronto-parallel patch model (`register_depth_640x480`, its name from before the mesh) and
//! the mesh model, the default (`register_depth_mesh_640x480`).
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::frame::{CameraIntrinsics, DepthImage, RgbImage};
use surfmap::log::compressed_depth::DepthCodec;
use surfmap::log::writer::ImageCompression;
use surfmap::log::{read_frames, DepthEncoding, LogWriter, SyncOptions, Topics};
use surfmap::robot::JointPositions;
use surfmap::sim::rng::mix64 as hash;

fn write_log(path: &std::path::Path, compression: ImageCompression) {
    let (w, h) = (640usize, 480usize);
    let mut wr = LogWriter::create(path, &compression.topics(&Topics::default())).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 525.0);
    let t0 = 1_700_000_000_000_000_000i64;
    let names = ["j1", "j2", "j3", "j4", "j5", "j6"];
    for s in 0..=3000 {
        let q = JointPositions::from_pairs(names.iter().map(|n| (*n, 0.1)));
        wr.write_joint_state(t0 + s * 10_000_000, &q).unwrap();
    }
    for k in 0..30u64 {
        let t = t0 + k as i64 * 1_000_000_000 + 500_000_000;
        let mut rgb = RgbImage::new(w, h);
        for (i, b) in rgb.data.iter_mut().enumerate() {
            // smooth gradient plus 4 bits of per-pixel noise, like a real sensor
            let x = (i / 3) % w;
            *b = ((x / 3) as u64 + (hash(i as u64 + k * 1_000_003) & 15)) as u8;
        }
        let mut depth = DepthImage::new(w, h);
        for (i, z) in depth.data.iter_mut().enumerate() {
            *z = (700 + (hash(i as u64 ^ (k << 40)) % 8)) as f32 * 1e-3;
        }
        wr.write_camera_info(t, &cam, "c").unwrap();
        wr.write_color_as(t, &rgb, compression, "c").unwrap();
        if compression == ImageCompression::Raw {
            wr.write_depth(t, &depth, DepthEncoding::Millimetres16, "c")
                .unwrap();
        } else {
            let (e, codec) = (DepthEncoding::Millimetres16, DepthCodec::Png);
            wr.write_depth_compressed(t, &depth, e, codec, "c").unwrap();
        }
    }
    wr.finish().unwrap();
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group("log_read");
    g.sample_size(10);
    for (name, compression) in [
        ("read_decode_30_frames_640x480", ImageCompression::Raw),
        ("read_decode_30_frames_640x480_png", ImageCompression::Png),
        (
            "read_decode_30_frames_640x480_jpeg",
            ImageCompression::Jpeg { quality: 95 },
        ),
    ] {
        let path = dir.path().join(format!("{name}.mcap"));
        write_log(&path, compression);
        let size = std::fs::metadata(&path).unwrap().len();
        eprintln!("{name}: log of {size} bytes");
        g.bench_function(name, |b| {
            b.iter(|| {
                let (frames, _) =
                    read_frames(&path, &Topics::default(), &SyncOptions::default()).unwrap();
                assert_eq!(frames.len(), 30);
                frames
            })
        });
    }
    g.finish();
}

fn bench_registration(c: &mut Criterion) {
    use surfmap::frame::{DepthRegistration, RegistrationModel};
    let (w, h) = (640usize, 480usize);
    let color = CameraIntrinsics::centred(w as u32, h as u32, 525.0);
    let mut depth_camera = CameraIntrinsics::centred(w as u32, h as u32, 0.7 * 525.0);
    depth_camera.cx += 2.0;
    depth_camera.cy -= 1.5;
    let depth_to_color = nalgebra::Isometry3::translation(0.015, 0.0, 0.0);
    let mut depth = DepthImage::new(w, h);
    for (i, z) in depth.data.iter_mut().enumerate() {
        let (u, v) = ((i % w) as f32, (i / w) as f32);
        let mm = (600.0 + 0.4 * u + 0.1 * v).round();
        *z = if hash(i as u64).is_multiple_of(50) {
            0.0
        } else {
            mm * 1e-3
        };
    }
    let reg = DepthRegistration::new(&depth_camera, &color, &depth_to_color);
    let patch = reg.clone().with_model(RegistrationModel::FrontoParallel);
    let mesh = reg.with_model(RegistrationModel::Mesh);
    let mut g = c.benchmark_group("log_read");
    g.sample_size(20);
    g.bench_function("register_depth_640x480", |b| {
        b.iter(|| patch.register(&depth).unwrap())
    });
    g.bench_function("register_depth_mesh_640x480", |b| {
        b.iter(|| mesh.register(&depth).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench, bench_registration);
criterion_main!(benches);
