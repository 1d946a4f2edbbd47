//! The planned next views of `surfmap plan`, read from `views.json`: a JSON array of
//! `{"joint_positions":{name:value}, "camera_pose":{"position":[x,y,z], "quaternion_xyzw":[x,y,z,w]},
//! "expected_gain":g, "visible_surfels":n}`; positions in metres in the map frame, the quaternion is
//! the camera optical frame's orientation in the map frame, gain in nats.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::data::PlannedView;
use crate::error::{Error, Result};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPose {
    position: [f64; 3],
    quaternion_xyzw: [f64; 4],
}

#[derive(Deserialize)]
struct RawView {
    joint_positions: BTreeMap<String, f64>,
    camera_pose: RawPose,
    expected_gain: f64,
    visible_surfels: u64,
}

/// Parse the text of a `views.json`; `path` names the file in errors.
pub fn parse_views(path: &Path, text: &str) -> Result<Vec<PlannedView>> {
    let raw: Vec<RawView> = serde_json::from_str(text).map_err(|e| {
        Error::invalid_file(
            path,
            format!("not a views.json (array of planned views): {e}"),
        )
    })?;
    raw.into_iter()
        .enumerate()
        .map(|(i, v)| {
            let q = v.camera_pose.quaternion_xyzw;
            let finite = v
                .camera_pose
                .position
                .iter()
                .chain(q.iter())
                .all(|x| x.is_finite())
                && v.expected_gain.is_finite()
                && v.joint_positions.values().all(|x| x.is_finite());
            if !finite {
                return Err(Error::invalid_file(
                    path,
                    format!("view {i}: a non-finite number"),
                ));
            }
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(Error::invalid_file(
                    path,
                    format!(
                        "view {i}: quaternion_xyzw has norm {norm:.4}, expected a unit quaternion"
                    ),
                ));
            }
            Ok(PlannedView {
                joint_positions: v.joint_positions,
                camera_position_m: v.camera_pose.position,
                camera_quaternion_xyzw: q,
                expected_gain: v.expected_gain,
                visible_surfels: v.visible_surfels,
            })
        })
        .collect()
}

/// Read a `views.json` file.
pub fn read_views(path: &Path) -> Result<Vec<PlannedView>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_views(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"[{"joint_positions":{"j1":0.5,"j2":-1.0},
        "camera_pose":{"position":[1,2,3],"quaternion_xyzw":[0,0,0,1]},
        "expected_gain":12.5,"visible_surfels":340}]"#;

    #[test]
    fn parses_the_documented_format() {
        let v = parse_views(Path::new("views.json"), GOOD).unwrap();
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].joint_positions["j2"], -1.0);
        assert_eq!(v[0].camera_position_m, [1.0, 2.0, 3.0]);
        assert_eq!(v[0].camera_quaternion_xyzw, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(v[0].expected_gain, 12.5);
        assert_eq!(v[0].visible_surfels, 340);
    }

    #[test]
    fn bad_files_name_the_file() {
        let p = Path::new("plan/views.json");
        for bad in [
            "{}",
            "[{\"joint_positions\":{}}]",
            &GOOD.replace("[0,0,0,1]", "[0,0,0,2]"),
        ] {
            let e = parse_views(p, bad).unwrap_err().to_string();
            assert!(e.starts_with("plan/views.json: "), "{e}");
        }
    }
}
