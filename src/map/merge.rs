//! Merging maps: the merge of maps is the map of all their frames, because a map *is* the sum of
//! its frames' contributions (log-likelihoods and weighted sums add; extremes and the
//! smallest-hash sample sets are order-free). Merging is therefore commutative and associative,
//! equal to fusing every frame into one map (up to floating-point summation order, ~1e-15), and is
//! how fusion scales past one machine: fuse logs or tiles independently, then merge.

use std::collections::HashSet;

use super::{RunInfo, SurfelMap};
use crate::error::{Error, Result};

impl SurfelMap {
    /// Why `other` cannot be merged into `self`, if it cannot (classes, cell size, sample bound,
    /// map frame or fusion rule differ).
    pub fn incompatibility(&self, other: &SurfelMap) -> Option<String> {
        if self.classes != other.classes {
            return Some(format!(
                "its classes {:?} differ from {:?}",
                other.classes, self.classes
            ));
        }
        if self.config.cell_size_m != other.config.cell_size_m {
            return Some(format!(
                "its cell size {} m differs from {} m",
                other.config.cell_size_m, self.config.cell_size_m
            ));
        }
        if self.config.max_samples != other.config.max_samples {
            return Some(format!(
                "it keeps {} samples per surfel, not {}",
                other.config.max_samples, self.config.max_samples
            ));
        }
        if let Some(why) = other
            .recorded_frames()
            .iter()
            .find_map(|f| self.frame_conflict(f))
        {
            return Some(why);
        }
        if self.config.rule != other.config.rule {
            return Some(format!(
                "it was fused with another rule ({:?} vs {:?})",
                other.config.rule, self.config.rule
            ));
        }
        None
    }

    /// Add every frame (and run) of `other`. Nothing changes if the maps are incompatible or
    /// share a frame (which would then count twice).
    pub fn absorb(&mut self, other: SurfelMap) -> Result<()> {
        if let Some(why) = self.incompatibility(&other) {
            return Err(Error::InvalidInput(format!("cannot merge: {why}")));
        }
        let mine: HashSet<_> = self.frames.iter().map(|f| &f.id).collect();
        if let Some(f) = other.frames.iter().find(|f| mine.contains(&f.id)) {
            return Err(Error::InvalidInput(format!(
                "cannot merge: frame {} is in both maps (it would be counted twice)",
                f.id
            )));
        }
        // the frames all or none first (SurfelMap::add_frames): a bad record leaves this map,
        // run counts included, as it was
        self.add_frames(other.frames)?;
        for run in other.runs {
            match self.runs.iter_mut().find(|r| r.source == run.source) {
                Some(r) => merge_run(r, run),
                None => self.runs.push(run),
            }
        }
        Ok(())
    }
}

fn merge_run(into: &mut RunInfo, other: RunInfo) {
    into.frames_used += other.frames_used;
    for (k, v) in other.frames_dropped {
        *into.frames_dropped.entry(k).or_default() += v;
    }
    for (k, v) in other.provenance {
        into.provenance.entry(k).or_insert(v);
    }
}

/// Merge maps into one (the first one's configuration; all must be compatible).
pub fn merge(maps: Vec<SurfelMap>) -> Result<SurfelMap> {
    let mut it = maps.into_iter();
    let mut out = it
        .next()
        .ok_or_else(|| Error::InvalidInput("nothing to merge".into()))?;
    for m in it {
        out.absorb(m)?;
    }
    Ok(out)
}
