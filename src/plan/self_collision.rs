//! The arm against itself: the least distance between the collision shapes of the arm's links
//! ([`super::arm_body`]) that can meet, for a joint configuration. Which pairs can meet follows
//! MoveIt's rules for an allowed-collision matrix: two shapes are not checked when they move as
//! one rigid body (links joined by fixed joints), when their rigid bodies are *adjacent* (joined
//! by one moving joint: the joint's own housing overlaps by design), when the robot's SRDF
//! disables the pair (`<disable_collisions>`, [`crate::robot::srdf`]), or when they are already
//! within the required clearance, and at least [`REFERENCE_MARGIN_M`], at the reference
//! configuration (every joint at 0, clamped into its limits; MoveIt's "Default" reason: modelled
//! shapes that overlap where the arm is known to be fine; the floor keeps the exemptions the
//! same when the clearance is only measured, at 0), or when their distance is the same at every
//! configuration ([`ExemptReason::Constant`]: every moving joint between them turns one of the
//! two shapes about its own axis of symmetry — by the product of exponentials, the pose of the
//! far shape relative to the near one is `e^{ξ_1 Δ_1} ⋯ e^{ξ_n Δ_n}` times its reference pose,
//! with the joints' twists `ξ_k` at the reference configuration, so a leading run of rotations
//! about the near shape's axis and a trailing run about the far shape's leave the distance as it
//! is; e.g. the UR wrist 1 link's wrist-2 housing and the flange: such a pair never comes nearer,
//! and would only ever be reported as the nearest pair at its one distance). Every exempted pair
//! is listed with its reason ([`SelfCollision::exempt`]) for the caller to say so. Distances are between the shapes placed by forward kinematics in the
//! chain's base frame (a self distance does not depend on where the arm is placed): for two
//! convex shapes a certified lower bound from parry3d's GJK (`separation_lower_bound`; parry3d's
//! own distance overstated it by up to 9.8 mm on the bundled cylinders), else parry3d's
//! distance (f32). Branch and bound over the shapes' bounding balls (the centres' distance less
//! both radii bounds a pair's distance from below) measures the nearest pair first and skips
//! pairs that cannot be nearer. Metres.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use super::arm_body::{ArmBody, BodyPart};
use super::visibility::parry_pose;
use crate::robot::srdf::DisabledPair;
use crate::robot::{Chain, JointKind, JointRole};

/// Pairs of shapes closer than this at the reference configuration are never checked, whatever
/// clearance is asked (metres).
pub const REFERENCE_MARGIN_M: f64 = 0.01;

/// Why a pair of links is not checked against each other.
#[derive(Debug, Clone, PartialEq)]
pub enum ExemptReason {
    /// Joined by fixed joints: one rigid body.
    SameBody,
    /// Joined by one moving joint.
    Adjacent,
    /// The SRDF disables the pair, with its reason attribute.
    Srdf(String),
    /// Within the required clearance at the reference configuration: this distance, metres.
    AtReference(f64),
    /// At this distance (metres) at every configuration: the joints between them only turn
    /// each shape about its own axis (module doc).
    Constant(f64),
}

impl std::fmt::Display for ExemptReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExemptReason::SameBody => write!(f, "one rigid body"),
            ExemptReason::Adjacent => write!(f, "adjacent (one joint apart)"),
            ExemptReason::Srdf(r) if r.is_empty() => write!(f, "disabled by the SRDF"),
            ExemptReason::Srdf(r) => write!(f, "disabled by the SRDF ({r})"),
            ExemptReason::AtReference(d) => {
                write!(f, "{d:.3} m apart at the reference configuration")
            }
            ExemptReason::Constant(d) => write!(f, "{d:.4} m apart at every configuration"),
        }
    }
}

/// A pair of links not checked against each other, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ExemptPair {
    /// First link (URDF name).
    pub link1: String,
    /// Second link.
    pub link2: String,
    /// Why.
    pub reason: ExemptReason,
    /// How many of the two links' shape pairs are exempt for this reason…
    pub shape_pairs: usize,
    /// …of how many they have (the rest are checked).
    pub of_shape_pairs: usize,
}

