//! The planned next views shown in the report, read from the `views.json` of `surfmap plan` with
//! the planner's own reader ([`crate::plan::output::read_views`]; format
//! `[{"joint_positions":{name:value}, "camera_pose":{"position":[x,y,z], "quaternion_xyzw":[x,y,z,w]},
//! "expected_gain":g, "visible_surfels":n}, ...]`): positions in metres in the map (URDF root)
//! frame, the quaternion is the camera optical frame's orientation (normalised here), gain in bits.

use std::path::Path;

use super::data::PlannedView;
use crate::error::Result;
use crate::plan::output;

/// The report's form of one planned view (quaternion normalised to unit length).
pub fn from_plan(v: &output::PlannedView) -> PlannedView {
    let q = v.camera_pose.quaternion_xyzw;
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    PlannedView {
        joint_positions: v.joint_positions.clone(),
        camera_position_m: v.camera_pose.position,
        camera_quaternion_xyzw: if norm > 0.0 { q.map(|x| x / norm) } else { q },
        expected_gain: v.expected_gain,
        visible_surfels: v.visible_surfels as u64,
    }
}

/// Read a `views.json` file (errors name the file).
pub fn read_views(path: &Path) -> Result<Vec<PlannedView>> {
    Ok(output::read_views(path)?.iter().map(from_plan).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"[{"joint_positions":{"j1":0.5,"j2":-1.0},
        "camera_pose":{"position":[1,2,3],"quaternion_xyzw":[0,0,0,2]},
        "expected_gain":12.5,"visible_surfels":340}]"#;

    #[test]
    fn reads_the_planner_format() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("views.json");
        std::fs::write(&p, GOOD).unwrap();
        let v = read_views(&p).unwrap();
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].joint_positions["j2"], -1.0);
        assert_eq!(v[0].camera_position_m, [1.0, 2.0, 3.0]);
        assert_eq!(v[0].camera_quaternion_xyzw, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(v[0].expected_gain, 12.5);
        assert_eq!(v[0].visible_surfels, 340);
    }

    #[test]
    fn bad_files_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("views.json");
        for bad in [
            "{}",
            "[{\"joint_positions\":{}}]",
            &GOOD.replace("[0,0,0,2]", "[0,0,0,0]"),
        ] {
            std::fs::write(&p, bad).unwrap();
            let e = read_views(&p).unwrap_err().to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
        }
    }
}
