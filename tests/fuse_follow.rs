//! `surfmap fuse --follow`: fusing a recording while it is still being written. A small simulated
//! sweep is copied to the followed path in pieces (chunk ends and half chunks, as a recorder
//! flushes them) while the real binary follows it: the final map is the map of a plain `fuse` of
//! the finished log (frames, surfels and beliefs bit for bit, the run's counts and provenance but
//! its time stamp), a snapshot written while the log grew is a whole map of fewer frames, a closed
//! log ends the command without waiting for the idle timeout, and the reads go on from where the
//! last one stopped (bytes counted in the `--stats`). A bag folder written as rosbag2 writes one
//! (the next split file opened before the previous one is closed, no metadata.yaml at a split, and
//! at the end metadata.yaml before the last file's last chunk and footer, as in its Humble-era
//! code, or after them, as in Rolling's newer `SequentialWriter::close`) is followed to its end. A
//! bag folder whose oldest files the recorder deletes at its splits (`--max-bag-files`) keeps what
//! was fused of them and says so. A
//! log that stays cut ends on the idle timeout with the `--allow-truncated` map of the cut log; a
//! log that never appears, and wrong follow options, are one-line errors with exit status 2 and
//! nothing written.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use surfmap::map::SurfelMap;

/// The model and light in `dir` and the finished sweep at `dir/finished.mcap` (its path), for
/// the bag-folder tests to split.
fn finished_sweep(dir: &Path) -> std::path::PathBuf {
    model_and_light(dir);
    let (bytes, _) = sweep(dir);
    let finished_log = dir.join("finished.mcap");
    std::fs::write(&finished_log, &bytes).unwrap();
    finished_log
}

/// A simulated sweep (6 views of the bridge channel at 64×48, labels included) rewritten in
/// uncompressed 8 KB chunks, so that it grows in many pieces; its bytes and chunk extents.
fn sweep(dir: &Path) -> (Vec<u8>, Vec<(u64, u64)>) {
    let raw = dir.join("raw.mcap");
    succeeds(
        surfmap()
            .args(["simulate", "sweep", "--robot", "robots/ur5e_camera.urdf"])
            .args(["--structure", "maps/bridge_channel.json", "--out"])
            .arg(&raw)
            .args(["--columns", "4", "--rows", "2"])
            .args(SMALL_CAMERA),
    );
    let mut out = Vec::new();
    {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(8 << 10))
            .create(std::io::Cursor::new(&mut out))
            .unwrap();
        for m in messages(&raw) {
            w.write(&m).unwrap();
        }
        w.finish().unwrap();
    }
    let chunks = chunk_extents(&out);
    (out, chunks)
}

