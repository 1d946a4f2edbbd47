//! BRDF fit benchmark (paper 2's pipeline per pixel): photometric-stereo normal, joint normal
//! refinement and the multi-start Ashikhmin–Shirley fit for 100,000 pixels × 42 lights of a
//! simulated stack (400 × 250 pixels, all on the sample, default materials and noise), with the
//! default options of `surfmap brdf` (3 starts, pinhole view vectors).
#![allow(missing_docs)] // criterion_group! generates an undocumented function
use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::brdf::stack::Stack;
use surfmap::brdf::{fit_stack, StackFitOptions};
use surfmap::sim::stack::{render_stack, StackSimConfig};

fn stack() -> Stack {
    let cfg = StackSimConfig {
        width: 400,
        height: 250,
        sample_radius_fraction: 10.0, // the sample fills the image
        ..StackSimConfig::default()
    };
    let sim = render_stack(&cfg).unwrap();
    let images = sim
        .images
        .iter()
        .map(|img| {
            img.iter()
                .zip(&sim.dark)
                .map(|(v, d)| (v - d).max(0.0))
                .collect()
        })
        .collect();
    Stack {
        dir: "benchmark".into(),
        camera: sim.camera,
        lights: sim.lights.images.clone(),
        excluded: Vec::new(),
        images,
        mask: vec![true; sim.camera.pixel_count()],
        working_distance_m: None,
    }
}

fn bench(c: &mut Criterion) {
    let stack = stack();
    assert_eq!(stack.mask.len(), 100_000);
    assert_eq!(stack.lights.len(), 42);
    let opts = StackFitOptions::default();
    let fit = fit_stack(&stack, &opts).unwrap();
    eprintln!("{} of {} pixels fitted", fit.fitted(), fit.selected);
    let mut group = c.benchmark_group("brdf_fit");
    group.sample_size(10);
    group.bench_function("fit_stack_100k_pixels_42_lights", |b| {
        b.iter(|| fit_stack(&stack, &opts).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
