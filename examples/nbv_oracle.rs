//! How few views *could* reach 95 % confident-and-correct coverage on the bundled structure
//! (README, "Next-best-view planning", oracle): every feasible view of a candidate pool is
//! rendered, classified and fused alone into an empty map, exactly as the closed loop
//! (`surfmap simulate inspect`) does; the per-surfel log-belief it leaves is recorded. Fusion is
//! additive in log space (`map::belief`), so the map after any set of views is the sum of their
//! single-view log-beliefs, and a greedy *oracle* that knows the true class and the real outcome
//! of every view picks, one at a time, the view that makes the most surfels newly confident and
//! correct. It also prints what one view does to a surfel per distance and incidence bin.
//!
//! `cargo run --release --example nbv_oracle -- [MODEL.json] [POOL] [SEED]`
//! (MODEL: the K_d classifier of `surfmap simulate inspect`, default `inspect_out/model.json`;
//! POOL: random proposals over the structure, default 1500; SEED default 1).

use std::path::PathBuf;
use std::time::Instant;

use surfmap::classify::{Classifier, SurfaceModel};
use surfmap::map::{FrameId, MapConfig, SurfelMap};
use surfmap::plan::arm_body::ArmBody;
use surfmap::plan::candidates::{feasible_candidates, propose_poses, Candidate, CandidateOptions};
use surfmap::plan::coverage::{feasible_pass_views, CoverageOptions};
use surfmap::plan::from_map::matching_surfel;
use surfmap::plan::inspect::InspectWorld;
use surfmap::plan::reach::ArmReach;
use surfmap::plan::self_collision::SelfCollision;
use surfmap::plan::sweep::SweepOptions;
use surfmap::plan::{Sensor, VisibilityRules};
use surfmap::robot::mesh::PackageSearch;
use surfmap::robot::RobotModel;
use surfmap::sim::Scene;
use surfmap::{CameraIntrinsics, LightSource};

/// One rendered candidate: where it came from and the log-belief it leaves on each surfel.
struct Outcome {
    source: &'static str,
    /// (inspectable surfel, normalised log-posterior after this frame alone).
    evidence: Vec<(u32, [f32; 4])>,
    /// Geometry of the surfels the planner's ray casts say it sees.
    seen: Vec<(u32, f32, f32)>,
}

const CONFIDENT: f64 = 0.9;

