//! Robot kinematics from a URDF: the joint chain from the root link to the camera link, forward
//! kinematics, the geometric Jacobian and damped-least-squares inverse kinematics, with poses as
//! `nalgebra::Isometry3<f64>` in metres and radians. A pose `a_to_b` maps coordinates in frame `a`
//! into frame `b` (so `FK(tip)` is `tip_to_root`). URDF conventions: a joint's pose in its parent
//! link is `origin` (xyz, then rpy = Rz(yaw)·Ry(pitch)·Rx(roll)) followed by the motion about or
//! along `axis`; mimic joints follow `q = multiplier · q_leader + offset`.
//!
//! ```
//! use surfmap::robot::{JointPositions, RobotModel};
//! let robot = RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf")).unwrap();
//! let chain = robot.chain("camera_color_optical_frame").unwrap();
//! let q = JointPositions::parse("shoulder_pan_joint=0,shoulder_lift_joint=-1.5,elbow_joint=1.6,\
//!     wrist_1_joint=-1.55,wrist_2_joint=-1.6,wrist_3_joint=0").unwrap();
//! let camera_to_base = chain.forward(&q).unwrap();
//! assert!(camera_to_base.translation.vector.norm() < 1.5);
//! ```

mod chain;
mod collision;
mod ik;
pub mod mesh;
mod model;
mod mount;
mod positions;
pub mod srdf;
mod trajectory;

pub use chain::{Chain, ChainJoint, JointRole};
pub use collision::{CollisionGeometry, LinkCollision};
pub use ik::{IkOptions, IkSolution};
pub use model::{JointKind, JointLimits, JointModel, Mimic, RobotModel};
pub use mount::mount_correction;
pub use positions::JointPositions;
pub use trajectory::DwellTrajectory;
