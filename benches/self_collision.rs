//! The arm's links against each other (`surfmap::plan::self_collision`): the least self
//! distance of the bundled UR5e at one configuration (branch and bound, and every pair for
//! comparison), and what it adds to checking one move every 0.01 rad (`route::line_clearance`
//! on the bridge, the links against the structure with and without the self distance).
#![allow(missing_docs)] // criterion_group! generates an undocumented function
use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::plan::arm_body::ArmBody;
use surfmap::plan::prior::occluder_of;
use surfmap::plan::reach::{ArmReach, JointValues};
use surfmap::plan::route::line_clearance;
use surfmap::plan::self_collision::SelfCollision;
use surfmap::robot::mesh::PackageSearch;
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;

fn bench(c: &mut Criterion) {
    let robot = RobotModel::from_file("robots/ur5e_camera.urdf".as_ref()).unwrap();
    let chain = robot.chain("camera_color_optical_frame").unwrap();
    let body = ArmBody::of(&robot, &chain, &PackageSearch::default()).unwrap();
    let own = SelfCollision::new(&body, &chain, &[], 0.0);
    eprintln!("{} shape pairs checked", own.checked_pairs());
    // 200 configurations over the joint ranges the planner uses
    let mut rng = surfmap::rng::SplitMix64::new(3);
    let configs: Vec<Vec<f64>> = (0..200)
        .map(|_| (0..6).map(|_| rng.range(-3.2, 3.2)).collect())
        .collect();
    let mut g = c.benchmark_group("self_collision");
    g.bench_function("ur5e_200_configurations_bounded", |b| {
        b.iter(|| {
            configs
                .iter()
                .map(|q| own.clearance(&chain, q).distance_m)
                .fold(f64::INFINITY, f64::min)
        })
    });
    g.bench_function("ur5e_200_configurations_every_pair", |b| {
        b.iter(|| {
            configs
                .iter()
                .map(|q| own.clearance_exhaustive(&chain, q))
                .fold(f64::INFINITY, f64::min)
        })
    });
    // one move of 2 rad on the largest joint, as the route checks it (201 samples)
    let scene = Scene::load("maps/bridge_channel.json".as_ref()).unwrap();
    let occ = occluder_of(&scene);
    let links = ArmReach::new(chain.clone()).with_body(body.clone());
    let both = links.clone().with_self_collision(own);
    let from = JointValues(vec![0.0, -1.57, 1.57, -1.57, -1.57, 0.0]);
    let to = JointValues(vec![2.0, -1.0, 1.2, -2.0, -1.0, 0.5]);
    g.bench_function("move_2rad_links_against_structure", |b| {
        b.iter(|| line_clearance(&from, &to, &links, &occ, 0.01))
    });
    g.bench_function("move_2rad_links_against_structure_and_each_other", |b| {
        b.iter(|| line_clearance(&from, &to, &both, &occ, 0.01))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
