//! Evaluation of a map against a known structure (a scene file under `maps/`, in the map's frame):
//! point accuracy (the fused label of each surfel against the surface type of the nearest true
//! surface point), geometric error (distance of each surfel's fused position to the true surface,
//! metres: median, mean, 90th percentile), and coverage of the structure (the share of its
//! surface area, sampled on a grid, that has a surfel on it — in total, per class, with the right
//! label, and with the right label and a confident belief). Hidden faces (box interiors, faces
//! against other faces) count in the structure's area, so full coverage is not always reachable.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{belief, SurfelMap, VoxelKey};
use crate::error::{Error, Result};
use crate::sim::Scene;

/// Options of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvaluationOptions {
    /// Max posterior at or above which a correct surfel counts as confidently correct.
    pub confident: f64,
    /// Grid step of the coverage sampling, metres (default: half a cell).
    pub coverage_step_m: Option<f64>,
}

impl Default for EvaluationOptions {
    fn default() -> Self {
        EvaluationOptions {
            confident: 0.9,
            coverage_step_m: None,
        }
    }
}

/// Per-class figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassEvaluation {
    /// Class name.
    pub class: String,
    /// Surfels whose true class is this one.
    pub surfels: usize,
    /// Share of them labelled correctly (`null` when none).
    pub accuracy: Option<f64>,
    /// True area of the class in the structure, m² (sampled).
    pub true_area_m2: f64,
    /// Share of that area with a surfel on it.
    pub coverage: f64,
    /// Share of that area with a correctly labelled surfel on it.
    pub correct_coverage: f64,
}

/// The evaluation of a map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Surfels evaluated.
    pub surfels: usize,
    /// Share of surfels whose label is the true class of the nearest surface.
    pub point_accuracy: f64,
    /// The same, each surfel weighted by its area.
    pub area_accuracy: f64,
    /// Median distance of the surfel positions to the true surface, metres.
    pub median_geometric_error_m: f64,
    /// Mean distance, metres.
    pub mean_geometric_error_m: f64,
    /// 90th percentile of the distance, metres.
    pub p90_geometric_error_m: f64,
    /// Share of surfels farther than two cells from any true surface.
    pub outlier_share: f64,
    /// Share of the structure's surface area with a surfel on it.
    pub coverage: f64,
    /// Share with a correctly labelled surfel on it.
    pub correct_coverage: f64,
    /// Share with a correctly labelled surfel of max posterior ≥ `confident`.
    pub confident_correct_coverage: f64,
    /// The confidence threshold used.
    pub confident: f64,
    /// Total (sampled) area of the structure, m².
    pub structure_area_m2: f64,
    /// Confusion matrix over surfels, rows = truth, columns = label.
    pub confusion: Vec<Vec<u64>>,
    /// Per class.
    pub per_class: Vec<ClassEvaluation>,
}

