//! Which surfels a camera pose really sees: the view geometry of [`super::view`] plus occlusion
//! and shadow tests by ray casts against the structure (parry3d triangle meshes with their BVH),
//! and the collision test of the camera body (a sphere around the optical centre) and, through
//! [`super::Reachability::body_clearance`], of the arm's links ([`super::arm_body`]).
//!
//! A surfel counts as visible if the ray from the camera centre towards it meets no surface more
//! than `surface_tolerance_m` before it (the surfel itself lies on the surface, give or take the
//! map's cell size), and the ray from the light to it likewise (no shadow: eq. 10 needs the
//! light). Geometry comes from any [`Occluder`]: the prior structure's mesh, or a mesh of small
//! squares built from the map's own surfels.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::Vector as PVec;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::TriMesh;
use rayon::prelude::*;

use super::model::WorkingRange;
use super::surfels::PlanSurfel;
use super::view::{surfel_in_view, Sensor, SurfelInView};
use crate::error::{Error, Result};

/// Geometry that can block rays and collide with the camera body.
pub trait Occluder: Sync {
    /// Distance along the unit direction `dir` from `origin` to the first surface, if one is
    /// closer than `max_m`.
    fn first_hit(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<f64>;
    /// Distance from `p` to the nearest surface, metres.
    fn clearance(&self, p: &Point3<f64>) -> f64;
    /// Distance from `shape`, placed at `shape_to_base`, to the nearest surface, metres (0 when
    /// they touch or overlap; ∞ where there is no geometry).
    fn shape_clearance(
        &self,
        shape_to_base: &Isometry3<f64>,
        shape: &dyn parry3d::shape::Shape,
    ) -> f64;
}

/// No geometry at all: nothing is occluded (for planning without a prior structure).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoOcclusion;

impl Occluder for NoOcclusion {
    fn first_hit(&self, _: &Point3<f64>, _: &Vector3<f64>, _: f64) -> Option<f64> {
        None
    }
    fn clearance(&self, _: &Point3<f64>) -> f64 {
        f64::INFINITY
    }
    fn shape_clearance(&self, _: &Isometry3<f64>, _: &dyn parry3d::shape::Shape) -> f64 {
        f64::INFINITY
    }
}

/// A triangle mesh in the robot base frame.
pub struct MeshOccluder {
    mesh: TriMesh,
}

fn pv(p: &Point3<f64>) -> PVec {
    PVec::new(p.x as f32, p.y as f32, p.z as f32)
}

impl MeshOccluder {
    /// A mesh from triangles (vertices in the base frame, metres).
    pub fn from_triangles(triangles: &[[Point3<f64>; 3]]) -> Result<Self> {
        let mut vertices = Vec::with_capacity(triangles.len() * 3);
        let mut indices = Vec::with_capacity(triangles.len());
        for t in triangles {
            let i = vertices.len() as u32;
            vertices.extend(t.iter().map(pv));
            indices.push([i, i + 1, i + 2]);
        }
        let mesh = TriMesh::new(vertices, indices)
            .map_err(|e| Error::InvalidInput(format!("cannot build the occlusion mesh: {e}")))?;
        Ok(MeshOccluder { mesh })
    }

    /// Wrap an existing parry3d mesh (e.g. a simulator scene's).
    pub fn from_mesh(mesh: TriMesh) -> Self {
        MeshOccluder { mesh }
    }

    /// A mesh of one square of side `side_m` per surfel, centred on it and perpendicular to its
    /// normal (occlusion by the map itself when there is no prior structure).
    pub fn from_surfels(surfels: &[PlanSurfel], side_m: f64) -> Result<Self> {
        let h = 0.5 * side_m;
        let mut tris = Vec::with_capacity(surfels.len() * 2);
        for s in surfels {
            let n = s.normal;
            let a = if n.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let u = n.cross(&a).normalize() * h;
            let v = n.cross(&u);
            let c = s.position;
            let q = [c - u - v, c + u - v, c + u + v, c - u + v];
            tris.push([q[0], q[1], q[2]]);
            tris.push([q[0], q[2], q[3]]);
        }
        MeshOccluder::from_triangles(&tris)
    }

