//! A closed-form eigen solver for symmetric 3×3 matrices (covariances of point neighbourhoods):
//! eigenvalues by the trigonometric solution of the characteristic cubic (Smith 1961), the
//! eigenvector of the smallest eigenvalue — the PCA surface normal of paper 1, ref. [19] — from the
//! largest cross product of two rows of `A − λI`. No allocation, f64 throughout.
//!
//! [`SymMat3::normal_and_variation`] is the per-pixel fast path: the smallest eigenvector of a
//! positive semi-definite `A` is the dominant eigenvector of its adjugate `adj A` (eigenvalues
//! λ1λ2 ≥ λ0λ2 ≥ λ0λ1), so the largest column of `adj A` (the cross product of two rows of `A`)
//! followed by four power steps converges by a factor (λ0/λ1)⁵; the surface variation is then
//! the Rayleigh quotient over the trace. No trigonometry, no square roots but one.

use nalgebra::Vector3;

/// A symmetric 3×3 matrix stored by its six distinct entries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SymMat3 {
    /// Entry (0, 0).
    pub xx: f64,
    /// Entry (0, 1) = (1, 0).
    pub xy: f64,
    /// Entry (0, 2) = (2, 0).
    pub xz: f64,
    /// Entry (1, 1).
    pub yy: f64,
    /// Entry (1, 2) = (2, 1).
    pub yz: f64,
    /// Entry (2, 2).
    pub zz: f64,
}

/// Eigenvalues in ascending order and the unit eigenvector of the smallest one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallestEigen {
    /// Eigenvalues λ0 ≤ λ1 ≤ λ2.
    pub values: [f64; 3],
    /// Unit eigenvector of λ0 (its sign is arbitrary).
    pub vector: Vector3<f64>,
}

impl SmallestEigen {
    /// Surface variation `λ0 / (λ0 + λ1 + λ2)` (Pauly et al.): 0 on a plane, 1/3 for isotropic
    /// scatter; 0 when the matrix is zero.
    pub fn surface_variation(&self) -> f64 {
        let s = self.values[0] + self.values[1] + self.values[2];
        if s > 0.0 {
            (self.values[0] / s).clamp(0.0, 1.0 / 3.0)
        } else {
            0.0
        }
    }
}

impl SymMat3 {
    /// The rows of `self − λI`.
    #[inline]
    fn shifted_rows(&self, lambda: f64) -> [Vector3<f64>; 3] {
        [
            Vector3::new(self.xx - lambda, self.xy, self.xz),
            Vector3::new(self.xy, self.yy - lambda, self.yz),
            Vector3::new(self.xz, self.yz, self.zz - lambda),
        ]
    }

    /// The eigenvalues in ascending order.
    pub fn eigenvalues(&self) -> [f64; 3] {
        let p1 = self.xy * self.xy + self.xz * self.xz + self.yz * self.yz;
        let q = (self.xx + self.yy + self.zz) / 3.0;
        let (d0, d1, d2) = (self.xx - q, self.yy - q, self.zz - q);
        let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        if p.is_nan() || p <= 0.0 {
            return [q, q, q];
        }
        // B = (A − qI)/p; r = det(B)/2 ∈ [−1, 1]
        let (b00, b11, b22) = (d0 / p, d1 / p, d2 / p);
        let (b01, b02, b12) = (self.xy / p, self.xz / p, self.yz / p);
        let det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02);
        let r = (det / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let l2 = q + 2.0 * p * phi.cos();
        let l0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        let l1 = 3.0 * q - l0 - l2;
        [l0, l1.clamp(l0, l2), l2]
    }

    /// A unit eigenvector of eigenvalue `lambda`, `None` if `lambda` is (numerically) a repeated
    /// eigenvalue so that its eigenvector is not unique.
    fn eigenvector(&self, lambda: f64, scale: f64) -> Option<Vector3<f64>> {
        let [r0, r1, r2] = self.shifted_rows(lambda);
        let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
        let (best, n2) = candidates
            .iter()
            .map(|c| (c, c.norm_squared()))
            .fold((&candidates[0], -1.0), |a, b| if b.1 > a.1 { b } else { a });
        // rank 2 of (A − λI) means the cross product is of the order of scale²
        if n2 > (1e-12 * scale * scale).powi(2) && n2 > 0.0 {
            Some(best / n2.sqrt())
        } else {
            None
        }
    }