/// The least self distance of a configuration and the links it is between.
#[derive(Debug, Clone, PartialEq)]
pub struct SelfClearance {
    /// Metres; ∞ when no pair is checked.
    pub distance_m: f64,
    /// The nearest pair's links, if any pair is checked.
    pub links: Option<(String, String)>,
}

/// The arm's checked shape pairs (module doc).
#[derive(Debug, Clone)]
pub struct SelfCollision {
    parts: Vec<BodyPart>,
    /// Indices into `parts` of the pairs checked.
    pairs: Vec<(usize, usize)>,
    exempt: Vec<ExemptPair>,
}

/// The rigid body of each of the chain's link poses: the base is body 0, and each moving joint
/// (a variable or a mimic joint) starts a new one.
fn rigid_bodies(chain: &Chain) -> Vec<usize> {
    let mut body = vec![0];
    for cj in chain.joints() {
        let last = *body.last().expect("the base");
        body.push(last + usize::from(!matches!(cj.role, JointRole::Fixed)));
    }
    body
}

/// The reference configuration: every variable at 0, clamped into its limits.
fn reference(chain: &Chain) -> Vec<f64> {
    chain
        .limits()
        .iter()
        .map(|&(lo, hi)| 0.0f64.clamp(lo, hi.max(lo)))
        .collect()
}

/// Lines closer than this in direction (radians) and position (metres) are the same line.
const SAME_LINE_TOLERANCE: f64 = 1e-6;

/// The lines a shape turns about unchanged, placed in the base frame.
#[derive(Debug, Clone, Copy)]
enum Symmetry {
    /// None (boxes, convex hulls of meshes).
    None,
    /// One line (cylinders, cones, capsules): a point on it and its unit direction.
    Axis(Point3<f64>, Unit<Vector3<f64>>),
    /// Every line through a point (balls).
    Centre(Point3<f64>),
}

impl Symmetry {
    /// The symmetry of `part` placed at `shape_to_base` (parry3d's cylinders and cones have
    /// their axis along their frame's y).
    fn of(part: &BodyPart, shape_to_base: &Isometry3<f64>) -> Symmetry {
        let shape = part.shape();
        let y_axis = || {
            Symmetry::Axis(
                shape_to_base * Point3::origin(),
                shape_to_base * Vector3::y_axis(),
            )
        };
        if shape.as_ball().is_some() {
            Symmetry::Centre(shape_to_base * Point3::origin())
        } else if shape.as_cylinder().is_some() || shape.as_cone().is_some() {
            y_axis()
        } else if let Some(c) = shape.as_capsule() {
            let (a, b) = (c.segment.a, c.segment.b);
            let a = shape_to_base * Point3::new(a.x as f64, a.y as f64, a.z as f64);
            let b = shape_to_base * Point3::new(b.x as f64, b.y as f64, b.z as f64);
            match Unit::try_new(b - a, SAME_LINE_TOLERANCE) {
                Some(d) => Symmetry::Axis(a, d),
                None => Symmetry::Centre(a),
            }
        } else {
            Symmetry::None
        }
    }

    /// True if a rotation about the line through `p` along `d` leaves the shape as it is.
    fn about(&self, p: &Point3<f64>, d: &Unit<Vector3<f64>>) -> bool {
        let off_line = |x: &Point3<f64>| (x - p).cross(d).norm() <= SAME_LINE_TOLERANCE;
        match self {
            Symmetry::None => false,
            Symmetry::Centre(c) => off_line(c),
            Symmetry::Axis(o, e) => e.cross(d).norm() <= SAME_LINE_TOLERANCE && off_line(o),
        }
    }
}

/// True if the distance between `parts[i]` and `parts[j]` is the same at every configuration
/// (module doc): `links` and `placed` are the link and shape poses at the reference
/// configuration.
fn distance_is_constant(
    chain: &Chain,
    parts: &[BodyPart],
    links: &[Isometry3<f64>],
    placed: &[Isometry3<f64>],
    (i, j): (usize, usize),
) -> bool {
    let (near, far) = if parts[i].anchor() <= parts[j].anchor() {
        (i, j)
    } else {
        (j, i)
    };
    // the moving joints between them, from the near shape's link to the far one's: the axis
    // line of joint k (link k → k + 1) passes through its child link's origin
    let mut lines = Vec::new();
    for k in parts[near].anchor()..parts[far].anchor() {
        let cj = &chain.joints()[k];
        if matches!(cj.role, JointRole::Fixed) {
            continue;
        }
        if !matches!(cj.joint.kind, JointKind::Revolute | JointKind::Continuous) {
            return false;
        }
        let child = &links[k + 1];
        lines.push((child * Point3::origin(), child * cj.joint.axis));
    }
    let (a, b) = (
        Symmetry::of(&parts[near], &placed[near]),
        Symmetry::of(&parts[far], &placed[far]),
    );
    let leading = lines.iter().take_while(|(p, d)| a.about(p, d)).count();
    let trailing = lines
        .iter()
        .rev()
        .take_while(|(p, d)| b.about(p, d))
        .count();
    leading + trailing >= lines.len()
}

