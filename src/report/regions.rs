//! "Where to look next": the uncertain surfels (confidence = max posterior below a threshold)
//! grouped into connected regions on the map's voxel grid (26-neighbourhood: two uncertain surfels
//! belong to one region when their cells touch by a face, edge or corner), ranked by area, largest
//! first. Positions in metres in the map frame; the grid is the map's own (cell index
//! `floor(p / cell_size + 1/2)`, as [`crate::map::VoxelKey::of`]).

use std::collections::HashMap;

use super::data::UncertainRegion;

/// One surfel as the region search needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionSurfel {
    /// Position, metres, map frame.
    pub position_m: [f64; 3],
    /// Area the surfel stands for, m².
    pub area_m2: f64,
    /// Most probable class.
    pub class: u8,
    /// Confidence = max posterior.
    pub confidence: f64,
}

/// Union–find with path halving and union by size.
struct DisjointSets {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        DisjointSets {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }
    fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] != a {
            self.parent[a] = self.parent[self.parent[a]];
            a = self.parent[a];
        }
        a
    }
    fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra;
        self.size[ra] += self.size[rb];
    }
}

/// The connected regions of surfels with `confidence < threshold`, largest area first.
/// `cell_size_m` is the map's voxel size (must be > 0).
pub fn uncertain_regions(
    surfels: &[RegionSurfel],
    cell_size_m: f64,
    threshold: f64,
) -> Vec<UncertainRegion> {
    let uncertain: Vec<&RegionSurfel> = surfels
        .iter()
        .filter(|s| s.confidence < threshold)
        .collect();
    if uncertain.is_empty() || cell_size_m.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    let cell = |p: &[f64; 3]| -> [i64; 3] { p.map(|x| (x / cell_size_m + 0.5).floor() as i64) };
    let mut by_cell: HashMap<[i64; 3], usize> = HashMap::with_capacity(uncertain.len());
    let mut sets = DisjointSets::new(uncertain.len());
    for (i, s) in uncertain.iter().enumerate() {
        let c = cell(&s.position_m);
        // Two surfels in one cell (should not happen in a voxel-hashed map) are one region.
        if let Some(&j) = by_cell.get(&c) {
            sets.union(i, j);
        } else {
            by_cell.insert(c, i);
        }
    }
    for (&c, &i) in &by_cell {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(&j) = by_cell.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        sets.union(i, j);
                    }
                }
            }
        }
    }
    struct Acc {
        area: f64,
        count: usize,
        weighted: [f64; 3],
        min: [f64; 3],
        max: [f64; 3],
        class_counts: HashMap<u8, usize>,
        confidence_sum: f64,
    }
    let mut accs: HashMap<usize, Acc> = HashMap::new();
    for (i, s) in uncertain.iter().enumerate() {
        let root = sets.find(i);
        let a = accs.entry(root).or_insert_with(|| Acc {
            area: 0.0,
            count: 0,
            weighted: [0.0; 3],
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
            class_counts: HashMap::new(),
            confidence_sum: 0.0,
        });
        a.area += s.area_m2;
        a.count += 1;
        for k in 0..3 {
            a.weighted[k] += s.area_m2 * s.position_m[k];
            a.min[k] = a.min[k].min(s.position_m[k]);
            a.max[k] = a.max[k].max(s.position_m[k]);
        }
        *a.class_counts.entry(s.class).or_insert(0) += 1;
        a.confidence_sum += s.confidence;
    }
    let mut regions: Vec<UncertainRegion> = accs
        .into_values()
        .map(|a| {
            let centroid_m = if a.area > 0.0 {
                a.weighted.map(|w| w / a.area)
            } else {
                [0, 1, 2].map(|k| 0.5 * (a.min[k] + a.max[k]))
            };
            let dominant_class = a
                .class_counts
                .iter()
                .max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0)))
                .map(|(&c, _)| c)
                .unwrap_or(0);
            UncertainRegion {
                area_m2: a.area,
                surfel_count: a.count,
                centroid_m,
                bbox_min_m: a.min,
                bbox_max_m: a.max,
                dominant_class,
                mean_confidence: a.confidence_sum / a.count as f64,
            }
        })
        .collect();
    regions.sort_by(|a, b| {
        b.area_m2
            .total_cmp(&a.area_m2)
            .then(b.surfel_count.cmp(&a.surfel_count))
            .then(
                a.bbox_min_m
                    .map(f64::to_bits)
                    .cmp(&b.bbox_min_m.map(f64::to_bits)),
            )
    });
    regions
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: f64, y: f64, conf: f64) -> RegionSurfel {
        RegionSurfel {
            position_m: [x, y, 1.0],
            area_m2: 1e-4,
            class: 2,
            confidence: conf,
        }
    }

    #[test]
    fn two_patches_ranked_by_area() {
        // 1 cm grid: a 3×3 uncertain patch at x≈0 and a 2×1 patch at x≈0.5, certain surfels between.
        let mut v = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                v.push(s(0.005 + 0.01 * i as f64, 0.005 + 0.01 * j as f64, 0.4));
            }
        }
        v.push(s(0.505, 0.005, 0.5));
        v.push(s(0.515, 0.005, 0.5));
        v.push(s(0.2, 0.005, 0.99)); // certain: not a region
        let r = uncertain_regions(&v, 0.01, 0.6);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].surfel_count, 9);
        assert!((r[0].area_m2 - 9e-4).abs() < 1e-12);
        assert!((r[0].centroid_m[0] - 0.015).abs() < 1e-12);
        assert!((r[0].centroid_m[1] - 0.015).abs() < 1e-12);
        assert_eq!(r[0].bbox_min_m, [0.005, 0.005, 1.0]);
        assert_eq!(r[1].surfel_count, 2);
        assert!((r[1].mean_confidence - 0.5).abs() < 1e-12);
        assert_eq!(r[1].dominant_class, 2);
    }

    #[test]
    fn diagonal_neighbours_join_gaps_split() {
        // Corner-touching cells are one region; a one-cell gap separates two.
        let v = vec![
            s(0.005, 0.005, 0.1),
            s(0.015, 0.015, 0.1),
            s(0.035, 0.015, 0.1),
        ];
        let r = uncertain_regions(&v, 0.01, 0.6);
        assert_eq!(
            r.iter().map(|r| r.surfel_count).collect::<Vec<_>>(),
            vec![2, 1]
        );
    }

    #[test]
    fn nothing_uncertain_no_region() {
        assert!(uncertain_regions(&[s(0.0, 0.0, 0.9)], 0.01, 0.6).is_empty());
        assert!(uncertain_regions(&[s(0.0, 0.0, 0.1)], 0.0, 0.6).is_empty());
    }
}