    /// Eigenvalues and the unit eigenvector of the smallest eigenvalue. When λ0 is repeated
    /// (points on a line) any unit vector orthogonal to the largest eigenvector is returned; when
    /// all three are equal, +z.
    pub fn smallest_eigen(&self) -> SmallestEigen {
        let values = self.eigenvalues();
        let scale = values[2].abs().max(values[0].abs());
        if !scale.is_finite() || scale <= 0.0 {
            return SmallestEigen {
                values,
                vector: Vector3::z(),
            };
        }
        if let Some(v) = self.eigenvector(values[0], scale) {
            return SmallestEigen { values, vector: v };
        }
        // λ0 = λ1: the normal is any direction orthogonal to the λ2 eigenvector
        let vector = match self.eigenvector(values[2], scale) {
            Some(e2) => any_orthogonal(&e2),
            None => Vector3::z(),
        };
        SmallestEigen { values, vector }
    }
}

impl SymMat3 {
    /// The adjugate (transpose of the cofactor matrix; symmetric for symmetric `self`).
    #[inline]
    pub fn adjugate(&self) -> SymMat3 {
        SymMat3 {
            xx: self.yy * self.zz - self.yz * self.yz,
            xy: self.xz * self.yz - self.xy * self.zz,
            xz: self.xy * self.yz - self.xz * self.yy,
            yy: self.xx * self.zz - self.xz * self.xz,
            yz: self.xy * self.xz - self.xx * self.yz,
            zz: self.xx * self.yy - self.xy * self.xy,
        }
    }

    /// `self · v`.
    #[inline]
    pub fn mul_vec(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }

    /// Unit eigenvector of the smallest eigenvalue and the surface variation
    /// `λ0 / (λ0 + λ1 + λ2)` of a covariance matrix (positive semi-definite), by power steps on
    /// the adjugate; falls back to [`SymMat3::smallest_eigen`] when the adjugate vanishes (rank
    /// ≤ 1: points on a line).
    #[inline]
    pub fn normal_and_variation(&self) -> (Vector3<f64>, f64) {
        let adj = self.adjugate();
        let c0 = Vector3::new(adj.xx, adj.xy, adj.xz);
        let c1 = Vector3::new(adj.xy, adj.yy, adj.yz);
        let c2 = Vector3::new(adj.xz, adj.yz, adj.zz);
        let (n0, n1, n2) = (c0.norm_squared(), c1.norm_squared(), c2.norm_squared());
        let (mut v, best) = if n0 >= n1 && n0 >= n2 {
            (c0, n0)
        } else if n1 >= n2 {
            (c1, n1)
        } else {
            (c2, n2)
        };
        let trace = self.xx + self.yy + self.zz;
        if !(best > 0.0 && best.is_finite()) || trace <= 0.0 {
            let e = self.smallest_eigen();
            return (e.vector, e.surface_variation());
        }
        for _ in 0..4 {
            v = adj.mul_vec(&v);
            // keep the magnitude bounded (the direction is all that matters)
            let m = v.x.abs().max(v.y.abs()).max(v.z.abs());
            v *= 1.0 / m;
        }
        let v = v.normalize();
        let lambda0 = v.dot(&self.mul_vec(&v)).max(0.0);
        (v, (lambda0 / trace).clamp(0.0, 1.0 / 3.0))
    }
}

