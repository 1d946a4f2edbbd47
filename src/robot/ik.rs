//! Inverse kinematics of a [`Chain`]: Levenberg–Marquardt (damped least squares with adaptive
//! damping) on the chain's geometric Jacobian. The error of a pose is the 6-vector
//! `[p_target − p; w · log(R_target · Rᵀ)]` in the base frame (metres; `w` metres per radian
//! weighs rotation against position). Each step solves `(JᵀJ + λ·diag(JᵀJ) + μI) Δq = Jᵀe`, is
//! clamped to the joint limits and accepted only if it lowers the error (then λ shrinks; else λ
//! grows). Several seeds are tried in a fixed order (the caller's seed, the middle of the limits,
//! then pseudo-random ones from a fixed generator), so results are deterministic. A pose that no
//! seed reaches within tolerance is reported as a failure with the best error found. A caller may
//! refuse solutions ([`Chain::inverse_where`]: e.g. one whose links collide): the search then goes
//! on from the next seed, which can land on another branch of the arm.

use nalgebra::{DMatrix, DVector, Isometry3, Vector3, Vector6};

use super::chain::Chain;
use super::positions::JointPositions;
use crate::error::{Error, Result};
use crate::rng::SplitMix64;

/// Settings of [`Chain::inverse`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Iterations per seed.
    pub max_iterations: usize,
    /// Number of seeds tried (including the caller's seed and the middle of the limits).
    pub seeds: usize,
    /// Largest accepted position error, metres.
    pub position_tolerance_m: f64,
    /// Largest accepted rotation error, radians.
    pub rotation_tolerance_rad: f64,
    /// Metres of position error equivalent to one radian of rotation error in the step.
    pub rotation_weight_m: f64,
    /// Seed of the pseudo-random seed generator.
    pub random_seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 150,
            seeds: 24,
            position_tolerance_m: 1e-5,
            rotation_tolerance_rad: 1e-5,
            rotation_weight_m: 0.2,
            random_seed: 0x5eed_0f1c,
        }
    }
}

/// A converged IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint positions of the chain's variables (and its mimic joints).
    pub positions: JointPositions,
    /// The variable vector, in [`Chain::variable_names`] order.
    pub variables: Vec<f64>,
    /// Remaining position error, metres.
    pub position_error_m: f64,
    /// Remaining rotation error, radians.
    pub rotation_error_rad: f64,
    /// Iterations used on the successful seed.
    pub iterations: usize,
    /// Which seed succeeded (0 = the caller's seed, if given).
    pub seed_index: usize,
}

fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    (dp, dr)
}

impl Chain {
    /// Shift revolute variables by whole turns towards `seed` (within limits); FK is unchanged.
    fn wrap_towards(&self, q: &mut [f64], seed: &[f64]) {
        use super::chain::JointRole;
        use super::model::JointKind;
        let mut periodic = vec![false; self.dof()];
        for cj in self.joints() {
            match cj.role {
                JointRole::Variable(i) => {
                    periodic[i] =
                        matches!(cj.joint.kind, JointKind::Revolute | JointKind::Continuous);
                }
                JointRole::Mimic { variable, .. } => periodic[variable] = false,
                JointRole::Fixed => {}
            }
        }
        let tau = std::f64::consts::TAU;
        for i in 0..q.len() {
            if !periodic[i] {
                continue;
            }
            let (lo, hi) = self.limits()[i];
            let v = q[i] + ((seed[i] - q[i]) / tau).round() * tau;
            if v >= lo && v <= hi {
                q[i] = v;
            }
        }
    }

    fn clamp(&self, q: &mut [f64]) {
        for (v, &(lo, hi)) in q.iter_mut().zip(self.limits()) {
            *v = v.clamp(lo, hi);
        }
    }

    /// The seeds tried, in order.
    fn seeds(&self, seed: Option<&[f64]>, options: &IkOptions) -> Vec<Vec<f64>> {
        let n = self.dof();
        let mut out = Vec::with_capacity(options.seeds.max(1));
        if let Some(s) = seed {
            out.push(s.to_vec());
        }
        // Sample range: the limits, cut to one turn around the middle for wide joints.
        let range: Vec<(f64, f64)> = self
            .limits()
            .iter()
            .map(|&(lo, hi)| {
                let mid = if lo.is_finite() && hi.is_finite() {
                    0.5 * (lo + hi)
                } else {
                    0.0
                };
                (
                    lo.max(mid - std::f64::consts::PI),
                    hi.min(mid + std::f64::consts::PI),
                )
            })
            .collect();
        out.push(range.iter().map(|&(a, b)| 0.5 * (a + b)).collect());
        let mut rng = SplitMix64::new(options.random_seed);
        while out.len() < options.seeds.max(1) {
            out.push(
                (0..n)
                    .map(|i| range[i].0 + rng.uniform() * (range[i].1 - range[i].0))
                    .collect(),
            );
        }
        out
    }

