//! A closed-form eigen solver for symmetric 3×3 matrices (covariances of point neighbourhoods):
//! eigenvalues by the trigonometric solution of the characteristic cubic (Smith 1961), the
//! eigenvector of the smallest eigenvalue — the PCA surface normal of paper 1, ref. \[19\] — from the
//! largest cross product of two rows of `A − λI`. No allocation, f64 throughout.
//!
//! [`SymMat3::normal_and_variation`] is the per-pixel fast path for covariances (positive
//! semi-definite): λ0 by Newton's method on the characteristic polynomial from λ = 0, which rises
//! monotonically to λ0 (3–4 steps on plane-like windows), then the eigenvector as the largest
//! cross product of two rows of `A − λ0 I`, the surface variation as λ0 over the trace. No
//! trigonometry, one square root; the trigonometric solver is the fallback for repeated λ0.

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
    /// `λ0 / (λ0 + λ1 + λ2)` of a covariance matrix (positive semi-definite): λ0 by Newton's
    /// method on the characteristic polynomial started at 0 ([`SymMat3::smallest_eigenvalue_psd`]),
    /// the eigenvector as the largest cross product of two rows of `A − λ0 I`. Falls back to
    /// [`SymMat3::smallest_eigen`] when λ0 is (nearly) repeated or the matrix has rank ≤ 1, where
    /// that cross product vanishes.
    #[inline]
    pub fn normal_and_variation(&self) -> (Vector3<f64>, f64) {
        let trace = self.xx + self.yy + self.zz;
        let Some(lambda0) = self.smallest_eigenvalue_psd() else {
            let e = self.smallest_eigen();
            return (e.vector, e.surface_variation());
        };
        let [r0, r1, r2] = self.shifted_rows(lambda0);
        let c0 = r1.cross(&r2);
        let c1 = r0.cross(&r2);
        let c2 = r0.cross(&r1);
        let (n0, n1, n2) = (c0.norm_squared(), c1.norm_squared(), c2.norm_squared());
        let (v, best) = if n0 >= n1 && n0 >= n2 {
            (c0, n0)
        } else if n1 >= n2 {
            (c1, n1)
        } else {
            (c2, n2)
        };
        // |cross| ≈ (λ1 − λ0)(λ2 − λ0): below 1e-8 · trace² the eigenvector of λ0 is not unique
        let unique = best > 1e-16 * trace * trace * trace * trace; // false for NaN too
        if !unique {
            let e = self.smallest_eigen();
            return (e.vector, e.surface_variation());
        }
        (
            v * (1.0 / best.sqrt()),
            (lambda0 / trace).clamp(0.0, 1.0 / 3.0),
        )
    }

    /// The smallest eigenvalue of a positive semi-definite matrix by Newton's method on
    /// `f(λ) = det(λI − A) = λ³ − tλ² + mλ − d` (t the trace, m the sum of the principal 2×2
    /// minors, d the determinant) started at λ = 0. Left of λ0, f is increasing and concave
    /// (f'' < 0 for λ < t/3 ≥ λ0), so the iterates rise monotonically to λ0, quadratically once
    /// close: 3–4 steps for a plane-like covariance (λ0 ≪ λ1). `None` when the trace is not
    /// positive or the matrix has rank ≤ 1 (m ≈ 0), where f'(0) vanishes.
    #[inline]
    pub fn smallest_eigenvalue_psd(&self) -> Option<f64> {
        let t = self.xx + self.yy + self.zz;
        let a00 = self.yy * self.zz - self.yz * self.yz;
        let a11 = self.xx * self.zz - self.xz * self.xz;
        let a22 = self.xx * self.yy - self.xy * self.xy;
        let m = a00 + a11 + a22;
        if !(t > 0.0 && t.is_finite() && m > 1e-14 * t * t) {
            return None;
        }
        let a01 = self.xz * self.yz - self.xy * self.zz;
        let a02 = self.xy * self.yz - self.xz * self.yy;
        let d = self.xx * a00 + self.xy * a01 + self.xz * a02;
        let mut lambda = 0.0f64;
        for _ in 0..64 {
            let f = ((lambda - t) * lambda + m) * lambda - d;
            let df = (3.0 * lambda - 2.0 * t) * lambda + m;
            let step = f / df;
            lambda -= step;
            let moving = step.abs() > 1e-10 * t; // false for NaN too
            if !moving {
                break;
            }
        }
        Some(lambda.max(0.0))
    }
}

/// Newton steps of the batched solver (enough for λ0/λ1 up to ~0.1; the rest are re-solved).
const BATCH_NEWTON_STEPS: usize = 4;
/// The batched solver's λ0 is settled when its last Newton step is below this fraction of the
/// trace (the step after it would be far smaller: the error is squared each step).
const BATCH_SETTLED: f64 = 1e-8;

