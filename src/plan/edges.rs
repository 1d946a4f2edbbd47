//! Structure edges: which planning surfels lie at an edge of the surface they belong to.
//!
//! The single-view core estimates normals over a full pixel window, so at a depth discontinuity
//! (the rim of a flange, the end of a plate) it drops the pixels and the map makes no surfel
//! there, although the view sees the point. The observation model therefore measures edge and
//! interior surfels apart ([`super::model::EdgeSamples`]), and the planner looks a surfel's
//! channel up by this property, which it knows without ground truth:
//! - over a **prior structure** (a grid of `cell` on every face, [`super::prior`]) a surfel is at
//!   an edge when fewer than [`EDGE_MIN_NEIGHBOURS`] = 8 surfels *of its own face* lie within
//!   [`EDGE_RADIUS_CELLS`] = 1.5 cells of it ([`face_edges`]; on a square grid an interior
//!   point has exactly 8 such neighbours at 1 and √2 cells) — the rule of the tail diagnosis,
//!   [`super::tail`];
//! - over a **map alone** (no structure) the face is not known, so a neighbour counts when it
//!   lies on the surfel's own surface: its normal within [`MAP_SAME_SURFACE_DEG`] = 30° of the
//!   surfel's and its offset along the surfel's normal at most half a cell ([`map_edges`]).
//!
//! Positions in metres (any frame, the same for all surfels), `cell` the grid or voxel size.

use std::collections::HashMap;

use nalgebra::Point3;
use rayon::prelude::*;

use super::surfels::PlanSurfel;

/// An interior surfel has at least this many neighbours on its own surface.
pub const EDGE_MIN_NEIGHBOURS: usize = 8;
/// Neighbours count within this many cells (centre to centre).
pub const EDGE_RADIUS_CELLS: f64 = 1.5;
/// Map-only rule: neighbours whose normal is within this angle are on the same surface, degrees.
pub const MAP_SAME_SURFACE_DEG: f64 = 30.0;

/// Bucket key of a point on a grid of `size` metres.
fn bucket(p: &Point3<f64>, size: f64) -> [i64; 3] {
    [
        (p.x / size).floor() as i64,
        (p.y / size).floor() as i64,
        (p.z / size).floor() as i64,
    ]
}

/// For every surfel, the number of other surfels within `EDGE_RADIUS_CELLS · cell_m` for which
/// `same(i, j)` holds (buckets of the radius, so only the 27 around a surfel are searched).
/// Also the class-boundary test of [`super::tail`].
pub(crate) fn neighbour_counts(
    surfels: &[PlanSurfel],
    cell_m: f64,
    same: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<usize> {
    let r = EDGE_RADIUS_CELLS * cell_m;
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, s) in surfels.iter().enumerate() {
        grid.entry(bucket(&s.position, r)).or_default().push(i);
    }
    let r2 = r * r;
    (0..surfels.len())
        .into_par_iter()
        .map(|i| {
            let p = &surfels[i].position;
            let b = bucket(p, r);
            let mut n = 0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = grid.get(&[b[0] + dx, b[1] + dy, b[2] + dz]) else {
                            continue;
                        };
                        n += list
                            .iter()
                            .filter(|&&j| {
                                j != i
                                    && (surfels[j].position - p).norm_squared() <= r2
                                    && same(i, j)
                            })
                            .count();
                    }
                }
            }
            n
        })
        .collect()
}

/// Edge flags of a prior structure's surfels: fewer than [`EDGE_MIN_NEIGHBOURS`] surfels of the
/// same `face` within [`EDGE_RADIUS_CELLS`] cells (see the module doc). `face[i]` is the face
/// of surfel `i`; `cell_m` the grid size.
pub fn face_edges(surfels: &[PlanSurfel], face: &[usize], cell_m: f64) -> Vec<bool> {
    neighbour_counts(surfels, cell_m, |i, j| face[i] == face[j])
        .into_iter()
        .map(|n| n < EDGE_MIN_NEIGHBOURS)
        .collect()
}

/// Edge flags of a map's surfels (no structure known): fewer than [`EDGE_MIN_NEIGHBOURS`]
/// surfels on the same surface — normal within [`MAP_SAME_SURFACE_DEG`], offset along the normal
/// at most half a cell — within [`EDGE_RADIUS_CELLS`] cells (see the module doc).
pub fn map_edges(surfels: &[PlanSurfel], cell_m: f64) -> Vec<bool> {
    let cos_max = MAP_SAME_SURFACE_DEG.to_radians().cos();
    let half = 0.5 * cell_m;
    neighbour_counts(surfels, cell_m, |i, j| {
        let (a, b) = (&surfels[i], &surfels[j]);
        a.normal.dot(&b.normal) >= cos_max && a.normal.dot(&(b.position - a.position)).abs() <= half
    })
    .into_iter()
    .map(|n| n < EDGE_MIN_NEIGHBOURS)
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A `nu` × `nv` grid of `cell` in the plane z = z0 with normal +z.
    fn grid(nu: usize, nv: usize, cell: f64, z0: f64) -> Vec<PlanSurfel> {
        let mut s = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                s.push(PlanSurfel::unobserved(
                    Point3::new((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell, z0),
                    Vector3::z(),
                    4,
                ));
            }
        }
        s
    }

    #[test]
    fn a_face_grid_has_its_border_as_edge() {
        // 4 × 3 grid: only (1, 1) and (2, 1) have all 8 neighbours; the 10 others are edges.
        let s = grid(4, 3, 0.02, 0.0);
        let e = face_edges(&s, &[0; 12], 0.02);
        let interior: Vec<usize> = (0..12).filter(|&i| !e[i]).collect();
        // index = i * nv + j: (1, 1) → 4, (2, 1) → 7
        assert_eq!(interior, vec![4, 7]);
        // Split into two faces along i < 2 | i ≥ 2: no surfel keeps 8 neighbours of its face.
        let face: Vec<usize> = (0..12).map(|k| (k / 3 >= 2) as usize).collect();
        assert!(face_edges(&s, &face, 0.02).iter().all(|&x| x));
    }

    #[test]
    fn map_edges_count_only_the_same_surface() {
        // 5 × 5 grid: the 3 × 3 inside are interior, the 16 on the rim are edges.
        let mut s = grid(5, 5, 0.02, 0.0);
        let e = map_edges(&s, 0.02);
        assert_eq!(e.iter().filter(|&&x| !x).count(), 9);
        assert!(!e[2 * 5 + 2] && e[0] && e[4]);
        // A second plate 2 cm above (a cell off the plane, more than half a cell) does not
        // count, nor do the surfels of a crossing face 1 cm away (normal 90° off).
        let n = s.len();
        s.extend(grid(5, 5, 0.02, 0.02));
        for k in 0..5 {
            s.push(PlanSurfel::unobserved(
                Point3::new(0.05, 0.01 + 0.02 * k as f64, 0.01),
                Vector3::x(),
                4,
            ));
        }
        let e2 = map_edges(&s, 0.02);
        assert_eq!(&e2[..n], &e[..]);
        // The crossing face's 5 surfels in a row have 2 neighbours at most: edges.
        assert!(e2[2 * n..].iter().all(|&x| x));
    }
}