/// `surfmap fuse --follow` of `log` into `out` on one thread (as [`fuse_1`] fuses), with a
/// short poll, `extra` added; started, not waited for.
fn follow(dir: &Path, log: &Path, out: &Path, extra: &[&str]) -> std::process::Child {
    let (model, light) = (dir.join("model.json"), dir.join("light.json"));
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    args.extend(["--run-name", "run", "--follow", "--poll-ms", "20"]);
    args.extend_from_slice(extra);
    surfmap()
        .args(&args)
        .env("RAYON_NUM_THREADS", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait for `child`; its standard output, after asserting it succeeded.
fn finished(child: std::process::Child) -> String {
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "fuse --follow failed: {err}");
    String::from_utf8(out.stdout).unwrap()
}

/// A plain `fuse` of `log` (with `extra`) into `out` under the run name `run`.
fn plain(dir: &Path, log: &Path, out: &str, extra: &[&str]) -> SurfelMap {
    let (model, light) = (dir.join("model.json"), dir.join("light.json"));
    let mut args = vec!["--run-name", "run"];
    args.extend_from_slice(extra);
    fuse_1(log, &model, &light, &dir.join(out), &args)
}

/// [`assert_same_map`], and the same run counts and provenance but for the time of fusion
/// and the log's path (`got` says `log`).
fn assert_same_run(want: &SurfelMap, got: &SurfelMap, log: &Path, what: &str) {
    assert_same_map(want, got, what);
    let strip = |m: &SurfelMap| {
        let mut runs = m.runs().to_vec();
        for r in &mut runs {
            assert!(r.provenance.remove("fused_at_unix_s").is_some(), "{what}");
            assert!(r.provenance.remove("log").is_some(), "{what}");
        }
        runs
    };
    assert_eq!(strip(want), strip(got), "{what}: the run infos differ");
    assert_eq!(got.runs()[0].provenance["log"], log.display().to_string());
}

/// Append `bytes` to `path`, as a recorder adds to its file.
fn append(path: &Path, bytes: &[u8]) {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .unwrap();
    f.write_all(bytes).unwrap();
    f.flush().unwrap();
}

/// Wait (at most 20 s) until `path` reads as a map.
fn wait_for_map(path: &Path) -> SurfelMap {
    let t = Instant::now();
    loop {
        if let Ok(m) = SurfelMap::read(path) {
            return m;
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "no snapshot at {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_growing_log_fuses_to_the_map_of_the_finished_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let (bytes, chunks) = sweep(d);
    assert!(chunks.len() > 10, "{} chunks", chunks.len());
    let finished_log = d.join("finished.mcap");
    std::fs::write(&finished_log, &bytes).unwrap();
    let plain_stats = d.join("plain.json");
    let want = plain(
        d,
        &finished_log,
        "plain.surfmap",
        &["--stats", plain_stats.to_str().unwrap()],
    );
    let frames = want.frames().len();
    assert!(frames >= 6 && want.len() > 100, "{frames} frames");

    // the pieces: every chunk's end and, of every third chunk, its first half
    let mut ends: Vec<usize> = Vec::new();
    for (k, (start, length)) in chunks.iter().enumerate() {
        if k % 3 == 1 {
            ends.push((start + length / 2) as usize);
        }
        ends.push((start + length) as usize);
    }
    let half = bytes.len() / 2;
    let live = d.join("live.mcap");
    let out = d.join("live.surfmap");
    let stats = d.join("live.json");
    let child = follow(
        d,
        &live,
        &out,
        &[
            "--snapshot-every",
            "2",
            "--idle-timeout-s",
            "30",
            "--stats",
            stats.to_str().unwrap(),
        ],
    );
    let mut written = 0;
    let mut snapshot = None;
    let pieces = ends.len() + 1;
    for end in ends {
        append(&live, &bytes[written..end]);
        written = end;
        std::thread::sleep(Duration::from_millis(40));
        // half way: a snapshot is there before the log is finished
        if snapshot.is_none() && written >= half {
            snapshot = Some(wait_for_map(&out));
        }
    }
    // the summary and the footer: the recording is closed
    append(&live, &bytes[written..]);
    let closed_at = Instant::now();
    let stdout = finished(child);
    let after_close = closed_at.elapsed();
    assert!(
        after_close < Duration::from_secs(10),
        "the closed log ended the command only after {after_close:?}"
    );

    let snapshot = snapshot.unwrap();
    assert!(
        (1..frames).contains(&snapshot.frames().len()),
        "a snapshot of {} of {frames} frames",
        snapshot.frames().len()
    );
    // its frames are the first ones of the final map
    assert!(snapshot.frames()[..] == want.frames()[..snapshot.frames().len()]);
    assert!(stdout.contains("snapshot 1: "), "{stdout}");
    assert!(stdout.contains("ended as the bag was closed"), "{stdout}");
    assert!(!stdout.contains("truncated:"), "{stdout}");

    let got = SurfelMap::read(&out).unwrap();
    assert_same_run(&want, &got, &live, "followed while written");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(s["closed"], true);
    assert_eq!(s["frames_used"], frames);
    assert!(s["reads"].as_u64().unwrap() >= 3, "{}", s["reads"]);
    assert!(s["snapshots"].as_u64().unwrap() >= 1, "{}", s["snapshots"]);
    assert!(s.get("truncated").is_none(), "{}", s["truncated"]);
    assert!(s["same_pixel"].is_object(), "the sweep has labels");
    // the frames are numbered as a plain `fuse` of the finished log numbers them
    assert_indices_increase(&s, "followed while written");
    let plain_stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&plain_stats).unwrap()).unwrap();
    assert_eq!(frame_indices(&s), frame_indices(&plain_stats));
    // the reads went on from where the last one stopped: every byte of the log once, and at
    // each read at most the record the file ended in again (a read from the start each time
    // would take the sum of the lengths at the reads); the second passes, one per batch of
    // frames (at most one per frame), whose images follow each other in the file, each start
    // at most one record before where the last one ended
    let reads = s["reads"].as_u64().unwrap();
    let largest = chunks.iter().map(|&(_, length)| length).max().unwrap();
    let len = bytes.len() as u64;
    let (one, two) = (
        s["pass_one_bytes"].as_u64().unwrap(),
        s["pass_two_bytes"].as_u64().unwrap(),
    );
    assert!(
        (len..=len + reads * largest).contains(&one),
        "pass one read {one} bytes of a {len}-byte log in {reads} reads (largest record \
         {largest})"
    );
    assert!(
        two <= len + frames as u64 * largest,
        "the second passes read {two} bytes of a {len}-byte log"
    );
    // `cargo test --test fuse_follow -- --nocapture` prints it
    eprintln!(
        "followed a {} KB log in {} pieces: {} reads, {} snapshots before the end, {frames} \
         frames; the command ended {:.0} ms after the footer was written (poll 20 ms); pass \
         one read {} KB, the second passes {} KB",
        bytes.len() / 1000,
        pieces,
        s["reads"],
        s["snapshots"],
        after_close.as_secs_f64() * 1e3,
        one / 1000,
        two / 1000
    );
}

#[test]
fn a_growing_bag_folder_fuses_to_the_map_of_the_finished_bag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let finished_log = finished_sweep(d);
    // the finished recording: split files (metadata.yaml), the first ending with the second
    // colour image, whose depth and next joint state are in the second file: a whole first
    // file must decide nothing
    let colour = surfmap::log::Topics::default().color;
    let second_colour = messages(&finished_log)
        .iter()
        .enumerate()
        .filter(|(_, m)| m.channel.topic == colour)
        .nth(1)
        .unwrap()
        .0;
    let bag = d.join("finished");
    let options = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(8 << 10));
    let files = split_with(&finished_log, &bag, second_colour + 1, true, options);
    assert!(files >= 3, "{files} files");
    let want = plain(d, &bag, "plain.surfmap", &[]);

    // recorded again into `live`: each file in 16 KB pieces, metadata.yaml once the last file
    // is closed (the order of Rolling's newer `SequentialWriter::close`)
    let live = d.join("live");
    let out = d.join("live.surfmap");
    let child = follow(d, &live, &out, &["--idle-timeout-s", "30"]);
    std::thread::sleep(Duration::from_millis(60));
    std::fs::create_dir(&live).unwrap();
    for k in 0..files {
        let name = format!("finished_{k}.mcap");
        let file = std::fs::read(bag.join(&name)).unwrap();
        // rosbag2 names the files after the folder
        let to = live.join(format!("live_{k}.mcap"));
        for piece in file.chunks(16 << 10) {
            append(&to, piece);
            std::thread::sleep(Duration::from_millis(30));
        }
        // between two files: this one is whole, the bag not closed
        std::thread::sleep(Duration::from_millis(150));
    }
    let yaml = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    std::fs::write(
        live.join("metadata.yaml"),
        yaml.replace("finished_", "live_"),
    )
    .unwrap();
    let closed_at = Instant::now();
    let stdout = finished(child);
    assert!(closed_at.elapsed() < Duration::from_secs(10));
    assert!(stdout.contains("ended as the bag was closed"), "{stdout}");
    let got = SurfelMap::read(&out).unwrap();
    assert_same_run(&want, &got, &live, "bag folder followed while written");
}

