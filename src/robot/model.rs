//! A robot description read from a URDF (xacro already expanded) with urdf-rs: the links, and the
//! joints with their kind, origin, axis, limits and mimic relation, indexed by child link so that
//! the chain from the root to any link can be walked; and the links' collision geometry
//! ([`super::collision`]; visual geometry is ignored, and mesh files are only read by whoever
//! uses the collision geometry, so `package://` paths that do not exist here are fine).

use std::collections::{BTreeSet, HashMap};
use std::path::Path;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use super::chain::Chain;
use super::collision::{link_collisions, LinkCollision};
use crate::error::{Error, Result};

/// The kind of a URDF joint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid.
    Fixed,
    /// Rotation about the axis within limits (rad).
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis within limits (m).
    Prismatic,
    /// Floating, planar or spherical: loaded, but refused in a kinematic chain.
    Unsupported(String),
}

/// Position and velocity limits of a joint (rad or m, rad/s or m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest speed (0 or infinite when not given).
    pub velocity: f64,
}

/// A mimic relation `q = multiplier · q_leader + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mimic {
    /// The joint this one follows.
    pub joint: String,
    /// Multiplier (1 when not given).
    pub multiplier: f64,
    /// Offset (0 when not given).
    pub offset: f64,
}

/// One joint of the robot.
#[derive(Debug, Clone)]
pub struct JointModel {
    /// Joint name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// Pose of the joint frame at q = 0 in the parent link frame (`joint_to_parent`).
    pub origin: Isometry3<f64>,
    /// Unit axis of motion in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position limits (None for fixed and continuous joints).
    pub limits: Option<JointLimits>,
    /// Mimic relation, if any.
    pub mimic: Option<Mimic>,
}

impl JointModel {
    /// Pose of the child link in the parent link for joint position `q` (`child_to_parent`).
    #[inline]
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => {
                self.origin * UnitQuaternion::from_axis_angle(&self.axis, q)
            }
            JointKind::Prismatic => self.origin * Translation3::from(self.axis.into_inner() * q),
            _ => self.origin,
        }
    }
}

/// A parsed robot: its links and joints.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// Robot name from the URDF.
    pub name: String,
    /// The root link (the only link that is no joint's child).
    pub root: String,
    links: BTreeSet<String>,
    joints: Vec<JointModel>,
    by_child: HashMap<String, usize>,
    by_name: HashMap<String, usize>,
    collisions: Vec<LinkCollision>,
    source_dir: Option<std::path::PathBuf>,
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// True when `text` uses xacro: a `<xacro:…>` element, a `${…}` expression or a `$(…)`
/// substitution (xacro's output keeps the `xmlns:xacro` declaration, so that alone says nothing).
fn is_xacro(text: &str) -> bool {
    text.contains("<xacro:") || text.contains("${") || text.contains("$(")
}

