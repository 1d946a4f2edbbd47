//! RANSAC plane detection (Fischler & Bolles; paper 1, ref. \[18\]): planes through random triples of
//! points are scored by how many points lie within a distance threshold, the best is refitted by
//! total least squares on its inliers (twice, re-selecting inliers each time). Points in metres, in
//! any frame; NaN points (pixels without depth) are skipped. Seeded and deterministic.

use nalgebra::Point3;
use rayon::prelude::*;

use super::cloud::is_valid_point;
use super::plane::Plane;
use crate::error::{Error, Result};
use crate::rng::SplitMix64;

/// Settings of [`fit_plane_ransac`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    /// Number of random triples tried.
    pub iterations: usize,
    /// A point within this distance of the plane is an inlier, metres.
    pub inlier_threshold_m: f64,
    /// Hypotheses are scored on at most this many randomly chosen points (the final inlier set
    /// uses all points).
    pub max_score_points: usize,
    /// Fewest inliers (as a fraction of the valid points) for a plane to count as found.
    pub min_inlier_fraction: f64,
    /// Seed of the random number generator.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            iterations: 400,
            inlier_threshold_m: 0.01,
            max_score_points: 4000,
            min_inlier_fraction: 0.2,
            seed: 0x5EED,
        }
    }
}

/// A plane found by RANSAC.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneFit {
    /// The least-squares plane of the inliers.
    pub plane: Plane,
    /// Indices (into the input slice) of the points within the threshold of `plane`.
    pub inliers: Vec<usize>,
    /// Root mean square orthogonal distance of the inliers from `plane`, metres.
    pub rms_m: f64,
    /// Number of valid (finite) input points.
    pub valid_points: usize,
}

/// A uniform index in `0..n` (n > 0) from the next 53 random bits of `rng`, by an exact
/// multiply-shift (not [`SplitMix64::below`]'s floating-point product).
fn index_below(rng: &mut SplitMix64, n: usize) -> usize {
    (((rng.next_u64() >> 11) as u128 * n as u128) >> 53) as usize
}

#[inline]
fn to_f64(p: &Point3<f32>) -> Point3<f64> {
    Point3::new(p.x as f64, p.y as f64, p.z as f64)
}

/// Find the dominant plane of `points`. Errors when there are fewer than 3 valid points or no
/// plane holds at least `min_inlier_fraction` of them.
pub fn fit_plane_ransac(points: &[Point3<f32>], params: &RansacParams) -> Result<PlaneFit> {
    let valid: Vec<usize> = (0..points.len())
        .into_par_iter()
        .filter(|&i| is_valid_point(&points[i]))
        .collect();
    if valid.len() < 3 {
        return Err(Error::InvalidInput(format!(
            "no plane: only {} points with depth",
            valid.len()
        )));
    }
    let mut rng = SplitMix64::new(params.seed);
    let score_set: Vec<Point3<f64>> = if valid.len() <= params.max_score_points {
        valid.iter().map(|&i| to_f64(&points[i])).collect()
    } else {
        (0..params.max_score_points)
            .map(|_| to_f64(&points[valid[index_below(&mut rng, valid.len())]]))
            .collect()
    };
    let thr = params.inlier_threshold_m;
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..params.iterations.max(1) {
        let a = to_f64(&points[valid[index_below(&mut rng, valid.len())]]);
        let b = to_f64(&points[valid[index_below(&mut rng, valid.len())]]);
        let c = to_f64(&points[valid[index_below(&mut rng, valid.len())]]);
        let Some(plane) = Plane::through(&a, &b, &c) else {
            continue;
        };
        let score = score_set
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= thr)
            .count();
        if best.as_ref().is_none_or(|(s, _)| score > *s) {
            best = Some((score, plane));
        }
    }
    let Some((_, mut plane)) = best else {
        return Err(Error::InvalidInput(
            "no plane: all sampled point triples are collinear".into(),
        ));
    };
    let select = |plane: &Plane| -> Vec<usize> {
        valid
            .par_iter()
            .copied()
            .filter(|&i| plane.signed_distance(&to_f64(&points[i])).abs() <= thr)
            .collect()
    };
    let mut inliers = select(&plane);
    let mut rms = f64::NAN;
    for _ in 0..2 {
        let Some((refit, r)) =
            Plane::fit_least_squares(inliers.iter().map(|&i| to_f64(&points[i])))
        else {
            break;
        };
        plane = refit;
        rms = r;
        inliers = select(&plane);
    }
    let need = (params.min_inlier_fraction * valid.len() as f64).ceil() as usize;
    if inliers.len() < need.max(3) || !rms.is_finite() {
        return Err(Error::InvalidInput(format!(
            "no plane: the best plane has {} of {} points within {:.1} mm (need {:.0} %)",
            inliers.len(),
            valid.len(),
            thr * 1e3,
            params.min_inlier_fraction * 100.0
        )));
    }
    Ok(PlaneFit {
        plane,
        inliers,
        rms_m: rms,
        valid_points: valid.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn finds_plane_among_outliers() {
        let n = Vector3::new(0.1, 0.2, -1.0).normalize();
        let c = Point3::new(0.0, 0.0, 0.7);
        let a = n.cross(&Vector3::x()).normalize();
        let b = n.cross(&a);
        let mut rng = SplitMix64::new(7);
        let mut pts = Vec::new();
        for i in 0..3000 {
            let s = (index_below(&mut rng, 1000) as f64 / 1000.0 - 0.5) * 0.4;
            let t = (index_below(&mut rng, 1000) as f64 / 1000.0 - 0.5) * 0.4;
            let e = (index_below(&mut rng, 1000) as f64 / 1000.0 - 0.5) * 0.004;
            let p = c + a * s + b * t + n * e;
            pts.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
            if i % 3 == 0 {
                // outliers scattered in a box in front of the plane
                let q = Point3::new(s as f32, t as f32, 0.3 + 0.3 * (e as f32 / 0.002).abs());
                pts.push(q);
            }
            if i % 7 == 0 {
                pts.push(Point3::new(f32::NAN, f32::NAN, f32::NAN));
            }
        }
        let fit = fit_plane_ransac(&pts, &RansacParams::default()).unwrap();
        assert!(fit.plane.normal.dot(&n).abs() > (0.1f64).to_radians().cos());
        assert!(fit.inliers.len() >= 2990 && fit.inliers.len() <= 3000);
        // uniform ±2 mm noise has rms 2/√3 mm
        assert!(
            (fit.rms_m - 0.002 / 3f64.sqrt()).abs() < 2e-4,
            "{}",
            fit.rms_m
        );
        // deterministic
        let again = fit_plane_ransac(&pts, &RansacParams::default()).unwrap();
        assert_eq!(fit, again);
    }

    #[test]
    fn no_plane_is_an_error() {
        let pts = vec![Point3::new(f32::NAN, 0.0, 0.0); 10];
        assert!(fit_plane_ransac(&pts, &RansacParams::default()).is_err());
        // a random cloud has no plane with 20 % of the points within 1 cm
        let mut rng = SplitMix64::new(1);
        let cloud: Vec<Point3<f32>> = (0..2000)
            .map(|_| {
                Point3::new(
                    index_below(&mut rng, 1000) as f32 / 1000.0,
                    index_below(&mut rng, 1000) as f32 / 1000.0,
                    1.0 + index_below(&mut rng, 1000) as f32 / 1000.0,
                )
            })
            .collect();
        let e = fit_plane_ransac(&cloud, &RansacParams::default()).unwrap_err();
        assert!(e.to_string().contains("no plane"), "{e}");
    }
}