/// A unit vector orthogonal to unit vector `v`.
fn any_orthogonal(v: &Vector3<f64>) -> Vector3<f64> {
    let a = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    v.cross(&a).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3};
    use proptest::prelude::*;

    fn to_matrix(m: &SymMat3) -> Matrix3<f64> {
        Matrix3::new(m.xx, m.xy, m.xz, m.xy, m.yy, m.yz, m.xz, m.yz, m.zz)
    }

    fn from_matrix(a: &Matrix3<f64>) -> SymMat3 {
        SymMat3 {
            xx: a[(0, 0)],
            xy: a[(0, 1)],
            xz: a[(0, 2)],
            yy: a[(1, 1)],
            yz: a[(1, 2)],
            zz: a[(2, 2)],
        }
    }

    #[test]
    fn diagonal() {
        let m = SymMat3 {
            xx: 3.0,
            yy: 1.0,
            zz: 2.0,
            ..Default::default()
        };
        let e = m.smallest_eigen();
        assert!((e.values[0] - 1.0).abs() < 1e-12);
        assert!((e.values[1] - 2.0).abs() < 1e-12);
        assert!((e.values[2] - 3.0).abs() < 1e-12);
        assert!((e.vector.y.abs() - 1.0).abs() < 1e-12);
        assert!((e.surface_variation() - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn plane_covariance_has_exact_normal() {
        // rank-2 covariance of a tilted plane: λ0 = 0 exactly
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        let d = Matrix3::from_diagonal(&Vector3::new(0.0, 4e-5, 9e-5));
        let a = r.matrix() * d * r.matrix().transpose();
        let e = from_matrix(&a).smallest_eigen();
        let truth = r.matrix().column(0).into_owned();
        assert!(e.vector.dot(&truth).abs() > 1.0 - 1e-10);
        assert!(e.surface_variation() < 1e-9);
    }

    #[test]
    fn degenerate_cases() {
        let zero = SymMat3::default().smallest_eigen();
        assert_eq!(zero.vector, Vector3::z());
        assert_eq!(zero.surface_variation(), 0.0);
        // a line along x: normal is orthogonal to x
        let line = SymMat3 {
            xx: 1.0,
            ..Default::default()
        }
        .smallest_eigen();
        assert!(line.vector.x.abs() < 1e-12 && (line.vector.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fast_normal_matches_exact_on_plane_like_covariances() {
        // λ0/λ1 up to 0.1 (noisy plane windows have 0.02–0.03): the fast path agrees with the
        // exact eigenvector within 0.05°; at 0.3 within 0.5°
        for (k, ratio) in [0.0, 1e-6, 0.01, 0.1, 0.3].iter().enumerate() {
            let r = Rotation3::from_euler_angles(0.2 * k as f64, -0.5, 0.9 + k as f64);
            let d = Matrix3::from_diagonal(&Vector3::new(ratio * 4e-5, 4e-5, 9e-5));
            let m = from_matrix(&(r.matrix() * d * r.matrix().transpose()));
            let exact = m.smallest_eigen();
            let (n, var) = m.normal_and_variation();
            let angle = n.dot(&exact.vector).abs().min(1.0).acos().to_degrees();
            let limit = if *ratio <= 0.1 { 0.05 } else { 0.5 };
            assert!(angle < limit, "ratio {ratio}: {angle}°");
            assert!((var - exact.surface_variation()).abs() < 1e-3 * (1.0 + var));
        }
        // rank 1 falls back to the exact solver
        let line = SymMat3 {
            xx: 1.0,
            ..Default::default()
        };
        let (n, _) = line.normal_and_variation();
        assert!(n.x.abs() < 1e-12 && (n.norm() - 1.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn agrees_with_nalgebra(
            a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0,
            d in -1.0f64..1.0, e in -1.0f64..1.0, f in -1.0f64..1.0,
        ) {
            let m = SymMat3 { xx: a, xy: b, xz: c, yy: d, yz: e, zz: f };
            let ours = m.smallest_eigen();
            let reference = to_matrix(&m).symmetric_eigen();
            let mut vals: Vec<f64> = reference.eigenvalues.iter().copied().collect();
            vals.sort_by(|x, y| x.partial_cmp(y).unwrap());
            for k in 0..3 {
                prop_assert!((ours.values[k] - vals[k]).abs() < 1e-9, "{:?} vs {:?}", ours.values, vals);
            }
            // A v = λ0 v, where λ0 is separated from λ1
            if vals[1] - vals[0] > 1e-6 {
                let av = to_matrix(&m) * ours.vector;
                prop_assert!((av - ours.vector * ours.values[0]).norm() < 1e-6);
                prop_assert!((ours.vector.norm() - 1.0).abs() < 1e-12);
            }
        }
    }
}
