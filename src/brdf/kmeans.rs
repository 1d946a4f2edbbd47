//! K-means clustering of fitted BRDF parameters into reflectance classes (paper 2, section
//! 3.2.4): Lloyd iterations from k-means++ seeding (Arthur & Vassilvitskii 2007), several seeded
//! restarts, the lowest within-cluster sum of squares kept; clusters are numbered in increasing
//! order of their centroid's first coordinate so that results are stable. Also the feature
//! vector used for parameters: `(R_s, R_d, ln(1+n_x), ln(1+n_y))`, standardised per feature.

use rayon::prelude::*;

use super::ashikhmin_shirley::BrdfParams;
use crate::error::{Error, Result};
use crate::rng::SplitMix64;

/// The adjusted Rand index of a clustering against known regions ([`super::rand_index`]).
pub use super::rand_index::adjusted_rand_index;

/// Settings of K-means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KMeansOptions {
    /// Number of clusters.
    pub k: usize,
    /// Independent k-means++ restarts.
    pub restarts: usize,
    /// Lloyd iteration limit per restart.
    pub max_iterations: usize,
    /// Seed.
    pub seed: u64,
}

impl Default for KMeansOptions {
    fn default() -> Self {
        KMeansOptions {
            k: 4,
            restarts: 5,
            max_iterations: 100,
            seed: 42,
        }
    }
}

/// The result of K-means.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// Cluster per point.
    pub labels: Vec<usize>,
    /// `k × dim` centroids, row-major.
    pub centroids: Vec<f64>,
    /// Dimension of the points.
    pub dim: usize,
    /// Within-cluster sum of squared distances.
    pub inertia: f64,
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn nearest(p: &[f64], centroids: &[f64], dim: usize) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (c, centre) in centroids.chunks_exact(dim).enumerate() {
        let d = dist2(p, centre);
        if d < best.1 {
            best = (c, d);
        }
    }
    best
}

fn seed_plus_plus(points: &[f64], dim: usize, k: usize, rng: &mut SplitMix64) -> Vec<f64> {
    let n = points.len() / dim;
    let mut centroids = Vec::with_capacity(k * dim);
    let first = rng.below(n);
    centroids.extend_from_slice(&points[first * dim..(first + 1) * dim]);
    let mut d2: Vec<f64> = points
        .chunks_exact(dim)
        .map(|p| dist2(p, &centroids[..dim]))
        .collect();
    while centroids.len() < k * dim {
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut target = rng.uniform() * total;
            let mut idx = n - 1;
            for (i, &d) in d2.iter().enumerate() {
                if target < d {
                    idx = i;
                    break;
                }
                target -= d;
            }
            idx
        } else {
            rng.below(n)
        };
        let c = &points[pick * dim..(pick + 1) * dim];
        centroids.extend_from_slice(c);
        for (d, p) in d2.iter_mut().zip(points.chunks_exact(dim)) {
            *d = d.min(dist2(p, c));
        }
    }
    centroids
}

fn lloyd(points: &[f64], dim: usize, mut centroids: Vec<f64>, max_iterations: usize) -> Clustering {
    let k = centroids.len() / dim;
    let mut labels = vec![usize::MAX; points.len() / dim];
    let mut inertia = f64::INFINITY;
    for _ in 0..max_iterations.max(1) {
        let assigned: Vec<(usize, f64)> = points
            .par_chunks_exact(dim)
            .map(|p| nearest(p, &centroids, dim))
            .collect();
        let changed = assigned.iter().zip(&labels).any(|(a, &l)| a.0 != l);
        inertia = assigned.iter().map(|a| a.1).sum();
        for (l, a) in labels.iter_mut().zip(&assigned) {
            *l = a.0;
        }
        if !changed {
            break;
        }
        let mut sums = vec![0.0; k * dim];
        let mut counts = vec![0usize; k];
        for (p, &l) in points.chunks_exact(dim).zip(&labels) {
            counts[l] += 1;
            for j in 0..dim {
                sums[l * dim + j] += p[j];
            }
        }
        for c in 0..k {
            if counts[c] == 0 {
                // Empty cluster: move it to the point farthest from its centroid.
                let far = assigned
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
                    .map(|(i, _)| i)
                    .unwrap_or(0);
                centroids[c * dim..(c + 1) * dim]
                    .copy_from_slice(&points[far * dim..(far + 1) * dim]);
            } else {
                for j in 0..dim {
                    centroids[c * dim + j] = sums[c * dim + j] / counts[c] as f64;
                }
            }
        }
    }
    Clustering {
        labels,
        centroids,
        dim,
        inertia,
    }
}

