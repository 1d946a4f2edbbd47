//! Following a recording in progress (`surfmap fuse --follow`): while `ros2 bag record` is still
//! writing the log, its file is a log cut at its last flushed bytes ([`crate::log::truncation`]).
//! Every `poll` the follower looks at the size of the log's files; when they grew, it reads the
//! log as a cut log ([`crate::log::TruncatedLog::UseCompleteMessages`]) through a
//! [`GrowingLog`], which goes on from the last whole record the previous read passed (and
//! whose second pass starts at the first record holding an image it needs): a read costs the
//! new bytes plus copying and sorting pass one's small per-message state, not the file (the
//! follower used to read the whole log again, both passes, every time: 2.92 s a read at 1000
//! frames of 640×480, now 17 ms; benches/follow_read.rs). It then plans the log's frames
//! ([`InspectionLog::synchronise`], all of them: a few ms at 1000 frames) and
//! fuses the colour images whose fate is decided — those before the first image the cut could
//! still change ([`DropReason::Truncated`]), which are a prefix in stamp order of the finished
//! log's images, with the same frames — after the ones fused already ([`fuse_plan`]). The
//! frame records are added in stamp order, so the map at the end is the map [`fuse_log`] makes
//! of the finished log (the same frames, surfels and beliefs; the run's provenance differs only
//! in its time stamp). A bag folder between two split files (whole, no `metadata.yaml` yet)
//! decides nothing: its cut horizon is not known; a log whose (last) file has fewer bytes than
//! the MCAP magic is not read yet. The map is handed out as a snapshot after a
//! read brings the frames fused since the last snapshot to `snapshot_every`. Following ends
//! when the log is closed (the MCAP footer is there; for a bag folder also its
//! `metadata.yaml`), or when its files have not grown for `idle_timeout`: the log is then
//! fused as the cut log it is, as `--allow-truncated` fuses it (the images the cut left
//! incomplete dropped as `truncated`).
//!
//! A split does not close a bag folder: rosbag2 writes `metadata.yaml` only when the recording
//! ends. In ros2/rosbag2's `rosbag2_cpp/src/rosbag2_cpp/writers/sequential_writer.cpp` (read at
//! 77662e59, code of the Humble era, at 016c042, later than Iron's `recv_timestamp`, and a Rolling
//! version after PR #2265) `metadata_io_->write_metadata` is called from `close` alone; a split
//! (`switch_to_next_storage`) only hands the metadata to the MCAP files
//! (`storage_->update_metadata`), and opens the next file before the previous one is closed — that
//! file is empty on disk until then (the mcap C++ writer's magic and header wait in stdio's buffer:
//! `FileWriter`, foxglove/mcap `cpp/mcap/include/mcap/writer.inl`), and a last file without its
//! magic is not read (`readable`). At the end, up to 016c042 `close` writes `metadata.yaml` before
//! it closes the last file (whose last chunk and footer come after it); the Rolling version closes
//! the file first. Either way "closed" needs both, the footer and the metadata.
//! `tests/fuse_follow.rs` replays the split and the older close.
//!
//! The recorder may delete a bag's oldest files while it records: `ros2 bag record
//! --max-bag-files N` (ros2/rosbag2 PR #2218, Rolling; not in the versions at 77662e59 and
//! 016c042, whose `--max-recording-size`/`-duration` stop the recording instead) deletes them
//! in `switch_to_next_storage` (`delete_oldest_files_if_needed`), once the next file is open
//! and the previous one closed, until N files are left, and leaves them out of the
//! `metadata.yaml` written at the end. A deleted file changes the folder's list of files, so
//! the next read starts again from the start of the files that are left ([`GrowingLog`]), and
//! the frames after the last decided one are fused from them; what the map fused of a deleted file stays in it (more than a plain
//! `fuse` of the bag as it is left gives). A file deleted while a read or a batch's second pass
//! reads it is no error: the batch leaves the map as it was ([`fuse_plan`]) and the files left
//! are read at the next look. The deleted files are reported ([`FollowReport::deleted_files`]).
//! A frame's [`FrameReport::index`] counts the frames planned over the whole run, those of the
//! deleted files among them (the plan of the files that are left numbers its frames from 0
//! again): no index is reported twice.
//!
//! A bag recorded with `ros2 bag record --compression-mode file` is not followed: rosbag2's
//! `SequentialCompressionWriter` (`rosbag2_compression/src/rosbag2_compression/
//! sequential_compression_writer.cpp`, read at 028f859) hands each file it closes at a split
//! to a compression thread, which writes `X.mcap.zstd` (one zstd frame of the whole file,
//! `ZstdCompressor::compress_uri`) and then removes `X.mcap`; at the end it compresses the last
//! file too and only then writes `metadata.yaml` (`compression_mode: FILE`, the `.zstd` names).
//! The follower would have taken each removed file for one the recorder deleted and gone on
//! without it (the frames it had not read yet lost), to fail only at `metadata.yaml`; it fails
//! instead at the first look that sees a `.mcap.zstd` split, with an error naming it.
//!
//! [`fuse_log`]: super::fuse::fuse_log

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::fuse::{
    check_map, fuse_plan, no_usable_frame, sync_options, FrameReport, FuseInputs, FuseOptions,
    FuseReport, FuseRun, PlanFused,
};
use super::SurfelMap;
use crate::error::{Error, Result};
use crate::log::{DropReason, GrowingLog, InspectionLog, SyncPlan};