/// `child` back if it still runs, else a failure with what it said (`when`: the moment).
fn still_following(mut child: std::process::Child, when: &str) -> std::process::Child {
    if child.try_wait().unwrap().is_none() {
        return child;
    }
    let out = child.wait_with_output().unwrap();
    panic!(
        "following ended {when} ({}): {}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A bag folder recorded as `ros2 bag record --max-bag-size` leaves it on disk at each moment
/// (ros2/rosbag2 rosbag2_cpp/src/rosbag2_cpp/writers/sequential_writer.cpp, read at 77662e59, of
/// the Humble era, and 016c042): at a split (`switch_to_next_storage`) the next file is opened
/// before the previous one is closed, and no metadata.yaml is written; at the end (`close`)
/// metadata.yaml, listing every file, is written before the last file is closed, so it is there
/// while the last file still lacks its last chunk (the MCAP writer holds the open chunk until it
/// closes) and its footer. Following goes on through both and ends once the footer is there, with
/// the map of the finished bag.
#[test]
fn a_bag_folder_written_as_rosbag2_splits_and_closes_it_is_followed_to_its_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let finished_log = finished_sweep(d);
    let bag = d.join("finished");
    // chunks of several frames, as rosbag2's (768 KiB by default) are of full-size images
    let options = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(64 << 10));
    let all = messages(&finished_log);
    let files = split_with(&finished_log, &bag, all.len() / 3 + 1, true, options);
    assert_eq!(files, 3);
    let want = plain(d, &bag, "plain.surfmap", &[]);
    let file = |k: usize| std::fs::read(bag.join(format!("finished_{k}.mcap"))).unwrap();
    // what of a file is on disk before it is closed: the chunks before its last one
    let before_close = |b: &[u8]| chunk_extents(b).last().unwrap().0 as usize;
    // the last file's last chunk holds colour images: ending at metadata.yaml would lose them
    let last = file(files - 1);
    let colour = surfmap::log::Topics::default().color;
    let colour_in = |b: &[u8]| {
        mcap::MessageStream::new(b)
            .unwrap()
            .map_while(|m| m.ok())
            .filter(|m| m.channel.topic == colour)
            .count()
    };
    let held_back = colour_in(&last) - colour_in(&last[..before_close(&last)]);
    assert!(held_back > 0, "the last chunk holds no colour image");

    let (got, stdout, s) = follow_as_rosbag2(d, &bag, files, files, true);
    assert!(stdout.contains("ended as the bag was closed"), "{stdout}");
    assert_same_run(
        &want,
        &got,
        &d.join("live"),
        "bag folder followed as rosbag2 writes it",
    );
    assert_eq!(s["closed"], true);
    assert_eq!(s["frames_used"], want.frames().len());
}

