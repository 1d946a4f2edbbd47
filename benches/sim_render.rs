//! Rendering one 640×480 frame of the bridge channel with noise (primary + shadow ray per pixel).
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::sim::{self, render::RenderOptions, scene::Scene};
use surfmap::{CameraIntrinsics, LightSource};

fn bench(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/bridge_channel.json");
    let scene = Scene::load(&path).unwrap();
    let cam = CameraIntrinsics::centred(640, 480, 525.0);
    let pose = sim::camera_at_view(scene.view(), 0.6, 20.0).unwrap();
    let light = LightSource::at(0.06, -0.04, 0.0);
    let o = RenderOptions::default();
    c.bench_function("sim_render_640x480_bridge", |b| {
        b.iter(|| sim::render(&scene, &cam, &pose, &light, &o))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