/// Each part's `shape_to_base` with the chain at `q`.
fn place(
    parts: &[BodyPart],
    chain: &Chain,
    q: &[f64],
    links: &mut Vec<Isometry3<f64>>,
) -> Vec<Isometry3<f64>> {
    chain.link_poses_into(q, links);
    parts
        .iter()
        .map(|p| p.pose_on(&links[p.anchor()]))
        .collect()
}

fn distance(a: &BodyPart, pa: &Isometry3<f64>, b: &BodyPart, pb: &Isometry3<f64>) -> f64 {
    let (qa, qb) = (parry_pose(pa), parry_pose(pb));
    match (a.shape().as_support_map(), b.shape().as_support_map()) {
        (Some(ga), Some(gb)) => separation_lower_bound(&qa.inv_mul(&qb), ga, gb),
        _ => parry3d::query::distance(&qa, a.shape(), &qb, b.shape())
            .map_or(0.0, |d| d.distance as f64),
    }
}

/// GJK runs (restarts) of [`separation_lower_bound`].
const GJK_RESTARTS: usize = 6;

/// The distance between two convex shapes (`g2` at `pos12` in `g1`'s frame), never more than
/// the true one. parry3d's GJK (f32) stops early on curved shapes and returns the distance of
/// its last witness points, which can exceed the true distance: between the bundled arm's base
/// and upper-arm cylinders by up to 9.8 mm at 2000 random poses, against a dense sampling of
/// their surfaces. Here GJK is restarted from the last witness direction, and each run's
/// direction `d` (from `g2`'s witness to `g1`'s) gives a certified bound: no point of the
/// Minkowski difference `g1 − g2` lies nearer the origin than `min⟨x, d⟩` over it, one support
/// query. The largest such bound is returned (0 when the shapes touch or overlap): at the same
/// poses it was within 5 µm of the sampled distance at the median, 0.19 mm at the 99th
/// percentile, 2 mm at worst, and never above it.
fn separation_lower_bound(
    pos12: &parry3d::math::Pose,
    g1: &dyn parry3d::shape::SupportMap,
    g2: &dyn parry3d::shape::SupportMap,
) -> f64 {
    use parry3d::query::gjk::{closest_points, CsoPoint, GJKResult, VoronoiSimplex};
    let mut simplex = VoronoiSimplex::new();
    let mut dir = (-pos12.translation)
        .try_normalize()
        .unwrap_or(parry3d::math::Vector::X);
    let mut lower = 0.0f64;
    for _ in 0..GJK_RESTARTS {
        simplex.reset(CsoPoint::from_shapes(pos12, g1, g2, dir));
        match closest_points(pos12, g1, g2, f32::MAX, true, &mut simplex) {
            GJKResult::ClosestPoints(p1, p2, _) => {
                let Some(d) = (p1 - p2).try_normalize() else {
                    return 0.0;
                };
                let bound = CsoPoint::from_shapes(pos12, g1, g2, -d).point.dot(d) as f64;
                lower = lower.max(bound);
                dir = -d;
            }
            _ => return 0.0,
        }
    }
    lower
}

