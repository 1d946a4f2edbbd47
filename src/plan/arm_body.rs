//! The arm's body for collision checks: the URDF's `<collision>` shapes of every link the
//! camera chain moves (the chain's links, and links hung below them by further joints, those
//! off the chain taken at position 0), placed by forward kinematics, and their least distance
//! from the structure ([`Occluder::shape_clearance`], parry3d). Boxes, cylinders, capsules and
//! spheres are used as they are; a mesh (STL, [`crate::robot::mesh`]) by its convex hull, which
//! holds the mesh, so a clearance is never overstated. A link whose mesh is not on this machine
//! or not STL is left out and listed in [`ArmBody::unchecked`] for the caller to say so; a mesh
//! file that is there but wrong is an error. Links above the chain's base do not move with it
//! and are left out too. The camera's own body is checked separately (a sphere around the
//! optical centre, [`super::VisibilityRules::camera_radius_m`]). Metres; shapes in the chain's
//! base frame, then in the frame the arm is placed in.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;

use super::visibility::Occluder;
use crate::error::{Error, Result};
use crate::robot::mesh::{read_stl_vertices, resolve, PackageSearch};
use crate::robot::{Chain, CollisionGeometry, RobotModel};

/// One collision shape fixed to a chain link.
#[derive(Clone)]
pub struct BodyPart {
    /// The URDF link the shape belongs to.
    pub link: String,
    /// Index into the chain's link poses ([`Chain::link_poses_into`]) it moves with.
    anchor: usize,
    /// `shape_to_anchor`.
    offset: Isometry3<f64>,
    /// The shape (in its own frame: parry3d's conventions).
    shape: SharedShape,
    /// A ball holding the shape, in its frame: centre and radius (metres).
    bound: (Point3<f64>, f64),
}

impl std::fmt::Debug for BodyPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BodyPart")
            .field("link", &self.link)
            .field("anchor", &self.anchor)
            .field("offset", &self.offset)
            .field("shape", &self.shape.shape_type())
            .finish()
    }
}

/// A link whose collision geometry is not checked, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct UncheckedLink {
    /// The URDF link.
    pub link: String,
    /// Why it is left out.
    pub reason: String,
}

/// The arm's collision shapes (module doc).
#[derive(Debug, Clone, Default)]
pub struct ArmBody {
    parts: Vec<BodyPart>,
    unchecked: Vec<UncheckedLink>,
}

/// `shape_to_urdf_origin`: parry3d's cylinder has its axis along y, URDF's along z.
fn y_to_z() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    )
}

impl ArmBody {
    /// The collision shapes of `robot` that `chain` moves; meshes are looked for with `search`.
    /// Errors: a mesh file that exists but is no STL mesh (names the file).
    pub fn of(robot: &RobotModel, chain: &Chain, search: &PackageSearch) -> Result<ArmBody> {
        let mut anchors: HashMap<&str, usize> = HashMap::new();
        anchors.insert(chain.base(), 0);
        for (k, cj) in chain.joints().iter().enumerate() {
            anchors.insert(cj.joint.child.as_str(), k + 1);
        }
        let mut body = ArmBody::default();
        for c in robot.collisions() {
            // walk up to a chain link, collecting link -> anchor
            let mut offset = Isometry3::identity();
            let mut link = c.link.as_str();
            let anchor = loop {
                if let Some(&a) = anchors.get(link) {
                    break Some(a);
                }
                match robot.parent_joint(link) {
                    Some(j) => {
                        offset = j.transform(0.0) * offset;
                        link = j.parent.as_str();
                    }
                    None => break None,
                }
            };
            let Some(anchor) = anchor else {
                body.unchecked.push(UncheckedLink {
                    link: c.link.clone(),
                    reason: format!("not moved by the chain from '{}'", chain.base()),
                });
                continue;
            };
            let (shape, local) = match &c.geometry {
                CollisionGeometry::Box { size } => (
                    SharedShape::cuboid(
                        0.5 * size.x as f32,
                        0.5 * size.y as f32,
                        0.5 * size.z as f32,
                    ),
                    Isometry3::identity(),
                ),
                CollisionGeometry::Cylinder { radius, length } => (
                    SharedShape::cylinder(0.5 * *length as f32, *radius as f32),
                    y_to_z(),
                ),
                CollisionGeometry::Capsule { radius, length } => (
                    SharedShape::capsule_z(0.5 * *length as f32, *radius as f32),
                    Isometry3::identity(),
                ),
                CollisionGeometry::Sphere { radius } => {
                    (SharedShape::ball(*radius as f32), Isometry3::identity())
                }
                CollisionGeometry::Mesh { filename, scale } => {
                    match mesh_hull(filename, scale, robot, search)? {
                        Ok(shape) => (shape, Isometry3::identity()),
                        Err(reason) => {
                            body.unchecked.push(UncheckedLink {
                                link: c.link.clone(),
                                reason,
                            });
                            continue;
                        }
                    }
                }
            };
            let ball = shape.compute_local_bounding_sphere();
            let centre = ball.center();
            body.parts.push(BodyPart {
                link: c.link.clone(),
                anchor,
                offset: offset * c.origin * local,
                bound: (
                    Point3::new(centre.x as f64, centre.y as f64, centre.z as f64),
                    ball.radius() as f64,
                ),
                shape,
            });
        }
        Ok(body)
    }

