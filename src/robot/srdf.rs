//! The link pairs a robot's SRDF (MoveIt's Semantic Robot Description Format,
//! <https://moveit.picknik.ai/main/doc/examples/urdf_srdf/urdf_srdf_tutorial.html>) exempts from
//! self-collision checks: its `<disable_collisions link1="…" link2="…" reason="…"/>` elements
//! (reasons such as `Adjacent`, `Never`, `Default`, `Always`, as MoveIt's setup assistant writes
//! them). Only these elements are read; groups, end effectors and virtual joints are not needed
//! here. The file must be plain SRDF: a `.srdf.xacro` macro (link names with `${…}` or `$(…)`)
//! has to be expanded with xacro first. Link names are checked against the URDF.

use std::path::Path;

use quick_xml::events::Event;

use super::RobotModel;
use crate::error::{Error, Result};

/// One `<disable_collisions>` element: two links and the reason given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DisabledPair {
    /// First link.
    pub link1: String,
    /// Second link.
    pub link2: String,
    /// The SRDF's `reason` attribute (empty when not given).
    pub reason: String,
}

impl DisabledPair {
    /// True if this pair names `a` and `b`, in either order.
    pub fn names(&self, a: &str, b: &str) -> bool {
        (self.link1 == a && self.link2 == b) || (self.link1 == b && self.link2 == a)
    }
}

/// Read the disabled pairs of the SRDF at `path`, checking that every link is one of `robot`'s.
/// Errors name the file: not readable, not XML, no `<robot>` root, a `<disable_collisions>`
/// without both links, an unexpanded xacro name, or a link the URDF does not have.
pub fn read_disabled_pairs(path: &Path, robot: &RobotModel) -> Result<Vec<DisabledPair>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let pairs = parse_disabled_pairs(&text).map_err(|m| Error::invalid_file(path, m))?;
    for p in &pairs {
        for link in [&p.link1, &p.link2] {
            if !robot.has_link(link) {
                return Err(Error::invalid_file(
                    path,
                    format!(
                        "<disable_collisions> names link '{link}', which the URDF '{}' does not \
                         have (an SRDF for another robot?)",
                        robot.name
                    ),
                ));
            }
        }
    }
    Ok(pairs)
}

/// The `<disable_collisions>` elements of an SRDF document; `Err(message)` on malformed input.
pub fn parse_disabled_pairs(text: &str) -> std::result::Result<Vec<DisabledPair>, String> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut pairs = Vec::new();
    let mut depth = 0usize;
    let mut saw_robot = false;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format!("not XML: {e} (at byte {})", reader.error_position()))?;
        let (element, opens) = match &event {
            Event::Start(e) => (Some(e.clone()), true),
            Event::Empty(e) => (Some(e.clone()), false),
            Event::End(_) => {
                depth = depth.saturating_sub(1);
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        if let Some(e) = element {
            let name = e.name();
            if depth == 0 {
                if name.as_ref() != b"robot" {
                    return Err(format!(
                        "not an SRDF: the root element is <{}>, not <robot>",
                        String::from_utf8_lossy(name.as_ref())
                    ));
                }
                saw_robot = true;
            } else if name.as_ref() == b"disable_collisions" {
                let attr = |key: &str| -> std::result::Result<Option<String>, String> {
                    match e.try_get_attribute(key) {
                        Ok(Some(a)) => a
                            .unescape_value()
                            .map(|v| Some(v.into_owned()))
                            .map_err(|err| format!("<disable_collisions> {key}: {err}")),
                        Ok(None) => Ok(None),
                        Err(err) => Err(format!("<disable_collisions>: {err}")),
                    }
                };
                let (Some(link1), Some(link2)) = (attr("link1")?, attr("link2")?) else {
                    return Err("a <disable_collisions> element lacks link1 or link2".into());
                };
                for link in [&link1, &link2] {
                    if link.contains("${") || link.contains("$(") {
                        return Err(format!(
                            "link name '{link}' is a xacro expression: expand the file with \
                             xacro first (xacro robot.srdf.xacro > robot.srdf)"
                        ));
                    }
                }
                pairs.push(DisabledPair {
                    link1,
                    link2,
                    reason: attr("reason")?.unwrap_or_default(),
                });
            }
            if opens {
                depth += 1;
            }
        }
    }
    if !saw_robot {
        return Err("not an SRDF: no <robot> element".into());
    }
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_disabled_pairs_as_moveit_writes_them() {
        let srdf = r#"<?xml version="1.0" encoding="UTF-8"?>
        <robot name="ur5e">
          <group name="ur_manipulator"><chain base_link="base_link" tip_link="tool0"/></group>
          <disable_collisions link1="base_link_inertia" link2="shoulder_link" reason="Adjacent"/>
          <disable_collisions link1="tool0" link2="wrist_1_link" reason="Never"></disable_collisions>
          <disable_collisions link1="wrist_1_link" link2="wrist_3_link"/>
        </robot>"#;
        let pairs = parse_disabled_pairs(srdf).unwrap();
        assert_eq!(pairs.len(), 3);
        assert_eq!(pairs[0].reason, "Adjacent");
        assert!(pairs[1].names("wrist_1_link", "tool0"));
        assert!(!pairs[1].names("wrist_1_link", "wrist_1_link"));
        assert_eq!(pairs[2].reason, "");
    }

    #[test]
    fn malformed_srdf_is_refused_with_what_is_wrong() {
        let e = parse_disabled_pairs("<robot><disable_collisions link1=\"a\"/></robot>");
        assert!(e.unwrap_err().contains("lacks link1 or link2"));
        let e = parse_disabled_pairs(
            "<robot><disable_collisions link1=\"${prefix}a\" link2=\"b\"/></robot>",
        );
        assert!(e.unwrap_err().contains("xacro"));
        let e = parse_disabled_pairs("<urdf/>");
        assert!(e.unwrap_err().contains("root element is <urdf>"));
        let e = parse_disabled_pairs("");
        assert!(e.unwrap_err().contains("no <robot>"));
        let e = parse_disabled_pairs("<robot><a></b></robot>");
        assert!(e.unwrap_err().contains("not XML"));
    }
}
