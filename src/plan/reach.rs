//! Reachability of a camera pose: the planner asks an inverse-kinematics solver for joint values
//! that put the camera link at a target pose within the joint limits, and uses the solver's
//! forward kinematics of the answer as the view's real pose (so a reported pose is always FK of
//! the reported joints, in the URDF root frame).

use nalgebra::Isometry3;

/// Joint values of the arm's chain, in the order of [`Reachability::joint_names`] (radians or
/// metres).
#[derive(Debug, Clone, PartialEq)]
pub struct JointValues(pub Vec<f64>);

impl JointValues {
    /// Joint travel from `self` to `other`: the largest absolute change of any joint (the arm's
    /// joints move simultaneously, so the slowest one sets the time), radians.
    pub fn travel_to(&self, other: &JointValues) -> f64 {
        self.0
            .iter()
            .zip(&other.0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }
}

/// A solved view: the joints and their forward kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct Reached {
    /// Joint values that reach the pose.
    pub joints: JointValues,
    /// FK of `joints`: the camera optical frame in the base frame.
    pub camera_to_base: Isometry3<f64>,
}

/// Something that knows which camera poses the arm can reach.
pub trait Reachability: Sync {
    /// Names of the chain's joints, in the order of [`JointValues`].
    fn joint_names(&self) -> Vec<String>;
    /// Joint values that put the camera at `camera_to_base` (position within 1 mm, orientation
    /// within 0.1°, joint limits respected), starting from `seed` if given; `None` if unreachable.
    fn reach(&self, camera_to_base: &Isometry3<f64>, seed: Option<&JointValues>)
        -> Option<Reached>;
    /// Forward kinematics of `joints`.
    fn forward(&self, joints: &JointValues) -> Isometry3<f64>;
}

/// A free-flying camera: every pose is reachable, the "joints" are the pose itself
/// (x, y, z in metres and a rotation vector in radians). For planning without an arm and for tests.
#[derive(Debug, Clone, Copy, Default)]
pub struct FreeCamera;

impl Reachability for FreeCamera {
    fn joint_names(&self) -> Vec<String> {
        ["x", "y", "z", "rx", "ry", "rz"].map(String::from).to_vec()
    }
    fn reach(&self, camera_to_base: &Isometry3<f64>, _: Option<&JointValues>) -> Option<Reached> {
        let t = camera_to_base.translation.vector;
        let r = camera_to_base.rotation.scaled_axis();
        let joints = JointValues(vec![t.x, t.y, t.z, r.x, r.y, r.z]);
        Some(Reached {
            camera_to_base: self.forward(&joints),
            joints,
        })
    }
    fn forward(&self, j: &JointValues) -> Isometry3<f64> {
        Isometry3::new(
            nalgebra::Vector3::new(j.0[0], j.0[1], j.0[2]),
            nalgebra::Vector3::new(j.0[3], j.0[4], j.0[5]),
        )
    }
}

/// A real arm: the URDF chain from the root link to the camera link, solved by the robot module's
/// Levenberg–Marquardt IK within the joint limits.
#[derive(Debug, Clone)]
pub struct ArmReach {
    chain: crate::robot::Chain,
    options: crate::robot::IkOptions,
}

impl ArmReach {
    /// The planner's IK settings: the robot module's solver with 8 seeds (the caller's seed, the
    /// middle of the limits, then fixed pseudo-random ones), 0.1 mm and 0.01° tolerance.
    pub fn new(chain: crate::robot::Chain) -> Self {
        let options = crate::robot::IkOptions {
            seeds: 8,
            max_iterations: 100,
            position_tolerance_m: 1e-4,
            rotation_tolerance_rad: 1e-4,
            ..Default::default()
        };
        ArmReach { chain, options }
    }

    /// With explicit IK settings.
    pub fn with_options(chain: crate::robot::Chain, options: crate::robot::IkOptions) -> Self {
        ArmReach { chain, options }
    }

    /// The chain.
    pub fn chain(&self) -> &crate::robot::Chain {
        &self.chain
    }

    /// All joint positions of `joints` by name (variables and mimic joints), for `views.json`.
    pub fn positions(&self, joints: &JointValues) -> crate::robot::JointPositions {
        self.chain.positions_from(&joints.0)
    }
}

