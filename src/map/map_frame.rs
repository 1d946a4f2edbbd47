//! The frame a map's positions are in: the URDF root link, or the tf world frame of
//! `fuse --world-frame`. `fuse` records it in each run's provenance under [`MAP_FRAME_KEY`], so
//! that maps fused in different frames are not merged (their coordinates would not match) and
//! exports can say which frame their points are in. Maps written before it was recorded have
//! no such key; they merge with any map.

use super::SurfelMap;

/// The run provenance key of the map's frame.
pub const MAP_FRAME_KEY: &str = "map_frame";

impl SurfelMap {
    /// The distinct frames the map's runs recorded, sorted (empty for maps fused before the
    /// frame was recorded).
    pub fn recorded_frames(&self) -> Vec<&str> {
        let mut frames: Vec<&str> = self
            .runs()
            .iter()
            .filter_map(|r| r.provenance.get(MAP_FRAME_KEY).map(String::as_str))
            .collect();
        frames.sort_unstable();
        frames.dedup();
        frames
    }

    /// Why frames fused in `frame` do not belong in this map, if they do not.
    pub fn frame_conflict(&self, frame: &str) -> Option<String> {
        let mine = self.recorded_frames();
        (!mine.is_empty() && mine != [frame]).then(|| {
            format!(
                "it was fused in frame '{frame}', this map in '{}'",
                mine.join("', '")
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{MapConfig, RunInfo};

    fn map_in(frames: &[&str]) -> SurfelMap {
        let mut m = SurfelMap::new(MapConfig::default(), vec!["a".into(), "b".into()]).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let mut info = RunInfo {
                source: format!("run{i}"),
                ..Default::default()
            };
            info.provenance.insert(MAP_FRAME_KEY.into(), f.to_string());
            m.set_run_info(info);
        }
        m
    }

    #[test]
    fn frames_conflict_only_when_both_are_known_and_differ() {
        assert_eq!(map_in(&[]).recorded_frames(), Vec::<&str>::new());
        assert!(map_in(&[]).frame_conflict("world").is_none());
        assert!(map_in(&["base_link", "base_link"])
            .frame_conflict("base_link")
            .is_none());
        assert!(map_in(&["base_link"]).frame_conflict("world").is_some());
        assert_eq!(
            map_in(&["world", "base_link"]).recorded_frames(),
            vec!["base_link", "world"]
        );
    }
}
