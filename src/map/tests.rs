//! Tests of fusion on synthetic observations of a striped plane.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use proptest::prelude::*;

use super::synthetic::{stripe_class, SyntheticFrame, SyntheticView};
use super::*;
use crate::frame::CameraIntrinsics;

const CLASSES: [&str; 4] = ["painted", "timber", "rusted", "blasted"];

fn classes() -> Vec<String> {
    CLASSES.iter().map(|s| s.to_string()).collect()
}

fn view(source: &str, n: i64) -> SyntheticView {
    let cam = CameraIntrinsics::centred(80, 60, 90.0);
    let a = n as f64 * 0.7;
    let eye = Point3::new(0.1 * a.cos(), 0.1 * a.sin(), 0.55 + 0.03 * (n % 4) as f64);
    let mut v = SyntheticView::new(
        FrameId::new(source, n * 1_000_000),
        cam,
        eye,
        Point3::new(0.0, 0.0, 0.0),
    );
    v.seed = 7 + n as u64;
    v
}

fn record(map: &SurfelMap, f: &SyntheticFrame) -> FrameRecord {
    integrate(
        &f.observation(),
        map.config().cell_size_m,
        map.class_count(),
        &map.config().rule,
    )
    .unwrap()
}

fn frames(source: &str, n: usize) -> Vec<SyntheticFrame> {
    (0..n).map(|i| view(source, i as i64).render()).collect()
}

fn empty() -> SurfelMap {
    SurfelMap::new(MapConfig::default(), classes()).unwrap()
}

fn fuse(order: &[usize], all: &[SyntheticFrame]) -> SurfelMap {
    let mut m = empty();
    for &i in order {
        let r = record(&m, &all[i]);
        m.add_frame(r).unwrap();
    }
    m
}

/// Largest difference between two maps (beliefs, positions, normals, weights); panics if their
/// surfel sets, counts, extremes or samples differ.
fn max_difference(a: &SurfelMap, b: &SurfelMap) -> f64 {
    assert_eq!(a.len(), b.len(), "surfel counts differ");
    let mut worst = 0f64;
    let (mut pa, mut pb) = (vec![0.0; a.class_count()], vec![0.0; b.class_count()]);
    for i in 0..a.len() {
        let sa = &a.surfels()[i];
        let j = b.find(sa.key).expect("surfel missing in the other map");
        let sb = &b.surfels()[j];
        assert_eq!(sa.frames, sb.frames);
        assert_eq!(sa.pixels, sb.pixels);
        assert_eq!(sa.best_cos_incidence, sb.best_cos_incidence);
        assert_eq!(sa.best_distance_m, sb.best_distance_m);
        assert_eq!(sa.samples, sb.samples);
        a.posterior(i, &mut pa);
        b.posterior(j, &mut pb);
        for (x, y) in pa.iter().zip(&pb) {
            worst = worst.max((x - y).abs());
        }
        for (x, y) in a.log_belief(i).iter().zip(b.log_belief(j)) {
            worst = worst.max((x - y).abs());
        }
        worst = worst.max((sa.position() - sb.position()).norm());
        worst = worst.max((sa.normal() - sb.normal()).norm());
        worst = worst.max((sa.weight - sb.weight).abs());
    }
    worst
}

#[test]
fn fused_belief_sums_to_one_and_names_the_stripes() {
    let all = frames("a", 8);
    let m = fuse(&(0..8).collect::<Vec<_>>(), &all);
    assert!(m.len() > 100, "{} surfels", m.len());
    let mut ok = 0;
    let mut single = 0.0;
    for f in &all {
        single += f.single_view_accuracy() / all.len() as f64;
    }
    for i in 0..m.len() {
        let p = m.posterior_vec(i);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let s = &m.surfels()[i];
        let c = s.key.centre(0.01);
        let truth = stripe_class(c.x, 0.05, 4);
        ok += (belief::argmax(&p).0 == truth) as usize;
        // surfels lie on the plane z = 0 (points carry ±0.2 % depth noise)
        assert!(s.position().z.abs() < 0.003, "{}", s.position().z);
        assert!(s.normal().dot(&Vector3::z()) > 0.999);
    }
    let fused = ok as f64 / m.len() as f64;
    // fusion beats one view (single-view accuracy is about 80 % by construction)
    assert!(fused > single + 0.1, "fused {fused}, single {single}");
}