/// The finished bag `bag` of `files` files recorded again into `live` of `dir` as rosbag2's
/// `SequentialWriter` leaves it on disk (see the test below), followed; the followed map, what
/// the follower printed and its `--stats`. At a split the next file is there (empty: the
/// writer's magic and header are still in its buffer) before the previous one gets its last
/// chunk and footer; then, as `--max-bag-files keep` makes it (ros2/rosbag2 PR #2218, Rolling:
/// `switch_to_next_storage` calls `delete_oldest_files_if_needed` once the next file is open and
/// the previous one closed), the oldest files are deleted until `keep` are left, and they are
/// left out of metadata.yaml. At the end metadata.yaml comes before the last file's last chunk
/// and footer when `metadata_first` (the Humble-era `close`), else after them.
fn follow_as_rosbag2(
    dir: &Path,
    bag: &Path,
    files: usize,
    keep: usize,
    metadata_first: bool,
) -> (SurfelMap, String, serde_json::Value) {
    let recorder = Recorder {
        keep,
        metadata_first,
        compress_files: false,
    };
    let stdout = finished(record_as_rosbag2(dir, bag, files, recorder));
    let stats = std::fs::read(dir.join("live.json")).unwrap();
    let s = serde_json::from_slice(&stats).unwrap();
    (
        SurfelMap::read(&dir.join("live.surfmap")).unwrap(),
        stdout,
        s,
    )
}

/// How [`record_as_rosbag2`] records.
#[derive(Clone, Copy)]
struct Recorder {
    /// `--max-bag-files keep`.
    keep: usize,
    /// metadata.yaml before the last file's last chunk and footer.
    metadata_first: bool,
    /// `--compression-mode file --compression-format zstd`: each file, once closed, is
    /// compressed to `X.mcap.zstd` and `X.mcap` removed, the last one too before metadata.yaml
    /// is written (which lists the compressed files, `compression_mode: FILE`), as
    /// ros2/rosbag2's `SequentialCompressionWriter` does (`split_bagfile` queues the closed file,
    /// `compress_file` writes the `.zstd` then removes the file, `reset` compresses the last one
    /// and then writes the metadata; read at 028f859; `ZstdCompressor::compress_uri` at
    /// 08cb768, one zstd frame at level 1).
    compress_files: bool,
}

