//! `surfmap plan` keeps the arm's links clear of each other, not only of the structure. On the
//! bridge (`maps/bridge_channel.json`) the unchecked planner (`--self-clearance 0`, seed 3)
//! brings the bundled UR5e's links within 1 cm of each other at a view (and `plan` warns of it); by
//! default (1 cm) every view keeps its links 1 cm apart. The links' self distance is measured
//! here independently of the planner, for the pairs of the URDF's collision cylinders that can
//! meet (links at least two moving joints apart, less the one pair within 1 cm with every joint
//! at 0: the upper arm's shoulder-lift housing against the base's column, 1 mm apart at any
//! configuration, since the housing turns about its own axis): each cylinder placed by FK of
//! its link's own chain, points sampled on its surface every ≤ 1 mm, and their exact distance
//! from the other solid cylinder. The least of these bounds a pair's distance from above, and
//! less the samples' spacing (≤ 0.71 mm) from below. Five pairs keep one distance at every
//! configuration (coaxial housings, [`CONSTANT`]) and are not checked by the planner: they count
//! in the lower bound (every pair keeps 1 cm), not in the upper bound the printed least is
//! compared with. (The camera's box is checked by the
//! planner too, not here: the printed clearance may be less than the cylinders' but never
//! more.)

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use surfmap::plan::output::read_views;
use surfmap::robot::{CollisionGeometry, JointPositions, RobotModel};

const SCENE: &str = "maps/bridge_channel.json";
const URDF: &str = "robots/ur5e_camera.urdf";
/// The arm at home with the wrist folded so that the camera lies against the forearm (clear of
/// the bridge).
const FOLDED: &str = "shoulder_pan_joint=0,shoulder_lift_joint=-1.5708,elbow_joint=1.5708,\
                      wrist_1_joint=1.5708,wrist_2_joint=-3.0,wrist_3_joint=0";
const HOME: &str = "shoulder_pan_joint=0,shoulder_lift_joint=-1.5708,elbow_joint=1.5708,\
                    wrist_1_joint=-1.5708,wrist_2_joint=-1.5708,wrist_3_joint=0";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn plan(dir: &Path, extra: &[&str]) -> std::process::Output {
    // seed 3: unchecked, one of its 8 views brings the forearm within 6 mm of wrist 3 (at seed
    // 1 none of the 8 comes within 1 cm with the fitted cylinders)
    let mut args = vec!["--candidates", "300", "--seed", "3"];
    if !extra.contains(&"--views") {
        args.extend(["--views", "8"]);
    }
    args.extend_from_slice(extra);
    common::plan_on_empty_map(dir, Path::new(URDF), SCENE, &args)
}

/// The rigid body of each link carrying a cylinder (0 = the base, one more per moving joint).
fn body_of(link: &str) -> usize {
    [
        "base_link_inertia",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ]
    .iter()
    .position(|l| *l == link)
    .unwrap_or_else(|| panic!("{link}"))
}

/// Sample spacing on the cylinders' surfaces, metres.
const SPACING_M: f64 = 0.001;

/// A collision cylinder placed by FK: its centre, unit axis, half length and radius, and points
/// on its surface no farther than `delta` from any point of the surface.
struct Placed {
    link: String,
    length: f64,
    centre: Point3<f64>,
    axis: Vector3<f64>,
    half: f64,
    radius: f64,
    surface: Vec<Point3<f64>>,
    delta: f64,
}

impl Placed {
    /// Exact distance of `p` from the solid cylinder (0 inside).
    fn distance(&self, p: &Point3<f64>) -> f64 {
        let v = p - self.centre;
        let t = v.dot(&self.axis);
        let rho = (v - t * self.axis).norm();
        let dz = (t.abs() - self.half).max(0.0);
        let dr = (rho - self.radius).max(0.0);
        (dz * dz + dr * dr).sqrt()
    }
}