#[test]
fn one_confident_wrong_frame_does_not_flip_ten_good_ones() {
    // ten good frames, each wrong on 5 % of its pixel blocks
    let good: Vec<SyntheticFrame> = (0..10)
        .map(|i| {
            let mut v = view("good", i);
            let a = i as f64 * 0.7;
            v.eye = Point3::new(0.03 * a.cos(), 0.03 * a.sin(), 0.55 + 0.01 * i as f64);
            v.error_rate = 0.05;
            v.render()
        })
        .collect();
    // the wrong frame is closer (more pixels per surfel) and says the next class with p ≈ 1 − 1e-7
    let mut bad = view("bad", 3);
    bad.eye = Point3::new(0.0, 0.0, 0.25);
    bad.wrong_everywhere = Some((1, 0.999_999_9));
    let bad = bad.render();
    // surfels that all ten good frames saw and each, on its own, gave the same class
    let agreed = |m: &SurfelMap| -> Vec<(VoxelKey, usize)> {
        (0..m.len())
            .filter_map(|i| {
                let key = m.surfels()[i].key.pack();
                let mut votes = m.frames().iter().map(|f| {
                    f.find(key).map(|(_, ll)| {
                        let ll: Vec<f64> = ll.iter().map(|&x| x as f64).collect();
                        belief::argmax(&ll).0
                    })
                });
                let first = votes.next()??;
                let all_agree = m.frames().len() == 10 && votes.all(|v| v == Some(first));
                all_agree.then_some((m.surfels()[i].key, first))
            })
            .collect()
    };
    let with = |rule: FusionRule| -> (usize, usize) {
        let cfg = MapConfig {
            rule,
            ..Default::default()
        };
        let mut m = SurfelMap::new(cfg, classes()).unwrap();
        for f in &good {
            let r = record(&m, f);
            m.add_frame(r).unwrap();
        }
        let r = record(&m, &bad);
        let before: Vec<_> = agreed(&m)
            .into_iter()
            .filter(|(key, _)| r.find(key.pack()).is_some())
            .collect();
        m.add_frame(r).unwrap();
        let flipped = before
            .iter()
            .filter(|(key, c)| {
                let i = m.find(*key).unwrap();
                belief::argmax(&m.posterior_vec(i)).0 != *c
            })
            .count();
        (before.len(), flipped)
    };
    let (n, flipped) = with(FusionRule::default());
    assert!(n > 50, "only {n} surfels the good frames agree on");
    eprintln!("clamped+tempered rule: {flipped} of {n} agreed surfels flipped");
    assert_eq!(flipped, 0, "{flipped} of {n} agreed surfels flipped");
    // the naive rule (independent pixels, no clamping) does flip them: the test has teeth
    let (n, flipped) = with(FusionRule {
        clamp_epsilon: 1e-6,
        neighbour_correlation: 0.0,
        ..Default::default()
    });
    eprintln!("naive rule: {flipped} of {n} agreed surfels flipped");
    assert!(flipped > n / 2, "naive rule flipped only {flipped} of {n}");
}

#[test]
fn removing_a_frame_equals_never_adding_it() {
    let all = frames("r", 5);
    let full = fuse(&[0, 1, 2, 3, 4], &all);
    let without = fuse(&[0, 1, 3, 4], &all);
    let mut m = full.clone();
    let rec = m.remove_frame(&all[2].id).unwrap();
    assert_eq!(rec.id, all[2].id);
    assert!(max_difference(&m, &without) < 1e-9);
    assert!(m.remove_frame(&all[2].id).is_err());
    // remove a whole source
    let mut m = full.clone();
    assert_eq!(m.remove_source("r"), 5);
    assert!(m.is_empty() && m.frames().is_empty());
}

#[test]
fn frame_added_twice_is_refused() {
    let all = frames("d", 1);
    let mut m = empty();
    let r = record(&m, &all[0]);
    m.add_frame(r.clone()).unwrap();
    let e = m.add_frame(r).unwrap_err().to_string();
    assert!(e.contains("already"), "{e}");
}

