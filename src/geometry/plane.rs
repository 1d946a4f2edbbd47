//! An infinite plane `n · p + d = 0` in the camera optical frame (metres, unit normal `n`) and its
//! total-least-squares fit to points: the plane through the centroid whose normal is the smallest
//! eigenvector of the points' covariance (the refit step of RANSAC, paper 1, ref. \[18\]).

use nalgebra::{Point3, Vector3};

use super::eigen::SymMat3;

/// A plane `normal · p + offset = 0`; `normal` is a unit vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Signed offset `d` (metres): the plane's signed distance from the origin is `−d`.
    pub offset: f64,
}

impl Plane {
    /// The plane through `point` with normal `normal` (normalised here). `None` for a zero or
    /// non-finite normal.
    pub fn from_point_normal(point: &Point3<f64>, normal: &Vector3<f64>) -> Option<Self> {
        let n = normal.try_normalize(1e-300)?;
        if !n.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Plane {
            normal: n,
            offset: -n.dot(&point.coords),
        })
    }

    /// The plane through three points, `None` if they are (nearly) collinear.
    pub fn through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Self> {
        let n = (b - a).cross(&(c - a));
        let scale = (b - a).norm() * (c - a).norm();
        if n.norm().is_nan() || n.norm() <= 1e-9 * scale {
            return None;
        }
        Self::from_point_normal(a, &n)
    }

    /// Total-least-squares plane of `points` (at least 3, not collinear), with the root mean
    /// square of their orthogonal distances.
    pub fn fit_least_squares<I>(points: I) -> Option<(Self, f64)>
    where
        I: IntoIterator<Item = Point3<f64>> + Clone,
    {
        let mut n = 0usize;
        let mut sum = Vector3::zeros();
        for p in points.clone() {
            n += 1;
            sum += p.coords;
        }
        if n < 3 {
            return None;
        }
        let c = sum / n as f64;
        let mut m = SymMat3::default();
        for p in points {
            let d = p.coords - c;
            m.xx += d.x * d.x;
            m.xy += d.x * d.y;
            m.xz += d.x * d.z;
            m.yy += d.y * d.y;
            m.yz += d.y * d.z;
            m.zz += d.z * d.z;
        }
        let e = m.smallest_eigen();
        // rank < 2: the points are collinear or coincide
        if e.values[1].is_nan() || e.values[1] <= 1e-12 * e.values[2].max(1e-300) {
            return None;
        }
        let plane = Self::from_point_normal(&Point3::from(c), &e.vector)?;
        let rms = (e.values[0].max(0.0) / n as f64).sqrt();
        Some((plane, rms))
    }

    /// Signed distance of `p` from the plane (positive on the side the normal points to).
    #[inline]
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }

    /// The same plane with its normal turned towards `viewpoint` (the camera centre is the origin).
    pub fn oriented_towards(self, viewpoint: &Point3<f64>) -> Self {
        if self.signed_distance(viewpoint) < 0.0 {
            Plane {
                normal: -self.normal,
                offset: -self.offset,
            }
        } else {
            self
        }
    }

    /// Where the ray from the origin along `direction` meets the plane, `None` if it is parallel
    /// or the plane is behind.
    pub fn intersect_ray_from_origin(&self, direction: &Vector3<f64>) -> Option<Point3<f64>> {
        let denom = self.normal.dot(direction);
        if denom.abs() < 1e-12 * direction.norm() {
            return None;
        }
        let t = -self.offset / denom;
        (t > 0.0).then(|| Point3::from(direction * t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_recovers_plane() {
        let n = Vector3::new(0.2, -0.3, -1.0).normalize();
        let c = Point3::new(0.05, -0.02, 0.8);
        let a = n.cross(&Vector3::x()).normalize();
        let b = n.cross(&a);
        let pts: Vec<Point3<f64>> = (0..100)
            .map(|i| {
                let (s, t) = ((i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01);
                // ±1 mm checkerboard offsets along the normal (no trend)
                let e = if (i % 10 + i / 10) % 2 == 0 {
                    1e-3
                } else {
                    -1e-3
                };
                c + a * s + b * t + n * e
            })
            .collect();
        let (p, rms) = Plane::fit_least_squares(pts.iter().copied()).unwrap();
        assert!(p.normal.dot(&n).abs() > 1.0 - 1e-6);
        assert!((rms - 1e-3).abs() < 1e-5, "{rms}");
        let p = p.oriented_towards(&Point3::origin());
        assert!(p.signed_distance(&Point3::origin()) > 0.0);
        let hit = p.intersect_ray_from_origin(&c.coords).unwrap();
        assert!((hit - c).norm() < 2e-3);
    }

    #[test]
    fn collinear_points_have_no_plane() {
        let pts: Vec<Point3<f64>> = (0..5).map(|i| Point3::new(i as f64, 0.0, 1.0)).collect();
        assert!(Plane::fit_least_squares(pts.iter().copied()).is_none());
        assert!(Plane::through(&pts[0], &pts[1], &pts[2]).is_none());
    }
}