    /// The shapes that are checked.
    pub fn parts(&self) -> &[BodyPart] {
        &self.parts
    }

    /// The links left out, and why.
    pub fn unchecked(&self) -> &[UncheckedLink] {
        &self.unchecked
    }

    /// True when no shape is checked.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// Least distance of the shapes from `occ` with the chain at `q` and its base at
    /// `base_to_world` (the occluder's frame), metres; ∞ without shapes. Branch and bound: the
    /// distance of a shape's bounding ball (its centre's distance less its radius, one point
    /// query) bounds the shape's own from below, so the shape with the nearest ball is measured
    /// first and a shape whose ball is no nearer than the least distance found is not measured
    /// at all; the answer is the least distance of all shapes (within parry3d's f32 rounding,
    /// [`ArmBody::clearance_exhaustive`] measures every shape).
    pub fn clearance(
        &self,
        chain: &Chain,
        q: &[f64],
        base_to_world: &Isometry3<f64>,
        occ: &dyn Occluder,
    ) -> f64 {
        if self.parts.is_empty() {
            return f64::INFINITY;
        }
        let placed: Vec<(f64, Isometry3<f64>)> = self
            .placed(chain, q, base_to_world)
            .into_iter()
            .map(|(p, pose)| {
                let (centre, radius) = p.bound;
                (occ.clearance(&(pose * centre)) - radius, pose)
            })
            .collect();
        let first = (0..placed.len())
            .min_by(|&a, &b| placed[a].0.total_cmp(&placed[b].0))
            .expect("a part");
        let mut least = occ.shape_clearance(&placed[first].1, self.parts[first].shape.as_ref());
        for (k, (lower, pose)) in placed.iter().enumerate() {
            // 1e-5 m: the point query and the shape distance round differently in f32
            if k != first && *lower < least + 1e-5 {
                least = least.min(occ.shape_clearance(pose, self.parts[k].shape.as_ref()));
            }
        }
        least
    }

    /// [`ArmBody::clearance`] measuring every shape (for checking the bound).
    pub fn clearance_exhaustive(
        &self,
        chain: &Chain,
        q: &[f64],
        base_to_world: &Isometry3<f64>,
        occ: &dyn Occluder,
    ) -> f64 {
        self.placed(chain, q, base_to_world)
            .iter()
            .map(|(p, pose)| occ.shape_clearance(pose, p.shape()))
            .fold(f64::INFINITY, f64::min)
    }

    /// Each shape's `shape_to_world` with the chain at `q` and its base at `base_to_world`
    /// (parry3d's shape frame: a cylinder's axis is its y).
    pub fn placed(
        &self,
        chain: &Chain,
        q: &[f64],
        base_to_world: &Isometry3<f64>,
    ) -> Vec<(&BodyPart, Isometry3<f64>)> {
        let mut links = Vec::with_capacity(chain.joints().len() + 1);
        chain.link_poses_into(q, &mut links);
        self.parts
            .iter()
            .map(|p| (p, base_to_world * links[p.anchor] * p.offset))
            .collect()
    }
}

impl BodyPart {
    /// The parry3d shape.
    pub fn shape(&self) -> &dyn parry3d::shape::Shape {
        self.shape.as_ref()
    }