/// How to follow a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct FollowOptions {
    /// Time between two looks at the log's size.
    pub poll: Duration,
    /// Hand out a snapshot of the map once this many frames were fused since the last one
    /// (≥ 1).
    pub snapshot_every: usize,
    /// End when the log has not grown for this long (it is then fused as a cut log); also the
    /// time the log has to appear.
    pub idle_timeout: Duration,
}

/// What following a recording did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FollowReport {
    /// What was fused, as [`fuse_log`](super::fuse::fuse_log) reports it (`truncated`: where
    /// the log was cut when following ended on the idle timeout).
    #[serde(flatten)]
    pub fuse: FuseReport,
    /// Times the log was read because it had grown.
    pub reads: usize,
    /// Bytes of the log's files the reads took, in all: each whole record once, and at each
    /// read the record the file ended in ([`GrowingLog`]).
    pub pass_one_bytes: u64,
    /// Bytes the second passes read for the images of the frames the reads decided, in all.
    pub pass_two_bytes: u64,
    /// Snapshots handed out before the end.
    pub snapshots: usize,
    /// The log was closed when following ended; false after the idle timeout.
    pub closed: bool,
    /// Files of the bag folder that were deleted while it was followed (their names, in the
    /// order they were missed; absent from the JSON when none): what the map fused of them
    /// stays in it, though the bag no longer holds it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub deleted_files: Vec<String>,
}

/// The files of a bag folder seen while following it, to tell the files the recorder deleted
/// (rosbag2's `--max-bag-files`, see the module documentation) from a log that is wrong.
#[derive(Default)]
struct SeenFiles {
    /// Every file listed so far and not deleted.
    known: Vec<PathBuf>,
    /// The names of those deleted, in the order they were missed.
    deleted: Vec<String>,
}

impl SeenFiles {
    /// Note the files of the bag folder at `path` now (nothing for a single file, or a folder
    /// that cannot be listed), and those deleted since the last look.
    fn look(&mut self, path: &Path) {
        self.note_deleted();
        if !path.is_dir() {
            return;
        }
        for f in crate::log::bag::log_files(path).unwrap_or_default() {
            if !self.known.contains(&f) {
                self.known.push(f);
            }
        }
    }

    /// Note the known files that are gone; true if there were any.
    fn note_deleted(&mut self) -> bool {
        let (kept, gone): (Vec<PathBuf>, Vec<PathBuf>) = std::mem::take(&mut self.known)
            .into_iter()
            .partition(|f| f.is_file());
        self.known = kept;
        for f in &gone {
            let name = f.file_name().map_or_else(
                || f.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            self.deleted.push(name);
        }
        !gone.is_empty()
    }
}

/// Size of the log's files (and whether a bag folder has its metadata), to see it grow. Fails
/// once a bag folder holds a split compressed file by file, which is not read
/// ([`crate::log::bag::file_compressed_split`]).
fn log_state(path: &Path) -> Result<(u64, bool)> {
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    if !path.is_dir() {
        return Ok((size(path), false));
    }
    let (mut total, mut others) = (0, Vec::new());
    if let Ok(entries) = std::fs::read_dir(path) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".mcap") {
                total += size(&e.path());
            } else {
                others.push(name);
            }
        }
    }
    if let Some(e) = crate::log::bag::file_compressed_split(path, &others) {
        return Err(e);
    }
    Ok((total, path.join("metadata.yaml").is_file()))
}