    /// The parry3d mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }
}

impl Occluder for MeshOccluder {
    fn first_hit(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<f64> {
        let ray = Ray::new(
            pv(origin),
            PVec::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        self.mesh
            .cast_local_ray(&ray, max_m as f32, true)
            .map(|t| t as f64)
    }
    fn clearance(&self, p: &Point3<f64>) -> f64 {
        self.mesh.distance_to_local_point(pv(p), true) as f64
    }
    /// parry3d's distance between the mesh and the shape; a pair parry3d cannot measure (none
    /// of the convex shapes the arm body is made of) counts as touching.
    fn shape_clearance(
        &self,
        shape_to_base: &Isometry3<f64>,
        shape: &dyn parry3d::shape::Shape,
    ) -> f64 {
        let pose = parry_pose(shape_to_base);
        parry3d::query::distance(&parry3d::math::Pose::IDENTITY, &self.mesh, &pose, shape)
            .map_or(0.0, |d| d.distance as f64)
    }
}

/// `pose` in parry3d's single precision.
pub(crate) fn parry_pose(pose: &Isometry3<f64>) -> parry3d::math::Pose {
    let q = pose.rotation.quaternion();
    parry3d::math::Pose::from_parts(
        pv(&Point3::from(pose.translation.vector)),
        parry3d::math::Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

/// What a visibility test checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibilityRules {
    /// The classifier's working range.
    pub range: WorkingRange,
    /// A surface closer than this to the surfel along the ray does not occlude it, metres.
    pub surface_tolerance_m: f64,
    /// Also require the light to reach the surfel.
    pub check_shadow: bool,
    /// Radius of the camera body (a sphere at the optical centre), metres.
    pub camera_radius_m: f64,
    /// Least distance of the arm's links' collision shapes from the structure, metres
    /// ([`super::Reachability::body_clearance`]; arms without collision shapes are not checked).
    pub arm_clearance_m: f64,
    /// Least distance between the arm's own links that can meet, metres
    /// ([`super::Reachability::self_clearance`]; 1 cm by default, see the README's "The arm's
    /// links checked against each other" for why; 0: measured, not enforced).
    pub self_clearance_m: f64,
    /// Surfels a view sees beyond the working range's incidence, up to this angle (degrees),
    /// are *credited* to the view's expected gain ([`Visible::oblique`]): the map fuses pixels
    /// up to its fusion limit (`FusionRule::max_incidence_deg`, 75°), so a view changes their
    /// belief too. Set it no larger than the observation model's measured incidence bins
    /// ([`super::ObservationModel::max_incidence_deg`]); at `range.max_incidence_deg` or below
    /// nothing oblique is credited. The views are still aimed and chosen within the range.
    pub credit_max_incidence_deg: f64,
}

impl VisibilityRules {
    /// True when surfels beyond the working range's incidence are credited.
    pub fn credits_oblique(&self) -> bool {
        self.credit_max_incidence_deg > self.range.max_incidence_deg
    }

    /// The rules crediting oblique surfels as far as both the observation model measured
    /// (`model_max_incidence_deg`, [`super::ObservationModel::max_incidence_deg`]) and the map
    /// fuses (`fusion_max_incidence_deg`), never below the working range's incidence.
    pub fn crediting(self, model_max_incidence_deg: f64, fusion_max_incidence_deg: f64) -> Self {
        VisibilityRules {
            credit_max_incidence_deg: model_max_incidence_deg
                .min(fusion_max_incidence_deg)
                .max(self.range.max_incidence_deg),
            ..self
        }
    }
}

impl Default for VisibilityRules {
    fn default() -> Self {
        VisibilityRules {
            range: WorkingRange::default(),
            surface_tolerance_m: 0.01,
            check_shadow: true,
            camera_radius_m: 0.06,
            arm_clearance_m: 0.02,
            self_clearance_m: 0.01,
            credit_max_incidence_deg: WorkingRange::default().max_incidence_deg,
        }
    }
}

/// True if the segment `from → to` reaches `to` (within the tolerance) without hitting a surface.
fn clear_line(occ: &dyn Occluder, from: &Point3<f64>, to: &Point3<f64>, tol: f64) -> bool {
    let d = to - from;
    let len = d.norm();
    if len <= tol {
        return true;
    }
    occ.first_hit(from, &(d / len), len - tol).is_none()
}

/// True if the camera body and the arm's links of a solved view are clear of the structure, and
/// the links clear of each other.
pub fn reached_is_clear(
    reached: &super::Reached,
    robot: &dyn super::Reachability,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
) -> bool {
    camera_is_clear(&reached.camera_to_base, occ, rules)
        && robot.body_clearance(&reached.joints, occ) >= rules.arm_clearance_m
        && (rules.self_clearance_m <= 0.0
            || robot.self_clearance(&reached.joints) >= rules.self_clearance_m)
}

/// True if the camera body at `camera_to_base` is clear of the structure.
pub fn camera_is_clear(
    camera_to_base: &Isometry3<f64>,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
) -> bool {
    occ.clearance(&Point3::from(camera_to_base.translation.vector)) >= rules.camera_radius_m
}

/// The surfels seen from `camera_to_base`: in the image, in the working range, facing the camera,
/// lit, and neither occluded nor in shadow. Parallel over surfels (rayon).
pub fn visible_surfels(
    camera_to_base: &Isometry3<f64>,
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
) -> Vec<SurfelInView> {
    visible_within(camera_to_base, surfels, sensor, occ, rules, &rules.range)
}

/// What a view sees: the surfels within the working range, and those seen beyond its incidence
/// up to [`VisibilityRules::credit_max_incidence_deg`] (same distance, image, light, occlusion
/// and shadow tests).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Visible {
    /// Within the working range.
    pub seen: Vec<SurfelInView>,
    /// Beyond the working range's incidence, up to the credited limit.
    pub oblique: Vec<SurfelInView>,
}

/// [`visible_surfels`], plus the oblique surfels credited by `rules` (see [`Visible`]); one
/// pass over the surfels.
pub fn visible_split(
    camera_to_base: &Isometry3<f64>,
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
) -> Visible {
    if !rules.credits_oblique() {
        return Visible {
            seen: visible_surfels(camera_to_base, surfels, sensor, occ, rules),
            oblique: Vec::new(),
        };
    }
    let wide = WorkingRange {
        max_incidence_deg: rules.credit_max_incidence_deg,
        ..rules.range
    };
    let (seen, oblique) = visible_within(camera_to_base, surfels, sensor, occ, rules, &wide)
        .into_iter()
        .partition(|v| v.incidence_deg <= rules.range.max_incidence_deg);
    Visible { seen, oblique }
}

fn visible_within(
    camera_to_base: &Isometry3<f64>,
    surfels: &[PlanSurfel],
    sensor: &Sensor,
    occ: &dyn Occluder,
    rules: &VisibilityRules,
    range: &WorkingRange,
) -> Vec<SurfelInView> {
    let eye = Point3::from(camera_to_base.translation.vector);
    let light = camera_to_base.transform_point(&Point3::from(sensor.light.position_m));
    let tol = rules.surface_tolerance_m;
    surfels
        .par_iter()
        .enumerate()
        .filter_map(|(i, s)| {
            let v = surfel_in_view(camera_to_base, sensor, range, i, s)?;
            if !clear_line(occ, &eye, &s.position, tol) {
                return None;
            }
            if rules.check_shadow && !clear_line(occ, &light, &s.position, tol) {
                return None;
            }
            Some(v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::view::look_at;

    fn square(z: f64, half: f64) -> Vec<[Point3<f64>; 3]> {
        let p = |x: f64, y: f64| Point3::new(x, y, z);
        vec![
            [p(-half, -half), p(half, -half), p(half, half)],
            [p(-half, -half), p(half, half), p(-half, half)],
        ]
    }

    fn sensor() -> Sensor {
        Sensor::test_640x480(0.08)
    }

    #[test]
    fn ray_hits_a_plane_at_its_distance() {
        let occ = MeshOccluder::from_triangles(&square(0.0, 1.0)).unwrap();
        let t = occ
            .first_hit(&Point3::new(0.1, 0.2, 0.7), &-Vector3::z(), 5.0)
            .unwrap();
        assert!((t - 0.7).abs() < 1e-5);
        assert!(occ
            .first_hit(&Point3::new(0.1, 0.2, 0.7), &Vector3::z(), 5.0)
            .is_none());
        assert!((occ.clearance(&Point3::new(0.0, 0.0, 0.3)) - 0.3).abs() < 1e-5);
    }

    #[test]
    fn surfel_behind_a_plate_is_not_visible() {
        // Floor at z = 0 with two surfels; a small plate at z = 0.3 hides the one at the origin.
        let mut tris = square(0.0, 1.0);
        tris.extend(square(0.3, 0.05));
        let occ = MeshOccluder::from_triangles(&tris).unwrap();
        let surfels = vec![
            PlanSurfel::unobserved(Point3::origin(), Vector3::z(), 4),
            PlanSurfel::unobserved(Point3::new(0.25, 0.0, 0.0), Vector3::z(), 4),
        ];
        let pose = look_at(
            &Point3::new(0.0, 0.0, 0.8),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let rules = VisibilityRules {
            check_shadow: false,
            ..Default::default()
        };
        let seen = visible_surfels(&pose, &surfels, &sensor(), &occ, &rules);
        let ids: Vec<usize> = seen.iter().map(|v| v.surfel).collect();
        assert_eq!(ids, vec![1]);
        // Without the plate both are visible.
        let occ = MeshOccluder::from_triangles(&square(0.0, 1.0)).unwrap();
        let seen = visible_surfels(&pose, &surfels, &sensor(), &occ, &rules);
        assert_eq!(seen.len(), 2);
    }

    #[test]
    fn shadowed_surfel_is_not_visible() {
        // A plate between the light (8 cm above the camera, toward −y) and the surfel but not
        // between the camera and the surfel.
        let pose = look_at(
            &Point3::new(0.0, 0.0, 0.8),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let light = pose.transform_point(&Point3::new(0.0, -0.08, 0.0));
        // point 0.4 of the way from the light to the origin, then beside the camera ray
        let mid = light + (Point3::origin() - light) * 0.5;
        let p = |x: f64, y: f64| Point3::new(mid.x + x, mid.y + y, mid.z);
        let tris = vec![
            [p(-0.01, -0.01), p(0.01, -0.01), p(0.01, 0.01)],
            [p(-0.01, -0.01), p(0.01, 0.01), p(-0.01, 0.01)],
        ];
        let occ = MeshOccluder::from_triangles(&tris).unwrap();
        let surfels = vec![PlanSurfel::unobserved(Point3::origin(), Vector3::z(), 4)];
        let mut rules = VisibilityRules::default();
        assert!(visible_surfels(&pose, &surfels, &sensor(), &occ, &rules).is_empty());
        rules.check_shadow = false;
        assert_eq!(
            visible_surfels(&pose, &surfels, &sensor(), &occ, &rules).len(),
            1
        );
    }

    #[test]
    fn oblique_surfels_are_split_off_up_to_the_credited_limit() {
        // Camera 0.21 m above a floor (normal +z) looking straight down; surfels at x = 0.03,
        // 0.24 and 0.36 m are seen at incidence atan(x / 0.21) = 8.1°, 48.8° and 59.7°.
        let pose = look_at(
            &Point3::new(0.0, 0.0, 0.21),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let surfels: Vec<PlanSurfel> = [0.03, 0.24, 0.36]
            .iter()
            .map(|&x| PlanSurfel::unobserved(Point3::new(x, 0.0, 0.0), Vector3::z(), 4))
            .collect();
        let range = WorkingRange {
            min_distance_m: 0.1,
            max_distance_m: 1.5,
            max_incidence_deg: 45.0,
            max_light_incidence_deg: 89.0,
        };
        let mut rules = VisibilityRules {
            range,
            check_shadow: false,
            ..Default::default()
        };
        let occ = NoOcclusion;
        let s = Sensor {
            camera: crate::frame::CameraIntrinsics::centred(1280, 1280, 200.0),
            ..sensor()
        };
        assert!(!rules.credits_oblique());
        assert!(!rules.crediting(45.0, 75.0).credits_oblique());
        assert!(!rules.crediting(30.0, 75.0).credits_oblique());
        assert_eq!(rules.crediting(75.0, 60.0).credit_max_incidence_deg, 60.0);
        assert_eq!(rules.crediting(55.0, 75.0).credit_max_incidence_deg, 55.0);
        let v = visible_split(&pose, &surfels, &s, &occ, &rules);
        assert_eq!(v.seen.iter().map(|x| x.surfel).collect::<Vec<_>>(), vec![0]);
        assert!(v.oblique.is_empty());
        rules.credit_max_incidence_deg = 55.0;
        let v = visible_split(&pose, &surfels, &s, &occ, &rules);
        assert_eq!(v.seen.iter().map(|x| x.surfel).collect::<Vec<_>>(), vec![0]);
        assert_eq!(
            v.oblique.iter().map(|x| x.surfel).collect::<Vec<_>>(),
            vec![1]
        );
        assert!((v.oblique[0].incidence_deg - (0.24f64 / 0.21).atan().to_degrees()).abs() < 1e-9);
        rules.credit_max_incidence_deg = 75.0;
        let v = visible_split(&pose, &surfels, &s, &occ, &rules);
        assert_eq!(
            v.oblique.iter().map(|x| x.surfel).collect::<Vec<_>>(),
            vec![1, 2]
        );
        // The in-range list is what visible_surfels returns.
        assert_eq!(v.seen, visible_surfels(&pose, &surfels, &s, &occ, &rules));
    }

    #[test]
    fn camera_inside_the_structure_collides() {
        let occ = MeshOccluder::from_triangles(&square(0.0, 1.0)).unwrap();
        let rules = VisibilityRules::default();
        let near = look_at(
            &Point3::new(0.0, 0.0, 0.03),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        let far = look_at(
            &Point3::new(0.0, 0.0, 0.5),
            &Point3::origin(),
            &Vector3::y(),
            0.0,
        )
        .unwrap();
        assert!(!camera_is_clear(&near, &occ, &rules));
        assert!(camera_is_clear(&far, &occ, &rules));
    }

    #[test]
    fn surfel_mesh_occludes_like_the_surfels() {
        let s = vec![PlanSurfel::unobserved(
            Point3::new(0.0, 0.0, 0.3),
            Vector3::z(),
            4,
        )];
        let occ = MeshOccluder::from_surfels(&s, 0.02).unwrap();
        assert!(occ
            .first_hit(&Point3::new(0.005, 0.005, 1.0), &-Vector3::z(), 2.0)
            .is_some());
        assert!(occ
            .first_hit(&Point3::new(0.05, 0.0, 1.0), &-Vector3::z(), 2.0)
            .is_none());
    }
}