#[test]
fn frames_added_together_are_added_all_or_none() {
    let all = frames("t", 4);
    let before = fuse(&[0, 1], &all);
    let (r2, r3) = (record(&before, &all[2]), record(&before, &all[3]));
    // a good record before one already in the map, and two of one identity: nothing changes
    for (batch, says) in [
        (
            vec![r2.clone(), record(&before, &all[1])],
            "already in the map",
        ),
        (vec![r2.clone(), r3.clone(), r2.clone()], "twice among"),
    ] {
        let mut m = before.clone();
        let e = m.add_frames(batch).unwrap_err().to_string();
        assert!(e.contains(says), "{e}");
        assert_eq!(m.frames(), before.frames());
        assert_eq!(max_difference(&m, &before), 0.0);
    }
    // else the map of adding them one by one, bit for bit
    let mut together = before.clone();
    together.add_frames(vec![r2, r3]).unwrap();
    let one_by_one = fuse(&[0, 1, 2, 3], &all);
    assert_eq!(together.frames(), one_by_one.frames());
    assert_eq!(max_difference(&together, &one_by_one), 0.0);
}

#[test]
fn a_merge_with_a_bad_record_leaves_the_map_as_it_was() {
    let all = frames("t", 4);
    let before = fuse(&[0, 1], &all);
    let mut other = fuse(&[2, 3], &all);
    other.runs.push(RunInfo {
        source: "t".into(),
        frames_used: 2,
        frames_dropped: Default::default(),
        provenance: Default::default(),
    });
    // the second record of the other map lost a value: refused after the first was checked
    other.frames[1].log_likelihood.pop();
    let mut m = before.clone();
    let e = m.absorb(other).unwrap_err().to_string();
    assert!(e.contains("log-likelihood values"), "{e}");
    assert_eq!(m.frames(), before.frames());
    assert_eq!(m.runs(), before.runs());
    assert_eq!(max_difference(&m, &before), 0.0);
}

#[test]
fn reintegration_after_pose_correction() {
    let all = frames("p", 3);
    let mut m = fuse(&[0, 1, 2], &all);
    let reference = m.clone();
    // identity correction changes nothing
    m.reintegrate_frame(&all[1].id, all[1].camera_to_base)
        .unwrap();
    assert!(max_difference(&m, &reference) < 1e-6);
    // moving frame 1 by exactly 3 cells along x moves its contributions by exactly 3 keys
    let shift = Isometry3::from_parts(Translation3::new(0.03, 0.0, 0.0), Default::default());
    let corrected = shift * all[1].camera_to_base;
    let mut moved = empty();
    moved.add_frame(record(&moved, &all[1])).unwrap();
    moved.reintegrate_frame(&all[1].id, corrected).unwrap();
    let original = {
        let mut o = empty();
        o.add_frame(record(&o, &all[1])).unwrap();
        o
    };
    let mut same = 0;
    for i in 0..original.len() {
        let k = original.surfels()[i].key;
        let k2 = VoxelKey { x: k.x + 3, ..k };
        if let Some(j) = moved.find(k2) {
            let d = (moved.surfels()[j].position()
                - original.surfels()[i].position()
                - Vector3::new(0.03, 0.0, 0.0))
            .norm();
            assert!(d < 1e-6);
            for (a, b) in original.log_belief(i).iter().zip(moved.log_belief(j)) {
                assert!((a - b).abs() < 1e-9);
            }
            same += 1;
        }
    }
    // centroids within 1e-7 m of a cell border may round to the neighbour cell
    assert!(
        same as f64 > 0.99 * original.len() as f64,
        "{same}/{}",
        original.len()
    );
}