/// True once the log can be read: its file (for a bag folder, the last of its files) has at
/// least the 8 bytes of the MCAP magic. A recording that has not started yet (no file, a folder
/// without MCAP files) or has just opened its next split file is not read yet; a folder whose
/// `metadata.yaml` is wrong is, to report it.
fn readable(path: &Path) -> bool {
    let started = |f: &Path| std::fs::metadata(f).is_ok_and(|m| m.len() >= 8);
    if !path.is_dir() {
        return started(path);
    }
    match crate::log::bag::log_files(path) {
        Ok(files) => files.last().is_some_and(|f| started(f)),
        Err(_) => path.join("metadata.yaml").is_file(),
    }
}

/// The images of `plan` decided after `decided_until_ns`: those before the first image the
/// cut may still change (all of them when `last`), as a plan of their own; and the stamp of
/// the last decided image.
fn decided(plan: &SyncPlan, decided_until_ns: Option<i64>, last: bool) -> (SyncPlan, Option<i64>) {
    let cutoff = if last {
        i64::MAX
    } else {
        plan.dropped
            .iter()
            .filter(|d| matches!(d.reason, DropReason::Truncated { .. }))
            .map(|d| d.stamp_ns)
            .min()
            .unwrap_or(i64::MAX)
    };
    let new = |t: i64| decided_until_ns.is_none_or(|u| t > u) && (last || t < cutoff);
    let batch = SyncPlan {
        frames: plan
            .frames
            .iter()
            .filter(|f| new(f.stamp_ns))
            .cloned()
            .collect(),
        dropped: plan
            .dropped
            .iter()
            .filter(|d| new(d.stamp_ns))
            .cloned()
            .collect(),
    };
    let until = batch
        .frames
        .iter()
        .map(|f| f.stamp_ns)
        .chain(batch.dropped.iter().map(|d| d.stamp_ns))
        .max()
        .or(decided_until_ns);
    (batch, until)
}

/// Fuse `batch` of `log` into `map` and add it to `fused`; `planned` counts the frames planned
/// so far, in all the batches, and the batch's frames are numbered on from there
/// ([`FrameReport::index`]: their plan's index starts again at 0 once a deleted file changed the
/// log). The frames fused, or 0 for an empty batch.
#[allow(clippy::too_many_arguments)]
fn fuse_batch(
    map: &mut SurfelMap,
    path: &Path,
    log: &InspectionLog,
    mut batch: SyncPlan,
    run: &FuseRun,
    inputs: &FuseInputs<'_>,
    fused: &mut PlanFused,
    planned: &mut usize,
    on_frame: &mut (impl FnMut(&FrameReport, usize) + Send),
) -> Result<usize> {
    if batch.frames.is_empty() && batch.dropped.is_empty() {
        return Ok(0);
    }
    let before = *planned;
    for (k, f) in batch.frames.iter_mut().enumerate() {
        f.index = before + k;
    }
    let r = fuse_plan(map, path, log, &batch, run, inputs, |f, n| {
        on_frame(f, before + n)
    })?;
    *planned += batch.frames.len();
    let frames_used = r.frames_used;
    fused.add(r);
    Ok(frames_used)
}

