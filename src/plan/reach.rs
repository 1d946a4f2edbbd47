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

/// A ball that holds every camera position the arm can reach (metres, the planning frame): a
/// necessary condition only, used to spend proposals where a view can exist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// Centre of the ball.
    pub centre: nalgebra::Point3<f64>,
    /// Radius, metres.
    pub radius_m: f64,
}

impl Workspace {
    /// True unless the camera certainly cannot be at `eye`.
    pub fn contains(&self, eye: &nalgebra::Point3<f64>) -> bool {
        (eye - self.centre).norm() <= self.radius_m
    }

    /// True unless no camera in the ball sees `target` from at most `max_distance_m`.
    pub fn may_see(&self, target: &nalgebra::Point3<f64>, max_distance_m: f64) -> bool {
        (target - self.centre).norm() <= self.radius_m + max_distance_m
    }
}

/// Why [`Reachability::reach_where`] gives no solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotReached {
    /// No joint values put the camera there.
    Unreachable,
    /// Some do, and each was refused.
    Refused,
}

/// Something that knows which camera poses the arm can reach.
pub trait Reachability: Sync {
    /// Names of the chain's joints, in the order of [`JointValues`].
    fn joint_names(&self) -> Vec<String>;
    /// Joint values that put the camera at `camera_to_base` (position within 1 mm, orientation
    /// within 0.1°, joint limits respected), starting from `seed` if given; `None` if unreachable.
    fn reach(
        &self,
        camera_to_base: &Isometry3<f64>,
        seed: Option<&JointValues>,
    ) -> Option<Reached> {
        self.reach_where(camera_to_base, seed, &|_| true).ok()
    }
    /// [`Reachability::reach`], taking only a solution `accept` admits: an arm with several IK
    /// solutions for the pose (elbow up or down, wrist flipped) tries the next one when one is
    /// refused (e.g. its links hit the structure or each other).
    fn reach_where(
        &self,
        camera_to_base: &Isometry3<f64>,
        seed: Option<&JointValues>,
        accept: &dyn Fn(&Reached) -> bool,
    ) -> Result<Reached, NotReached>;
    /// Forward kinematics of `joints`.
    fn forward(&self, joints: &JointValues) -> Isometry3<f64>;
    /// Speed limit of each joint, in [`JointValues`] order (rad/s, m/s; `f64::INFINITY` where
    /// none is known), for the travel time between views ([`super::travel::TravelCost`]).
    fn speed_limits(&self) -> Vec<f64>;
    /// A ball holding every reachable camera position, if one is known (`None`: anywhere).
    fn workspace(&self) -> Option<Workspace> {
        None
    }
    /// Least distance of the arm's collision shapes ([`super::arm_body`]) from `occ` at
    /// `joints`, with the arm's base at `base_to_world` in the occluder's frame, metres; ∞ when
    /// the arm has no shapes (a free camera, or a URDF without `<collision>`).
    fn body_clearance_placed(
        &self,
        _joints: &JointValues,
        _base_to_world: &Isometry3<f64>,
        _occ: &dyn super::Occluder,
    ) -> f64 {
        f64::INFINITY
    }
    /// [`Reachability::body_clearance_placed`] in the frame the arm's poses are in.
    fn body_clearance(&self, joints: &JointValues, occ: &dyn super::Occluder) -> f64 {
        self.body_clearance_placed(joints, &Isometry3::identity(), occ)
    }
    /// Least distance between the arm's own links that can meet ([`super::self_collision`]) at
    /// `joints`, metres; ∞ when no pair is checked (a free camera, an arm without collision
    /// shapes).
    fn self_clearance(&self, _joints: &JointValues) -> f64 {
        f64::INFINITY
    }
}

/// A free-flying camera: every pose is reachable, the "joints" are the pose itself
/// (x, y, z in metres and a rotation vector in radians). For planning without an arm and for tests.
#[derive(Debug, Clone, Copy, Default)]
pub struct FreeCamera;

