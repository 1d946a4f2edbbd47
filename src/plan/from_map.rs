//! The planner's view of a fused surface map ([`crate::map::SurfelMap`]): the map surfel that
//! stands for a point of the structure, and the planning surfels built from the map alone or
//! from a prior structure whose beliefs come from the map.
//!
//! A structure point is matched to the map surfel whose voxel is the point's or one of its 26
//! neighbours (depth noise moves pixels across a voxel boundary), whose position is within
//! `1.5 cells` of the point and whose normal is within 60° of the point's normal; the nearest
//! such surfel wins. A prior surfel without a match is still unobserved.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::model::ObservationModel;
use super::surfels::{PlanSurfel, PlanningSurfels};
use crate::map::{SurfelMap, VoxelKey};

/// The index of the map surfel that stands for the structure point `p` with normal `n`, if any.
pub fn matching_surfel(map: &SurfelMap, p: &Point3<f64>, n: &Vector3<f64>) -> Option<usize> {
    let cell = map.config().cell_size_m;
    let key = VoxelKey::of(p, cell)?;
    let max_d2 = (1.5 * cell) * (1.5 * cell);
    let mut best: Option<(f64, usize)> = None;
    for dx in -1..=1 {
        for dy in -1..=1 {
            for dz in -1..=1 {
                let k = VoxelKey {
                    x: key.x + dx,
                    y: key.y + dy,
                    z: key.z + dz,
                };
                let Some(i) = map.find(k) else { continue };
                let s = &map.surfels()[i];
                let d2 = (s.position() - p).norm_squared();
                if d2 > max_d2 || s.normal().dot(n) < 0.5 {
                    continue;
                }
                if best.is_none_or(|(bd, _)| d2 < bd) {
                    best = Some((d2, i));
                }
            }
        }
    }
    best.map(|(_, i)| i)
}

/// Planning surfels of the map alone: every map surfel, observed, with its fused posterior, and
/// at an edge when fewer than 8 map surfels of the same surface are its neighbours
/// ([`super::edges::map_edges`]).
pub fn surfels_of_map(map: &SurfelMap) -> PlanningSurfels {
    let mut surfels: Vec<PlanSurfel> = (0..map.len())
        .into_par_iter()
        .map(|i| {
            let s = &map.surfels()[i];
            PlanSurfel {
                position: s.position(),
                normal: s.normal(),
                belief: map.posterior_vec(i),
                observed: true,
                edge: false,
            }
        })
        .collect();
    let cell_m = map.config().cell_size_m;
    let edges = super::edges::map_edges(&surfels, cell_m);
    for (s, e) in surfels.iter_mut().zip(edges) {
        s.edge = e;
    }
    PlanningSurfels { surfels, cell_m }
}

/// Give every prior surfel the belief of its matching map surfel (observed), or a uniform belief
/// (unobserved) where the map has none. Returns the number of observed surfels.
pub fn update_from_map(prior: &mut PlanningSurfels, map: &SurfelMap) -> usize {
    let k = map.class_count();
    prior
        .surfels
        .par_iter_mut()
        .map(|s| match matching_surfel(map, &s.position, &s.normal) {
            Some(i) => {
                s.belief = map.posterior_vec(i);
                s.observed = true;
                1
            }
            None => {
                s.belief = vec![1.0 / k as f64; k];
                s.observed = false;
                0
            }
        })
        .sum()
}

