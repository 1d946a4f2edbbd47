//! Fusion benchmarks: integrating one 640×480 frame whose posteriors are already computed (goal
//! ≤ 20 ms), the same-pixel tally of a labelled frame (what `fuse` adds per frame of a log with
//! labels), and the map's memory per surfel and per frame contribution (printed, also when a
//! filter skips every benchmark: `cargo bench --bench fusion -- memory-only`).
//! `cargo bench --bench fusion -- --warm-up-time 1 --measurement-time 3`
#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Point3;
use surfmap::map::same_pixel::PixelTally;
use surfmap::map::synthetic::SyntheticView;
use surfmap::map::{integrate, FrameId, MapConfig, SurfelMap};
use surfmap::CameraIntrinsics;

fn classes() -> Vec<String> {
    ["painted", "timber", "rusted", "blasted"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn view(n: i64) -> SyntheticView {
    let a = n as f64 * 0.7;
    let eye = Point3::new(0.1 * a.cos(), 0.1 * a.sin(), 0.6);
    let mut v = SyntheticView::new(
        FrameId::new("bench", n),
        CameraIntrinsics::centred(640, 480, 525.0),
        eye,
        Point3::origin(),
    );
    v.seed = n as u64;
    v
}

fn bench(c: &mut Criterion) {
    let frame = view(0).render();
    let config = MapConfig::default();
    c.bench_function("integrate 640x480 frame (posteriors given)", |b| {
        b.iter(|| integrate(&frame.observation(), config.cell_size_m, 4, &config.rule).unwrap())
    });
    c.bench_function("same-pixel tally of a labelled 640x480 frame", |b| {
        b.iter(|| {
            PixelTally::of_observation(&frame.observation(), &frame.truth, config.cell_size_m)
                .unwrap()
        })
    });
    let mut map = SurfelMap::new(config, classes()).unwrap();
    let record = integrate(&frame.observation(), config.cell_size_m, 4, &config.rule).unwrap();
    c.bench_function("integrate + add 640x480 frame to a map", |b| {
        b.iter_batched(
            || map.clone(),
            |mut m| {
                let r =
                    integrate(&frame.observation(), config.cell_size_m, 4, &config.rule).unwrap();
                m.add_frame(r).unwrap();
                m
            },
            criterion::BatchSize::LargeInput,
        )
    });
    map.add_frame(record).unwrap();
    for n in 1..30 {
        let f = view(n).render();
        map.add_frame(integrate(&f.observation(), config.cell_size_m, 4, &config.rule).unwrap())
            .unwrap();
    }
    let contributions: usize = map.frames().iter().map(|f| f.len()).sum();
    println!(
        "memory: {} surfels, {:.0} bytes per surfel (state + belief + samples + index); \
         {} frame contributions, {:.0} bytes each ({:.0} bytes of contributions per surfel for 30 frames)",
        map.len(),
        map.surfel_memory_bytes() as f64 / map.len() as f64,
        contributions,
        map.frame_memory_bytes() as f64 / contributions as f64,
        map.frame_memory_bytes() as f64 / map.len() as f64,
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