impl Reachability for FreeCamera {
    fn joint_names(&self) -> Vec<String> {
        ["x", "y", "z", "rx", "ry", "rz"].map(String::from).to_vec()
    }
    /// The pose itself, its one solution.
    fn reach_where(
        &self,
        camera_to_base: &Isometry3<f64>,
        _: Option<&JointValues>,
        accept: &dyn Fn(&Reached) -> bool,
    ) -> Result<Reached, NotReached> {
        let t = camera_to_base.translation.vector;
        let r = camera_to_base.rotation.scaled_axis();
        let joints = JointValues(vec![t.x, t.y, t.z, r.x, r.y, r.z]);
        let reached = Reached {
            camera_to_base: self.forward(&joints),
            joints,
        };
        if accept(&reached) {
            Ok(reached)
        } else {
            Err(NotReached::Refused)
        }
    }
    fn forward(&self, j: &JointValues) -> Isometry3<f64> {
        Isometry3::new(
            nalgebra::Vector3::new(j.0[0], j.0[1], j.0[2]),
            nalgebra::Vector3::new(j.0[3], j.0[4], j.0[5]),
        )
    }
    /// 1 m/s and 1 rad/s.
    fn speed_limits(&self) -> Vec<f64> {
        vec![1.0; 6]
    }
}

/// A real arm: the URDF chain from the root link to the camera link, solved by the robot module's
/// Levenberg–Marquardt IK within the joint limits. Poses that fail the chain's [`ReachBound`]
/// are refused before IK is tried (they cannot be reached, and a failing IK search is the
/// planner's most expensive call: every seed runs to its iteration limit).
#[derive(Debug, Clone)]
pub struct ArmReach {
    chain: crate::robot::Chain,
    options: crate::robot::IkOptions,
    bound: Option<ReachBound>,
    body: Option<std::sync::Arc<super::arm_body::ArmBody>>,
    self_check: Option<std::sync::Arc<super::self_collision::SelfCollision>>,
}

/// A necessary condition for reaching a tip pose, from the chain's geometry alone (triangle
/// inequality): the origin of the last moving joint — the *wrist point* — is fixed in the tip
/// frame, the first moving joint's origin — the *shoulder point* — is fixed in the base frame,
/// and no joint configuration puts the two farther apart than the summed lengths of the joint
/// origins' translations between them. Metres, base and tip frames of the chain. Only for chains
/// of revolute, continuous and fixed joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachBound {
    /// The first moving joint's origin in the base frame.
    pub shoulder_in_base: nalgebra::Point3<f64>,
    /// The last moving joint's origin in the tip frame.
    pub wrist_in_tip: nalgebra::Point3<f64>,
    /// Largest possible shoulder–wrist distance.
    pub max_m: f64,
}

impl ReachBound {
    /// The bound of `chain`, or `None` if it has a prismatic joint or no moving joint.
    pub fn of(chain: &crate::robot::Chain) -> Option<Self> {
        use crate::robot::{JointKind, JointRole};
        let joints = chain.joints();
        let moving = |j: &crate::robot::ChainJoint| {
            !matches!(j.role, JointRole::Fixed) && j.joint.kind != JointKind::Fixed
        };
        if joints.iter().any(|j| {
            moving(j) && !matches!(j.joint.kind, JointKind::Revolute | JointKind::Continuous)
        }) {
            return None;
        }
        let first = joints.iter().position(moving)?;
        let last = joints.iter().rposition(moving)?;
        let to_shoulder = joints[..=first]
            .iter()
            .fold(Isometry3::identity(), |acc, j| acc * j.joint.origin);
        let after_wrist = joints[last + 1..]
            .iter()
            .fold(Isometry3::identity(), |acc, j| acc * j.joint.origin);
        let max_m = joints[first + 1..=last]
            .iter()
            .map(|j| j.joint.origin.translation.vector.norm())
            .sum();
        Some(ReachBound {
            shoulder_in_base: to_shoulder * nalgebra::Point3::origin(),
            wrist_in_tip: after_wrist.inverse() * nalgebra::Point3::origin(),
            max_m,
        })
    }

