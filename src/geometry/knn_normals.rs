//! PCA normals of an unorganised point cloud (paper 1, ref. \[19\]): for every point the covariance
//! of its k nearest neighbours (kiddo k-d tree, squared Euclidean distances) gives the normal as
//! the eigenvector of the smallest eigenvalue and the surface variation `λ0/(λ0+λ1+λ2)` as its
//! curvature; normals are turned towards a viewpoint. Metres, any frame; NaN points are skipped
//! and get NaN normals.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::cloud::is_valid_point;
use super::eigen::SymMat3;
use crate::error::{Error, Result};

/// A normal and curvature of one point; NaN where undefined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointNormal {
    /// Unit normal, towards the viewpoint.
    pub normal: Vector3<f32>,
    /// Surface variation in [0, 1/3].
    pub curvature: f32,
}

/// Normals of `points` from their `k` nearest neighbours (the point itself included), turned
/// towards `viewpoint` (the camera centre, usually the origin). Errors when `k < 3` or there are
/// fewer than `k` valid points.
pub fn knn_normals(
    points: &[Point3<f32>],
    k: usize,
    viewpoint: &Point3<f32>,
) -> Result<Vec<PointNormal>> {
    if k < 3 {
        return Err(Error::InvalidInput(format!(
            "k-NN normals need k >= 3 neighbours, got {k}"
        )));
    }
    let index: Vec<u32> = (0..points.len() as u32)
        .filter(|&i| is_valid_point(&points[i as usize]))
        .collect();
    if index.len() < k {
        return Err(Error::InvalidInput(format!(
            "k-NN normals need at least k = {k} valid points, got {}",
            index.len()
        )));
    }
    let coords: Vec<[f32; 3]> = index
        .iter()
        .map(|&i| {
            let p = points[i as usize];
            [p.x, p.y, p.z]
        })
        .collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&coords)
        .map_err(|e| Error::InvalidInput(format!("cannot build k-d tree: {e}")))?;
    let kk = NonZeroUsize::new(k).expect("k >= 3");
    let undefined = PointNormal {
        normal: Vector3::repeat(f32::NAN),
        curvature: f32::NAN,
    };
    Ok(points
        .par_iter()
        .map(|p| {
            if !is_valid_point(p) {
                return undefined;
            }
            let nn = tree
                .query(&[p.x, p.y, p.z])
                .nearest_n::<SquaredEuclidean<f32>>(kk)
                .execute();
            // covariance about the query point's neighbourhood mean, f64
            let mut s = [0.0f64; 10];
            for q in &nn {
                let c = coords[q.item as usize];
                let (x, y, z) = (
                    (c[0] - p.x) as f64,
                    (c[1] - p.y) as f64,
                    (c[2] - p.z) as f64,
                );
                super::normals::add_point_moments(&mut s, x, y, z);
            }
            let n = s[0];
            let (mx, my, mz) = (s[1] / n, s[2] / n, s[3] / n);
            let e = SymMat3 {
                xx: s[4] / n - mx * mx,
                xy: s[5] / n - mx * my,
                xz: s[6] / n - mx * mz,
                yy: s[7] / n - my * my,
                yz: s[8] / n - my * mz,
                zz: s[9] / n - mz * mz,
            }
            .smallest_eigen();
            let to_view = Vector3::new(
                (viewpoint.x - p.x) as f64,
                (viewpoint.y - p.y) as f64,
                (viewpoint.z - p.z) as f64,
            );
            let nv = if e.vector.dot(&to_view) < 0.0 {
                -e.vector
            } else {
                e.vector
            };
            PointNormal {
                normal: Vector3::new(nv.x as f32, nv.y as f32, nv.z as f32),
                curvature: e.surface_variation() as f32,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::test_scene::{angle_deg, Gaussian};

    #[test]
    fn sphere_normals_are_radial_and_face_out_to_the_viewpoint() {
        // points on the camera-facing half of a sphere of radius 0.2 m centred at z = 1 m
        let mut g = Gaussian::new(3);
        let centre = Vector3::new(0.0, 0.0, 1.0);
        let mut pts = Vec::new();
        for _ in 0..4000 {
            let d = Vector3::new(g.sample(), g.sample(), -g.sample().abs()).normalize();
            let p = centre + d * 0.2;
            pts.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
        }
        pts.push(Point3::new(f32::NAN, f32::NAN, f32::NAN));
        let normals = knn_normals(&pts, 12, &Point3::origin()).unwrap();
        assert!(normals[4000].normal.x.is_nan());
        let mut worst: f64 = 0.0;
        for (p, n) in pts.iter().zip(&normals).take(4000) {
            let radial = Vector3::new(p.x as f64, p.y as f64, p.z as f64) - centre;
            let m = Vector3::new(n.normal.x as f64, n.normal.y as f64, n.normal.z as f64);
            // outward normals of the front half face the camera at the origin
            if radial.z < -0.05 {
                worst = worst.max(angle_deg(&m, &radial));
            }
            assert!(n.curvature >= 0.0 && n.curvature < 0.05);
        }
        assert!(worst < 5.0, "worst {worst}°");
    }

    #[test]
    fn rejects_bad_k() {
        let pts = vec![Point3::new(0.0, 0.0, 1.0); 5];
        assert!(knn_normals(&pts, 2, &Point3::origin()).is_err());
        assert!(knn_normals(&pts, 6, &Point3::origin()).is_err());
    }
}
