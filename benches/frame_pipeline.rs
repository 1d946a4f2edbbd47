//! The per-frame single-view geometry and reflectance: back-projected points, integral-image PCA
//! normals (25×25 window, radius 12) with curvature, and K_d (paper 1, eqs. 10–12) for one 640×480
//! frame. The frame is synthesised here: a plane at 0.75 m tilted by 30°, Lambertian shading
//! under a light 7 cm off the axis, Kinect-like depth noise with 1 mm quantisation. The same
//! frame through a barrel lens (plumb_bob, `src/frame/lens.rs`) measures the per-pixel ray table
//! path, and the table's one-off build per camera.
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use criterion::{criterion_group, Criterion};
use nalgebra::Vector3;

use surfmap::features::{FeatureImage, FeatureParams, SurfaceSampler, SurfaceSamples};
use surfmap::frame::{CameraIntrinsics, DepthImage, LensDistortion, PixelRays, RgbImage};
use surfmap::reflectance::kd::kd_image_into;
use surfmap::reflectance::KdParams;
use surfmap::rng::SplitMix64;
use surfmap::{Frame, LightSource};

/// The barrel lens of `tests/lens_distortion.rs`.
fn lens_camera() -> CameraIntrinsics {
    CameraIntrinsics::centred(640, 480, 525.0).with_distortion(LensDistortion::plumb_bob([
        -0.1, 0.02, 0.0005, -0.0003, 0.0,
    ]))
}

/// A deterministic noisy plane frame (SplitMix64 + Box–Muller noise).
fn synthetic_frame() -> Frame {
    synthetic_frame_through(CameraIntrinsics::centred(640, 480, 525.0))
}

/// [`synthetic_frame`] seen through `camera` (its rays, lens included).
fn synthetic_frame_through(camera: CameraIntrinsics) -> Frame {
    let t = 30f64.to_radians();
    let normal = Vector3::new(t.sin(), 0.0, -t.cos());
    let centre = Vector3::new(0.0, 0.0, 0.75);
    let light = Vector3::new(0.07, 0.0, 0.0);
    let mut rng = SplitMix64::new(42);
    // uniform in (0, 1): never 0, for Box–Muller's logarithm
    let mut uniform = move || ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let mut rgb = RgbImage::new(640, 480);
    let mut depth = DepthImage::new(640, 480);
    for v in 0..480 {
        for u in 0..640 {
            let ray = camera.ray(u as f64, v as f64);
            let p = ray * (normal.dot(&centre) / normal.dot(&ray));
            let l = light - p;
            let r2 = l.norm_squared();
            let cos = normal.dot(&l) / r2.sqrt();
            let i = v * 640 + u;
            for (c, kd) in [0.08, 0.06, 0.04].iter().enumerate() {
                rgb.data[3 * i + c] = (255.0 * kd * cos / r2).round().clamp(0.0, 255.0) as u8;
            }
            let g = (-2.0 * uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
            let z = p.z + (0.0012 + 0.0019 * (p.z - 0.4).powi(2)) * g;
            depth.data[i] = ((z * 1e3).round() * 1e-3) as f32;
        }
    }
    Frame {
        camera,
        rgb,
        depth,
        labels: None,
    }
}

fn bench(c: &mut Criterion) {
    let frame = synthetic_frame();
    let light = LightSource::at(0.07, 0.0, 0.0);
    let params = FeatureParams::default();
    let mut sampler = SurfaceSampler::new(params);
    let mut out = SurfaceSamples::default();
    c.bench_function("points+normals+kd 640x480 (reused buffers)", |b| {
        b.iter(|| sampler.sample_into(&frame, Some(&light), &mut out))
    });
    c.bench_function("points+normals+kd 640x480 (one-off)", |b| {
        b.iter(|| SurfaceSamples::compute(&frame, Some(&light), &params))
    });
    let lens_frame = synthetic_frame_through(lens_camera());
    let mut lens_sampler = SurfaceSampler::new(params);
    let mut lens_out = SurfaceSamples::default();
    c.bench_function(
        "points+normals+kd 640x480 through a lens (reused buffers and ray table)",
        |b| b.iter(|| lens_sampler.sample_into(&lens_frame, Some(&light), &mut lens_out)),
    );
    c.bench_function("pixel ray table 640x480 (once per camera)", |b| {
        b.iter(|| PixelRays::new(&lens_frame.camera))
    });
    // the K_d step alone, with and without the dark limit (the vector-SNR test's cost)
    let samples = SurfaceSamples::compute(&frame, Some(&light), &params);
    let mut kd = FeatureImage::nan(640, 480, 3);
    for (name, min_snr) in [
        ("kd only 640x480 (dark limit SNR 10)", 10.0),
        ("kd only 640x480 (no dark limit)", 0.0),
    ] {
        let kp = KdParams {
            min_snr,
            ..params.kd
        };
        c.bench_function(name, |b| {
            b.iter(|| {
                kd_image_into(
                    &frame.rgb,
                    &samples.cloud,
                    &samples.normals,
                    &light,
                    &kp,
                    &mut kd,
                )
            })
        });
    }
}

criterion_group!(benches, bench);

/// `FRAME_PIPELINE_ITERS=N` runs the pipeline N times without criterion, for instruction counts
/// (`valgrind --tool=callgrind`, divide by N + 1: the warm-up call allocates the buffers);
/// with `FRAME_PIPELINE_KD_SNR=S` also the K_d step alone N more times with dark limit S (0 = off).
fn main() {
    if let Some(n) = std::env::var("FRAME_PIPELINE_ITERS")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        let frame = synthetic_frame();
        let light = LightSource::at(0.07, 0.0, 0.0);
        let mut sampler = SurfaceSampler::new(FeatureParams::default());
        let mut out = SurfaceSamples::default();
        for _ in 0..=n {
            sampler.sample_into(&frame, Some(&light), &mut out);
        }
        std::hint::black_box(&out);
        if let Some(min_snr) = std::env::var("FRAME_PIPELINE_KD_SNR")
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
        {
            let kp = KdParams {
                min_snr,
                ..FeatureParams::default().kd
            };
            let mut kd = FeatureImage::nan(640, 480, 3);
            for _ in 0..n {
                kd_image_into(&frame.rgb, &out.cloud, &out.normals, &light, &kp, &mut kd);
                std::hint::black_box(&kd);
            }
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
