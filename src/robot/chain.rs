//! A serial kinematic chain from a base link to a tip link of a URDF: forward kinematics
//! `tip_to_base = Π_j origin_j · motion_j(q_j)` and the geometric Jacobian of the tip origin in the
//! base frame (rows: linear velocity in m/s, then angular velocity in rad/s, per unit joint rate).
//! The chain's variables are its independent joints (mimic joints are expressed through their
//! leader, which becomes a variable even when it is not on the chain itself).

use std::collections::BTreeSet;
use std::sync::Arc;

use nalgebra::{Isometry3, Matrix6xX, Vector3};

use super::model::{JointKind, JointModel, RobotModel};
use super::positions::JointPositions;
use crate::error::{Error, Result};

/// How a chain joint gets its position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointRole {
    /// Rigid joint.
    Fixed,
    /// Independent joint: index into the chain's variables.
    Variable(usize),
    /// `q = multiplier · variable + offset`.
    Mimic {
        /// Index into the chain's variables (the leader).
        variable: usize,
        /// Multiplier.
        multiplier: f64,
        /// Offset.
        offset: f64,
    },
}

/// One joint of a chain with its role.
#[derive(Debug, Clone)]
pub struct ChainJoint {
    /// The URDF joint.
    pub joint: JointModel,
    /// How its position is found.
    pub role: JointRole,
}

/// A serial chain from `base` to `tip`.
#[derive(Debug, Clone)]
pub struct Chain {
    base: String,
    tip: String,
    joints: Vec<ChainJoint>,
    variables: Vec<String>,
    limits: Vec<(f64, f64)>,
    speeds: Vec<f64>,
    robot_joints: Arc<BTreeSet<String>>,
}

/// A URDF `velocity` as a speed limit: non-positive or non-finite values mean "not given".
fn speed_limit(velocity: f64) -> f64 {
    if velocity.is_finite() && velocity > 0.0 {
        velocity
    } else {
        f64::INFINITY
    }
}

impl Chain {
    pub(super) fn build(
        base: &str,
        tip: &str,
        path: Vec<JointModel>,
        robot: &RobotModel,
        robot_joints: Arc<BTreeSet<String>>,
    ) -> Result<Chain> {
        let mut variables: Vec<String> = Vec::new();
        let mut limits: Vec<(f64, f64)> = Vec::new();
        let mut speeds: Vec<f64> = Vec::new();
        let mut var_index = |name: &str, variables: &mut Vec<String>| -> Result<usize> {
            if let Some(i) = variables.iter().position(|v| v == name) {
                return Ok(i);
            }
            let j = robot.joint(name).expect("mimic leader checked at load");
            let (lo, hi) = match (&j.kind, j.limits) {
                (JointKind::Continuous, _) => (f64::NEG_INFINITY, f64::INFINITY),
                (_, Some(l)) => (l.lower, l.upper),
                (k, None) => {
                    return Err(Error::Robot(format!(
                        "joint '{name}' ({k:?}) cannot drive a chain"
                    )))
                }
            };
            variables.push(name.to_string());
            limits.push((lo, hi));
            speeds.push(j.limits.map_or(f64::INFINITY, |l| speed_limit(l.velocity)));
            Ok(variables.len() - 1)
        };
        let mut joints = Vec::with_capacity(path.len());
        for j in path {
            let role = match &j.kind {
                JointKind::Fixed => JointRole::Fixed,
                JointKind::Unsupported(k) => {
                    return Err(Error::Robot(format!(
                        "joint '{}' is {k}; only fixed, revolute, continuous and prismatic \
                         joints can be on a chain",
                        j.name
                    )))
                }
                _ => match &j.mimic {
                    None => JointRole::Variable(var_index(&j.name, &mut variables)?),
                    Some(m) => {
                        // Follow mimic-of-mimic to an independent leader.
                        let (mut leader, mut mul, mut off) =
                            (m.joint.clone(), m.multiplier, m.offset);
                        let mut hops = 0;
                        while let Some(m2) = robot.joint(&leader).and_then(|l| l.mimic.clone()) {
                            hops += 1;
                            if hops > robot.joints().len() {
                                return Err(Error::Robot(format!(
                                    "joint '{}': mimic relations form a cycle",
                                    j.name
                                )));
                            }
                            off += mul * m2.offset;
                            mul *= m2.multiplier;
                            leader = m2.joint;
                        }
                        JointRole::Mimic {
                            variable: var_index(&leader, &mut variables)?,
                            multiplier: mul,
                            offset: off,
                        }
                    }
                },
            };
            joints.push(ChainJoint { joint: j, role });
        }
        // A mimic joint's own limits restrict its leader: m·q + o ∈ [l, u], |m·q̇| ≤ v.
        for cj in &joints {
            if let (
                JointRole::Mimic {
                    variable,
                    multiplier,
                    offset,
                },
                Some(l),
            ) = (cj.role, cj.joint.limits)
            {
                if multiplier != 0.0 {
                    let speed = &mut speeds[variable];
                    *speed = speed.min(speed_limit(l.velocity) / multiplier.abs());
                    let a = (l.lower - offset) / multiplier;
                    let b = (l.upper - offset) / multiplier;
                    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
                    let lim = &mut limits[variable];
                    lim.0 = lim.0.max(lo);
                    lim.1 = lim.1.min(hi);
                    if lim.0 > lim.1 {
                        return Err(Error::Robot(format!(
                            "the limits of mimic joint '{}' leave no range for '{}'",
                            cj.joint.name, variables[variable]
                        )));
                    }
                }
            }
        }
        Ok(Chain {
            base: base.to_string(),
            tip: tip.to_string(),
            joints,
            variables,
            limits,
            speeds,
            robot_joints,
        })
    }