/// Many symmetric 3×3 matrices as a structure of arrays (one `Vec` per entry, equal lengths),
/// the input of [`normals_batch`], and its outputs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CovarianceBatch {
    /// Entries (0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2) of each matrix.
    pub xx: Vec<f64>,
    /// See `xx`.
    pub xy: Vec<f64>,
    /// See `xx`.
    pub xz: Vec<f64>,
    /// See `xx`.
    pub yy: Vec<f64>,
    /// See `xx`.
    pub yz: Vec<f64>,
    /// See `xx`.
    pub zz: Vec<f64>,
    /// Output: unit eigenvector of the smallest eigenvalue (x, y, z components, sign arbitrary).
    pub nx: Vec<f64>,
    /// See `nx`.
    pub ny: Vec<f64>,
    /// See `nx`.
    pub nz: Vec<f64>,
    /// Output: surface variation `λ0 / trace`.
    pub variation: Vec<f64>,
}

impl CovarianceBatch {
    /// Empty the batch, keeping its allocations.
    pub fn clear(&mut self) {
        for v in [
            &mut self.xx,
            &mut self.xy,
            &mut self.xz,
            &mut self.yy,
            &mut self.yz,
            &mut self.zz,
        ] {
            v.clear();
        }
    }

    /// Append one matrix.
    #[inline]
    pub fn push(&mut self, m: &SymMat3) {
        self.xx.push(m.xx);
        self.xy.push(m.xy);
        self.xz.push(m.xz);
        self.yy.push(m.yy);
        self.yz.push(m.yz);
        self.zz.push(m.zz);
    }

    /// Number of matrices.
    pub fn len(&self) -> usize {
        self.xx.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.xx.is_empty()
    }

    /// Matrix `i`.
    pub fn get(&self, i: usize) -> SymMat3 {
        SymMat3 {
            xx: self.xx[i],
            xy: self.xy[i],
            xz: self.xz[i],
            yy: self.yy[i],
            yz: self.yz[i],
            zz: self.zz[i],
        }
    }
}