fn cylinders(robot: &RobotModel, q: &JointPositions) -> Vec<Placed> {
    robot
        .collisions()
        .iter()
        .filter_map(|c| {
            let CollisionGeometry::Cylinder { radius, length } = c.geometry else {
                assert_eq!(c.link, "camera_link", "{c:?}");
                return None;
            };
            let pose = robot.chain(&c.link).unwrap().forward(q).unwrap() * c.origin;
            let local = |x: f64, y: f64, z: f64| pose * Point3::new(x, y, z);
            let (nz, nt) = (
                (length / SPACING_M).ceil() as usize,
                (std::f64::consts::TAU * radius / SPACING_M).ceil() as usize,
            );
            let (hz, ht) = (length / nz as f64, std::f64::consts::TAU / nt as f64);
            let mut surface = Vec::new();
            // the side: a grid in (angle, height); a point is within half a step of one
            for i in 0..nt {
                let (sin, cos) = (i as f64 * ht).sin_cos();
                for j in 0..=nz {
                    let z = -0.5 * length + j as f64 * hz;
                    surface.push(local(radius * cos, radius * sin, z));
                }
            }
            // the ends: a square grid clamped into the disc (projection onto the disc moves no
            // point of the disc farther away)
            let n = (radius / SPACING_M).ceil() as i64;
            for z in [-0.5 * length, 0.5 * length] {
                for i in -n..=n {
                    for j in -n..=n {
                        let (x, y) = (i as f64 * SPACING_M, j as f64 * SPACING_M);
                        let k = (radius / (x * x + y * y).sqrt()).min(1.0);
                        surface.push(local(k * x, k * y, z));
                    }
                }
            }
            let side = ((0.5 * hz).powi(2) + (0.5 * radius * ht).powi(2)).sqrt();
            let ends = SPACING_M * std::f64::consts::FRAC_1_SQRT_2;
            Some(Placed {
                link: c.link.clone(),
                length,
                centre: local(0.0, 0.0, 0.0),
                axis: (pose * Vector3::z()).normalize(),
                half: 0.5 * length,
                radius,
                surface,
                delta: side.max(ends),
            })
        })
        .collect()
}