    /// Index into the chain's link poses ([`Chain::link_poses_into`]) the shape moves with.
    pub fn anchor(&self) -> usize {
        self.anchor
    }

    /// The shape's `shape_to_world` given its anchor's `link_to_world`.
    pub fn pose_on(&self, anchor_to_world: &Isometry3<f64>) -> Isometry3<f64> {
        anchor_to_world * self.offset
    }

    /// A ball holding the shape, in the shape's frame: centre and radius, metres.
    pub fn bounding_ball(&self) -> (Point3<f64>, f64) {
        self.bound
    }
}

/// The convex hull of a mesh file, `Ok(Err(reason))` when it is not used (not found, not STL,
/// flat), `Err` when the file is there but wrong.
fn mesh_hull(
    filename: &str,
    scale: &Vector3<f64>,
    robot: &RobotModel,
    search: &PackageSearch,
) -> Result<std::result::Result<SharedShape, String>> {
    let Some(path) = resolve(filename, robot.source_dir(), search) else {
        return Ok(Err(format!(
            "its collision mesh {filename} is not on this machine (give its package folder \
             with --package-path, or set ROS_PACKAGE_PATH / AMENT_PREFIX_PATH)"
        )));
    };
    let is_stl = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("stl"));
    if !is_stl {
        return Ok(Err(format!(
            "its collision mesh {} is not STL (only STL meshes are read)",
            path.display()
        )));
    }
    let points: Vec<parry3d::math::Vector> = read_stl_vertices(&path)?
        .iter()
        .map(|p| {
            parry3d::math::Vector::new(
                (p.x * scale.x) as f32,
                (p.y * scale.y) as f32,
                (p.z * scale.z) as f32,
            )
        })
        .collect();
    SharedShape::convex_hull(&points)
        .map(Ok)
        .ok_or_else(|| Error::invalid_file(&path, "the mesh is flat: it has no convex hull"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::visibility::MeshOccluder;

    /// A 2-link planar arm along x: each link a capsule of radius 5 cm around the segment
    /// between its joint and the next (0.5 m), the tip 0.5 m past the second joint.
    const ARM: &str = r#"<robot name="arm">
      <link name="base"/>
      <link name="a"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
        <geometry><capsule radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="b"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
        <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="tip"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="t" type="fixed"><parent link="b"/><child link="tip"/>
        <origin xyz="0.5 0 0"/></joint>
    </robot>"#;

    /// A wall: the plane x = `x` for |y|, |z| ≤ 2 m, as two triangles.
    fn wall_x(x: f64) -> MeshOccluder {
        let p = |y: f64, z: f64| Point3::new(x, y, z);
        MeshOccluder::from_triangles(&[
            [p(-2.0, -2.0), p(2.0, -2.0), p(2.0, 2.0)],
            [p(-2.0, -2.0), p(2.0, 2.0), p(-2.0, 2.0)],
        ])
        .unwrap()
    }

    #[test]
    fn the_distance_of_the_links_from_a_wall_follows_the_joints() {
        let robot = RobotModel::from_urdf_str(ARM).unwrap();
        let chain = robot.chain("tip").unwrap();
        let body = ArmBody::of(&robot, &chain, &PackageSearch::default()).unwrap();
        assert_eq!(body.parts().len(), 2);
        assert!(body.unchecked().is_empty());
        let id = Isometry3::identity();
        // stretched along x, the cylinder's flat end is at x = 1.0; a wall at 1.3 is 0.3 away
        let d = body.clearance(&chain, &[0.0, 0.0], &id, &wall_x(1.3));
        assert!((d - 0.3).abs() < 1e-5, "{d}");
        // folded by 90° at the elbow: the second link points along +y from x = 0.5, its side
        // at x = 0.55, where the first link's capsule ends too: 0.75 from the wall
        let d = body.clearance(
            &chain,
            &[0.0, std::f64::consts::FRAC_PI_2],
            &id,
            &wall_x(1.3),
        );
        assert!((d - 0.75).abs() < 1e-5, "{d}");
        // a wall the straight arm reaches through: touching
        assert_eq!(body.clearance(&chain, &[0.0, 0.0], &id, &wall_x(0.8)), 0.0);
        // the arm placed 1 m further along x is 1 m closer
        let placed = Isometry3::translation(1.0, 0.0, 0.0);
        let d = body.clearance(
            &chain,
            &[0.0, std::f64::consts::FRAC_PI_2],
            &placed,
            &wall_x(2.3),
        );
        assert!((d - 0.75).abs() < 1e-5, "{d}");
    }

    #[test]
    fn a_mesh_that_is_not_here_is_listed_unchecked_and_an_stl_is_its_hull() {
        let dir = std::env::temp_dir().join(format!("surfmap_arm_body_{}", std::process::id()));
        std::fs::create_dir_all(dir.join("pkg/meshes")).unwrap();
        // a unit cube's corners as an ASCII STL of two "triangles" (the hull needs points only)
        let c = |x: u8, y: u8, z: u8| format!("vertex {x} {y} {z}\n");
        let mut stl = String::from("solid cube\n");
        for x in 0..2 {
            for y in 0..2 {
                for z in 0..2 {
                    stl += &c(x, y, z);
                }
            }
        }
        stl += &c(0, 0, 0);
        std::fs::write(dir.join("pkg/meshes/cube.stl"), stl).unwrap();
        let urdf = r#"<robot name="m">
          <link name="base"/>
          <link name="a">
            <collision><geometry><mesh filename="package://pkg/meshes/cube.stl" scale="0.1 0.1 0.1"/></geometry></collision>
            <collision><geometry><mesh filename="package://elsewhere/x.stl"/></geometry></collision>
            <collision><geometry><mesh filename="package://pkg/meshes/x.dae"/></geometry></collision>
          </link>
          <joint name="j" type="prismatic"><parent link="base"/><child link="a"/>
            <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#;
        std::fs::write(dir.join("pkg/meshes/x.dae"), "<COLLADA/>").unwrap();
        let robot = RobotModel::from_urdf_str(urdf).unwrap();
        let chain = robot.chain("a").unwrap();
        let search = PackageSearch {
            package_dirs: vec![dir.clone()],
            prefixes: vec![],
        };
        let body = ArmBody::of(&robot, &chain, &search).unwrap();
        assert_eq!(body.parts().len(), 1);
        let reasons: Vec<&str> = body.unchecked().iter().map(|u| u.reason.as_str()).collect();
        assert_eq!(reasons.len(), 2, "{reasons:?}");
        assert!(reasons[0].contains("not on this machine"), "{}", reasons[0]);
        assert!(reasons[1].contains("not STL"), "{}", reasons[1]);
        // the 10 cm cube at x = q: its far face at q + 0.1 from a wall at x = 1
        let d = body.clearance(&chain, &[0.5], &Isometry3::identity(), &wall_x(1.0));
        assert!((d - 0.4).abs() < 1e-5, "{d}");
        // a file that is there but broken is an error naming it
        std::fs::write(
            dir.join("pkg/meshes/cube.stl"),
            "solid broken\nvertex 1 2\n",
        )
        .unwrap();
        let e = ArmBody::of(&robot, &chain, &search)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cube.stl"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_bounded_clearance_is_the_least_of_every_shape_on_the_bridge() {
        let robot = RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf")).unwrap();
        let chain = robot.chain("camera_color_optical_frame").unwrap();
        let body = ArmBody::of(&robot, &chain, &PackageSearch::default()).unwrap();
        let scene =
            crate::sim::Scene::load(std::path::Path::new("maps/bridge_channel.json")).unwrap();
        let occ = crate::plan::prior::occluder_of(&scene);
        let mut rng = crate::rng::SplitMix64::new(11);
        let (mut near, mut touching) = (0, 0);
        for _ in 0..2000 {
            let q: Vec<f64> = (0..6).map(|_| rng.range(-3.2, 3.2)).collect();
            let id = Isometry3::identity();
            let bounded = body.clearance(&chain, &q, &id, &occ);
            let every = body.clearance_exhaustive(&chain, &q, &id, &occ);
            assert!(
                (bounded - every).abs() <= 2e-5,
                "{q:?}: {bounded} vs {every}"
            );
            near += usize::from(every < 0.1);
            touching += usize::from(every == 0.0);
        }
        // the draws include configurations near and inside the bridge, not only far ones
        assert!(
            near >= 20 && touching >= 5,
            "{near} near, {touching} touching"
        );
    }
}