/// Evaluate `map` against `scene` (same frame, same class list).
pub fn evaluate(map: &SurfelMap, scene: &Scene, options: &EvaluationOptions) -> Result<Evaluation> {
    if scene.class_names() != map.classes() {
        return Err(Error::Model(format!(
            "the structure's classes {:?} differ from the map's {:?}",
            scene.class_names(),
            map.classes()
        )));
    }
    let k = map.class_count();
    let cell = map.config().cell_size_m;
    let areas = map.surfel_areas();
    // per surfel: (truth, label, confidence, distance, area)
    let per: Vec<(usize, usize, f64, f64, f64)> = (0..map.len())
        .into_par_iter()
        .filter_map(|i| {
            let p = map.surfels()[i].position();
            let near = scene.nearest_surface(&p)?;
            let post = map.posterior_vec(i);
            let (label, conf) = belief::argmax(&post);
            Some((near.class as usize, label, conf, near.distance, areas[i]))
        })
        .collect();
    let n = per.len();
    let mut confusion = vec![vec![0u64; k]; k];
    let (mut ok, mut area_ok, mut area_all, mut outliers) = (0usize, 0.0, 0.0, 0usize);
    let mut dist: Vec<f64> = Vec::with_capacity(n);
    for &(t, l, _, d, a) in &per {
        confusion[t.min(k - 1)][l] += 1;
        if t == l {
            ok += 1;
            area_ok += a;
        }
        area_all += a;
        outliers += (d > 2.0 * cell) as usize;
        dist.push(d);
    }
    dist.sort_by(f64::total_cmp);
    let quantile = |q: f64| -> f64 {
        if dist.is_empty() {
            return f64::NAN;
        }
        dist[((dist.len() - 1) as f64 * q).round() as usize]
    };
    // coverage: sample every face on a grid
    let step = options.coverage_step_m.unwrap_or(cell / 2.0).max(1e-4);
    let mut true_area = vec![0.0; k];
    let mut covered = vec![0.0; k];
    let mut covered_ok = vec![0.0; k];
    let mut confident_ok = 0.0;
    for face in scene.faces() {
        let (nu, nv) = (
            (face.size[0] / step).ceil().max(1.0) as usize,
            (face.size[1] / step).ceil().max(1.0) as usize,
        );
        let (du, dv) = (face.size[0] / nu as f64, face.size[1] / nv as f64);
        let da = du * dv;
        let outward_only = face.name.contains('/');
        let normal = face.normal.into_inner();
        let axis = normal.iamax();
        let results: Vec<(usize, bool, bool, bool)> = (0..nu * nv)
            .into_par_iter()
            .map(|s| {
                let (iu, iv) = (s % nu, s / nu);
                let (u, v) = ((iu as f64 + 0.5) * du, (iv as f64 + 0.5) * dv);
                let p = face.origin + face.u_axis.into_inner() * u + face.v_axis.into_inner() * v;
                let class = face.class_at_uv(u, v) as usize;
                let Some(key) = VoxelKey::of(&p, cell) else {
                    return (class, false, false, false);
                };
                let mut best: Option<(usize, f64)> = None;
                for d in [0, -1, 1] {
                    let mut q = key;
                    match axis {
                        0 => q.x += d,
                        1 => q.y += d,
                        _ => q.z += d,
                    }
                    let Some(j) = map.find(q) else { continue };
                    let dot = map.surfels()[j].normal().dot(&normal);
                    let agrees = if outward_only {
                        dot > 0.5
                    } else {
                        dot.abs() > 0.5
                    };
                    if agrees {
                        let post = map.posterior_vec(j);
                        best = Some(belief::argmax(&post));
                        break;
                    }
                }
                match best {
                    None => (class, false, false, false),
                    Some((l, c)) => (
                        class,
                        true,
                        l == class,
                        l == class && c >= options.confident,
                    ),
                }
            })
            .collect();
        for (class, cov, right, conf) in results {
            let c = class.min(k - 1);
            true_area[c] += da;
            if cov {
                covered[c] += da;
            }
            if right {
                covered_ok[c] += da;
            }
            if conf {
                confident_ok += da;
            }
        }
    }
    let total: f64 = true_area.iter().sum();
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
    let per_class = (0..k)
        .map(|c| {
            let row: u64 = confusion[c].iter().sum();
            ClassEvaluation {
                class: map.classes()[c].clone(),
                surfels: row as usize,
                accuracy: (row > 0).then(|| confusion[c][c] as f64 / row as f64),
                true_area_m2: true_area[c],
                coverage: ratio(covered[c], true_area[c]),
                correct_coverage: ratio(covered_ok[c], true_area[c]),
            }
        })
        .collect();
    Ok(Evaluation {
        surfels: n,
        point_accuracy: ratio(ok as f64, n as f64),
        area_accuracy: ratio(area_ok, area_all),
        median_geometric_error_m: quantile(0.5),
        mean_geometric_error_m: if n > 0 {
            dist.iter().sum::<f64>() / n as f64
        } else {
            f64::NAN
        },
        p90_geometric_error_m: quantile(0.9),
        outlier_share: ratio(outliers as f64, n as f64),
        coverage: ratio(covered.iter().sum(), total),
        correct_coverage: ratio(covered_ok.iter().sum(), total),
        confident_correct_coverage: ratio(confident_ok, total),
        confident: options.confident,
        structure_area_m2: total,
        confusion,
        per_class,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::CameraIntrinsics;
    use crate::map::synthetic::SyntheticView;
    use crate::map::{integrate, FrameId, MapConfig};
    use nalgebra::Point3;

    /// The synthetic striped plane (z = 0, class round(x / 5 cm) mod 4) as a scene file.
    fn striped_scene(dir: &std::path::Path) -> Scene {
        let mut patches = Vec::new();
        for j in -7i32..=7 {
            let class = ["painted", "timber", "rusted", "blasted"][j.rem_euclid(4) as usize];
            let (x0, x1) = ((j as f64 - 0.5) * 0.05, (j as f64 + 0.5) * 0.05);
            let (u0, u1) = ((x0 + 0.3).max(0.0), (x1 + 0.3).min(0.6));
            if u1 > u0 {
                patches.push(format!(r#"{{"class":"{class}","rect":[{u0},0,{u1},0.6]}}"#));
            }
        }
        let json = format!(
            r#"{{"name":"striped","classes":["painted","timber","rusted","blasted"],"texture_seed":1,
            "view":{{"point":[0,0,0],"normal":[0,0,1],"tilt_towards":[1,0,0],"up":[0,1,0]}},
            "surfaces":[{{"type":"quad","name":"plane","origin":[-0.3,-0.3,0],"u":[0.6,0,0],
            "v":[0,0.6,0],"class":"painted","patches":[{}]}}]}}"#,
            patches.join(",")
        );
        let p = dir.join("striped.json");
        std::fs::write(&p, json).unwrap();
        Scene::load(&p).unwrap()
    }

    #[test]
    fn evaluates_a_fused_synthetic_plane() {
        let dir = tempfile::tempdir().unwrap();
        let scene = striped_scene(dir.path());
        let classes: Vec<String> = scene.class_names().to_vec();
        let mut map = SurfelMap::new(MapConfig::default(), classes).unwrap();
        let mut single = 0.0;
        for n in 0..8i64 {
            let a = n as f64 * 0.8;
            let eye = Point3::new(0.08 * a.cos(), 0.08 * a.sin(), 0.6);
            let mut v = SyntheticView::new(
                FrameId::new("eval", n),
                CameraIntrinsics::centred(96, 72, 100.0),
                eye,
                Point3::origin(),
            );
            v.seed = n as u64;
            let f = v.render();
            single += f.single_view_accuracy() / 8.0;
            let r = integrate(&f.observation(), 0.01, 4, &map.config().rule).unwrap();
            map.add_frame(r).unwrap();
        }
        let e = evaluate(&map, &scene, &EvaluationOptions::default()).unwrap();
        assert_eq!(e.surfels, map.len());
        // fusion of 80 %-right views, checked against the scene's own patch layout
        assert!(
            e.point_accuracy > 0.95 && e.point_accuracy > single + 0.1,
            "{e:?}"
        );
        // points carry at most ±0.2 % depth noise at 0.6 m (±1.2 mm), centroids average it
        assert!(
            e.median_geometric_error_m < 0.0008,
            "{}",
            e.median_geometric_error_m
        );
        assert_eq!(e.outlier_share, 0.0);
        assert!((e.structure_area_m2 - 0.36).abs() < 1e-9);
        // the coverage matches the map's own area estimate of the plane
        let observed = map.summary().observed_area_m2;
        let rel = (e.coverage * 0.36 - observed).abs() / observed;
        assert!(
            rel < 0.05,
            "coverage {} vs observed {observed} m²",
            e.coverage
        );
        assert!(e.confident_correct_coverage <= e.correct_coverage);
        assert!(e.correct_coverage <= e.coverage);
        // a map of other classes is refused
        let other = SurfelMap::new(MapConfig::default(), vec!["a".into()]).unwrap();
        assert!(evaluate(&other, &scene, &EvaluationOptions::default())
            .unwrap_err()
            .to_string()
            .contains("classes"));
    }
}