    /// The base link.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// The tip link.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// The joints from base to tip.
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// Names of the independent joints that move the tip, in chain order.
    pub fn variable_names(&self) -> &[String] {
        &self.variables
    }

    /// Number of independent joints.
    pub fn dof(&self) -> usize {
        self.variables.len()
    }

    /// Position limits `(lower, upper)` per variable (±∞ for continuous joints), including the
    /// limits of mimic joints mapped onto their leader.
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// Speed limits per variable, rad/s (m/s for prismatic joints): the URDF's `velocity`,
    /// including mimic joints' limits mapped onto their leader; `f64::INFINITY` where the URDF
    /// gives none (continuous joints without limits, or `velocity` 0).
    pub fn speed_limits(&self) -> &[f64] {
        &self.speeds
    }

    /// The variable vector of `positions`: every joint name must belong to the robot, and every
    /// variable of the chain must be given (other robot joints are ignored).
    pub fn variable_vector(&self, positions: &JointPositions) -> Result<Vec<f64>> {
        for name in positions.names() {
            if !self.robot_joints.contains(name) {
                return Err(Error::Robot(format!(
                    "joint '{name}' is not a joint of the URDF (chain {} -> {} has {})",
                    self.base,
                    self.tip,
                    self.variables.join(", ")
                )));
            }
        }
        self.variables
            .iter()
            .map(|v| {
                positions.get(v).ok_or_else(|| {
                    Error::Robot(format!(
                        "no position for joint '{v}', which the chain {} -> {} needs",
                        self.base, self.tip
                    ))
                })
            })
            .collect()
    }

    /// Named positions from a variable vector (mimic joints of the chain included).
    pub fn positions_from(&self, q: &[f64]) -> JointPositions {
        let mut p =
            JointPositions::from_pairs(self.variables.iter().cloned().zip(q.iter().copied()));
        for cj in &self.joints {
            if let JointRole::Mimic { .. } = cj.role {
                p.insert(cj.joint.name.clone(), self.joint_value(cj.role, q));
            }
        }
        p
    }

    /// True when every variable is within its limits (with tolerance `eps`).
    pub fn within_limits(&self, q: &[f64], eps: f64) -> bool {
        q.iter()
            .zip(&self.limits)
            .all(|(&v, &(lo, hi))| v >= lo - eps && v <= hi + eps)
    }

    #[inline]
    fn joint_value(&self, role: JointRole, q: &[f64]) -> f64 {
        match role {
            JointRole::Fixed => 0.0,
            JointRole::Variable(i) => q[i],
            JointRole::Mimic {
                variable,
                multiplier,
                offset,
            } => multiplier * q[variable] + offset,
        }
    }

    /// `tip_to_base` for named joint positions (checked as in [`Chain::variable_vector`]).
    pub fn forward(&self, positions: &JointPositions) -> Result<Isometry3<f64>> {
        let q = self.variable_vector(positions)?;
        Ok(self.forward_vec(&q))
    }

    /// `tip_to_base` for a variable vector of length [`Chain::dof`].
    pub fn forward_vec(&self, q: &[f64]) -> Isometry3<f64> {
        assert_eq!(q.len(), self.dof(), "variable vector length");
        self.joints.iter().fold(Isometry3::identity(), |acc, cj| {
            acc * cj.joint.transform(self.joint_value(cj.role, q))
        })
    }

    /// `link_to_base` of every link on the chain for the variable vector `q`, written into
    /// `out` (cleared first): the base (identity), then the child link of each joint in
    /// [`Chain::joints`] order (`joints().len() + 1` poses; the last is `tip_to_base`).
    pub fn link_poses_into(&self, q: &[f64], out: &mut Vec<Isometry3<f64>>) {
        assert_eq!(q.len(), self.dof(), "variable vector length");
        out.clear();
        let mut acc = Isometry3::identity();
        out.push(acc);
        for cj in &self.joints {
            acc *= cj.joint.transform(self.joint_value(cj.role, q));
            out.push(acc);
        }
    }

