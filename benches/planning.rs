//! Planning benchmark: candidate feasibility (ray-cast visibility of every surfel) and greedy
//! selection over 500 candidate views of the bundled structure (maps/bridge_channel.json), with
//! the arm's links checked as `surfmap plan` checks them (and once without, for comparison), and
//! the step as `surfmap plan` runs it since 2026-12-22: the links also kept 1 cm from each other,
//! the moves timed at the joints' speed limits and the leaders' moves routed clear.
#![allow(missing_docs)] // criterion_group! generates an undocumented function
use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::plan::arm_body::ArmBody;
use surfmap::plan::candidates::{feasible_candidates, propose_poses};
use surfmap::plan::greedy::{select_greedy, select_greedy_with, GreedyOptions};
use surfmap::plan::prior::{occluder_of, prior_from_scene};
use surfmap::plan::reach::{ArmReach, FreeCamera};
use surfmap::plan::route::{RouteOptions, RoutedMoves};
use surfmap::plan::self_collision::SelfCollision;
use surfmap::plan::travel::TravelCost;
use surfmap::plan::{CandidateOptions, Confusion, ObservationModel, Sensor, VisibilityRules};
use surfmap::robot::mesh::PackageSearch;
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

fn bench(c: &mut Criterion) {
    let scene = Scene::load("maps/bridge_channel.json".as_ref()).unwrap();
    let prior = prior_from_scene(&scene, 0.02).unwrap();
    let occ = occluder_of(&scene);
    let sensor = Sensor {
        camera: CameraIntrinsics::centred(640, 480, 525.0),
        light: LightSource::at(0.0, -0.07, 0.0),
        border_px: 4.0,
    };
    // The measured model the planner uses (the fused belief after one frame, 25 outcomes per
    // bin); `label` keeps the old comparison with a 4-outcome label confusion.
    // As the planner uses it by default (`--edge-channels pooled`).
    let model =
        ObservationModel::read_with("datasets/observation_model.json".as_ref(), false).unwrap();
    // As `surfmap plan` and `simulate inspect`: the surfels seen at 45° up to what the model
    // measured (65°) are credited to a view's gain.
    let rules = VisibilityRules::default().crediting(
        model.max_incidence_deg(),
        surfmap::map::MapConfig::default().rule.max_incidence_deg as f64,
    );
    eprintln!(
        "oblique surfels credited up to {}°",
        rules.credit_max_incidence_deg
    );
    let label =
        ObservationModel::uniform(scene.class_names().to_vec(), Confusion::symmetric(4, 0.9));
    eprintln!(
        "observation model: {} bins, fused = {}, {} outcomes per view",
        model.bin_count(),
        model.is_fused(),
        model.bin(0).outcomes()
    );
    let surfels = &prior.surfels.surfels;
    eprintln!("{} surfels", surfels.len());
    let poses = propose_poses(
        surfels,
        &rules,
        &CandidateOptions {
            proposals: 500,
            ..Default::default()
        },
    );
    let t = std::time::Instant::now();
    let (cands, stats) = feasible_candidates(&poses, surfels, &sensor, &occ, &rules, &FreeCamera);
    eprintln!("{stats:?} in {:?}", t.elapsed());
    let robot = RobotModel::from_file("robots/ur5e_camera.urdf".as_ref()).unwrap();
    // as `surfmap plan`: the arm's links' collision shapes checked too
    let camera_only = ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
    let body = ArmBody::of(&robot, camera_only.chain(), &PackageSearch::default()).unwrap();
    eprintln!("{} collision shapes on the arm", body.parts().len());
    let own = SelfCollision::new(&body, camera_only.chain(), &[], rules.self_clearance_m);
    let arm = camera_only.clone().with_body(body);
    let arm_self = arm.clone().with_self_collision(own);
    let t = std::time::Instant::now();
    let (arm_cands, arm_stats) = feasible_candidates(&poses, surfels, &sensor, &occ, &rules, &arm);
    eprintln!("UR5e IK: {arm_stats:?} in {:?}", t.elapsed());
    let t = std::time::Instant::now();
    let (_, all_ik) = feasible_candidates(
        &poses,
        surfels,
        &sensor,
        &occ,
        &rules,
        &arm.clone().without_reach_bound(),
    );
    eprintln!(
        "UR5e IK on every pose (no reach bound): {all_ik:?} in {:?}",
        t.elapsed()
    );
    // what `surfmap plan` and the closed loop's NBV propose: only where the arm can put the camera
    let workspace = surfmap::plan::reach::Reachability::workspace(&arm);
    let ws_poses = propose_poses(
        surfels,
        &rules,
        &CandidateOptions {
            proposals: 500,
            workspace,
            ..Default::default()
        },
    );
    let t = std::time::Instant::now();
    let (_, ws_stats) = feasible_candidates(&ws_poses, surfels, &sensor, &occ, &rules, &arm);
    eprintln!(
        "UR5e IK, proposals in the arm's workspace {workspace:?}: {ws_stats:?} in {:?}",
        t.elapsed()
    );
    // 10 views chosen greedily from `cands` through `model`
    let greedy_10 = |cands: &[surfmap::plan::candidates::Candidate], model: &ObservationModel| {
        let options = GreedyOptions {
            views: 10,
            ..Default::default()
        };
        select_greedy(cands, surfels, model, &options)
    };
    // one planning step: the feasible views of `proposals`, then 10 of them greedily
    let plan_10_with = |proposals: &[nalgebra::Isometry3<f64>], arm: &ArmReach| {
        let (cands, _) = feasible_candidates(proposals, surfels, &sensor, &occ, &rules, arm);
        greedy_10(&cands, &model)
    };
    let plan_10 = |proposals: &[nalgebra::Isometry3<f64>]| plan_10_with(proposals, &arm);
    // as `surfmap plan` runs it: links kept apart too, moves timed and the leaders' moves routed
    let travel = TravelCost::of(&arm_self, 1.0);
    let route_options = RouteOptions {
        clearance_m: rules.camera_radius_m,
        arm_clearance_m: rules.arm_clearance_m,
        self_clearance_m: rules.self_clearance_m,
        ..RouteOptions::default()
    };
    let plan_10_routed = |proposals: &[nalgebra::Isometry3<f64>]| {
        let (cands, _) = feasible_candidates(proposals, surfels, &sensor, &occ, &rules, &arm_self);
        let moves = RoutedMoves {
            arm: &arm_self,
            occluder: &occ,
            limits: arm_self.chain().limits(),
            travel: &travel,
            options: &route_options,
        };
        let options = GreedyOptions {
            views: 10,
            travel: travel.clone(),
            ..Default::default()
        };
        let picks = select_greedy_with(&cands, surfels, &model, &options, &moves);
        (cands.len(), picks)
    };
    {
        let t = std::time::Instant::now();
        let (n, picks) = plan_10_routed(&ws_poses);
        eprintln!(
            "routed step: {n} feasible, {} views, {} passed over (move not clear), moves {:.2} s, in {:?}",
            picks.len(),
            picks.iter().map(|p| p.moves_refused).sum::<usize>(),
            picks.iter().map(|p| p.travel_s).sum::<f64>(),
            t.elapsed()
        );
    }
    let mut g = c.benchmark_group("planning");
    g.bench_function("plan_500_workspace_candidates_ur5e_ik_and_greedy_10", |b| {
        b.iter(|| plan_10(&ws_poses))
    });
    g.bench_function(
        "plan_500_workspace_candidates_ur5e_self_checked_routed_greedy_10",
        |b| b.iter(|| plan_10_routed(&ws_poses)),
    );
    g.bench_function(
        "plan_500_workspace_candidates_ur5e_ik_and_greedy_10_camera_only",
        |b| b.iter(|| plan_10_with(&ws_poses, &camera_only)),
    );
    g.bench_function("plan_500_candidates_ur5e_ik_and_greedy_10", |b| {
        b.iter(|| plan_10(&poses))
    });
    let _ = arm_cands;
    g.sample_size(10);
    g.bench_function("feasible_500_free_camera", |b| {
        b.iter(|| feasible_candidates(&poses, surfels, &sensor, &occ, &rules, &FreeCamera))
    });
    g.bench_function("greedy_10_of_500", |b| b.iter(|| greedy_10(&cands, &model)));
    g.bench_function("greedy_10_of_500_label_confusion", |b| {
        b.iter(|| greedy_10(&cands, &label))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