fn confident_correct(l: &[f64; 4], truth: usize) -> bool {
    let max = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = l.iter().map(|x| (x - max).exp()).sum();
    let p = (l[truth] - max).exp() / sum;
    p >= CONFIDENT && l[truth] >= max
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let model_path = PathBuf::from(args.get(1).map_or("inspect_out/model.json", |s| s));
    let pool: usize = args.get(2).map_or(Ok(1500), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let t0 = Instant::now();
    let scene = Scene::load(std::path::Path::new("maps/bridge_channel.json"))?;
    let robot = RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))?;
    let frame = "camera_color_optical_frame";
    let chain = robot.chain(frame)?;
    let l = robot
        .chain_between(frame, "light_link")?
        .forward_vec(&[])
        .translation
        .vector;
    let light = LightSource::at(l.x, l.y, l.z);
    let sensor = Sensor {
        camera: CameraIntrinsics::centred(640, 480, 525.0),
        light,
        border_px: 4.0,
    };
    let rules = VisibilityRules::default();
    // the arm as the closed loop has it: its links' collision shapes kept clear of the structure
    // and (rules.self_clearance_m) of each other
    let arm = ArmReach::new(chain);
    let body = ArmBody::of(&robot, arm.chain(), &PackageSearch::from_env(&[]))?;
    let own = SelfCollision::new(&body, arm.chain(), &[], rules.self_clearance_m);
    let arm = arm.with_body(body).with_self_collision(own);
    let classes = scene.class_names().to_vec();
    assert_eq!(classes.len(), 4, "this harness is written for 4 classes");
    let classifier = Classifier::new(SurfaceModel::read(&model_path)?);
    let world = InspectWorld::new(
        scene,
        arm,
        sensor,
        light,
        rules,
        0.02,
        1500,
        &CoverageOptions::default(),
        seed,
    )?;
    let surfels = &world.prior.surfels.surfels;
    let inspectable: Vec<usize> = (0..surfels.len())
        .filter(|&i| world.inspectable[i])
        .collect();
    let n_ins = inspectable.len();
    eprintln!(
        "{n_ins} inspectable surfels [{:.1} s]",
        t0.elapsed().as_secs_f64()
    );

    // The candidate pool: the sweep's pass views (0.6/0.75/0.9 m), passes at the ends of the
    // working range (0.5, 1.0 m), and random feasible proposals over the whole structure.
    let mut pool_views: Vec<(&'static str, Candidate)> = world
        .library
        .views
        .iter()
        .map(|c| ("pass 0.6-0.9", c.clone()))
        .collect();
    let ends = SweepOptions {
        standoffs_m: vec![0.5, 1.0],
        ..Default::default()
    };
    let end_views = feasible_pass_views(
        surfels,
        Some(&world.inspectable),
        &world.sensor,
        &world.occluder,
        &world.rules,
        &world.arm,
        &ends,
        &[0.0, 180.0],
    );
    for c in end_views.views {
        let tag = if c.standoff_m < 0.75 {
            "pass 0.5"
        } else {
            "pass 1.0"
        };
        pool_views.push((tag, c.candidate));
    }
    let poses = propose_poses(
        surfels,
        &world.rules,
        &CandidateOptions {
            proposals: pool,
            seed: seed ^ 0x0_7ac1e,
            cone_fraction: 1.0,
            workspace: None,
        },
    );
    let (random, _) = feasible_candidates(
        &poses,
        surfels,
        &world.sensor,
        &world.occluder,
        &world.rules,
        &world.arm,
    );
    pool_views.extend(random.into_iter().map(|c| ("random", c)));
    eprintln!(
        "{} candidate views [{:.1} s]",
        pool_views.len(),
        t0.elapsed().as_secs_f64()
    );

    // Render each alone and record what it leaves on every inspectable surfel.
    let mut outcomes = Vec::with_capacity(pool_views.len());
    for (i, (source, c)) in pool_views.iter().enumerate() {
        let mut map = SurfelMap::new(MapConfig::default(), classes.clone())?;
        world.observe_into(
            &mut map,
            &classifier,
            &c.reached.camera_to_base,
            FrameId::new("oracle", i as i64),
            seed.wrapping_mul(104_729) + i as u64,
        )?;
        let mut evidence = Vec::new();
        for &s in &inspectable {
            let p = &surfels[s];
            if let Some(m) = matching_surfel(&map, &p.position, &p.normal) {
                let post = map.posterior_vec(m);
                let mut e = [0f32; 4];
                for k in 0..4 {
                    e[k] = post[k].max(1e-12).ln() as f32;
                }
                evidence.push((s as u32, e));
            }
        }
        let seen = c
            .seen
            .iter()
            .filter(|v| world.inspectable[v.surfel])
            .map(|v| (v.surfel as u32, v.distance_m as f32, v.incidence_deg as f32))
            .collect();
        outcomes.push(Outcome {
            source,
            evidence,
            seen,
        });
        if (i + 1) % 100 == 0 {
            eprintln!(
                "rendered {}/{} [{:.1} s]",
                i + 1,
                pool_views.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let truth = |s: u32| world.prior.truth[s as usize] as usize;

    // What one view does: per (distance, incidence) bin of the ray-cast geometry, the share of
    // the surfels seen that come out observed, correct, and confident-and-correct.
    let d_edges = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0];
    let i_edges = [0.0, 10.0, 20.0, 30.0, 40.0, 45.0];
    let mut cells = vec![[0u64; 4]; 25];
    for o in &outcomes {
        let ev: std::collections::HashMap<u32, [f32; 4]> = o.evidence.iter().cloned().collect();
        for &(s, d, inc) in &o.seen {
            let di = d_edges[1..]
                .iter()
                .position(|&e| (d as f64) < e)
                .unwrap_or(4);
            let ii = i_edges[1..]
                .iter()
                .position(|&e| (inc as f64) < e)
                .unwrap_or(4);
            let c = &mut cells[di * 5 + ii];
            c[0] += 1;
            if let Some(e) = ev.get(&s) {
                c[1] += 1;
                let l = e.map(|x| x as f64);
                let best = (0..4).max_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap();
                if best == truth(s) {
                    c[2] += 1;
                }
                if confident_correct(&l, truth(s)) {
                    c[3] += 1;
                }
            }
        }
    }
    println!("one view, alone: confident-and-correct share of the surfels it sees (ray casts)");
    println!("distance \\ incidence   0-10°   10-20°  20-30°  30-40°  40-45°   (samples)");
    for di in 0..5 {
        let mut line = format!("{:.1}-{:.1} m           ", d_edges[di], d_edges[di + 1]);
        let mut n = 0;
        for ii in 0..5 {
            let c = cells[di * 5 + ii];
            n += c[0];
            line.push_str(&format!(
                " {:6.1}%",
                100.0 * c[3] as f64 / c[0].max(1) as f64
            ));
        }
        println!("{line}   ({n})");
    }
    let (mut seen_all, mut obs_all, mut right_all, mut cc_all) = (0, 0, 0, 0);
    for c in &cells {
        seen_all += c[0];
        obs_all += c[1];
        right_all += c[2];
        cc_all += c[3];
    }
    println!(
        "all bins: {seen_all} samples, observed {:.1} %, correct {:.1} %, confident-and-correct {:.1} %",
        100.0 * obs_all as f64 / seen_all as f64,
        100.0 * right_all as f64 / seen_all as f64,
        100.0 * cc_all as f64 / seen_all as f64
    );
    for source in ["pass 0.6-0.9", "pass 0.5", "pass 1.0", "random"] {
        let (mut n, mut seen, mut cc) = (0usize, 0usize, 0usize);
        for o in outcomes.iter().filter(|o| o.source == source) {
            n += 1;
            seen += o.seen.len();
            cc += o
                .evidence
                .iter()
                .filter(|(s, e)| confident_correct(&e.map(|x| x as f64), truth(*s)))
                .count();
        }
        println!(
            "{source:>12}: {n} views, mean {:.0} surfels seen, {:.0} confident-and-correct after the view alone",
            seen as f64 / n.max(1) as f64,
            cc as f64 / n.max(1) as f64
        );
    }

    // Geometric bound: greedy set cover of the ray-cast visibility (views to *see* 95 %).
    let target = (0.95 * n_ins as f64).ceil() as usize;
    {
        let mut covered = vec![false; surfels.len()];
        let mut used = vec![false; outcomes.len()];
        let (mut n, mut views) = (0, 0);
        while n < target && views < 60 {
            let best = (0..outcomes.len())
                .filter(|&i| !used[i])
                .max_by_key(|&i| {
                    outcomes[i]
                        .seen
                        .iter()
                        .filter(|v| !covered[v.0 as usize])
                        .count()
                })
                .unwrap();
            used[best] = true;
            for v in &outcomes[best].seen {
                if !covered[v.0 as usize] {
                    covered[v.0 as usize] = true;
                    n += 1;
                }
            }
            views += 1;
        }
        println!(
            "greedy set cover of the ray-cast visibility: {views} views see {:.1} % of the inspectable surfels",
            100.0 * n as f64 / n_ins as f64
        );
    }

    // The oracle: greedy on the true outcome of the fused views.
    for (name, allowed) in [
        ("sweep's pass views (0.6-0.9 m)", vec!["pass 0.6-0.9"]),
        (
            "pass views 0.5-1.0 m",
            vec!["pass 0.6-0.9", "pass 0.5", "pass 1.0"],
        ),
        (
            "all (passes + random)",
            vec!["pass 0.6-0.9", "pass 0.5", "pass 1.0", "random"],
        ),
    ] {
        let mut belief = vec![[0f64; 4]; surfels.len()];
        let mut ok = vec![false; surfels.len()];
        let mut used = vec![false; outcomes.len()];
        let mut n_ok = 0usize;
        let mut curve = Vec::new();
        let mut picks: Vec<&'static str> = Vec::new();
        while curve.len() < 40 {
            let gain_of = |o: &Outcome| -> i64 {
                o.evidence
                    .iter()
                    .map(|(s, e)| {
                        let s = *s as usize;
                        let mut l = belief[s];
                        for k in 0..4 {
                            l[k] += e[k] as f64;
                        }
                        confident_correct(&l, truth(s as u32)) as i64 - ok[s] as i64
                    })
                    .sum()
            };
            let best = {
                use rayon::prelude::*;
                (0..outcomes.len())
                    .into_par_iter()
                    .filter(|&i| !used[i] && allowed.contains(&outcomes[i].source))
                    .map(|i| (gain_of(&outcomes[i]), i))
                    .max()
            };
            let Some((_, i)) = best else { break };
            used[i] = true;
            picks.push(outcomes[i].source);
            for (s, e) in &outcomes[i].evidence {
                let s = *s as usize;
                for k in 0..4 {
                    belief[s][k] += e[k] as f64;
                }
                let now = confident_correct(&belief[s], truth(s as u32));
                n_ok = n_ok + now as usize - ok[s] as usize;
                ok[s] = now;
            }
            curve.push(100.0 * n_ok as f64 / n_ins as f64);
            if n_ok >= target {
                break;
            }
        }
        let reached = curve.iter().position(|&c| c >= 95.0).map(|v| v + 1);
        println!(
            "oracle over {name}: 95 % after {}; curve {}",
            reached.map_or("not within 40 views".to_string(), |v| format!("{v} views")),
            curve
                .iter()
                .enumerate()
                .filter(|(v, _)| [0, 4, 9, 14, 19, 24, 29, 39].contains(v))
                .map(|(v, c)| format!("{}:{c:.1}", v + 1))
                .collect::<Vec<_>>()
                .join(" ")
        );
        let mut tally: std::collections::BTreeMap<&str, usize> = Default::default();
        for p in &picks {
            *tally.entry(p).or_default() += 1;
        }
        println!("    picks by source: {tally:?}");
    }
    eprintln!("[{:.1} s]", t0.elapsed().as_secs_f64());
    Ok(())
}