/// The recording of [`follow_as_rosbag2`] as `recorder` makes it, written while `surfmap fuse
/// --follow` follows it (`--stats` to `live.json`, the map to `live.surfmap` of `dir`); the
/// follower, not waited for.
fn record_as_rosbag2(
    dir: &Path,
    bag: &Path,
    files: usize,
    recorder: Recorder,
) -> std::process::Child {
    let Recorder {
        keep,
        metadata_first,
        compress_files,
    } = recorder;
    let live = dir.join("live");
    let out = dir.join("live.surfmap");
    let stats = dir.join("live.json");
    let mut child = follow(
        dir,
        &live,
        &out,
        &["--idle-timeout-s", "30", "--stats", stats.to_str().unwrap()],
    );
    std::fs::create_dir(&live).unwrap();
    let name = |k: usize| live.join(format!("live_{k}.mcap"));
    let compress = |file: &Path| {
        let bytes = std::fs::read(file).unwrap();
        let mut to = file.as_os_str().to_owned();
        to.push(".zstd");
        std::fs::write(to, zstd::bulk::compress(&bytes, 1).unwrap()).unwrap();
        std::fs::remove_file(file).unwrap();
    };
    for k in 0..files {
        let bytes = std::fs::read(bag.join(format!("finished_{k}.mcap"))).unwrap();
        // what of a file is on disk before it is closed: the chunks before its last one
        let open_part = chunk_extents(&bytes).last().unwrap().0 as usize;
        for piece in bytes[..open_part].chunks(16 << 10) {
            append(&name(k), piece);
            std::thread::sleep(Duration::from_millis(30));
        }
        if k + 1 < files {
            append(&name(k + 1), &[]);
            std::thread::sleep(Duration::from_millis(150));
            // (the first file compressed ends a follower of a file-compressed bag)
            if k == 0 || !compress_files {
                child = still_following(child, "at a split");
            }
            append(&name(k), &bytes[open_part..]);
            if k + 2 > keep {
                std::fs::remove_file(name(k + 1 - keep)).unwrap();
            }
            if compress_files {
                compress(&name(k));
            }
            std::thread::sleep(Duration::from_millis(100));
        } else {
            let mut yaml = std::fs::read_to_string(bag.join("metadata.yaml"))
                .unwrap()
                .replace("finished_", "live_");
            for gone in 0..files.saturating_sub(keep) {
                yaml = yaml.replace(&format!("    - live_{gone}.mcap\n"), "");
            }
            if compress_files {
                yaml = yaml
                    .replace(".mcap\n", ".mcap.zstd\n")
                    .replace("compression_format: \"\"", "compression_format: zstd")
                    .replace("compression_mode: \"\"", "compression_mode: FILE");
            }
            if metadata_first {
                std::fs::write(live.join("metadata.yaml"), yaml).unwrap();
                std::thread::sleep(Duration::from_millis(300));
                child = still_following(child, "at metadata.yaml, before the last file was closed");
                append(&name(k), &bytes[open_part..]);
            } else {
                append(&name(k), &bytes[open_part..]);
                if compress_files {
                    compress(&name(k));
                }
                std::fs::write(live.join("metadata.yaml"), yaml).unwrap();
            }
        }
    }
    child
}

/// The finished sweep split into `parts` uncompressed files of 64 KiB chunks with metadata, as a
/// bag folder `d/finished`, and the map a plain `fuse` of it makes.
fn split_finished_sweep(d: &Path, parts: usize) -> (PathBuf, usize, SurfelMap) {
    let finished_log = finished_sweep(d);
    let bag = d.join("finished");
    let options = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(64 << 10));
    let files = split_with(
        &finished_log,
        &bag,
        messages(&finished_log).len() / parts + 1,
        true,
        options,
    );
    assert_eq!(files, parts);
    let want = plain(d, &bag, "plain.surfmap", &[]);
    (bag, files, want)
}