#[test]
fn file_round_trip_and_bad_files() {
    let all = frames("f", 3);
    let mut m = fuse(&[0, 1, 2], &all);
    m.set_run_info(RunInfo {
        source: "f".into(),
        frames_used: 3,
        ..Default::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.surfmap");
    m.write(&p).unwrap();
    let back = SurfelMap::read(&p).unwrap();
    assert_eq!(max_difference(&m, &back), 0.0);
    assert_eq!(back.runs(), m.runs());
    assert_eq!(back.frames(), m.frames());
    let bytes = std::fs::read(&p).unwrap();
    // truncated
    let e = SurfelMap::decode(&bytes[..bytes.len() / 2]).unwrap_err();
    assert!(e.contains("truncated"), "{e}");
    // corrupt
    let mut c = bytes.clone();
    c[100] ^= 0x40;
    let e = SurfelMap::decode(&c).unwrap_err();
    assert!(e.contains("checksum"), "{e}");
    // another version (this build writes 3 and also reads 1 and 2)
    for other in [0u32, 4, 0xffff_ffff] {
        let mut v = bytes.clone();
        v[8..12].copy_from_slice(&other.to_le_bytes());
        let e = SurfelMap::decode(&v).unwrap_err();
        assert!(e.contains(&format!("version {other},")), "{e}");
        assert!(e.contains("reads versions 1 to 3"), "{e}");
    }
    // foreign
    let e = SurfelMap::decode(b"ply\nformat ascii 1.0\n").unwrap_err();
    assert!(e.contains("magic"), "{e}");
    let e = SurfelMap::read(&dir.path().join("none"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// The same frames in any order give the same map.
    #[test]
    fn fusion_is_order_independent(perm in Just((0..6usize).collect::<Vec<_>>()).prop_shuffle()) {
        let all = frames("o", 6);
        let a = fuse(&[0, 1, 2, 3, 4, 5], &all);
        let b = fuse(&perm, &all);
        prop_assert!(max_difference(&a, &b) < 1e-9);
    }

    /// Merging maps of any partition of the frames, in any order, equals fusing them all.
    #[test]
    fn merge_equals_fuse_all(
        groups in proptest::collection::vec(0..3usize, 6),
        order in Just(vec![0usize, 1, 2]).prop_shuffle(),
    ) {
        let all: Vec<SyntheticFrame> = frames("m1", 3).into_iter().chain(frames("m2", 3)).collect();
        let reference = fuse(&[0, 1, 2, 3, 4, 5], &all);
        let mut parts: Vec<SurfelMap> = (0..3).map(|_| empty()).collect();
        for (i, &g) in groups.iter().enumerate() {
            let r = record(&parts[g], &all[i]);
            parts[g].add_frame(r).unwrap();
        }
        let ordered: Vec<SurfelMap> = order.iter().map(|&g| parts[g].clone()).collect();
        let merged = merge::merge(ordered).unwrap();
        prop_assert_eq!(merged.frames().len(), 6);
        let d = max_difference(&merged, &reference);
        prop_assert!(d < 1e-6, "difference {}", d);
        for i in 0..merged.len() {
            let s: f64 = merged.posterior_vec(i).iter().sum();
            prop_assert!((s - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn merge_refuses_overlap_and_other_classes() {
    let all = frames("x", 2);
    let a = fuse(&[0, 1], &all);
    let b = fuse(&[1], &all);
    let e = merge::merge(vec![a.clone(), b]).unwrap_err().to_string();
    assert!(e.contains("both maps"), "{e}");
    let other = SurfelMap::new(MapConfig::default(), vec!["a".into(), "b".into()]).unwrap();
    let e = merge::merge(vec![a, other]).unwrap_err().to_string();
    assert!(e.contains("classes"), "{e}");
}

#[test]
fn memory_per_surfel_is_measured() {
    let all = frames("mem", 4);
    let m = fuse(&[0, 1, 2, 3], &all);
    let per_surfel = m.surfel_memory_bytes() as f64 / m.len() as f64;
    let contributions: usize = m.frames().iter().map(|f| f.len()).sum();
    let per_contribution = m.frame_memory_bytes() as f64 / contributions as f64;
    // sanity of the accounting: a surfel holds at least its struct and belief
    assert!(per_surfel >= (std::mem::size_of::<Surfel>() + 4 * 8) as f64);
    // a contribution: its 32-bit key offset, the 38-byte compact contribution and 4 f32
    // log-likelihoods (58 bytes), plus each record's own fields shared by its contributions
    assert_eq!(std::mem::size_of::<Contribution>(), 38);
    assert!(m.frames().iter().all(|f| f.keys.is_compact()));
    let shared: usize = m
        .frames()
        .iter()
        .map(|f| std::mem::size_of::<FrameRecord>() + f.id.source.len())
        .sum();
    assert_eq!(
        m.frame_memory_bytes(),
        shared + contributions * (4 + 38 + 4 * 4),
        "vectors hold no spare capacity"
    );
    eprintln!("{per_surfel:.0} B per surfel, {per_contribution:.1} B per frame contribution");
}

#[test]
fn integration_does_not_depend_on_the_thread_count() {
    let f = view("threads", 3).render();
    let rule = crate::map::FusionRule::default();
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| integrate(&f.observation(), 0.01, 4, &rule).unwrap())
    };
    let one = on(1);
    assert!(one.len() > 10);
    assert_eq!(one, on(3));
    assert_eq!(one, on(8));
}
