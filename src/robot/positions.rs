//! Named joint positions (radians for revolute and continuous joints, metres for prismatic
//! ones): the map type passed to forward and inverse kinematics and carried by synchronised log
//! frames, with the `NAME=VALUE,NAME=VALUE` text form of the command line.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Joint positions by joint name (rad or m).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct JointPositions(BTreeMap<String, f64>);

impl JointPositions {
    /// No joints.
    pub fn new() -> Self {
        JointPositions(BTreeMap::new())
    }

    /// Parse `NAME=VALUE,NAME=VALUE,...` (whitespace around items is ignored).
    pub fn parse(text: &str) -> Result<Self> {
        let mut map = BTreeMap::new();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (name, value) = item.split_once('=').ok_or_else(|| {
                Error::InvalidInput(format!("joint value '{item}' is not NAME=VALUE"))
            })?;
            let name = name.trim();
            let v: f64 = value.trim().parse().map_err(|_| {
                Error::InvalidInput(format!(
                    "joint '{name}': '{}' is not a number",
                    value.trim()
                ))
            })?;
            if !v.is_finite() {
                return Err(Error::InvalidInput(format!(
                    "joint '{name}': value must be finite"
                )));
            }
            if map.insert(name.to_string(), v).is_some() {
                return Err(Error::InvalidInput(format!(
                    "joint '{name}' is given twice"
                )));
            }
        }
        Ok(JointPositions(map))
    }

    /// Build from (name, value) pairs.
    pub fn from_pairs<S: Into<String>>(pairs: impl IntoIterator<Item = (S, f64)>) -> Self {
        JointPositions(pairs.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }

    /// Position of joint `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.get(name).copied()
    }

    /// Set joint `name` to `value`.
    pub fn insert(&mut self, name: impl Into<String>, value: f64) {
        self.0.insert(name.into(), value);
    }

    /// Joint names and values in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> {
        self.0.iter().map(|(k, v)| (k.as_str(), *v))
    }

    /// Joint names in name order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.0.keys().map(String::as_str)
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True when no joint is set.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// `NAME=VALUE,...` with full precision (the inverse of [`JointPositions::parse`]).
    pub fn to_arg_string(&self) -> String {
        self.0
            .iter()
            .map(|(k, v)| format!("{k}={v:?}"))
            .collect::<Vec<_>>()
            .join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_round_trip() {
        let q = JointPositions::parse(" a=1.5, b=-0.25 ,c=3e-3").unwrap();
        assert_eq!(q.get("a"), Some(1.5));
        assert_eq!(q.get("c"), Some(0.003));
        assert_eq!(JointPositions::parse(&q.to_arg_string()).unwrap(), q);
    }

    #[test]
    fn parse_errors_name_the_item() {
        assert!(JointPositions::parse("a=1,b")
            .unwrap_err()
            .to_string()
            .contains("'b'"));
        assert!(JointPositions::parse("a=x")
            .unwrap_err()
            .to_string()
            .contains("'x'"));
        assert!(JointPositions::parse("a=1,a=2")
            .unwrap_err()
            .to_string()
            .contains("twice"));
        assert!(JointPositions::parse("a=nan").is_err());
    }
}