    /// `tip_to_base` and the 6×dof geometric Jacobian of the tip origin in the base frame.
    pub fn jacobian_vec(&self, q: &[f64]) -> (Isometry3<f64>, Matrix6xX<f64>) {
        assert_eq!(q.len(), self.dof(), "variable vector length");
        // Joint axes and origins in the base frame, then the tip.
        let mut axes: Vec<(JointRole, Vector3<f64>, Vector3<f64>, bool)> = Vec::new();
        let mut acc = Isometry3::identity();
        for cj in &self.joints {
            let frame = acc * cj.joint.origin;
            if cj.role != JointRole::Fixed {
                let z = frame.rotation * cj.joint.axis.into_inner();
                let revolute = cj.joint.kind != JointKind::Prismatic;
                axes.push((cj.role, z, frame.translation.vector, revolute));
            }
            acc *= cj.joint.transform(self.joint_value(cj.role, q));
        }
        let p_tip = acc.translation.vector;
        let mut jac = Matrix6xX::zeros(self.dof());
        for (role, z, p, revolute) in axes {
            let (col, gain) = match role {
                JointRole::Variable(i) => (i, 1.0),
                JointRole::Mimic {
                    variable,
                    multiplier,
                    ..
                } => (variable, multiplier),
                JointRole::Fixed => unreachable!(),
            };
            let (lin, ang) = if revolute {
                (z.cross(&(p_tip - p)), z)
            } else {
                (z, Vector3::zeros())
            };
            let mut c = jac.column_mut(col);
            for k in 0..3 {
                c[k] += gain * lin[k];
                c[k + 3] += gain * ang[k];
            }
        }
        (acc, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIMIC: &str = r#"<robot name="m">
      <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/>
        <origin xyz="0.4 0 0" rpy="0.2 0 0"/><axis xyz="0 1 0"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/>
        <mimic joint="j1" multiplier="-0.5" offset="0.1"/></joint>
      <joint name="j3" type="prismatic"><parent link="c"/><child link="d"/>
        <origin xyz="0.2 0 0" rpy="0 0.3 0"/><axis xyz="1 0 0"/>
        <limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn mimic_follows_leader_and_limits_map() {
        let r = RobotModel::from_urdf_str(MIMIC).unwrap();
        let c = r.chain("d").unwrap();
        assert_eq!(c.variable_names(), ["j1", "j3"]);
        // j2 = -0.5 j1 + 0.1 ∈ [-2, 2]  ⇒  j1 ∈ [-3.8, 4.2].
        assert!((c.limits()[0].0 + 3.8).abs() < 1e-12 && (c.limits()[0].1 - 4.2).abs() < 1e-12);
        // j1 is continuous (no speed of its own); |−0.5 q̇1| ≤ 1 rad/s ⇒ q̇1 ≤ 2 rad/s.
        assert_eq!(c.speed_limits(), [2.0, 1.0]);
        let q = [0.7, 0.1];
        let p = c.positions_from(&q);
        assert!((p.get("j2").unwrap() - (-0.35 + 0.1)).abs() < 1e-15);
        // Same pose by composing the joints by hand.
        let j = |n: &str| r.joint(n).unwrap().clone();
        let want = j("j1").transform(0.7) * j("j2").transform(-0.25) * j("j3").transform(0.1);
        let got = c.forward_vec(&q);
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-14);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let r = RobotModel::from_urdf_str(MIMIC).unwrap();
        let c = r.chain("d").unwrap();
        let q = [0.4, 0.15];
        let (t0, jac) = c.jacobian_vec(&q);
        let h = 1e-6;
        for i in 0..2 {
            let mut qp = q;
            qp[i] += h;
            let t1 = c.forward_vec(&qp);
            let dp = (t1.translation.vector - t0.translation.vector) / h;
            let dr = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
            for k in 0..3 {
                assert!((dp[k] - jac[(k, i)]).abs() < 1e-5, "lin {k} {i}");
                assert!((dr[k] - jac[(k + 3, i)]).abs() < 1e-5, "ang {k} {i}");
            }
        }
    }

    #[test]
    fn positions_checked_against_urdf() {
        let r = RobotModel::from_urdf_str(MIMIC).unwrap();
        let c = r.chain("d").unwrap();
        let e = c
            .forward(&JointPositions::parse("j1=0,j3=0,gripper=1").unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'gripper'") && e.contains("not a joint of the URDF"),
            "{e}"
        );
        let e = c
            .forward(&JointPositions::parse("j1=0").unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("'j3'") && e.contains("needs"), "{e}");
        // A mimic joint's own value may be present (ignored): it is a URDF joint.
        assert!(c
            .forward(&JointPositions::parse("j1=0,j2=5,j3=0").unwrap())
            .is_ok());
    }
}