impl SelfCollision {
    /// The pairs of `body`'s shapes to check for `chain`, exempting (module doc) one rigid body,
    /// adjacent bodies, the SRDF's `disabled` pairs, and pairs within `clearance_m` (at least
    /// [`REFERENCE_MARGIN_M`]) at the reference configuration.
    pub fn new(
        body: &ArmBody,
        chain: &Chain,
        disabled: &[DisabledPair],
        clearance_m: f64,
    ) -> SelfCollision {
        let parts = body.parts().to_vec();
        let rigid = rigid_bodies(chain);
        let mut links = Vec::new();
        let at_ref = place(&parts, chain, &reference(chain), &mut links);
        let mut pairs = Vec::new();
        let mut exempt: Vec<ExemptPair> = Vec::new();
        for i in 0..parts.len() {
            for j in i + 1..parts.len() {
                let (a, b) = (&parts[i], &parts[j]);
                let (ba, bb) = (rigid[a.anchor()], rigid[b.anchor()]);
                let reason = if ba == bb {
                    Some(ExemptReason::SameBody)
                } else if ba.abs_diff(bb) == 1 {
                    Some(ExemptReason::Adjacent)
                } else if let Some(d) = disabled.iter().find(|d| d.names(&a.link, &b.link)) {
                    Some(ExemptReason::Srdf(d.reason.clone()))
                } else {
                    let d = distance(a, &at_ref[i], b, &at_ref[j]);
                    if d < clearance_m.max(REFERENCE_MARGIN_M) {
                        Some(ExemptReason::AtReference(d))
                    } else {
                        distance_is_constant(chain, &parts, &links, &at_ref, (i, j))
                            .then_some(ExemptReason::Constant(d))
                    }
                };
                match reason {
                    None => pairs.push((i, j)),
                    Some(reason) => {
                        // a link with several shapes is listed once per link pair and reason
                        let listed = exempt.iter_mut().find(|e| {
                            ((e.link1 == a.link && e.link2 == b.link)
                                || (e.link1 == b.link && e.link2 == a.link))
                                && std::mem::discriminant(&e.reason)
                                    == std::mem::discriminant(&reason)
                        });
                        match listed {
                            Some(e) => {
                                e.shape_pairs += 1;
                                if let (
                                    ExemptReason::AtReference(old) | ExemptReason::Constant(old),
                                    ExemptReason::AtReference(new) | ExemptReason::Constant(new),
                                ) = (&mut e.reason, &reason)
                                {
                                    *old = old.min(*new);
                                }
                            }
                            None => exempt.push(ExemptPair {
                                link1: a.link.clone(),
                                link2: b.link.clone(),
                                reason,
                                shape_pairs: 1,
                                of_shape_pairs: 0,
                            }),
                        }
                    }
                }
            }
        }
        for e in &mut exempt {
            let shapes = |link: &str| parts.iter().filter(|p| p.link == link).count();
            e.of_shape_pairs = if e.link1 == e.link2 {
                let n = shapes(&e.link1);
                n * (n - 1) / 2
            } else {
                shapes(&e.link1) * shapes(&e.link2)
            };
        }
        SelfCollision {
            parts,
            pairs,
            exempt,
        }
    }

    /// The link pairs not checked, and why (one entry per link pair).
    pub fn exempt(&self) -> &[ExemptPair] {
        &self.exempt
    }

    /// How many shape pairs are checked.
    pub fn checked_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// The least distance between the checked pairs at `q`, and its links.
    pub fn clearance(&self, chain: &Chain, q: &[f64]) -> SelfClearance {
        if self.pairs.is_empty() {
            return SelfClearance {
                distance_m: f64::INFINITY,
                links: None,
            };
        }
        let mut links = Vec::with_capacity(chain.joints().len() + 1);
        let poses = place(&self.parts, chain, q, &mut links);
        let balls: Vec<(nalgebra::Point3<f64>, f64)> = self
            .parts
            .iter()
            .zip(&poses)
            .map(|(p, pose)| {
                let (c, r) = p.bounding_ball();
                (pose * c, r)
            })
            .collect();
        let mut bounded: Vec<(f64, usize, usize)> = self
            .pairs
            .iter()
            .map(|&(i, j)| {
                (
                    (balls[i].0 - balls[j].0).norm() - balls[i].1 - balls[j].1,
                    i,
                    j,
                )
            })
            .collect();
        bounded.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut least = f64::INFINITY;
        let mut nearest = (bounded[0].1, bounded[0].2);
        for &(lower, i, j) in &bounded {
            // 1e-5 m: parry3d's f32 distances round
            if lower >= least + 1e-5 {
                break;
            }
            let d = distance(&self.parts[i], &poses[i], &self.parts[j], &poses[j]);
            if d < least {
                least = d;
                nearest = (i, j);
            }
        }
        SelfClearance {
            distance_m: least,
            links: Some((
                self.parts[nearest.0].link.clone(),
                self.parts[nearest.1].link.clone(),
            )),
        }
    }