impl RobotModel {
    /// Read a URDF file. Errors name the file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut robot = Self::from_urdf_str(&text).map_err(|e| match e {
            Error::Robot(m) => Error::invalid_file(path, m),
            other => other,
        })?;
        robot.source_dir = Some(
            path.parent()
                .map_or_else(|| Path::new(".").to_path_buf(), Path::to_path_buf),
        );
        Ok(robot)
    }

    /// Parse URDF text. A xacro file that does not parse as it stands (macros and `${…}`
    /// expressions, which only the xacro processor expands) is refused with what to run.
    pub fn from_urdf_str(text: &str) -> Result<Self> {
        let urdf = urdf_rs::read_from_string(text).map_err(|e| {
            if is_xacro(text) {
                return Error::Robot(
                    "is a xacro file, not a URDF: expand it first (`ros2 run xacro xacro FILE > \
                     robot.urdf`) and give the .urdf"
                        .into(),
                );
            }
            Error::Robot(format!(
                "not a valid URDF: {}",
                e.to_string().replace('\n', " ")
            ))
        })?;
        Self::from_urdf(&urdf)
    }

    /// Build from an already parsed urdf-rs robot.
    pub fn from_urdf(urdf: &urdf_rs::Robot) -> Result<Self> {
        let mut links = BTreeSet::new();
        let mut collisions = Vec::new();
        for l in &urdf.links {
            if !links.insert(l.name.clone()) {
                return Err(Error::Robot(format!("link '{}' is defined twice", l.name)));
            }
            collisions.extend(link_collisions(l, pose)?);
        }
        if links.is_empty() {
            return Err(Error::Robot("the URDF has no links".into()));
        }
        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut by_child = HashMap::new();
        let mut by_name = HashMap::new();
        for j in &urdf.joints {
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains(l) {
                    return Err(Error::Robot(format!(
                        "joint '{}' refers to link '{l}', which is not defined",
                        j.name
                    )));
                }
            }
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => JointKind::Unsupported(format!("{other:?}").to_lowercase()),
            };
            let o = &j.origin;
            if !o.xyz.0.iter().chain(&o.rpy.0).all(|v| v.is_finite()) {
                return Err(Error::Robot(format!(
                    "joint '{}' has a non-finite origin (xyz {:?}, rpy {:?})",
                    j.name, o.xyz.0, o.rpy.0
                )));
            }
            let a = Vector3::from(j.axis.xyz.0);
            if !a.iter().all(|v| v.is_finite()) {
                return Err(Error::Robot(format!(
                    "joint '{}' has a non-finite axis {:?}",
                    j.name, j.axis.xyz.0
                )));
            }
            let axis = match kind {
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                    Unit::try_new(a, 1e-12).ok_or_else(|| {
                        Error::Robot(format!("joint '{}' has a zero axis", j.name))
                    })?
                }
                _ => Vector3::x_axis(),
            };
            let limits = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lo, hi) = (j.limit.lower, j.limit.upper);
                    if lo.is_nan() || hi.is_nan() || lo > hi {
                        return Err(Error::Robot(format!(
                            "joint '{}' has limits lower={lo} > upper={hi}",
                            j.name
                        )));
                    }
                    Some(JointLimits {
                        lower: lo,
                        upper: hi,
                        velocity: j.limit.velocity,
                    })
                }
                _ => None,
            };
            if let Some(m) = &j.mimic {
                let (k, c) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
                if !(k.is_finite() && c.is_finite()) {
                    return Err(Error::Robot(format!(
                        "joint '{}' has a non-finite mimic multiplier {k} or offset {c}",
                        j.name
                    )));
                }
            }
            let mimic = j.mimic.as_ref().map(|m| Mimic {
                joint: m.joint.clone(),
                multiplier: m.multiplier.unwrap_or(1.0),
                offset: m.offset.unwrap_or(0.0),
            });
            if by_child
                .insert(j.child.link.clone(), joints.len())
                .is_some()
            {
                return Err(Error::Robot(format!(
                    "link '{}' is the child of two joints (a URDF must be a tree)",
                    j.child.link
                )));
            }
            if by_name.insert(j.name.clone(), joints.len()).is_some() {
                return Err(Error::Robot(format!("joint '{}' is defined twice", j.name)));
            }
            joints.push(JointModel {
                name: j.name.clone(),
                kind,
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: pose(&j.origin),
                axis,
                limits,
                mimic,
            });
        }
        for j in &joints {
            if let Some(m) = &j.mimic {
                if !by_name.contains_key(&m.joint) {
                    return Err(Error::Robot(format!(
                        "joint '{}' mimics '{}', which is not defined",
                        j.name, m.joint
                    )));
                }
            }
        }
        let roots: Vec<&String> = links
            .iter()
            .filter(|l| !by_child.contains_key(*l))
            .collect();
        let root = match roots.as_slice() {
            [r] => (*r).clone(),
            [] => return Err(Error::Robot("the URDF has no root link (a cycle?)".into())),
            many => {
                return Err(Error::Robot(format!(
                    "the URDF has {} root links ({}); it must be one tree",
                    many.len(),
                    many.iter()
                        .take(4)
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )))
            }
        };
        Ok(RobotModel {
            name: urdf.name.clone(),
            root,
            links,
            joints,
            by_child,
            by_name,
            collisions,
            source_dir: None,
        })
    }

    /// The links' collision elements, in URDF order.
    pub fn collisions(&self) -> &[LinkCollision] {
        &self.collisions
    }

    /// The folder of the URDF file it was read from (relative mesh paths are relative to it);
    /// `None` when it was parsed from text.
    pub fn source_dir(&self) -> Option<&Path> {
        self.source_dir.as_deref()
    }

    /// True when the URDF defines link `name`.
    pub fn has_link(&self, name: &str) -> bool {
        self.links.contains(name)
    }

    /// All link names.
    pub fn links(&self) -> impl Iterator<Item = &str> {
        self.links.iter().map(String::as_str)
    }

    /// All joints in URDF order.
    pub fn joints(&self) -> &[JointModel] {
        &self.joints
    }

    /// The joint called `name`.
    pub fn joint(&self, name: &str) -> Option<&JointModel> {
        self.by_name.get(name).map(|&i| &self.joints[i])
    }

    /// The joint whose child is link `link` (None for the root).
    pub fn parent_joint(&self, link: &str) -> Option<&JointModel> {
        self.by_child.get(link).map(|&i| &self.joints[i])
    }

    /// The kinematic chain from the root link to `tip`.
    pub fn chain(&self, tip: &str) -> Result<Chain> {
        self.chain_between(&self.root, tip)
    }

    /// The kinematic chain from link `base` to its descendant `tip`.
    pub fn chain_between(&self, base: &str, tip: &str) -> Result<Chain> {
        for l in [base, tip] {
            if !self.has_link(l) {
                return Err(Error::Robot(format!(
                    "link '{l}' is not in the URDF of '{}' (links: {})",
                    self.name,
                    self.link_list_hint()
                )));
            }
        }
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let j = self.parent_joint(link).ok_or_else(|| {
                Error::Robot(format!("link '{tip}' is not a descendant of link '{base}'"))
            })?;
            if path.len() > self.joints.len() {
                return Err(Error::Robot("the URDF joint tree has a cycle".into()));
            }
            path.push(j.clone());
            link = &j.parent;
        }
        path.reverse();
        let all_joints: Arc<BTreeSet<String>> =
            Arc::new(self.joints.iter().map(|j| j.name.clone()).collect());
        Chain::build(base, tip, path, self, all_joints)
    }

    fn link_list_hint(&self) -> String {
        let mut v: Vec<&str> = self.links().take(12).collect();
        if self.links.len() > 12 {
            v.push("...");
        }
        v.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="t">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
        <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
        <limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn xacro_is_named_with_what_to_run() {
        let xacro = TWO_LINK
            .replace(r#"<robot name="t">"#, r#"<robot name="t" xmlns:xacro="http://ros.org/wiki/xacro"><xacro:property name="l" value="1"/>"#)
            .replace(r#"<origin xyz="0 0 1""#, r#"<origin xyz="0 0 ${l}""#);
        let e = RobotModel::from_urdf_str(&xacro).unwrap_err().to_string();
        assert!(
            e.contains("is a xacro file") && e.contains("xacro xacro"),
            "{e}"
        );
        // xacro's output keeps the namespace declaration: still a URDF
        let expanded = TWO_LINK.replace(
            r#"<robot name="t">"#,
            r#"<robot name="t" xmlns:xacro="http://ros.org/wiki/xacro">"#,
        );
        assert!(RobotModel::from_urdf_str(&expanded).is_ok());
        // a broken URDF that is not xacro keeps the parser's message
        let broken = TWO_LINK.replace(r#"xyz="0 0 1""#, r#"xyz="0 0""#);
        let e = RobotModel::from_urdf_str(&broken).unwrap_err().to_string();
        assert!(e.contains("not a valid URDF"), "{e}");
    }

    #[test]
    fn loads_and_finds_root() {
        let r = RobotModel::from_urdf_str(TWO_LINK).unwrap();
        assert_eq!(r.root, "a");
        assert_eq!(r.joints().len(), 2);
        assert_eq!(r.joint("j2").unwrap().kind, JointKind::Prismatic);
    }

    #[test]
    fn unknown_link_is_named() {
        let r = RobotModel::from_urdf_str(TWO_LINK).unwrap();
        let e = r
            .chain("camera_color_optical_frame")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'camera_color_optical_frame'") && e.contains("not in the URDF"),
            "{e}"
        );
    }

    #[test]
    fn rpy_is_fixed_axis_xyz() {
        // rpy = (r, p, y) means Rz(y)·Ry(p)·Rx(r): rotate x by roll first.
        let p = urdf_rs::Pose {
            xyz: urdf_rs::Vec3([0.0; 3]),
            rpy: urdf_rs::Vec3([0.3, -0.2, 1.1]),
        };
        let want = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.1)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.2)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3);
        assert!(pose(&p).rotation.angle_to(&want) < 1e-12);
    }

    #[test]
    fn two_parents_rejected() {
        let bad = TWO_LINK.replace(r#"<child link="c"/>"#, r#"<child link="b"/>"#);
        let e = RobotModel::from_urdf_str(&bad).unwrap_err().to_string();
        assert!(e.contains("child of two joints"), "{e}");
    }
}