/// The `index` of each frame in the `--stats` `s`, in the order they are listed.
fn frame_indices(s: &serde_json::Value) -> Vec<u64> {
    s["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["index"].as_u64().unwrap())
        .collect()
}

/// Assert that the frames of the `--stats` `s` have indices that increase (so none is
/// reported twice), and that the same-pixel comparison's frames are among them.
fn assert_indices_increase(s: &serde_json::Value, what: &str) {
    let indices = frame_indices(s);
    assert!(!indices.is_empty(), "{what}: no frame");
    assert!(
        indices.windows(2).all(|w| w[0] < w[1]),
        "{what}: frame indices {indices:?} do not increase"
    );
    if let Some(per_frame) = s["same_pixel"]["per_frame"].as_array() {
        for f in per_frame {
            let i = f["index"].as_u64().unwrap();
            assert!(indices.contains(&i), "{what}: same-pixel frame {i}");
        }
    }
}

/// The oldest file deleted at a split, as `--max-bag-files 2` deletes it, after the follower
/// read it: nothing fused is lost, the deletion is said, and the map is the map of the whole
/// recording, more than a plain `fuse` of the bag as it is left gives. The frames' indices go
/// on over the deleted files: they are the plain `fuse`'s of the whole recording.
#[test]
fn a_bag_folder_whose_oldest_files_are_deleted_while_followed_keeps_what_was_fused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (bag, files, want) = split_finished_sweep(d, 4);
    let whole = d.join("whole.json");
    plain(
        d,
        &bag,
        "whole.surfmap",
        &["--stats", whole.to_str().unwrap()],
    );
    let whole: serde_json::Value = serde_json::from_slice(&std::fs::read(&whole).unwrap()).unwrap();
    let (got, stdout, s) = follow_as_rosbag2(d, &bag, files, 2, false);
    assert_indices_increase(&s, "--max-bag-files 2");
    assert_eq!(frame_indices(&s), frame_indices(&whole));
    assert!(stdout.contains("ended as the bag was closed"), "{stdout}");
    assert!(
        stdout.contains("deleted while followed: live_0.mcap, live_1.mcap"),
        "{stdout}"
    );
    assert_eq!(
        s["deleted_files"],
        serde_json::json!(["live_0.mcap", "live_1.mcap"])
    );
    assert_same_run(
        &want,
        &got,
        &d.join("live"),
        "bag folder whose oldest files were deleted",
    );
    let left = plain(d, &d.join("live"), "left.surfmap", &[]);
    assert!(
        left.frames().len() < got.frames().len(),
        "the bag as left holds {} frames, the followed map {}",
        left.frames().len(),
        got.frames().len()
    );
}

/// `--max-bag-files 1`: each file deleted as soon as it is closed, before the follower has read
/// its last chunk (whether a read or a second pass is under way then is left to chance):
/// following goes on to the end, and every frame fused is one of the recording's.
#[test]
fn a_bag_folder_whose_files_are_deleted_as_they_close_is_followed_to_its_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (bag, files, want) = split_finished_sweep(d, 3);
    let (got, stdout, s) = follow_as_rosbag2(d, &bag, files, 1, false);
    assert_indices_increase(&s, "--max-bag-files 1");
    assert!(stdout.contains("ended as the bag was closed"), "{stdout}");
    assert!(
        stdout.contains("deleted while followed: live_0.mcap, live_1.mcap"),
        "{stdout}"
    );
    assert_eq!(s["frames_used"], got.frames().len());
    // every frame fused is a frame of the recording, the deleted files' among them
    for f in got.frames() {
        assert!(
            want.contains_frame(&f.id),
            "{} is not in the recording",
            f.id
        );
    }
    let left = plain(d, &d.join("live"), "left.surfmap", &[]);
    assert!(left.frames().len() < got.frames().len());
}

