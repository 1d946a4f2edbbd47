//! The per-surfel table every export is made of: the fused position, normal, class label and
//! probabilities, confidence (max posterior), entropy (nats), observation counts, area
//! (double-layer aware, m²), mean K_d and the best view, in the canonical (voxel-key) order.

use rayon::prelude::*;

use crate::map::{belief, SurfelMap};

/// One surfel as exported.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfelRow {
    /// Position, metres, map frame.
    pub position: [f64; 3],
    /// Unit normal, map frame.
    pub normal: [f64; 3],
    /// Most probable class index.
    pub label: u8,
    /// Its probability (max posterior).
    pub confidence: f64,
    /// Probability per class.
    pub probabilities: Vec<f64>,
    /// Entropy of the belief, nats.
    pub entropy: f64,
    /// Frames that saw the surfel.
    pub observations: u32,
    /// Pixels fused.
    pub pixels: u64,
    /// Fusion weight.
    pub weight: f64,
    /// Surface area the surfel stands for, m².
    pub area_m2: f64,
    /// Mean K_d per channel (NaN when none was measured).
    pub kd: [f64; 3],
    /// Best (smallest) incidence angle seen, degrees.
    pub best_incidence_deg: f64,
    /// Smallest camera distance seen, metres.
    pub best_distance_m: f64,
}

/// The table of all surfels of `map`, ordered by voxel key.
pub fn surfel_table(map: &SurfelMap) -> Vec<SurfelRow> {
    let areas = map.surfel_areas();
    let order = map.sorted_indices();
    order
        .par_iter()
        .map(|&i| {
            let s = &map.surfels()[i];
            let p = map.posterior_vec(i);
            let (label, confidence) = belief::argmax(&p);
            let pos = s.position();
            let n = s.normal();
            SurfelRow {
                position: [pos.x, pos.y, pos.z],
                normal: [n.x, n.y, n.z],
                label: label as u8,
                confidence,
                entropy: belief::entropy_nats(&p),
                probabilities: p,
                observations: s.frames,
                pixels: s.pixels,
                weight: s.weight,
                area_m2: areas[i],
                kd: s.mean_kd().unwrap_or([f64::NAN; 3]),
                best_incidence_deg: s.best_incidence_deg(),
                best_distance_m: s.best_distance_m as f64,
            }
        })
        .collect()
}