/// A cylinder of the bundled URDF: its link and its length, metres.
type Cylinder = (&'static str, f64);

/// The cylinder pairs that keep one distance at every configuration:
/// each joint between the two turns one of them about its own axis (coaxial housings), so the
/// planner does not check them (`src/plan/self_collision.rs`). Their distance is measured here
/// all the same, in the lower bound of [`self_distance`].
const CONSTANT: [(Cylinder, Cylinder); 5] = [
    // the base's foot and the upper arm's shoulder-lift housing: shoulder pan and lift
    (("base_link_inertia", 0.036), ("upper_arm_link", 0.138)),
    // the shoulder's and the forearm's housings of the shoulder lift and the elbow
    (("shoulder_link", 0.077), ("forearm_link", 0.112)),
    // the upper arm's elbow housing and wrist 1's own: elbow, wrist 1
    (("upper_arm_link", 0.152), ("wrist_1_link", 0.114)),
    // the forearm's wrist-1 housing and wrist 2's own: wrist 1, wrist 2
    (("forearm_link", 0.113), ("wrist_2_link", 0.088)),
    // wrist 1's wrist-2 housing and the flange: wrist 2, wrist 3
    (("wrist_1_link", 0.113), ("wrist_3_link", 0.049)),
];

/// Lower and upper bounds of the least distance between the cylinder pairs that can meet (the
/// lower bound over all of them, the upper one over those whose distance changes, less
/// [`CONSTANT`]), and the pair of the upper bound. A pair's distance is that of some point of one surface from
/// the other solid: at most the least over the samples, and, the distance being 1-Lipschitz, at
/// least that less the samples' spacing bound `delta`.
fn self_distance(robot: &RobotModel, q: &JointPositions) -> (f64, f64, String) {
    let cyl = cylinders(robot, q);
    assert_eq!(cyl.len(), 19, "the bundled URDF's arm cylinders");
    let (mut lower, mut upper) = (f64::INFINITY, f64::INFINITY);
    let (mut pairs, mut constants) = (0, 0);
    let mut nearest = String::new();
    for (i, a) in cyl.iter().enumerate() {
        for b in &cyl[i + 1..] {
            let (ba, bb) = (body_of(&a.link), body_of(&b.link));
            // the upper arm's shoulder-lift housing (138 mm long) and the base's column (101 mm)
            let is = |s: &Placed, link: &str, length: f64| {
                s.link == link && (s.length - length).abs() < 1e-9
            };
            let reference = |s: &Placed, t: &Placed| {
                is(s, "upper_arm_link", 0.138) && is(t, "base_link_inertia", 0.101)
            };
            let exempt = ba.abs_diff(bb) < 2 || reference(a, b) || reference(b, a);
            if exempt {
                continue;
            }
            pairs += 1;
            let constant = CONSTANT.iter().any(|&((l1, n1), (l2, n2))| {
                (is(a, l1, n1) && is(b, l2, n2)) || (is(b, l1, n1) && is(a, l2, n2))
            });
            constants += usize::from(constant);
            let d = a
                .surface
                .iter()
                .map(|p| b.distance(p))
                .fold(f64::INFINITY, f64::min);
            if d < upper && !constant {
                upper = d;
                nearest = format!("{} ({} m) – {} ({} m)", a.link, a.length, b.link, b.length);
            }
            lower = lower.min(d - a.delta);
        }
    }
    // at least two joints apart (cylinders per link: base 2, shoulder 2, upper arm 5, forearm 5,
    // wrists 2, 2, 1): the base's with 15, the shoulder's with 10, the upper arm's with 5, the
    // forearm's with 3, wrist 1's with 1 (92), less the 1 within 1 cm at 0
    assert_eq!((pairs, constants), (91, CONSTANT.len()));
    (lower.max(0.0), upper, nearest)
}

/// Per view of `dir/views.json`: the bounds measured here, and what `plan` printed
/// ("view  k: ..., D m from each other (a–b)").
fn view_self_distances(dir: &Path, stdout: &str) -> Vec<(f64, f64, f64, String, String)> {
    let robot = RobotModel::from_file(&root().join(URDF)).unwrap();
    let printed: Vec<(f64, String)> = stdout
        .lines()
        .filter(|l| l.starts_with("view "))
        .map(|l| {
            let (before, after) = l.split_once(" m from each other (").expect(l);
            (
                before.rsplit(' ').next().unwrap().parse().unwrap(),
                after.trim_end_matches(')').to_string(),
            )
        })
        .collect();
    let views = read_views(&dir.join("views.json")).unwrap();
    assert_eq!(printed.len(), views.len(), "{stdout}");
    views
        .iter()
        .zip(printed)
        .map(|(v, (p, links))| {
            let q = JointPositions::from_pairs(v.joint_positions.clone());
            let (lo, hi, pair) = self_distance(&robot, &q);
            (lo, hi, p, links, pair)
        })
        .collect()
}

#[test]
fn views_keep_the_arms_links_apart_where_the_unchecked_planner_folds_them_together() {
    let free = tempfile::tempdir().unwrap();
    // unchecked: measured, not enforced (and warned about)
    let out = plan(free.path(), &["--self-clearance", "0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let unchecked = view_self_distances(free.path(), &String::from_utf8_lossy(&out.stdout));
    let near: Vec<usize> = (0..unchecked.len())
        .filter(|&i| unchecked[i].1 < 0.01)
        .collect();
    assert!(
        !near.is_empty(),
        "the unchecked planner must fold some view's links within 1 cm: {unchecked:?}"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    for i in near {
        assert!(
            err.contains(&format!("warning: view {}: links", i + 1)),
            "view {} is not warned about: {err}",
            i + 1
        );
    }

    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("views.mcap");
    // the default: 1 cm
    let out = plan(
        dir.path(),
        &["--mcap", mcap.to_str().unwrap(), "--start-joints", HOME],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let checked = view_self_distances(dir.path(), &stdout);
    assert_eq!(checked.len(), 8);
    for (i, (lo, hi, reported, printed, pair)) in checked.iter().enumerate() {
        let (lo, hi, reported) = (*lo, *hi, *reported);
        // the camera's box may be nearer than any cylinder pair: bounded from below only when
        // the printed nearest pair is two cylinders (parry3d's f32, printed to 0.1 mm)
        assert!(
            reported >= 0.01 && reported <= hi + 1e-4,
            "view {}: reported {reported} m ({printed}), cylinders {lo}..{hi} m ({pair})",
            i + 1
        );
        assert!(
            lo >= 0.01 - 1e-3,
            "view {}: the cylinders may come within {lo} m ({pair})",
            i + 1
        );
        if !printed.contains("camera_link") {
            assert!(
                reported >= lo - 1e-4,
                "view {}: reported {reported} m ({printed}), cylinders from {lo} m ({pair})",
                i + 1
            );
        }
    }
    // the route's moves keep them apart too, and plan says how far
    let summary = stdout
        .lines()
        .find(|l| l.starts_with("wrote ") && l.contains("waypoints"))
        .expect(&stdout);
    let (before, _) = summary.split_once(" m from each other").expect(summary);
    let along: f64 = before.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(along >= 0.01, "{summary}");
}

#[test]
fn a_folded_start_fails_with_one_line_unless_the_srdf_disables_the_pair() {
    let robot = RobotModel::from_file(&root().join(URDF)).unwrap();
    let (lo, _, _) = self_distance(&robot, &JointPositions::parse(FOLDED).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("views.mcap");
    let args = [
        "--views",
        "2",
        "--self-clearance",
        "0.01",
        "--mcap",
        mcap.to_str().unwrap(),
    ];
    let out = plan(
        dir.path(),
        &[&args[..], &["--start-joints", FOLDED]].concat(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err} (cylinders {lo} m apart)");
    let last = err.trim().lines().last().unwrap_or("");
    assert!(
        last.contains("--start-joints") && last.contains("from each other"),
        "{err}"
    );
    assert!(!mcap.exists() && !dir.path().join("views.json").exists());

    // an SRDF that disables the camera and wrist 3 against the forearm (and the camera against
    // wrist 1) lets it start there
    let srdf = dir.path().join("ur5e.srdf");
    std::fs::write(
        &srdf,
        r#"<?xml version="1.0"?>
<robot name="ur5e_camera">
  <disable_collisions link1="forearm_link" link2="camera_link" reason="User"/>
  <disable_collisions link1="camera_link" link2="wrist_1_link" reason="User"/>
  <disable_collisions link1="wrist_3_link" link2="forearm_link" reason="User"/>
</robot>"#,
    )
    .unwrap();
    let out = plan(
        dir.path(),
        &[
            &args[..],
            &["--start-joints", FOLDED, "--srdf", srdf.to_str().unwrap()],
        ]
        .concat(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(mcap.exists());
}

#[test]
fn a_bad_srdf_or_self_clearance_fails_with_one_line_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("not_xml.srdf", "<robot><a></b></robot>", "not XML"),
        (
            "other_robot.srdf",
            r#"<robot name="x"><disable_collisions link1="forearm_link" link2="gripper" reason="Never"/></robot>"#,
            "'gripper'",
        ),
        (
            "macro.srdf",
            r#"<robot name="x"><disable_collisions link1="${prefix}forearm_link" link2="camera_link"/></robot>"#,
            "xacro",
        ),
        ("urdf.srdf", "<urdf/>", "not an SRDF"),
    ];
    for (name, text, what) in cases {
        let srdf = dir.path().join(name);
        std::fs::write(&srdf, text).unwrap();
        let out = plan(
            dir.path(),
            &["--views", "2", "--srdf", srdf.to_str().unwrap()],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        let last = err.trim().lines().last().unwrap();
        assert!(last.contains(name) && last.contains(what), "{name}: {err}");
        assert!(!dir.path().join("views.json").exists());
    }
    let out = plan(
        dir.path(),
        &["--views", "2", "--srdf", "/nonexistent/robot.srdf"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/robot.srdf"));
    for bad in ["-0.01", "nan"] {
        let out = plan(dir.path(), &[&format!("--self-clearance={bad}")]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err
            .trim()
            .lines()
            .last()
            .unwrap()
            .contains("--self-clearance"));
        assert!(!dir.path().join("views.json").exists());
    }
}