/// Cluster `points` (`n × dim`, row-major) into `opts.k` clusters.
pub fn kmeans(points: &[f64], dim: usize, opts: &KMeansOptions) -> Result<Clustering> {
    if dim == 0 || !points.len().is_multiple_of(dim) {
        return Err(Error::InvalidInput(format!(
            "k-means: {} values are not rows of dimension {dim}",
            points.len()
        )));
    }
    let n = points.len() / dim;
    if opts.k == 0 || opts.k > n {
        return Err(Error::InvalidInput(format!(
            "k-means: cannot make {} clusters of {n} points",
            opts.k
        )));
    }
    if points.iter().any(|v| !v.is_finite()) {
        return Err(Error::InvalidInput("k-means: points must be finite".into()));
    }
    let mut rng = SplitMix64::new(opts.seed);
    let mut best: Option<Clustering> = None;
    for _ in 0..opts.restarts.max(1) {
        let c = lloyd(
            points,
            dim,
            seed_plus_plus(points, dim, opts.k, &mut rng),
            opts.max_iterations,
        );
        if best.as_ref().is_none_or(|b| c.inertia < b.inertia) {
            best = Some(c);
        }
    }
    let mut best = best.expect("at least one restart");
    // Renumber by the first centroid coordinate.
    let k = opts.k;
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| best.centroids[a * dim].total_cmp(&best.centroids[b * dim]));
    let mut rank = vec![0; k];
    for (new, &old) in order.iter().enumerate() {
        rank[old] = new;
    }
    let mut centroids = vec![0.0; k * dim];
    for (old, &new) in rank.iter().enumerate() {
        centroids[new * dim..(new + 1) * dim]
            .copy_from_slice(&best.centroids[old * dim..(old + 1) * dim]);
    }
    for l in &mut best.labels {
        *l = rank[*l];
    }
    best.centroids = centroids;
    Ok(best)
}

/// The clustering features of fitted parameters: `(R_s, R_d, ln(1+n_x), ln(1+n_y))` per row,
/// standardised to zero mean and unit variance per feature (constant features left at zero).
pub fn parameter_features(params: &[BrdfParams]) -> Vec<f64> {
    let mut out: Vec<f64> = params
        .iter()
        .flat_map(|p| [p.rs, p.rd, p.nx.ln_1p(), p.ny.ln_1p()])
        .collect();
    standardise(&mut out, 4);
    out
}

/// Standardise the columns of `points` (`n × dim`) in place.
pub fn standardise(points: &mut [f64], dim: usize) {
    let n = (points.len() / dim.max(1)) as f64;
    if n == 0.0 {
        return;
    }
    for j in 0..dim {
        let mean = points.iter().skip(j).step_by(dim).sum::<f64>() / n;
        let var = points
            .iter()
            .skip(j)
            .step_by(dim)
            .map(|v| (v - mean).powi(2))
            .sum::<f64>()
            / n;
        let sd = var.sqrt();
        for v in points.iter_mut().skip(j).step_by(dim) {
            *v = if sd > 0.0 { (*v - mean) / sd } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_well_separated_blobs() {
        let mut rng = SplitMix64::new(3);
        let centres = [[0.0, 0.0], [5.0, 5.0], [0.0, 8.0]];
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for (c, centre) in centres.iter().enumerate() {
            for _ in 0..200 {
                pts.push(centre[0] + 0.5 * rng.normal());
                pts.push(centre[1] + 0.5 * rng.normal());
                truth.push(c);
            }
        }
        let r = kmeans(
            &pts,
            2,
            &KMeansOptions {
                k: 3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(adjusted_rand_index(&r.labels, &truth) > 0.99);
        // Numbered by first centroid coordinate.
        assert!(r.centroids[0] <= r.centroids[2] && r.centroids[2] <= r.centroids[4]);
        // Seeded: same result twice.
        let again = kmeans(
            &pts,
            2,
            &KMeansOptions {
                k: 3,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r, again);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(kmeans(
            &[1.0, 2.0],
            2,
            &KMeansOptions {
                k: 2,
                ..Default::default()
            }
        )
        .is_err());
        assert!(kmeans(
            &[1.0, f64::NAN],
            1,
            &KMeansOptions {
                k: 1,
                ..Default::default()
            }
        )
        .is_err());
    }
}