impl Reachability for ArmReach {
    fn joint_names(&self) -> Vec<String> {
        self.chain.variable_names().to_vec()
    }
    fn reach(
        &self,
        camera_to_base: &Isometry3<f64>,
        seed: Option<&JointValues>,
    ) -> Option<Reached> {
        let seed = seed.map(|s| self.chain.positions_from(&s.0));
        let sol = self
            .chain
            .inverse(camera_to_base, seed.as_ref(), &self.options)
            .ok()?;
        let joints = JointValues(sol.variables);
        Some(Reached {
            camera_to_base: self.forward(&joints),
            joints,
        })
    }
    fn forward(&self, joints: &JointValues) -> Isometry3<f64> {
        self.chain.forward_vec(&joints.0)
    }
}

/// An arm whose base sits at `base_to_world` in a world frame: poses in and out are in the
/// world frame (for planning over a structure described in its own frame).
#[derive(Debug, Clone)]
pub struct PlacedArm<R> {
    /// The arm, in its base frame.
    pub arm: R,
    /// Robot base frame → world frame.
    pub base_to_world: Isometry3<f64>,
}

impl<R: Reachability> Reachability for PlacedArm<R> {
    fn joint_names(&self) -> Vec<String> {
        self.arm.joint_names()
    }
    fn reach(
        &self,
        camera_to_world: &Isometry3<f64>,
        seed: Option<&JointValues>,
    ) -> Option<Reached> {
        let r = self
            .arm
            .reach(&(self.base_to_world.inverse() * camera_to_world), seed)?;
        Some(Reached {
            camera_to_base: self.base_to_world * r.camera_to_base,
            joints: r.joints,
        })
    }
    fn forward(&self, joints: &JointValues) -> Isometry3<f64> {
        self.base_to_world * self.arm.forward(joints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn travel_is_the_largest_joint_change() {
        let a = JointValues(vec![0.0, 1.0, -1.0]);
        let b = JointValues(vec![0.5, 1.0, 0.5]);
        assert_eq!(a.travel_to(&b), 1.5);
    }

    #[test]
    fn arm_reaches_the_fk_of_a_configuration_within_limits() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let arm = ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
        assert_eq!(arm.joint_names().len(), 6);
        let q = JointValues(vec![0.3, -1.4, 1.5, -1.6, -1.5, 0.2]);
        let target = arm.forward(&q);
        let r = arm.reach(&target, None).expect("reachable by construction");
        let err = (r.camera_to_base.translation.vector - target.translation.vector).norm();
        assert!(err < 1e-3, "{err}");
        assert!(
            r.camera_to_base
                .rotation
                .angle_to(&target.rotation)
                .to_degrees()
                < 0.1
        );
        assert!(arm.chain().within_limits(&r.joints.0, 1e-9));
        // 3 m away: out of reach.
        let far = Isometry3::translation(3.0, 0.0, 0.5);
        assert!(arm.reach(&far, None).is_none());
    }

    #[test]
    fn a_placed_arm_answers_in_the_world_frame() {
        let base_to_world = Isometry3::new(
            nalgebra::Vector3::new(0.5, -0.2, 0.1),
            nalgebra::Vector3::new(0.0, 0.0, 0.7),
        );
        let placed = PlacedArm {
            arm: FreeCamera,
            base_to_world,
        };
        let in_world = Isometry3::new(
            nalgebra::Vector3::new(0.1, 0.2, 0.3),
            nalgebra::Vector3::new(0.3, -0.2, 1.0),
        );
        let r = placed.reach(&in_world, None).unwrap();
        assert!((r.camera_to_base.to_homogeneous() - in_world.to_homogeneous()).norm() < 1e-12);
        // The joints are the pose in the base frame.
        let in_base = FreeCamera.forward(&r.joints);
        let expect = base_to_world.inverse() * in_world;
        assert!((in_base.to_homogeneous() - expect.to_homogeneous()).norm() < 1e-12);
        assert!(
            (placed.forward(&r.joints).to_homogeneous() - in_world.to_homogeneous()).norm() < 1e-12
        );
    }

    #[test]
    fn free_camera_round_trips() {
        let pose = Isometry3::new(
            nalgebra::Vector3::new(0.1, 0.2, 0.3),
            nalgebra::Vector3::new(0.3, -0.2, 1.0),
        );
        let r = FreeCamera.reach(&pose, None).unwrap();
        assert!((r.camera_to_base.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
    }
}
