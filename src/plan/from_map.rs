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

/// Planning surfels of the map alone: every map surfel, observed, with its fused posterior.
pub fn surfels_of_map(map: &SurfelMap) -> PlanningSurfels {
    let surfels = (0..map.len())
        .into_par_iter()
        .map(|i| {
            let s = &map.surfels()[i];
            PlanSurfel {
                position: s.position(),
                normal: s.normal(),
                belief: map.posterior_vec(i),
                observed: true,
            }
        })
        .collect();
    PlanningSurfels {
        surfels,
        cell_m: map.config().cell_size_m,
    }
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
        let id = FrameId::new("test", 0);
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
        let config = MapConfig::default();
        let mut map = SurfelMap::new(config, vec!["a".into(), "b".into()]).unwrap();
        let rec = integrate(&obs, config.cell_size_m, 2, &config.rule).unwrap();
        map.add_frame(rec).unwrap();
        map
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
    }
}