/// [`SymMat3::normal_and_variation`] of every matrix of `batch` (positive semi-definite) into its
/// outputs. The same method — Newton on the characteristic polynomial from 0, then the largest
/// cross product of rows of `A − λ0 I` — with a fixed number of steps and no branches, so that
/// consecutive matrices pipeline and vectorise instead of each waiting on its chain of divisions;
/// the few matrices it cannot settle (λ0 not converged: λ0/λ1 ≳ 0.2, repeated λ0, rank ≤ 1) are
/// then solved one at a time by [`SymMat3::normal_and_variation`].
pub fn normals_batch(batch: &mut CovarianceBatch) {
    let n = batch.len();
    for v in [
        &mut batch.nx,
        &mut batch.ny,
        &mut batch.nz,
        &mut batch.variation,
    ] {
        v.clear();
        v.resize(n, 0.0);
    }
    {
        let (xx, xy, xz) = (&batch.xx[..n], &batch.xy[..n], &batch.xz[..n]);
        let (yy, yz, zz) = (&batch.yy[..n], &batch.yz[..n], &batch.zz[..n]);
        let (nx, ny, nz) = (&mut batch.nx[..n], &mut batch.ny[..n], &mut batch.nz[..n]);
        let variation = &mut batch.variation[..n];
        for i in 0..n {
            let (a, b, c, d_, e, f_) = (xx[i], xy[i], xz[i], yy[i], yz[i], zz[i]);
            let t = a + d_ + f_;
            let a00 = d_ * f_ - e * e;
            let a11 = a * f_ - c * c;
            let a22 = a * d_ - b * b;
            let m = a00 + a11 + a22;
            let a01 = c * e - b * f_;
            let a02 = b * e - c * d_;
            let det = a * a00 + b * a01 + c * a02;
            // the first Newton step from 0 is d/m
            let mut lambda = det / m;
            let mut step = lambda;
            for _ in 1..BATCH_NEWTON_STEPS {
                let fl = ((lambda - t) * lambda + m) * lambda - det;
                let df = (3.0 * lambda - 2.0 * t) * lambda + m;
                step = fl / df;
                lambda -= step;
            }
            // rows of A − λI and their cross products (the columns of its adjugate)
            let (r00, r11, r22) = (a - lambda, d_ - lambda, f_ - lambda);
            let c0 = [b * e - c * r11, c * b - r00 * e, r00 * r11 - b * b]; // r0 × r1
            let c1 = [b * r22 - c * e, c * c - r00 * r22, r00 * e - b * c]; // r0 × r2
            let c2 = [r11 * r22 - e * e, e * c - b * r22, b * e - r11 * c]; // r1 × r2
            let n0 = c0[0] * c0[0] + c0[1] * c0[1] + c0[2] * c0[2];
            let n1 = c1[0] * c1[0] + c1[1] * c1[1] + c1[2] * c1[2];
            let n2 = c2[0] * c2[0] + c2[1] * c2[1] + c2[2] * c2[2];
            let pick01 = n0 >= n1;
            let (ca, na) = if pick01 { (c0, n0) } else { (c1, n1) };
            let pick2 = n2 > na;
            let (best, nb) = if pick2 { (c2, n2) } else { (ca, na) };
            let inv = 1.0 / nb.sqrt();
            let t2 = t * t;
            let settled = (t > 0.0)
                & (m > 1e-14 * t2)
                & (step.abs() <= BATCH_SETTLED * t)
                & (nb > 1e-16 * t2 * t2);
            // NaN marks the matrices left to the one-at-a-time solver
            let mark = if settled { 0.0 } else { f64::NAN };
            nx[i] = best[0] * inv + mark;
            ny[i] = best[1] * inv;
            nz[i] = best[2] * inv;
            variation[i] = (lambda / t).clamp(0.0, 1.0 / 3.0);
        }
    }
    for i in 0..n {
        if !batch.nx[i].is_finite() {
            let (v, var) = batch.get(i).normal_and_variation();
            batch.nx[i] = v.x;
            batch.ny[i] = v.y;
            batch.nz[i] = v.z;
            batch.variation[i] = var;
        }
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

    /// `R diag(l) Rᵀ` for the rotation of Euler angles `e`.
    fn psd(e: (f64, f64, f64), l: [f64; 3]) -> (SymMat3, Matrix3<f64>) {
        let r = Rotation3::from_euler_angles(e.0, e.1, e.2);
        let a = r.matrix() * Matrix3::from_diagonal(&Vector3::from(l)) * r.matrix().transpose();
        (from_matrix(&a), *r.matrix())
    }

    #[test]
    fn newton_normal_on_degenerate_covariances() {
        // zero, rank 1 (a line), isotropic, repeated smallest eigenvalue (a cylinder's axis
        // section), exactly planar: a unit vector, the right variation, never NaN
        let (line, rot) = psd((0.3, 0.2, -0.4), [0.0, 0.0, 2e-4]);
        let (n, var) = line.normal_and_variation();
        assert!((n.norm() - 1.0).abs() < 1e-12 && n.dot(&rot.column(2)).abs() < 1e-9);
        assert!(var.abs() < 1e-12);
        let (n, var) = SymMat3::default().normal_and_variation();
        assert!((n.norm() - 1.0).abs() < 1e-12 && var == 0.0);
        let (iso, _) = psd((1.0, 0.5, 0.2), [3e-5, 3e-5, 3e-5]);
        let (n, var) = iso.normal_and_variation();
        assert!((n.norm() - 1.0).abs() < 1e-12 && (var - 1.0 / 3.0).abs() < 1e-9);
        let (rep, rot) = psd((0.7, -0.1, 0.9), [1e-5, 1e-5, 9e-5]);
        let (n, var) = rep.normal_and_variation();
        assert!((n.norm() - 1.0).abs() < 1e-12 && n.dot(&rot.column(2)).abs() < 1e-6);
        // at a double root f is quadratic: λ0 is found to ~√ε relative
        assert!((var - 1.0 / 11.0).abs() < 1e-7, "{var}");
        let (plane, rot) = psd((-0.2, 0.4, 1.3), [0.0, 4e-5, 9e-5]);
        let (n, var) = plane.normal_and_variation();
        assert!(n.dot(&rot.column(0)).abs() > 1.0 - 1e-12 && var.abs() < 1e-12);
        // negative trace (not a covariance) and NaN do not panic
        let neg = SymMat3 {
            xx: -1.0,
            yy: -1.0,
            zz: -1.0,
            ..Default::default()
        };
        assert!((neg.normal_and_variation().0.norm() - 1.0).abs() < 1e-12);
        let nan = SymMat3 {
            xx: f64::NAN,
            ..Default::default()
        };
        let _ = nan.normal_and_variation();
    }

    #[test]
    fn batch_equals_one_at_a_time_including_the_hard_cases() {
        // plane-like, curved (λ0/λ1 = 0.5: Newton needs more steps than the batch takes),
        // repeated λ0, rank 1, zero, isotropic, exactly planar, and a NaN matrix
        let mut batch = CovarianceBatch::default();
        let mut mats = Vec::new();
        for (k, l) in [
            [2e-6, 1e-4, 3e-4],
            [5e-5, 1e-4, 3e-4],
            [1e-5, 1e-5, 9e-5],
            [0.0, 0.0, 2e-4],
            [0.0, 0.0, 0.0],
            [3e-5, 3e-5, 3e-5],
            [0.0, 4e-5, 9e-5],
            [9e-7, 2e-5, 2.1e-5],
        ]
        .iter()
        .enumerate()
        {
            mats.push(psd((0.3 * k as f64, 1.0 - 0.2 * k as f64, 0.7), *l).0);
        }
        mats.push(SymMat3 {
            xx: f64::NAN,
            ..Default::default()
        });
        for m in &mats {
            batch.push(m);
        }
        normals_batch(&mut batch);
        assert_eq!(batch.len(), mats.len());
        for (i, m) in mats.iter().enumerate().take(mats.len() - 1) {
            let (n, var) = m.normal_and_variation();
            let b = Vector3::new(batch.nx[i], batch.ny[i], batch.nz[i]);
            assert!((b.norm() - 1.0).abs() < 1e-12, "matrix {i}: {b:?}");
            assert!(b.cross(&n).norm() < 1e-8, "matrix {i}: {b:?} vs {n:?}");
            assert!((batch.variation[i] - var).abs() < 1e-9, "matrix {i}");
        }
        batch.clear();
        assert!(batch.is_empty());
        normals_batch(&mut batch);
        assert!(batch.nx.is_empty());
    }

    proptest! {
        /// The Newton + cross-product normal against nalgebra's `SymmetricEigen` on random
        /// covariances from plane-like (λ0/λ1 = 1e-9) to nearly isotropic, at the scale of
        /// window covariances (1e-6–1e-3 m²).
        #[test]
        fn newton_normal_agrees_with_nalgebra(
            e0 in -3.2f64..3.2, e1 in -1.6f64..1.6, e2 in -3.2f64..3.2,
            log_ratio in -9.0f64..0.0, spread in 1.0f64..20.0, log_scale in -6.0f64..-3.0,
        ) {
            let l1 = 10f64.powf(log_scale);
            let l = [l1 * 10f64.powf(log_ratio), l1, l1 * spread];
            let (m, _) = psd((e0, e1, e2), l);
            let (n, var) = m.normal_and_variation();
            let reference = to_matrix(&m).symmetric_eigen();
            let k = reference.eigenvalues.imin();
            let truth = reference.eigenvectors.column(k).into_owned();
            let trace = l[0] + l[1] + l[2];
            prop_assert!((n.norm() - 1.0).abs() < 1e-12);
            prop_assert!((var - reference.eigenvalues[k] / trace).abs() < 1e-10, "{var}");
            // eigenvector error ≈ rounding / relative gap
            let gap = (l[1] - l[0]) / l[2];
            if gap > 1e-3 {
                let angle = n.cross(&truth).norm().min(1.0).asin();
                prop_assert!(angle < 1e-9 / gap, "{angle} rad, gap {gap}");
            }
        }

        /// The batched solver agrees with the one-at-a-time one on random covariances.
        #[test]
        fn batch_agrees_with_scalar(
            seeds in proptest::collection::vec(
                (-3.2f64..3.2, -1.6f64..1.6, -3.2f64..3.2, -9.0f64..0.0, 1.0f64..20.0),
                1..40,
            ),
        ) {
            let mut batch = CovarianceBatch::default();
            let mats: Vec<SymMat3> = seeds
                .iter()
                .map(|&(a, b, c, r, sp)| psd((a, b, c), [1e-4 * 10f64.powf(r), 1e-4, 1e-4 * sp]).0)
                .collect();
            mats.iter().for_each(|m| batch.push(m));
            normals_batch(&mut batch);
            for (i, m) in mats.iter().enumerate() {
                let (n, var) = m.normal_and_variation();
                let b = Vector3::new(batch.nx[i], batch.ny[i], batch.nz[i]);
                prop_assert!((b.norm() - 1.0).abs() < 1e-12);
                // both solve the same equations; they differ only in Newton's stopping point
                prop_assert!(b.cross(&n).norm() < 1e-7, "{b:?} vs {n:?}");
                prop_assert!((batch.variation[i] - var).abs() < 1e-9);
            }
        }

        /// Newton's λ0 is the smallest eigenvalue of any random positive semi-definite matrix.
        #[test]
        fn newton_eigenvalue_agrees_with_nalgebra(
            a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0,
            d in -1.0f64..1.0, e in -1.0f64..1.0, f in -1.0f64..1.0,
        ) {
            // BᵀB is positive semi-definite
            let bm = Matrix3::new(a, b, c, 0.0, d, e, 0.0, 0.0, f);
            let m = from_matrix(&(bm.transpose() * bm));
            let reference = to_matrix(&m).symmetric_eigen().eigenvalues.min().max(0.0);
            let t = m.xx + m.yy + m.zz;
            match m.smallest_eigenvalue_psd() {
                Some(l0) => prop_assert!((l0 - reference).abs() < 1e-9 * t.max(1e-300) + 1e-15),
                None => prop_assert!(reference < 1e-6 * t + 1e-15),
            }
        }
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
