//! Coverage-sweep planning from scratch of the bundled structure (maps/bridge_channel.json, 2 cm
//! surfel grid, UR5e): the pool of random feasible views that finds the part of the structure the
//! arm can reach, the feasible views of the boustrophedon passes laid out over it (IK, collision,
//! ray-cast visibility and shadow, two rolls) and the layered set cover with its flying order —
//! what `surfmap simulate inspect` and `surfmap simulate sweep --layout coverage` do before the
//! first view. Also each phase alone, and the whole again with IK tried on every pose (without
//! the arm's reach-bound pre-check, `ArmReach::without_reach_bound`) for comparison.
#![allow(missing_docs)] // criterion_group! generates an undocumented function
use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::plan::candidates::{feasible_candidates, propose_poses};
use surfmap::plan::coverage::{
    cover_pass_views, feasible_pass_views, plan_coverage_sweep, CoverageOptions,
};
use surfmap::plan::prior::{occluder_of, prior_from_scene};
use surfmap::plan::reach::{ArmReach, ReachBound};
use surfmap::plan::surfels::PlanSurfel;
use surfmap::plan::visibility::MeshOccluder;
use surfmap::plan::{CandidateOptions, Sensor, VisibilityRules};
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

/// The surfels some feasible view of a 1 500-pose random pool sees (the inspect world's pool).
fn reachable(
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &MeshOccluder,
    rules: &VisibilityRules,
    arm: &ArmReach,
) -> Vec<bool> {
    let poses = propose_poses(
        surfels,
        rules,
        &CandidateOptions {
            proposals: 1500,
            seed: 1 ^ 0x9001,
            cone_fraction: 1.0,
            workspace: None,
        },
    );
    let (pool, _) = feasible_candidates(&poses, surfels, sensor, occ, rules, arm);
    let mut mask = vec![false; surfels.len()];
    for c in &pool {
        for v in &c.seen {
            mask[v.surfel] = true;
        }
    }
    mask
}

fn bench(c: &mut Criterion) {
    let scene = Scene::load("maps/bridge_channel.json".as_ref()).unwrap();
    let robot = RobotModel::from_file("robots/ur5e_camera.urdf".as_ref()).unwrap();
    let arm = ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
    // The light where the URDF mounts it (as `simulate inspect` places it).
    let light = robot
        .chain_between("camera_color_optical_frame", "light_link")
        .unwrap()
        .forward_vec(&[])
        .translation
        .vector;
    let sensor = Sensor {
        camera: CameraIntrinsics::centred(640, 480, 525.0),
        light: LightSource::at(light.x, light.y, light.z),
        border_px: 4.0,
    };
    let rules = VisibilityRules::default();
    let options = CoverageOptions::default();
    let from_scratch = |arm: &ArmReach| {
        let prior = prior_from_scene(&scene, 0.02).unwrap();
        let occ = occluder_of(&scene);
        let surfels = &prior.surfels.surfels;
        let mask = reachable(surfels, &sensor, &occ, &rules, arm);
        plan_coverage_sweep(
            surfels,
            Some(&mask),
            &sensor,
            &occ,
            &rules,
            arm,
            None,
            &options,
        )
    };
    // One timed run of each phase, for the record.
    let prior = prior_from_scene(&scene, 0.02).unwrap();
    let occ = occluder_of(&scene);
    let surfels = &prior.surfels.surfels;
    let t = std::time::Instant::now();
    let mask = reachable(surfels, &sensor, &occ, &rules, &arm);
    let t_pool = t.elapsed();
    let t = std::time::Instant::now();
    let pass_views = feasible_pass_views(
        surfels,
        Some(&mask),
        &sensor,
        &occ,
        &rules,
        &arm,
        &options.layout,
        &options.rolls_deg,
    );
    let t_pass = t.elapsed();
    let t = std::time::Instant::now();
    let sweep = cover_pass_views(
        &pass_views,
        surfels.len(),
        &occ,
        &rules,
        &arm,
        None,
        &options,
    );
    let t_cover = t.elapsed();
    eprintln!(
        "{} surfels, {} reachable: pool {t_pool:?}; {} of {} pass views feasible in {t_pass:?}; cover {} views {:?} in {t_cover:?}",
        surfels.len(),
        mask.iter().filter(|&&m| m).count(),
        pass_views.views.len(),
        pass_views.proposed,
        sweep.views.len(),
        sweep.layer_views
    );
    let bound = ReachBound::of(arm.chain()).unwrap();
    let laid_out = surfmap::plan::sweep::plan_passes(
        &surfels
            .iter()
            .zip(&mask)
            .filter(|(_, &m)| m)
            .map(|(s, _)| s.clone())
            .collect::<Vec<_>>(),
        &sensor,
        &options.layout,
    )
    .1;
    let (mut total, mut refused) = (0, 0);
    for p in &laid_out {
        for v in &p.views {
            if let Some(pose) = surfmap::plan::view::look_at(&v.eye, &v.target, &v.down, 0.0) {
                total += 1;
                refused += !bound.admits(&pose, 0.01) as usize;
            }
        }
    }
    eprintln!(
        "reach bound {:.3} m: refuses {refused} of {total} laid-out poses (roll 0) before IK",
        bound.max_m
    );
    let mut g = c.benchmark_group("coverage_sweep");
    g.sample_size(10);
    g.bench_function("bridge_channel_from_scratch", |b| {
        b.iter(|| from_scratch(&arm))
    });
    let no_bound = arm.clone().without_reach_bound();
    g.bench_function("bridge_channel_from_scratch_ik_on_every_pose", |b| {
        b.iter(|| from_scratch(&no_bound))
    });
    g.bench_function("pass_views_feasible", |b| {
        b.iter(|| {
            feasible_pass_views(
                surfels,
                Some(&mask),
                &sensor,
                &occ,
                &rules,
                &arm,
                &options.layout,
                &options.rolls_deg,
            )
        })
    });
    g.bench_function("set_cover_and_order", |b| {
        b.iter(|| {
            cover_pass_views(
                &pass_views,
                surfels.len(),
                &occ,
                &rules,
                &arm,
                None,
                &options,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