    /// [`SelfCollision::clearance`]'s distance measuring every checked pair (for checking the
    /// bound).
    pub fn clearance_exhaustive(&self, chain: &Chain, q: &[f64]) -> f64 {
        let mut links = Vec::new();
        let poses = place(&self.parts, chain, q, &mut links);
        self.pairs
            .iter()
            .map(|&(i, j)| distance(&self.parts[i], &poses[i], &self.parts[j], &poses[j]))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::mesh::PackageSearch;
    use crate::robot::RobotModel;

    /// A 3-link planar arm along x, each link a capsule of radius 5 cm around its 0.5 m
    /// segment, joints about z; the third link can fold back over the first.
    const ARM: &str = r#"<robot name="arm">
      <link name="base"/>
      <link name="a"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
        <geometry><capsule radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="b"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
        <geometry><capsule radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="c"><collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
        <geometry><capsule radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="tip"><collision><geometry><sphere radius="0.02"/></geometry></collision></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
        <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="t" type="fixed"><parent link="c"/><child link="tip"/>
        <origin xyz="0.5 0 0"/></joint>
    </robot>"#;

    /// The chain of `robot` up to `tip` and its collision shapes.
    fn chain_and_body(robot: &RobotModel, tip: &str) -> (Chain, ArmBody) {
        let chain = robot.chain(tip).unwrap();
        let body = ArmBody::of(robot, &chain, &PackageSearch::default()).unwrap();
        (chain, body)
    }

    fn arm() -> (Chain, ArmBody) {
        chain_and_body(&RobotModel::from_urdf_str(ARM).unwrap(), "tip")
    }

    /// The bundled UR5e up to its camera.
    fn bundled() -> (Chain, ArmBody) {
        let robot = RobotModel::from_file(std::path::Path::new("robots/ur5e_camera.urdf")).unwrap();
        chain_and_body(&robot, "camera_color_optical_frame")
    }

    #[test]
    fn a_folded_arm_meets_itself_and_a_stretched_one_does_not() {
        let (chain, body) = arm();
        let sc = SelfCollision::new(&body, &chain, &[], 0.01);
        // a–b, b–c adjacent; c–tip one rigid body; b–tip adjacent; a–c and a–tip checked
        assert_eq!(sc.checked_pairs(), 2, "{:?}", sc.exempt());
        let reasons: Vec<(&str, &str, &ExemptReason)> = sc
            .exempt()
            .iter()
            .map(|e| (e.link1.as_str(), e.link2.as_str(), &e.reason))
            .collect();
        assert!(
            reasons.contains(&("a", "b", &ExemptReason::Adjacent)),
            "{reasons:?}"
        );
        assert!(
            reasons.contains(&("c", "tip", &ExemptReason::SameBody)),
            "{reasons:?}"
        );
        // stretched: a's segment is x ∈ [0, 0.5], c's [1, 1.5]: 0.5 between the axes' ends,
        // less both radii
        let d = sc.clearance(&chain, &[0.0, 0.0, 0.0]);
        assert!((d.distance_m - 0.4).abs() < 1e-5, "{d:?}");
        assert_eq!(d.links, Some(("a".into(), "c".into())));
        // b at 90°, c folded back another 90°: c runs from (0.5, 0.5) to (0, 0.5), parallel
        // to a at 0.5 m: 0.4 between the capsules; the tip ball at (0, 0.5) is 0.5 − 0.05 −
        // 0.02 from a's axis end at the origin
        let h = std::f64::consts::FRAC_PI_2;
        let d = sc.clearance(&chain, &[0.0, h, h]);
        // 1e-4: parry3d places the shapes in f32 (rotations by π/2 rounded)
        assert!((d.distance_m - 0.4).abs() < 1e-4, "{d:?}");
        // folded tighter at the elbow (b at 150°, c back another 150°) c crosses a
        let f = 150f64.to_radians();
        let d = sc.clearance(&chain, &[0.0, f, f]);
        assert_eq!(d.distance_m, 0.0, "{d:?}");
        assert_eq!(sc.clearance_exhaustive(&chain, &[0.0, f, f]), 0.0);
    }

    /// A wrist: `a` holds a housing coaxial with j2 (z through x = 0.3); `c`, turned by j3 about
    /// its own x axis, holds a cylinder on that axis from 0.5 to 0.7 m out and a ball off it.
    const WRIST: &str = r#"<robot name="wrist">
      <link name="base"/>
      <link name="a"><collision><origin xyz="0.3 0 0"/>
        <geometry><cylinder radius="0.05" length="0.1"/></geometry></collision></link>
      <link name="b"/>
      <link name="c">
        <collision><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
          <geometry><cylinder radius="0.03" length="0.2"/></geometry></collision>
        <collision><origin xyz="0.1 0.1 0"/><geometry><sphere radius="0.02"/></geometry></collision>
      </link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j3" type="continuous"><parent link="b"/><child link="c"/>
        <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/></joint>
    </robot>"#;

    /// How far [`distance`] on curved shapes may lie below the truth, metres (the bound's 99th
    /// percentile against a dense sampling, test above: 0.19 mm).
    const MEASURE_M: f64 = 2e-4;

    /// Each shape pair's distance at `q` ([`place`], [`distance`]).
    fn pair_distances(body: &ArmBody, chain: &Chain, q: &[f64]) -> Vec<((usize, usize), f64)> {
        let parts = body.parts();
        let placed = place(parts, chain, q, &mut Vec::new());
        let mut out = Vec::new();
        for i in 0..parts.len() {
            for j in i + 1..parts.len() {
                let d = distance(&parts[i], &placed[i], &parts[j], &placed[j]);
                out.push(((i, j), d));
            }
        }
        out
    }

    #[test]
    fn a_pair_each_turned_about_its_own_axis_keeps_its_distance_and_is_not_checked() {
        let (chain, body) = chain_and_body(&RobotModel::from_urdf_str(WRIST).unwrap(), "c");
        let sc = SelfCollision::new(&body, &chain, &[], 0.01);
        // a's housing and c's cylinder: j2 turns c about the housing's axis, j3 about c's own;
        // c's cylinder starts 0.2 m from the housing's axis: 0.2 − 0.05 apart whatever the joints
        let constant: Vec<&ExemptPair> = sc
            .exempt()
            .iter()
            .filter(|e| matches!(e.reason, ExemptReason::Constant(_)))
            .collect();
        assert_eq!(constant.len(), 1, "{:?}", sc.exempt());
        let e = constant[0];
        assert_eq!((e.link1.as_str(), e.link2.as_str()), ("a", "c"));
        assert_eq!((e.shape_pairs, e.of_shape_pairs), (1, 2));
        assert!(matches!(e.reason, ExemptReason::Constant(d) if (d - 0.15).abs() < MEASURE_M));
        // the ball off c's axis is checked, and its distance does change
        assert_eq!(sc.checked_pairs(), 1);
        let mut rng = crate::rng::SplitMix64::new(3);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for _ in 0..200 {
            let q: Vec<f64> = (0..3).map(|_| rng.range(-3.0, 3.0)).collect();
            for ((i, j), d) in pair_distances(&body, &chain, &q) {
                if (i, j) == (0, 1) {
                    // the measure's own accuracy on cylinders (f32 GJK bound, test above)
                    assert!((d - 0.15).abs() < MEASURE_M, "{q:?}: {d}");
                } else if (i, j) == (0, 2) {
                    (lo, hi) = (lo.min(d), hi.max(d));
                    assert_eq!(sc.clearance(&chain, &q).distance_m, d);
                }
            }
        }
        assert!(hi - lo > 0.01, "{lo}–{hi}");
    }

    #[test]
    fn the_pairs_found_constant_on_the_bundled_arm_are_and_the_checked_ones_are_not() {
        let (chain, body) = bundled();
        let sc = SelfCollision::new(&body, &chain, &[], 0.01);
        let constant: usize = sc
            .exempt()
            .iter()
            .filter(|e| matches!(e.reason, ExemptReason::Constant(_)))
            .map(|e| e.shape_pairs)
            .sum();
        // e.g. the wrist 1 link's wrist-2 housing and the flange, 11.6 mm apart
        assert!(sc.exempt().iter().any(|e| e.link1 == "wrist_1_link"
            && e.link2 == "wrist_3_link"
            && matches!(e.reason, ExemptReason::Constant(d) if (d - 0.0116).abs() < 1e-4)
            && (e.shape_pairs, e.of_shape_pairs) == (1, 2)));
        let rigid = rigid_bodies(&chain);
        let parts = body.parts();
        let mut links = Vec::new();
        let at_ref = place(parts, &chain, &reference(&chain), &mut links);
        let mut rng = crate::rng::SplitMix64::new(9);
        let samples: Vec<Vec<((usize, usize), f64)>> = (0..300)
            .map(|_| {
                let q: Vec<f64> = (0..6).map(|_| rng.range(-3.2, 3.2)).collect();
                pair_distances(&body, &chain, &q)
            })
            .collect();
        let mut found = 0;
        for (k, &((i, j), _)) in samples[0].iter().enumerate() {
            let (ba, bb) = (rigid[parts[i].anchor()], rigid[parts[j].anchor()]);
            if ba.abs_diff(bb) <= 1 {
                continue; // one body or adjacent
            }
            let d: Vec<f64> = samples.iter().map(|s| s[k].1).collect();
            let spread = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - d.iter().cloned().fold(f64::INFINITY, f64::min);
            if sc.pairs.contains(&(i, j)) {
                // no checked pair keeps its distance
                assert!(spread > 1e-3, "{i}–{j} checked, spread {spread}");
            } else if d[0] >= REFERENCE_MARGIN_M
                && distance_is_constant(&chain, parts, &links, &at_ref, (i, j))
            {
                // (the shoulder-lift housing, 1 mm from the base's column, is exempt first as
                // within 1 cm at the reference; the f32 bound is unsteady that close)
                assert!(
                    spread < 2.0 * MEASURE_M,
                    "{i}–{j} constant, spread {spread}"
                );
                found += 1;
            }
        }
        assert_eq!(found, constant, "{:?}", sc.exempt());
        assert!(constant >= 1);
    }

    #[test]
    fn srdf_pairs_and_pairs_touching_at_the_reference_are_not_checked() {
        let (chain, body) = arm();
        let disabled = [DisabledPair {
            link1: "c".into(),
            link2: "a".into(),
            reason: "Never".into(),
        }];
        let sc = SelfCollision::new(&body, &chain, &disabled, 0.01);
        assert_eq!(sc.checked_pairs(), 1);
        assert!(sc
            .exempt()
            .iter()
            .any(|e| e.reason == ExemptReason::Srdf("Never".into())));
        // at 0.5 m of required clearance, a–c (0.4 apart stretched) is exempt at the reference
        let sc = SelfCollision::new(&body, &chain, &[], 0.5);
        let at_ref: Vec<&ExemptPair> = sc
            .exempt()
            .iter()
            .filter(|e| matches!(e.reason, ExemptReason::AtReference(_)))
            .collect();
        assert_eq!(at_ref.len(), 1, "{:?}", sc.exempt());
        assert!(matches!(at_ref[0].reason, ExemptReason::AtReference(d) if (d - 0.4).abs() < 1e-5));
        // nothing checked: infinitely clear
        let sc = SelfCollision::new(&body, &chain, &disabled, 10.0);
        assert_eq!(sc.clearance(&chain, &[0.0; 3]).distance_m, f64::INFINITY);
    }

    /// Distance of `p` from the solid cylinder of parry3d's frame (axis y, `half`, `r`).
    fn to_cylinder(p: parry3d::math::Vector, half: f64, r: f64) -> f64 {
        let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
        let dz = (y.abs() - half).max(0.0);
        let dr = ((x * x + z * z).sqrt() - r).max(0.0);
        (dz * dz + dr * dr).sqrt()
    }

    #[test]
    fn the_separation_bound_never_exceeds_a_dense_sampling_and_stays_near_it() {
        use parry3d::math::{Pose, Rotation, Vector};
        use parry3d::shape::Cylinder;
        // the bundled arm's base and upper-arm tube
        let (ha, ra, hb, rb) = (0.06, 0.076, 0.2125, 0.065);
        let (a, b) = (
            Cylinder::new(ha as f32, ra as f32),
            Cylinder::new(hb as f32, rb as f32),
        );
        // side by side, axes parallel 0.2 m apart: 0.2 − 0.076 − 0.065
        let pos = Pose::from_parts(Vector::new(0.2, 0.0, 0.0), Rotation::IDENTITY);
        let d = separation_lower_bound(&pos, &a, &b);
        assert!((d - 0.059).abs() < 1e-5, "{d}");
        let mut rng = crate::rng::SplitMix64::new(1);
        let (mut worst_over, mut under) = (f64::NEG_INFINITY, Vec::new());
        for _ in 0..150 {
            let axis = Vector::new(
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
            )
            .normalize();
            let rot =
                Rotation::from_scaled_axis(axis * rng.range(0.0, std::f64::consts::PI) as f32);
            let t = Vector::new(
                rng.range(-0.4, 0.4) as f32,
                rng.range(-0.4, 0.4) as f32,
                rng.range(-0.4, 0.4) as f32,
            );
            let pos = Pose::from_parts(t, rot);
            let bound = separation_lower_bound(&pos, &a, &b);
            // b's surface every ≤ 1 mm: the least distance of its points from a is ≥ the truth
            let mut sampled = f64::INFINITY;
            let (n, m) = (425, 409);
            for i in 0..m {
                let th = i as f64 / m as f64 * std::f64::consts::TAU;
                for j in 0..=n {
                    let y = -hb + j as f64 * 2.0 * hb / n as f64;
                    let p =
                        pos * Vector::new((rb * th.cos()) as f32, y as f32, (rb * th.sin()) as f32);
                    sampled = sampled.min(to_cylinder(p, ha, ra));
                }
            }
            for y in [-hb, hb] {
                for i in -65..=65 {
                    for j in -65..=65 {
                        let (x, z) = (i as f64 * 1e-3, j as f64 * 1e-3);
                        let k = (rb / (x * x + z * z).sqrt()).min(1.0);
                        let p = pos * Vector::new((k * x) as f32, y as f32, (k * z) as f32);
                        sampled = sampled.min(to_cylinder(p, ha, ra));
                    }
                }
            }
            if sampled > 0.0 {
                worst_over = worst_over.max(bound - sampled);
                under.push(sampled - bound);
            }
        }
        // never above an upper bound of the truth (f32 rounding), and near it: the sampling
        // itself lies up to 0.71 mm above the truth
        assert!(worst_over < 1e-5, "{worst_over}");
        under.sort_by(f64::total_cmp);
        let median = under[under.len() / 2];
        assert!(
            under.len() > 100 && median < 1e-3,
            "{median} of {}",
            under.len()
        );
    }

    #[test]
    fn the_bounded_self_clearance_is_the_least_of_every_pair_of_the_bundled_arm() {
        let (chain, body) = bundled();
        let sc = SelfCollision::new(&body, &chain, &[], 0.01);
        assert!(sc.checked_pairs() > 0);
        // the upper arm's shoulder-lift housing is 1 mm from the base's column at every
        // configuration (it turns about its own axis): exempt, also when the clearance is only
        // measured (0); the upper arm's other 4 cylinders against the base's 2 are checked
        let measured = SelfCollision::new(&body, &chain, &[], 0.0);
        assert_eq!(measured.exempt(), sc.exempt());
        assert_eq!(measured.checked_pairs(), sc.checked_pairs());
        assert!(sc.exempt().iter().any(|e| e.link1 == "base_link_inertia"
            && e.link2 == "upper_arm_link"
            && matches!(e.reason, ExemptReason::AtReference(d) if d < 1e-3)
            && (e.shape_pairs, e.of_shape_pairs) == (1, 10)));
        let mut rng = crate::rng::SplitMix64::new(5);
        let (mut near, mut touching) = (0, 0);
        for _ in 0..2000 {
            let q: Vec<f64> = (0..6).map(|_| rng.range(-3.2, 3.2)).collect();
            let bounded = sc.clearance(&chain, &q).distance_m;
            let every = sc.clearance_exhaustive(&chain, &q);
            assert!(
                (bounded - every).abs() <= 2e-5,
                "{q:?}: {bounded} vs {every}"
            );
            near += usize::from(every < 0.05);
            touching += usize::from(every == 0.0);
        }
        // random configurations fold the arm onto itself often enough to test the bound there
        assert!(
            near >= 20 && touching >= 5,
            "{near} near, {touching} touching"
        );
    }
}