    /// Joint positions that put the tip at `target` (`tip_to_base`), starting from `seed` when
    /// given (it must name every variable), within the joint limits. Fails with an
    /// [`Error::Robot`] that gives the smallest error reached when no seed converges.
    pub fn inverse(
        &self,
        target: &Isometry3<f64>,
        seed: Option<&JointPositions>,
        options: &IkOptions,
    ) -> Result<IkSolution> {
        self.inverse_where(target, seed, options, &|_| true)
    }

    /// [`Chain::inverse`], keeping only solutions `accept` admits (given the variables): a
    /// refused solution sends the search on to the next seed, so another branch of the arm
    /// (elbow up or down, wrist flipped) can serve. Fails as `inverse` does, saying so when
    /// solutions were found but all refused.
    pub fn inverse_where(
        &self,
        target: &Isometry3<f64>,
        seed: Option<&JointPositions>,
        options: &IkOptions,
        accept: &dyn Fn(&[f64]) -> bool,
    ) -> Result<IkSolution> {
        let mut refused = 0usize;
        let seed_vec = seed.map(|s| self.variable_vector(s)).transpose()?;
        let n = self.dof();
        if n == 0 {
            return Err(Error::Robot(format!(
                "chain {} -> {} has no moving joint",
                self.base(),
                self.tip()
            )));
        }
        let w = options.rotation_weight_m;
        let weighted = |dp: &Vector3<f64>, dr: &Vector3<f64>| {
            Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z)
        };
        let mut best = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut found: Vec<IkSolution> = Vec::new();
        'seeds: for (seed_index, mut q) in self
            .seeds(seed_vec.as_deref(), options)
            .into_iter()
            .enumerate()
        {
            self.clamp(&mut q);
            let (dp, dr) = pose_error(target, &self.forward_vec(&q));
            let mut e = weighted(&dp, &dr);
            let mut cost = e.norm_squared();
            let mut lambda = 1e-3;
            for it in 0..=options.max_iterations {
                let (dp, dr) = pose_error(target, &self.forward_vec(&q));
                let (pe, re) = (dp.norm(), dr.norm());
                let score = pe + w * re;
                if score < best.0 {
                    best = (score, pe, re);
                }
                if pe <= options.position_tolerance_m && re <= options.rotation_tolerance_rad {
                    if let Some(seed) = &seed_vec {
                        self.wrap_towards(&mut q, seed);
                    }
                    if !accept(&q) {
                        refused += 1;
                        continue 'seeds;
                    }
                    let sol = IkSolution {
                        positions: self.positions_from(&q),
                        variables: q,
                        position_error_m: pe,
                        rotation_error_rad: re,
                        iterations: it,
                        seed_index,
                    };
                    match &seed_vec {
                        None => return Ok(sol),
                        // From the caller's seed: done. Otherwise keep a few and take the nearest.
                        Some(_) if seed_index == 0 => return Ok(sol),
                        Some(_) => {
                            found.push(sol);
                            if found.len() >= 3 {
                                break 'seeds;
                            }
                            continue 'seeds;
                        }
                    }
                }
                if it == options.max_iterations || lambda > 1e10 {
                    break;
                }
                let (_, mut jac) = self.jacobian_vec(&q);
                for r in 3..6 {
                    for c in 0..n {
                        jac[(r, c)] *= w;
                    }
                }
                let jt = jac.transpose();
                let jtj: DMatrix<f64> = &jt * &jac;
                let g: DVector<f64> = &jt * DVector::from_column_slice(e.as_slice());
                // Try steps with growing damping until one lowers the cost.
                let mut accepted = false;
                while lambda <= 1e10 {
                    let mut a = jtj.clone();
                    for d in 0..n {
                        a[(d, d)] += lambda * jtj[(d, d)] + 1e-9;
                    }
                    let Some(step) = a.cholesky().map(|c| c.solve(&g)) else {
                        lambda *= 10.0;
                        continue;
                    };
                    let scale = (0.2 / step.amax()).min(1.0); // at most 0.2 rad (or m) a step: stay local
                    let mut qn: Vec<f64> = q
                        .iter()
                        .zip(step.iter())
                        .map(|(a, b)| a + scale * b)
                        .collect();
                    self.clamp(&mut qn);
                    let (dpn, drn) = pose_error(target, &self.forward_vec(&qn));
                    let en = weighted(&dpn, &drn);
                    let cn = en.norm_squared();
                    if cn < cost {
                        q = qn;
                        e = en;
                        cost = cn;
                        lambda = (lambda * 0.3).max(1e-9);
                        accepted = true;
                        break;
                    }
                    lambda *= 10.0;
                }
                if !accepted {
                    break; // a local minimum (often at a joint limit): next seed
                }
            }
        }
        if let Some(seed) = &seed_vec {
            let dist = |q: &[f64]| {
                q.iter()
                    .zip(seed)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
            };
            if let Some(best) = found
                .into_iter()
                .min_by(|a, b| dist(&a.variables).total_cmp(&dist(&b.variables)))
            {
                return Ok(best);
            }
        }
        if refused > 0 {
            return Err(Error::Robot(format!(
                "IK for link '{}' reached the pose {refused} time(s) in {} seeds, each refused",
                self.tip(),
                options.seeds.max(1)
            )));
        }
        Err(Error::Robot(format!(
            "no IK solution for link '{}' within {:.1e} m / {:.1e} rad after {} seeds \
             (closest: {:.4} m, {:.4} rad); the pose may be out of reach or outside the joint limits",
            self.tip(),
            options.position_tolerance_m,
            options.rotation_tolerance_rad,
            options.seeds.max(1),
            best.1,
            best.2
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::super::RobotModel;
    use super::*;

    const PLANAR: &str = r#"<robot name="p">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/>
        <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="3" effort="1" velocity="1"/></joint>
      <link name="d"/>
      <joint name="tip" type="fixed"><parent link="c"/><child link="d"/>
        <origin xyz="1 0 0" rpy="0 0 0"/></joint>
    </robot>"#;

    #[test]
    fn a_refused_solution_sends_the_search_to_the_other_elbow() {
        // A planar 3-link arm (links 1, 1, 0.5) reaches (x, y, θ) elbow up and elbow down:
        // j2 = ±0.8 for the pose of (0.3, 0.8, −0.5).
        let arm = r#"<robot name="p3">
          <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
          <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
            <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
            <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
          <joint name="j2" type="revolute"><parent link="b"/><child link="c"/>
            <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
            <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
          <joint name="j3" type="revolute"><parent link="c"/><child link="d"/>
            <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
            <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
          <joint name="tip" type="fixed"><parent link="d"/><child link="e"/>
            <origin xyz="0.5 0 0" rpy="0 0 0"/></joint>
        </robot>"#;
        let c = RobotModel::from_urdf_str(arm).unwrap().chain("e").unwrap();
        let target = c.forward_vec(&[0.3, 0.8, -0.5]);
        let o = IkOptions::default();
        for sign in [1.0, -1.0] {
            let s = c
                .inverse_where(&target, None, &o, &|q| q[1] * sign > 0.0)
                .unwrap();
            assert!(
                (s.variables[1] - 0.8 * sign).abs() < 1e-4,
                "{:?}",
                s.variables
            );
            let (dp, dr) = pose_error(&target, &c.forward_vec(&s.variables));
            assert!(dp.norm() < 1e-5 && dr.norm() < 1e-5);
        }
        // the other elbow from j1 = 0.3 + 0.8 (the triangle's mirror): j1 = 1.1, j3 = 0.3
        let down = c.inverse_where(&target, None, &o, &|q| q[1] < 0.0).unwrap();
        assert!(
            (down.variables[0] - 1.1).abs() < 1e-4,
            "{:?}",
            down.variables
        );
        let e = c.inverse_where(&target, None, &o, &|_| false).unwrap_err();
        assert!(e.to_string().contains("refused"), "{e}");
    }

    #[test]
    fn two_link_planar_elbow_up_from_limits() {
        // Target (1, 1): solutions (0, π/2) and (π/2, −π/2); only the first is within j2 ≥ 0.
        let c = RobotModel::from_urdf_str(PLANAR)
            .unwrap()
            .chain("d")
            .unwrap();
        let target = c.forward_vec(&[0.0, std::f64::consts::FRAC_PI_2]);
        let s = c.inverse(&target, None, &IkOptions::default()).unwrap();
        assert!(s.variables[1] >= 0.0);
        assert!((s.variables[0]).abs() < 1e-4, "{:?}", s.variables);
        assert!((s.variables[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-4);
    }

    #[test]
    fn unreachable_fails_honestly() {
        let c = RobotModel::from_urdf_str(PLANAR)
            .unwrap()
            .chain("d")
            .unwrap();
        let target = Isometry3::translation(3.0, 0.0, 0.0);
        let e = c
            .inverse(&target, None, &IkOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no IK solution") && e.contains("closest: 1.0"),
            "{e}"
        );
    }
}
