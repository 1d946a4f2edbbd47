//! The collision geometry of a robot's links, as its URDF gives it: each link's `<collision>`
//! elements, a shape (box, cylinder, capsule, sphere or mesh) at a pose in the link's frame.
//! URDF conventions (<http://wiki.ros.org/urdf/XML/link>): a box's `size` is its full extent
//! along the link's x, y, z; a cylinder's axis, and a capsule's, is the z axis of its origin,
//! `length` its cylindrical part; a mesh is a file (`package://PKG/…`, `file://…` or a path
//! relative to the URDF) scaled per axis. Metres and radians. Only the description is kept here;
//! meshes are read where the geometry is used ([`super::mesh`]).

use nalgebra::{Isometry3, Vector3};

use crate::error::{Error, Result};

/// The shape of one collision element, in its own frame (metres).
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionGeometry {
    /// A box centred on the origin, full extents along x, y, z.
    Box {
        /// Full extents, metres.
        size: Vector3<f64>,
    },
    /// A cylinder centred on the origin, axis z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Length along z, metres.
        length: f64,
    },
    /// A capsule centred on the origin: a cylinder of `length` along z capped by half spheres.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Length of the cylindrical part along z, metres.
        length: f64,
    },
    /// A sphere centred on the origin.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// A mesh file, scaled per axis.
    Mesh {
        /// The file as the URDF names it.
        filename: String,
        /// Scale along x, y, z (1 when not given).
        scale: Vector3<f64>,
    },
}

/// One `<collision>` element of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCollision {
    /// The link it belongs to.
    pub link: String,
    /// Pose of the shape in the link frame (`shape_to_link`).
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: CollisionGeometry,
}

fn positive(link: &str, what: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::Robot(format!(
            "link '{link}': collision {what} {v} is not a finite non-negative length"
        )))
    }
}

/// The collision elements of one urdf-rs link, checked (finite origin, non-negative sizes).
pub(super) fn link_collisions(
    link: &urdf_rs::Link,
    pose: impl Fn(&urdf_rs::Pose) -> Isometry3<f64>,
) -> Result<Vec<LinkCollision>> {
    let name = &link.name;
    link.collision
        .iter()
        .map(|c| {
            let o = &c.origin;
            if !o.xyz.0.iter().chain(&o.rpy.0).all(|v| v.is_finite()) {
                return Err(Error::Robot(format!(
                    "link '{name}' has a collision element with a non-finite origin"
                )));
            }
            let geometry = match &c.geometry {
                urdf_rs::Geometry::Box { size } => {
                    let [x, y, z] = size.0;
                    CollisionGeometry::Box {
                        size: Vector3::new(
                            positive(name, "box size", x)?,
                            positive(name, "box size", y)?,
                            positive(name, "box size", z)?,
                        ),
                    }
                }
                urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
                    radius: positive(name, "cylinder radius", *radius)?,
                    length: positive(name, "cylinder length", *length)?,
                },
                urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
                    radius: positive(name, "capsule radius", *radius)?,
                    length: positive(name, "capsule length", *length)?,
                },
                urdf_rs::Geometry::Sphere { radius } => CollisionGeometry::Sphere {
                    radius: positive(name, "sphere radius", *radius)?,
                },
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let s = scale.map_or([1.0; 3], |s| s.0);
                    if !s.iter().all(|v| v.is_finite() && *v != 0.0) {
                        return Err(Error::Robot(format!(
                            "link '{name}': collision mesh {filename} has scale {s:?}"
                        )));
                    }
                    CollisionGeometry::Mesh {
                        filename: filename.clone(),
                        scale: Vector3::from(s),
                    }
                }
            };
            Ok(LinkCollision {
                link: name.clone(),
                origin: pose(o),
                geometry,
            })
        })
        .collect()
}