    /// True unless `tip_to_base` is certainly out of reach (`margin_m` of slack).
    pub fn admits(&self, tip_to_base: &Isometry3<f64>, margin_m: f64) -> bool {
        let wrist = tip_to_base * self.wrist_in_tip;
        (wrist - self.shoulder_in_base).norm() <= self.max_m + margin_m
    }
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
        Self::with_options(chain, options)
    }

    /// With explicit IK settings.
    pub fn with_options(chain: crate::robot::Chain, options: crate::robot::IkOptions) -> Self {
        let bound = ReachBound::of(&chain);
        ArmReach {
            chain,
            options,
            bound,
            body: None,
            self_check: None,
        }
    }

    /// The same arm whose links' collision shapes are checked against the structure
    /// ([`Reachability::body_clearance`]); an empty body checks nothing.
    pub fn with_body(mut self, body: super::arm_body::ArmBody) -> Self {
        self.body = (!body.is_empty()).then(|| std::sync::Arc::new(body));
        self
    }

    /// The links' collision shapes that are checked, if any.
    pub fn body(&self) -> Option<&super::arm_body::ArmBody> {
        self.body.as_deref()
    }

    /// The same arm whose links are checked against each other
    /// ([`Reachability::self_clearance`]); without checked pairs nothing is checked.
    pub fn with_self_collision(mut self, sc: super::self_collision::SelfCollision) -> Self {
        self.self_check = (sc.checked_pairs() > 0).then(|| std::sync::Arc::new(sc));
        self
    }

    /// The link pairs checked against each other, if any.
    pub fn self_collision(&self) -> Option<&super::self_collision::SelfCollision> {
        self.self_check.as_deref()
    }

    /// The same arm trying IK on every pose, without the [`ReachBound`] pre-check (same answers,
    /// slower; for comparisons).
    pub fn without_reach_bound(mut self) -> Self {
        self.bound = None;
        self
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
    fn reach_where(
        &self,
        camera_to_base: &Isometry3<f64>,
        seed: Option<&JointValues>,
        accept: &dyn Fn(&Reached) -> bool,
    ) -> Result<Reached, NotReached> {
        // 1 cm of slack: IK accepts a pose within 1 mm, and the bound is exact geometry.
        if self.bound.is_some_and(|b| !b.admits(camera_to_base, 0.01)) {
            return Err(NotReached::Unreachable);
        }
        let seed = seed.map(|s| self.chain.positions_from(&s.0));
        let reached = |q: &[f64]| {
            let joints = JointValues(q.to_vec());
            Reached {
                camera_to_base: self.forward(&joints),
                joints,
            }
        };
        let refused = std::cell::Cell::new(false);
        let accepting = |q: &[f64]| {
            let ok = accept(&reached(q));
            refused.set(refused.get() || !ok);
            ok
        };
        match self
            .chain
            .inverse_where(camera_to_base, seed.as_ref(), &self.options, &accepting)
        {
            Ok(sol) => Ok(reached(&sol.variables)),
            Err(_) if refused.get() => Err(NotReached::Refused),
            Err(_) => Err(NotReached::Unreachable),
        }
    }
    fn forward(&self, joints: &JointValues) -> Isometry3<f64> {
        self.chain.forward_vec(&joints.0)
    }
    fn speed_limits(&self) -> Vec<f64> {
        self.chain.speed_limits().to_vec()
    }
    /// The shoulder point's ball of radius `max_m` + the camera's distance from the wrist point
    /// (+ the 1 cm slack of [`Self::reach`]'s pre-check): where [`ReachBound`] admits a camera.
    fn workspace(&self) -> Option<Workspace> {
        self.bound.map(|b| Workspace {
            centre: b.shoulder_in_base,
            radius_m: b.max_m + b.wrist_in_tip.coords.norm() + 0.01,
        })
    }
    fn body_clearance_placed(
        &self,
        joints: &JointValues,
        base_to_world: &Isometry3<f64>,
        occ: &dyn super::Occluder,
    ) -> f64 {
        self.body.as_ref().map_or(f64::INFINITY, |b| {
            b.clearance(&self.chain, &joints.0, base_to_world, occ)
        })
    }
    fn self_clearance(&self, joints: &JointValues) -> f64 {
        self.self_check.as_ref().map_or(f64::INFINITY, |s| {
            s.clearance(&self.chain, &joints.0).distance_m
        })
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
    fn reach_where(
        &self,
        camera_to_world: &Isometry3<f64>,
        seed: Option<&JointValues>,
        accept: &dyn Fn(&Reached) -> bool,
    ) -> Result<Reached, NotReached> {
        let in_world = |r: Reached| Reached {
            camera_to_base: self.base_to_world * r.camera_to_base,
            joints: r.joints,
        };
        let r = self.arm.reach_where(
            &(self.base_to_world.inverse() * camera_to_world),
            seed,
            &|r| accept(&in_world(r.clone())),
        )?;
        Ok(in_world(r))
    }
    fn forward(&self, joints: &JointValues) -> Isometry3<f64> {
        self.base_to_world * self.arm.forward(joints)
    }
    fn speed_limits(&self) -> Vec<f64> {
        self.arm.speed_limits()
    }
    fn workspace(&self) -> Option<Workspace> {
        self.arm.workspace().map(|w| Workspace {
            centre: self.base_to_world * w.centre,
            ..w
        })
    }
    fn body_clearance_placed(
        &self,
        joints: &JointValues,
        base_to_world: &Isometry3<f64>,
        occ: &dyn super::Occluder,
    ) -> f64 {
        self.arm
            .body_clearance_placed(joints, &(base_to_world * self.base_to_world), occ)
    }
    fn self_clearance(&self, joints: &JointValues) -> f64 {
        self.arm.self_clearance(joints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reachable_camera_lies_in_the_arms_workspace() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let arm = ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
        let ws = arm.workspace().expect("a revolute chain has a workspace");
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut farthest = 0f64;
        for _ in 0..5000 {
            let q = JointValues(
                (0..6)
                    .map(|_| rng.range(-std::f64::consts::PI, std::f64::consts::PI))
                    .collect(),
            );
            let eye = nalgebra::Point3::from(arm.forward(&q).translation.vector);
            assert!(ws.contains(&eye), "{eye:?} outside {ws:?}");
            farthest = farthest.max((eye - ws.centre).norm());
        }
        // not a vacuous ball: stretched-out arms come within 10 cm of its surface
        assert!(
            farthest > ws.radius_m - 0.1,
            "{farthest} of {}",
            ws.radius_m
        );
        // placed in a world frame, the ball moves with the base
        let placed = PlacedArm {
            arm: arm.clone(),
            base_to_world: Isometry3::translation(1.0, 2.0, 3.0),
        };
        let w = placed.workspace().unwrap();
        assert_eq!(w.radius_m, ws.radius_m);
        assert!((w.centre - ws.centre - nalgebra::Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
        assert_eq!(FreeCamera.workspace(), None);
    }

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
    fn the_reach_bound_admits_every_configuration_and_refuses_far_poses() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let chain = robot.chain("camera_color_optical_frame").unwrap();
        let bound = ReachBound::of(&chain).expect("a revolute chain");
        // UR5e: 0.425 + 0.3922 m of arm plus the wrist offsets (0.1333 m and 0.0997 m).
        assert!(bound.max_m > 0.9 && bound.max_m < 1.2, "{}", bound.max_m);
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut tightest = f64::INFINITY;
        for _ in 0..2000 {
            let q: Vec<f64> = chain
                .limits()
                .iter()
                .map(|&(lo, hi)| rng.range(lo.max(-6.3), hi.min(6.3)))
                .collect();
            let pose = chain.forward_vec(&q);
            assert!(bound.admits(&pose, 0.0), "{q:?}");
            let wrist = pose * bound.wrist_in_tip;
            tightest = tightest.min(bound.max_m - (wrist - bound.shoulder_in_base).norm());
        }
        assert!(tightest >= -1e-9, "{tightest}");
        assert!(!bound.admits(&Isometry3::translation(3.0, 0.0, 0.5), 0.01));
        // A free camera has no bound to apply; an arm refuses the far pose before IK.
        let arm = ArmReach::new(chain);
        assert!(arm
            .reach(&Isometry3::translation(3.0, 0.0, 0.5), None)
            .is_none());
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
    fn a_refused_ik_solution_gives_way_to_another_branch_of_the_ur5e() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let arm = ArmReach::new(robot.chain("camera_color_optical_frame").unwrap());
        let placed = PlacedArm {
            arm,
            base_to_world: Isometry3::translation(0.1, -0.2, 0.3),
        };
        let q = JointValues(vec![0.4, -1.2, 1.3, -1.6, -1.4, 0.2]);
        let pose = placed.forward(&q);
        let first = placed.reach(&pose, None).unwrap();
        let elbow = first.joints.0[2];
        // refuse the first answer's elbow side: the other elbow reaches the same pose
        let other = placed
            .reach_where(&pose, None, &|r| r.joints.0[2] * elbow < 0.0)
            .unwrap();
        assert_eq!(
            placed.reach_where(&pose, None, &|_| true),
            Ok(first.clone())
        );
        assert!(other.joints.0[2] * elbow < 0.0, "{:?}", other.joints);
        let err = (other.camera_to_base.translation.vector - pose.translation.vector).norm();
        assert!(err < 1e-3, "{err}");
        assert!(other.camera_to_base.rotation.angle_to(&pose.rotation) < 1e-3);
        assert_eq!(
            placed.reach_where(&pose, None, &|_| false),
            Err(NotReached::Refused)
        );
        let far = Isometry3::translation(3.0, 0.0, 0.5);
        assert_eq!(
            placed.reach_where(&far, None, &|_| true),
            Err(NotReached::Unreachable)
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

    #[test]
    fn a_placed_arm_measures_its_links_where_it_stands() {
        let robot =
            crate::robot::RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf"))
                .unwrap();
        let chain = robot.chain("camera_color_optical_frame").unwrap();
        let body = super::super::arm_body::ArmBody::of(
            &robot,
            &chain,
            &crate::robot::mesh::PackageSearch::default(),
        )
        .unwrap();
        // 19 cylinders and the camera's box
        assert_eq!(body.parts().len(), 20);
        let arm = ArmReach::new(chain.clone()).with_body(body.clone());
        // a floor 0.3 m below the base, two triangles of 4 m
        let p = |x: f64, y: f64| nalgebra::Point3::new(x, y, -0.3);
        let floor = super::super::MeshOccluder::from_triangles(&[
            [p(-2.0, -2.0), p(2.0, -2.0), p(2.0, 2.0)],
            [p(-2.0, -2.0), p(2.0, 2.0), p(-2.0, 2.0)],
        ])
        .unwrap();
        let q = JointValues(vec![0.0, -1.57, 1.57, -1.57, -1.57, 0.0]);
        // the base cylinder stands on z = 0: 0.3 m above the floor
        let d = arm.body_clearance(&q, &floor);
        assert!((d - 0.3).abs() < 1e-4, "{d}");
        // the same arm placed 0.2 m lower is 0.2 m nearer, as its body alone says
        let lowered = Isometry3::translation(0.0, 0.0, -0.2);
        let placed = PlacedArm {
            arm,
            base_to_world: lowered,
        };
        let d = placed.body_clearance(&q, &floor);
        assert!((d - 0.1).abs() < 1e-4, "{d}");
        assert_eq!(d, body.clearance(&chain, &q.0, &lowered, &floor));
        // a free camera has no links
        assert_eq!(FreeCamera.body_clearance(&q, &floor), f64::INFINITY);
    }
}