/// [`update_from_map`], then every prior surfel whose map surfel fused exactly one frame gets
/// the model's *calibrated* belief of that frame's outcome instead of the map's posterior
/// ([`ObservationModel::calibrated_belief`] at the surfel's best distance and incidence in the
/// map): the planner is then no more sure of a surfel settled by one view than the measured
/// outcomes of such views justify, so a confidently wrong single view is still worth a second
/// look. Returns (observed, calibrated) counts; with a label model nothing is calibrated.
pub fn update_from_map_calibrated(
    prior: &mut PlanningSurfels,
    map: &SurfelMap,
    model: &ObservationModel,
) -> (usize, usize) {
    let observed = update_from_map(prior, map);
    let calibrated = prior
        .surfels
        .par_iter_mut()
        .filter(|s| s.observed)
        .map(|s| {
            let Some(i) = matching_surfel(map, &s.position, &s.normal) else {
                return 0;
            };
            let m = &map.surfels()[i];
            if m.frames != 1 {
                return 0;
            }
            let incidence = (m.best_cos_incidence as f64)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            match model.calibrated_belief(m.best_distance_m as f64, incidence, s.edge, &s.belief) {
                Some(b) => {
                    s.belief = b.to_vec();
                    1
                }
                None => 0,
            }
        })
        .sum();
    (observed, calibrated)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::PosteriorImage;
    use crate::frame::RgbImage;
    use crate::map::{integrate, FrameId, MapConfig, Observation};
    use crate::reflectance::LightSource;
    use nalgebra::Isometry3;

    /// A 20 × 20 pixel frame of a plane 0.7 m in front of the camera, all class 1 at p = 0.9.
    fn one_frame_map() -> SurfelMap {
        frames_map(1)
    }

    /// `n` such frames fused.
    fn frames_map(n: usize) -> SurfelMap {
        let (w, h) = (20, 20);
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for v in 0..h {
            for u in 0..w {
                points.push(nalgebra::Point3::new(
                    (u as f32 - 10.0) * 0.002,
                    (v as f32 - 10.0) * 0.002,
                    0.7,
                ));
                normals.push(nalgebra::Vector3::new(0.0f32, 0.0, -1.0));
            }
        }
        let mut post = PosteriorImage::unclassified(w, h, 2);
        for i in 0..w * h {
            post.data[2 * i] = 0.1;
            post.data[2 * i + 1] = 0.9;
        }
        let rgb = RgbImage::new(w, h);
        let config = MapConfig::default();
        let mut map = SurfelMap::new(config, vec!["a".into(), "b".into()]).unwrap();
        for f in 0..n {
            let id = FrameId::new("test", f as i64);
            let obs = Observation {
                id: &id,
                camera_to_base: Isometry3::identity(),
                points: &points,
                normals: &normals,
                posteriors: &post,
                kd: None,
                rgb: &rgb,
                light: LightSource::at(0.0, 0.0, 0.0),
                pixel_quality: None,
            };
            let rec = integrate(&obs, config.cell_size_m, 2, &config.rule).unwrap();
            map.add_frame(rec).unwrap();
        }
        map
    }

    #[test]
    fn a_surfel_of_one_frame_takes_the_calibrated_belief_of_its_outcome() {
        use crate::plan::model::{FusedOutcomes, ObservationModelFile};
        // One bin, levels [0, 0.9) and [0.9, 1]: outcomes a-unsure, a-sure, b-unsure, b-sure,
        // not observed. Class a: 290 "a, sure", 10 "b, sure"; class b: 190 "b, sure".
        let lb = [0.05f64.ln(), 0.95f64.ln()];
        let la = [0.95f64.ln(), 0.05f64.ln()];
        let mut sums = vec![vec![vec![vec![0.0; 2]; 5]; 1]; 1];
        sums[0][0][1] = la.iter().map(|x| x * 290.0).collect();
        sums[0][0][3] = lb.iter().map(|x| x * 200.0).collect();
        let file = ObservationModelFile {
            classes: vec!["a".into(), "b".into()],
            incidence_edges_deg: vec![0.0, 90.0],
            distance_edges_m: vec![0.4, 1.1],
            counts: vec![vec![vec![vec![0, 290, 0, 10, 0], vec![0, 0, 0, 190, 0]]]],
            fused: Some(FusedOutcomes {
                confidence_edges: vec![0.0, 0.9, 1.0],
                log_evidence_sums: sums,
            }),
            edge: None,
            sample: "test".into(),
            command: "hand-made".into(),
        };
        let model = ObservationModel::from_file(&file).unwrap();
        let surfel = || PlanningSurfels {
            surfels: vec![PlanSurfel::unobserved(
                Point3::new(0.0, 0.0, 0.7),
                -Vector3::z(),
                2,
            )],
            cell_m: 0.01,
        };
        // The map after one frame says "b" with p > 0.9: outcome "b, sure", of which 10 of 200
        // samples (plus pseudo-counts 10/300 for a and 1 for b) were class a.
        let map = one_frame_map();
        let mut prior = surfel();
        assert_eq!(update_from_map_calibrated(&mut prior, &map, &model), (1, 1));
        let pb = 191.0 / (191.0 + 10.0 + 10.0 / 300.0);
        assert!(
            (prior.surfels[0].belief[1] - pb).abs() < 1e-12,
            "{:?}",
            prior.surfels[0].belief
        );
        let mut plain = surfel();
        update_from_map(&mut plain, &map);
        assert!(plain.surfels[0].belief[1] > pb);
        // After a second frame the map's own posterior is the belief again.
        let map = frames_map(2);
        let (mut prior, mut plain) = (surfel(), surfel());
        assert_eq!(update_from_map_calibrated(&mut prior, &map, &model), (1, 0));
        update_from_map(&mut plain, &map);
        assert_eq!(prior.surfels[0].belief, plain.surfels[0].belief);
    }

    #[test]
    fn prior_surfels_take_the_beliefs_of_the_map_where_it_has_seen_them() {
        let map = one_frame_map();
        assert!(!map.is_empty());
        let mut prior = PlanningSurfels {
            surfels: vec![
                // on the observed plane, normal towards the camera (−z)
                PlanSurfel::unobserved(Point3::new(0.0, 0.0, 0.7), -Vector3::z(), 2),
                // on the plane but facing the other way: not the same surface
                PlanSurfel::unobserved(Point3::new(0.0, 0.0, 0.7), Vector3::z(), 2),
                // far away
                PlanSurfel::unobserved(Point3::new(1.0, 0.0, 0.7), -Vector3::z(), 2),
            ],
            cell_m: 0.01,
        };
        assert_eq!(update_from_map(&mut prior, &map), 1);
        assert!(prior.surfels[0].observed && prior.surfels[0].belief[1] > 0.9);
        assert!(!prior.surfels[1].observed && prior.surfels[1].belief == vec![0.5, 0.5]);
        assert!(!prior.surfels[2].observed);
        let all = surfels_of_map(&map);
        assert_eq!(all.len(), map.len());
        assert!(all.surfels.iter().all(|s| s.observed));
        // The 4 cm patch (pixels 2 mm apart from −2 to 1.8 cm) in 1 cm voxels: the surfel at
        // its centre has neighbours all round on the plane, the corner ones have none beyond
        // their corner.
        let nearest = |x: f64, y: f64| {
            let d = |s: &PlanSurfel| (s.position.x - x).hypot(s.position.y - y);
            all.surfels
                .iter()
                .min_by(|a, b| d(a).total_cmp(&d(b)))
                .unwrap()
        };
        assert!(!nearest(0.0, 0.0).edge);
        for (x, y) in [(-0.02, -0.02), (-0.02, 0.02), (0.02, -0.02), (0.02, 0.02)] {
            assert!(nearest(x, y).edge, "corner {x} {y}");
        }
    }
}