/// Follow the recording at `path` (a file or a bag folder) into `map` (see the module
/// documentation). `snapshot(map, frames)` is called with the map and the frames fused so far
/// every `follow.snapshot_every` fused frames while the log is not closed (not at the end: the
/// caller has the final map), `on_frame(report, planned)` after each fused frame, `planned`
/// being the frames planned so far. Fails when the log does not appear within the idle
/// timeout, when it cannot be read, when the model's classes or the frame are not the map's,
/// or when no frame could be fused; on an error, `map` holds the frames fused before it.
pub fn follow_log(
    map: &mut SurfelMap,
    path: &Path,
    inputs: &FuseInputs<'_>,
    options: &FuseOptions,
    follow: &FollowOptions,
    mut snapshot: impl FnMut(&SurfelMap, usize) -> Result<()>,
    mut on_frame: impl FnMut(&FrameReport, usize) + Send,
) -> Result<FollowReport> {
    let start = Instant::now();
    if follow.snapshot_every == 0 {
        return Err(Error::InvalidInput(
            "snapshot_every must be at least 1 frame".into(),
        ));
    }
    let run = FuseRun::new(path, inputs, options);
    check_map(map, path, inputs, &run)?;
    let chain = inputs.robot.chain(inputs.camera_frame)?;
    let sync = sync_options(&chain, options);
    // what the run's provenance says of a cut before: fusing a closed log keeps it
    let truncated_before = map
        .runs()
        .iter()
        .find(|r| r.source == run.name)
        .and_then(|r| r.provenance.get("truncated").cloned());
    let mut fused = PlanFused::default();
    let (mut reads, mut snapshots, mut closed) = (0, 0, false);
    let mut seen: Option<(u64, bool)> = None;
    // the log grew since it was last read
    let mut unread = false;
    let mut last_growth = Instant::now();
    let mut decided_until: Option<i64> = None;
    let mut since_snapshot = 0;
    let mut last_read: Option<(InspectionLog, SyncPlan)> = None;
    let mut last_error: Option<Error> = None;
    let mut growing = GrowingLog::new(path, &options.topics);
    let mut files = SeenFiles::default();
    // the frames planned so far, in all the batches
    let mut planned = 0;
    let mut fuse =
        |map: &mut SurfelMap, log: &InspectionLog, batch: SyncPlan, fused: &mut PlanFused| {
            fuse_batch(
                map,
                path,
                log,
                batch,
                &run,
                inputs,
                fused,
                &mut planned,
                &mut on_frame,
            )
        };
    loop {
        let state = log_state(path)?;
        if seen != Some(state) {
            seen = Some(state);
            last_growth = Instant::now();
            unread = true;
        }
        if unread && readable(path) {
            unread = false;
            files.look(path);
            let log = match growing.read() {
                Ok(log) => log,
                // a file deleted while it was read: read what is left at the next look
                Err(_) if files.note_deleted() => {
                    unread = true;
                    std::thread::sleep(follow.poll);
                    continue;
                }
                Err(e) => return Err(e),
            };
            reads += 1;
            closed = log.truncated.is_none() && (!path.is_dir() || state.1);
            match log.synchronise(&sync) {
                Ok(plan) => {
                    last_error = None;
                    // a whole bag folder not closed is between two files: nothing is decided
                    if log.truncated.is_some() || closed {
                        let (batch, until) = decided(&plan, decided_until, closed);
                        match fuse(map, &log, batch, &mut fused) {
                            Ok(n) => {
                                decided_until = until;
                                since_snapshot += n;
                            }
                            // the images of a deleted file: the map is as it was; the next
                            // read plans the frames of the files that are left
                            Err(_) if files.note_deleted() => {
                                unread = true;
                                closed = false;
                                std::thread::sleep(follow.poll);
                                continue;
                            }
                            Err(e) => return Err(e),
                        }
                        if !closed && since_snapshot >= follow.snapshot_every {
                            snapshot(map, fused.frames.len())?;
                            snapshots += 1;
                            since_snapshot = 0;
                        }
                    }
                    last_read = Some((log, plan));
                }
                // a recording without colour or depth images (or joints) yet
                Err(e) if !closed => last_error = Some(e),
                Err(e) => return Err(e),
            }
            if closed {
                break;
            }
        }
        if last_growth.elapsed() >= follow.idle_timeout {
            break;
        }
        std::thread::sleep(follow.poll);
    }
    // the last read's error (no colour images yet, ...), or the last read
    let (log, plan) = match (last_error, last_read) {
        (Some(e), _) => return Err(e),
        (None, Some(read)) => read,
        (None, None) => {
            return Err(Error::Log {
                path: path.to_path_buf(),
                message: format!(
                    "the log did not appear within the idle timeout of {:.1} s (no MCAP data)",
                    follow.idle_timeout.as_secs_f64()
                ),
            })
        }
    };
    let (log, plan) = if closed {
        (log, plan)
    } else {
        // ended on the idle timeout: what the cut held back is final now
        let (batch, _) = decided(&plan, decided_until, true);
        let last = fuse(map, &log, batch, &mut fused);
        match last {
            Ok(_) => (log, plan),
            // a file deleted since the last read: the files that are left, read again
            Err(_) if files.note_deleted() => {
                let log = growing.read()?;
                let plan = log.synchronise(&sync)?;
                let (batch, _) = decided(&plan, decided_until, true);
                fuse(map, &log, batch, &mut fused)?;
                (log, plan)
            }
            Err(e) => return Err(e),
        }
    };
    if fused.frames.is_empty() {
        let (color_images, dropped) = (fused.color_images, &fused.frames_dropped);
        return Err(no_usable_frame(path, &log, &plan, color_images, dropped));
    }
    if closed {
        // the earlier reads of the cut log marked the run as truncated
        if let Some(mut info) = map.runs().iter().find(|r| r.source == run.name).cloned() {
            match &truncated_before {
                Some(t) => info.provenance.insert("truncated".into(), t.clone()),
                None => info.provenance.remove("truncated"),
            };
            map.set_run_info(info);
        }
    }
    let truncated = if closed { None } else { log.truncated.clone() };
    Ok(FollowReport {
        fuse: fused.report(map, run.name, &log, truncated, start),
        reads,
        pass_one_bytes: growing.total_read().bytes,
        pass_two_bytes: growing.pass_two_bytes(),
        snapshots,
        closed,
        deleted_files: files.deleted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::DroppedImage;

    fn dropped(stamp_ns: i64, truncated: bool) -> DroppedImage {
        DroppedImage {
            color_ordinal: 0,
            stamp_ns,
            reason: if truncated {
                DropReason::Truncated { topic: "/d".into() }
            } else {
                DropReason::NoCameraInfo
            },
        }
    }

    #[test]
    fn only_the_images_before_the_first_undecided_one_are_taken() {
        // dropped at 1 and 2 (2 held back by the cut), 3 after it: 3 waits too
        let plan = SyncPlan {
            frames: Vec::new(),
            dropped: vec![dropped(1, false), dropped(2, true), dropped(3, false)],
        };
        let (batch, until) = decided(&plan, None, false);
        assert_eq!(batch.dropped, vec![dropped(1, false)]);
        assert_eq!(until, Some(1));
        // nothing new until the log grows
        let (batch, until) = decided(&plan, until, false);
        assert!(batch.dropped.is_empty());
        assert_eq!(until, Some(1));
        // at the end everything after 1 is final
        let (batch, until) = decided(&plan, until, true);
        assert_eq!(batch.dropped, vec![dropped(2, true), dropped(3, false)]);
        assert_eq!(until, Some(3));
    }

    #[test]
    fn a_log_is_read_once_its_last_file_has_its_magic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("never.mcap");
        assert!(!readable(&path));
        std::fs::write(&path, b"\x89MCAP").unwrap();
        assert!(!readable(&path), "fewer bytes than the magic");
        std::fs::write(&path, b"\x89MCAP0\r\n").unwrap();
        assert!(readable(&path));
        let folder = dir.path().join("bag");
        std::fs::create_dir(&folder).unwrap();
        assert!(!readable(&folder), "a folder without MCAP files");
        std::fs::write(folder.join("bag_0.mcap"), b"\x89MCAP0\r\n").unwrap();
        assert!(readable(&folder));
        std::fs::write(folder.join("bag_1.mcap"), b"").unwrap();
        assert!(!readable(&folder), "the next split file is still empty");
        std::fs::write(folder.join("metadata.yaml"), b"not a rosbag2 metadata file").unwrap();
        assert!(readable(&folder), "read, to report the metadata");
    }
}