/// A bag recorded with `ros2 bag record --compression-mode file` ([`Recorder::compress_files`]):
/// each closed split is replaced by `X.mcap.zstd`, which surfmap does not read. Following it
/// ends at the first compressed split with a one-line error naming it and saying so, rather
/// than taking the uncompressed file for one the recorder deleted, and nothing is written (no
/// snapshot was due); a plain `fuse` of the closed bag refuses it, and so it does of a killed
/// recording (compressed splits, the last file not, no metadata.yaml) instead of fusing the
/// last file alone.
#[test]
fn a_bag_folder_compressed_file_by_file_is_a_one_line_error_naming_the_split() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (bag, files, _) = split_finished_sweep(d, 3);
    let recorder = Recorder {
        keep: files,
        metadata_first: false,
        compress_files: true,
    };
    let done = record_as_rosbag2(d, &bag, files, recorder)
        .wait_with_output()
        .unwrap();
    let (stdout, err) = (
        String::from_utf8_lossy(&done.stdout),
        String::from_utf8_lossy(&done.stderr),
    );
    assert_eq!(done.status.code(), Some(2), "{stdout}{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let live = d.join("live");
    let first = live.join("live_0.mcap.zstd");
    let names_it = |err: &str| {
        err.contains(&format!("{}: ", first.display()))
            && err.contains("compressed file by file")
            && err.contains("are not read")
    };
    assert!(names_it(&err), "{err}");
    assert!(
        !format!("{stdout}{err}").contains("deleted"),
        "{stdout}{err}"
    );
    // `cargo test --test fuse_follow -- --nocapture` prints it
    eprintln!(
        "following a bag compressed file by file: {}",
        err.trim_end()
    );
    assert!(!d.join("live.surfmap").exists(), "a map was written");
    // the bag left is as rosbag2 leaves it: the compressed splits and the metadata
    let mut left: Vec<String> = std::fs::read_dir(&live)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "live_0.mcap.zstd",
            "live_1.mcap.zstd",
            "live_2.mcap.zstd",
            "metadata.yaml"
        ]
    );
    let yaml = std::fs::read_to_string(live.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("    - live_2.mcap.zstd\n") && yaml.contains("compression_mode: FILE"));
    for k in 0..files {
        let split = std::fs::File::open(live.join(format!("live_{k}.mcap.zstd"))).unwrap();
        let original = std::fs::read(bag.join(format!("finished_{k}.mcap"))).unwrap();
        assert!(zstd::decode_all(split).unwrap() == original, "split {k}");
    }

    let (model, light) = (d.join("model.json"), d.join("light.json"));
    let plain_out = d.join("refused.surfmap");
    let plain_args = fuse_args(
        live.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        plain_out.to_str().unwrap(),
    );
    let (code, err) = run_surfmap(&plain_args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("metadata.yaml: the bag is compressed file by file (compression_mode FILE)"),
        "{err}"
    );
    // killed while the last file was recorded: it is not compressed, there is no metadata
    std::fs::remove_file(live.join("metadata.yaml")).unwrap();
    std::fs::remove_file(live.join("live_2.mcap.zstd")).unwrap();
    std::fs::copy(bag.join("finished_2.mcap"), live.join("live_2.mcap")).unwrap();
    let (code, err) = run_surfmap(&plain_args);
    assert_eq!(code, 2, "{err}");
    assert!(names_it(&err), "{err}");
    assert!(!plain_out.exists(), "a map was written");
}

#[test]
fn a_log_that_stays_cut_ends_on_the_idle_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let (bytes, chunks) = sweep(d);
    // cut half way through a chunk after the middle of the file, where the cut leaves a
    // colour image without what it needs (dropped as truncated, not waited for any longer)
    let cut_log = d.join("cut.mcap");
    let cut = chunks[chunks.len() / 2..]
        .iter()
        .map(|(start, length)| &bytes[..(start + length / 2) as usize])
        .find(|cut| {
            std::fs::write(&cut_log, cut).unwrap();
            let info = succeeds_json(
                surfmap()
                    .args(["log", "info", "--json", "--allow-truncated"])
                    .arg(&cut_log),
            );
            info["dropped_by_reason"]["truncated"].as_u64().unwrap_or(0) > 0
        })
        .expect("a cut that leaves a colour image incomplete");
    let want = plain(d, &cut_log, "plain.surfmap", &["--allow-truncated"]);
    assert!(!want.frames().is_empty());
    assert!(want.runs()[0].frames_dropped["truncated"] > 0);

    let live = d.join("live.mcap");
    let out = d.join("live.surfmap");
    let stats = d.join("live.json");
    let t0 = Instant::now();
    let child = follow(
        d,
        &live,
        &out,
        &["--idle-timeout-s", "1", "--stats", stats.to_str().unwrap()],
    );
    append(&live, &cut[..cut.len() / 2]);
    std::thread::sleep(Duration::from_millis(100));
    append(&live, &cut[cut.len() / 2..]);
    let stdout = finished(child);
    assert!(t0.elapsed() >= Duration::from_secs(1), "{stdout}");
    assert!(
        stdout.contains("it had not grown for 1 s (--idle-timeout-s), fused as a cut log"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!(
            "truncated: {} was cut at byte {}",
            live.display(),
            cut.len()
        )),
        "{stdout}"
    );
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(s["closed"], false);
    assert_eq!(s["truncated"]["bytes_total"], cut.len());
    assert_eq!(
        s["frames_dropped"]["truncated"],
        want.runs()[0].frames_dropped["truncated"]
    );
    let mut got = SurfelMap::read(&out).unwrap();
    // the cut file has another name, which its provenance says
    let mut info = got.runs()[0].clone();
    let described = info.provenance["truncated"].replace("live.mcap", "cut.mcap");
    info.provenance.insert("truncated".into(), described);
    got.set_run_info(info);
    assert_same_run(&want, &got, &live, "idle timeout on a cut log");
}

#[test]
fn a_log_that_turns_corrupt_is_a_one_line_error_naming_the_last_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let (bytes, chunks) = sweep(d);
    // whole chunks up to two thirds of the file, then the next chunk with a byte of its
    // records changed (its CRC no longer matches)
    let k = chunks.len() * 2 / 3;
    let (start, length) = chunks[k];
    let mut bad = bytes[start as usize..(start + length) as usize].to_vec();
    let middle = bad.len() / 2;
    bad[middle] ^= 0x55;
    let live = d.join("live.mcap");
    let out = d.join("live.surfmap");
    let child = follow(
        d,
        &live,
        &out,
        &["--snapshot-every", "1", "--idle-timeout-s", "30"],
    );
    append(&live, &bytes[..start as usize]);
    let snapshot = wait_for_map(&out);
    append(&live, &bad);
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains(live.to_str().unwrap())
            && err.contains(&format!("{} holds the last snapshot", out.display())),
        "{err}"
    );
    // the map there is a whole map (the last snapshot)
    let last = SurfelMap::read(&out).unwrap();
    assert!(last.frames().len() >= snapshot.frames().len());
}

#[test]
fn a_log_that_never_appears_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (model, light) = model_and_light(d);
    let log = d.join("never.mcap");
    let out = d.join("never.surfmap");
    let mut args = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    args.extend(["--follow", "--poll-ms", "20", "--idle-timeout-s", "0.3"]);
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(log.to_str().unwrap()) && err.contains("did not appear"),
        "{err}"
    );
    assert!(!out.exists(), "a map was written");
}

#[test]
fn wrong_follow_options_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (model, light) = model_and_light(d);
    let (log, out): (PathBuf, PathBuf) = (d.join("a.mcap"), d.join("a.surfmap"));
    let base = fuse_args(
        log.to_str().unwrap(),
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let out_str = out.to_str().unwrap();
    for (extra, says) in [
        (
            &["--follow", "--snapshot-every", "0"][..],
            "--snapshot-every",
        ),
        (&["--follow", "--poll-ms", "0"][..], "--poll-ms"),
        (&["--follow", "--idle-timeout-s=-1"][..], "--idle-timeout-s"),
        (
            &["--follow", "--idle-timeout-s", "1e300"][..],
            "--idle-timeout-s",
        ),
        (&["--snapshot-every", "3"][..], "--follow"),
        (&["--follow", "--into", out_str][..], "--into"),
    ] {
        let mut args = base.clone();
        args.extend_from_slice(extra);
        let (code, err) = run_surfmap(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
    }
    assert!(!out.exists());
}
