//! A truncated MCAP (a recording cut off before the bag was closed) and a file that is not MCAP at
//! all: by default one-line errors naming the file (and `--allow-truncated`), exit status 2, no
//! panic — at every cut point. With `--allow-truncated`, `log info` counts exactly the messages
//! that end before the cut (found from the complete file's record framing, independently of
//! the reader), says where the file was cut, and `fuse` makes the map of a log of only the
//! frames the cut left complete — cut inside the summary, inside the last chunk, inside an early
//! chunk, between a frame's images and its next joint state, and (zstd) half way through a
//! compressed chunk; a file cut inside its magic is not an MCAP file.

mod common;

use std::path::Path;

use common::*;
use surfmap::log::{
    read_frames, ChunkCompression, DepthEncoding, InspectionLog, SyncOptions, Topics, TruncatedLog,
};
use surfmap::map::SurfelMap;

#[test]
fn truncated_log_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    write_log(
        &full,
        3,
        16,
        12,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (code, err) = run_surfmap(&["log", "info", cut.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("cut.mcap")
            && err.contains("truncated MCAP")
            && err.contains("pass --allow-truncated"),
        "{err}"
    );
}

#[test]
fn every_cut_point_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    write_log(
        &full,
        2,
        8,
        6,
        ChunkCompression::Lz4,
        DepthEncoding::Millimetres16,
    );
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    let mut n = 0;
    for len in (0..bytes.len()).step_by(97) {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let r = read_frames(&cut, &Topics::default(), &SyncOptions::default());
        let e = r
            .expect_err("a cut file must not read as complete")
            .to_string();
        assert!(e.contains("cut.mcap") && !e.contains('\n'), "{e}");
        n += 1;
    }
    assert!(n > 10);
}

#[test]
fn not_an_mcap_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.mcap");
    std::fs::write(&p, b"this is a text file, not a bag\n").unwrap();
    let (code, err) = run_surfmap(&["log", "info", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("notes.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
    let (code, err) = run_surfmap(&["log", "info", "/nonexistent/run.mcap"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/run.mcap"), "{err}");
}

/// End offset of every message record of an MCAP file with uncompressed chunks, in file order,
/// from its record framing (independent of the reader under test).
fn message_ends(bytes: &[u8]) -> Vec<u64> {
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
    let mut ends = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let (op, len) = (bytes[pos], u64_at(pos + 1) as usize);
        let body = pos + 9;
        match op {
            0x05 => ends.push((body + len) as u64),
            0x06 => {
                // start, end, uncompressed size (8 each), crc (4), compression, records length
                let clen = u32_at(body + 28);
                assert_eq!(clen, 0, "the test's log has uncompressed chunks");
                let records = body + 32 + clen + 8;
                let records_end = records + u64_at(body + 32 + clen) as usize;
                let mut p = records;
                while p < records_end {
                    let l = u64_at(p + 1) as usize;
                    if bytes[p] == 0x05 {
                        ends.push((p + 9 + l) as u64);
                    }
                    p += 9 + l;
                }
            }
            0x02 => break,
            _ => {}
        }
        pos = body + len;
    }
    ends
}

/// A message of the complete log: topic, log time, where its record ends.
struct Placed {
    topic: String,
    log_time: u64,
    end: u64,
}

fn placed(log: &Path) -> Vec<Placed> {
    let bytes = std::fs::read(log).unwrap();
    let ends = message_ends(&bytes);
    let all = messages(log);
    assert_eq!(ends.len(), all.len());
    all.iter()
        .zip(ends)
        .map(|(m, end)| Placed {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            end,
        })
        .collect()
}

/// The frames of [`write_log_in_time_order`] whose messages all end before `cut`: colour,
/// camera info, labels, depth, and the joint state after the frame (interpolation needs a
/// sample on both sides). They are the first ones, as the log is in time order.
fn complete_frames(msgs: &[Placed], cut: u64, n: usize) -> usize {
    let complete = |topic: &str, t: i64| {
        msgs.iter()
            .any(|m| m.topic == topic && m.log_time == t as u64 && m.end <= cut)
    };
    let t = Topics::default();
    (0..n)
        .take_while(|&k| {
            let s = frame_stamp(k);
            complete(&t.color, s)
                && complete(&t.camera_info, s)
                && complete(&t.labels, s)
                && complete(&t.depth, s + 3_000_000)
                && complete(&t.joint_states, s + 20_000_000)
        })
        .count()
}

fn info_json(log: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["log", "info", "--json", log.to_str().unwrap()];
    args.extend_from_slice(extra);
    succeeds_json(surfmap().args(&args))
}

/// Fuse `log` (with `extra` options) on one thread under one run name.
fn fuse(dir: &Path, log: &Path, out: &str, extra: &[&str]) -> SurfelMap {
    let (model, light) = (dir.join("model.json"), dir.join("light.json"));
    let mut args = vec!["--run-name", "run"];
    args.extend_from_slice(extra);
    fuse_1(log, &model, &light, &dir.join(out), &args)
}

/// Without the flag: exit 2, one line naming the file and the flag, nothing written.
fn refused(dir: &Path, cut: &Path, complete: usize) {
    let (code, err) = run_surfmap(&["log", "info", cut.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    let name = cut.to_str().unwrap();
    assert!(
        err.contains(name)
            && err.contains("truncated MCAP")
            && err.contains(&format!(
                "pass --allow-truncated to use the {complete} complete messages"
            )),
        "{err}"
    );
    let out = dir.join("refused.surfmap");
    let (model, light) = (dir.join("model.json"), dir.join("light.json"));
    let args = fuse_args(
        name,
        model.to_str().unwrap(),
        light.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let (code, err) = run_surfmap(&args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--allow-truncated"), "{err}");
    assert!(!out.exists(), "fuse wrote a map of a refused log");
}

#[test]
fn a_cut_recording_is_used_up_to_its_last_complete_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let n = 4;
    let full = d.join("full.mcap");
    // uncompressed 8 KB chunks: each image its own chunk, the joint states of a second in two
    write_log_in_time_order(&full, n, 64, 48, ChunkCompression::None, 8 << 10);
    let bytes = std::fs::read(&full).unwrap();
    let msgs = placed(&full);
    let t = Topics::default();
    let end_of = |topic: &str, stamp: i64| {
        msgs.iter()
            .find(|m| m.topic == topic && m.log_time == stamp as u64)
            .unwrap()
            .end
    };
    let chunks = chunk_extents(&bytes);
    assert!(chunks.len() > 10, "{} chunks", chunks.len());
    let chunk_of = |offset: u64| {
        *chunks
            .iter()
            .find(|(s, l)| (*s..s + l).contains(&offset))
            .unwrap()
    };
    let summary = mcap::read::footer(&bytes).unwrap().summary_start;
    let last_chunk = *chunks.last().unwrap();
    let colour_1 = chunk_of(end_of(&t.color, frame_stamp(1)) - 1);
    let depth_2 = end_of(&t.depth, frame_stamp(2) + 3_000_000);
    let labels_2 = end_of(&t.labels, frame_stamp(2));
    let cuts = [
        ("inside the summary", summary + 10),
        ("inside the last chunk", last_chunk.0 + last_chunk.1 / 2),
        (
            "inside an early chunk (frame 1's colour)",
            colour_1.0 + colour_1.1 / 2,
        ),
        ("inside frame 2's depth", depth_2 - 100),
        (
            "after frame 2, before its next joint state",
            labels_2.max(depth_2),
        ),
    ];
    let whole = fuse(d, &full, "full.surfmap", &[]);
    for (what, cut) in cuts {
        let path = d.join("cut.mcap");
        std::fs::write(&path, &bytes[..cut as usize]).unwrap();
        let complete: Vec<&Placed> = msgs.iter().filter(|m| m.end <= cut).collect();
        refused(d, &path, complete.len());

        let info = info_json(&path, &["--allow-truncated"]);
        assert_eq!(info["messages"], complete.len(), "{what}: {info}");
        for topic in [
            &t.color,
            &t.depth,
            &t.joint_states,
            &t.camera_info,
            &t.labels,
        ] {
            let want = complete.iter().filter(|m| &m.topic == topic).count();
            let got = info["topics"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| s["topic"] == topic.as_str())
                .map_or(0, |s| s["count"].as_u64().unwrap() as usize);
            assert_eq!(got, want, "{what}: {topic}");
        }
        let tr = &info["truncated"];
        assert_eq!(tr["file"], path.to_str().unwrap(), "{what}");
        assert_eq!(tr["complete_messages"], complete.len(), "{what}");
        assert_eq!(tr["bytes_total"], cut, "{what}");
        assert!(tr["bytes_read"].as_u64().unwrap() <= cut, "{what}");
        assert_eq!(tr["data_complete"], cut > summary, "{what}");
        let frames = complete_frames(&msgs, cut, n);
        assert_eq!(info["synchronised_frames"], frames, "{what}: {info}");
        let colour = info["color_images"].as_u64().unwrap() as usize;
        let cut_off = info["dropped_by_reason"]["truncated"].as_u64().unwrap_or(0) as usize;
        assert_eq!(colour - frames, cut_off, "{what}: {info}");

        if frames == n {
            let m = fuse(d, &path, "cut.surfmap", &["--allow-truncated"]);
            assert_same_map(&whole, &m, what);
            continue;
        }
        // the map of a log of only the complete frames
        let reference = d.join(format!("first_{frames}.mcap"));
        write_log_in_time_order(&reference, frames, 64, 48, ChunkCompression::None, 8 << 10);
        let want = fuse(d, &reference, "reference.surfmap", &[]);
        let got = fuse(d, &path, "cut.surfmap", &["--allow-truncated"]);
        assert!(got.len() > 100, "{what}: {} surfels", got.len());
        assert_same_map(&want, &got, what);
    }

    // cut inside the magic: not an MCAP file, with the flag or without
    for cut in [0, 5] {
        let path = d.join("stub.mcap");
        std::fs::write(&path, &bytes[..cut]).unwrap();
        for flag in [&[][..], &["--allow-truncated"][..]] {
            let mut args = vec!["log", "info", path.to_str().unwrap()];
            args.extend_from_slice(flag);
            let (code, err) = run_surfmap(&args);
            assert_eq!(code, 2);
            assert!(
                err.contains("stub.mcap") && err.contains("not an MCAP file"),
                "{err}"
            );
        }
    }
}

#[test]
fn a_cut_zstd_chunk_gives_its_decompressed_messages() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let n = 4;
    let full = d.join("full.mcap");
    write_log_in_time_order(&full, n, 64, 48, ChunkCompression::Zstd, 16 << 10);
    let bytes = std::fs::read(&full).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // messages per chunk, from the summary's chunk indexes
    let per_chunk: Vec<(u64, u64, usize)> = summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let k = summary.stream_chunk(&bytes, c).unwrap().count();
            (c.chunk_start_offset, c.chunk_length, k)
        })
        .collect();
    assert!(per_chunk.len() > 4, "{} chunks", per_chunk.len());
    let before = |i: usize| per_chunk[..i].iter().map(|c| c.2).sum::<usize>();
    let path = d.join("cut.mcap");
    for i in [1, per_chunk.len() / 2, per_chunk.len() - 1] {
        let (start, length, k) = per_chunk[i];
        // exactly at a chunk's end: the messages of the chunks before, exactly
        std::fs::write(&path, &bytes[..(start + length) as usize]).unwrap();
        let info = info_json(&path, &["--allow-truncated"]);
        assert_eq!(info["messages"], before(i + 1), "end of chunk {i}");
        // half way through the chunk: those before, and at most all but the last of its own
        std::fs::write(&path, &bytes[..(start + length / 2) as usize]).unwrap();
        let info = info_json(&path, &["--allow-truncated"]);
        let got = info["messages"].as_u64().unwrap() as usize;
        assert!(
            (before(i)..before(i) + k).contains(&got),
            "chunk {i}: {got} messages, {} before it, {k} in it",
            before(i)
        );
        let tr = &info["truncated"];
        assert_eq!(tr["bytes_read"], start, "chunk {i}");
        assert_eq!(tr["cut_record"]["kind"], "chunk");
        assert_eq!(tr["cut_record"]["offset"], start);
        assert_eq!(tr["cut_record"]["bytes"], length);
    }
    // the map of the cut log is the map of its complete frames
    let (start, length, _) = per_chunk[per_chunk.len() / 2];
    std::fs::write(&path, &bytes[..(start + length / 2) as usize]).unwrap();
    let frames = info_json(&path, &["--allow-truncated"])["synchronised_frames"]
        .as_u64()
        .unwrap() as usize;
    assert!((1..n).contains(&frames), "{frames} frames");
    let reference = d.join("reference.mcap");
    write_log_in_time_order(&reference, frames, 64, 48, ChunkCompression::Zstd, 16 << 10);
    let want = fuse(d, &reference, "reference.surfmap", &[]);
    let got = fuse(d, &path, "cut.surfmap", &["--allow-truncated"]);
    assert_same_map(&want, &got, "zstd cut half way through a chunk");

    // one chunk (4 MB chunks) of more than one zstd block (128 KB): cut at 90 %, the messages
    // of its first block are read
    let one = d.join("one_chunk.mcap");
    write_log_in_time_order(&one, 8, 64, 48, ChunkCompression::Zstd, 4 << 20);
    let bytes = std::fs::read(&one).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.chunk_indexes.len(), 1);
    let c = &summary.chunk_indexes[0];
    assert!(
        c.uncompressed_size > 128 << 10,
        "{} bytes",
        c.uncompressed_size
    );
    let in_chunk = summary.stream_chunk(&bytes, c).unwrap().count();
    std::fs::write(
        &path,
        &bytes[..(c.chunk_start_offset + c.chunk_length * 9 / 10) as usize],
    )
    .unwrap();
    let got = info_json(&path, &["--allow-truncated"])["messages"]
        .as_u64()
        .unwrap() as usize;
    assert!((1..in_chunk).contains(&got), "{got} of {in_chunk} messages");
}

#[test]
fn every_cut_point_reads_with_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    write_log_in_time_order(&full, 2, 8, 6, ChunkCompression::Lz4, 2 << 10);
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    let mut last = 0;
    for len in (8..bytes.len()).step_by(61) {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let log =
            InspectionLog::open_with(&cut, &Topics::default(), TruncatedLog::UseCompleteMessages)
                .unwrap_or_else(|e| panic!("cut at {len}: {e}"));
        // never fewer messages for a longer file
        assert!(log.message_count >= last, "cut at {len}");
        last = log.message_count;
        let t = log.truncated.as_ref().expect("the cut is reported");
        assert_eq!(
            (t.bytes_total, t.complete_messages),
            (len as u64, log.message_count)
        );
        // a plan of the cut log reads to its end without an error
        if let Ok(plan) = log.synchronise(&SyncOptions::default()) {
            let frames = log
                .frames(&plan)
                .unwrap()
                .collect::<Result<Vec<_>, _>>()
                .unwrap();
            assert_eq!(frames.len(), plan.frames.len());
        }
    }
    assert_eq!(last as usize, messages(&full).len());
}

#[test]
fn a_bag_folder_whose_last_file_is_cut_is_used_up_to_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    model_and_light(d);
    let n = 4;
    let full = d.join("full.mcap");
    write_log_in_time_order(&full, n, 64, 48, ChunkCompression::None, 8 << 10);
    let uncompressed = || {
        mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(8 << 10))
    };
    // a killed recording: split files, no metadata.yaml (and the same with it)
    let bag = d.join("run");
    let files = split_with(&full, &bag, 60, false, uncompressed());
    assert!(files >= 4, "{files} files");
    let listed = d.join("listed").join("run");
    std::fs::create_dir(listed.parent().unwrap()).unwrap();
    split_with(&full, &listed, 60, true, uncompressed());
    let last = format!("run_{}.mcap", files - 1);
    // every message with where it ends: those of the earlier files are whole
    let mut msgs = Vec::new();
    for k in 0..files {
        let file = bag.join(format!("run_{k}.mcap"));
        let mut p = placed(&file);
        if k + 1 < files {
            p.iter_mut().for_each(|m| m.end = 0);
        }
        msgs.extend(p);
    }
    let last_bytes = std::fs::read(bag.join(&last)).unwrap();
    // cut the last file inside the last frame's colour image
    let cut = placed(&bag.join(&last))
        .iter()
        .find(|m| m.topic == Topics::default().color && m.log_time == frame_stamp(n - 1) as u64)
        .expect("the last file holds the last frame")
        .end
        - 7;
    for folder in [&bag, &listed] {
        std::fs::write(folder.join(&last), &last_bytes[..cut as usize]).unwrap();
    }
    let complete = msgs.iter().filter(|m| m.end <= cut).count();
    let frames = complete_frames(&msgs, cut, n);
    assert!((1..n).contains(&frames), "{frames} frames");

    for folder in [&bag, &listed] {
        let (code, err) = run_surfmap(&["log", "info", folder.to_str().unwrap()]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(&last)
                && err.contains(&format!(
                    "pass --allow-truncated to use the {complete} complete messages"
                )),
            "{err}"
        );
        let info = info_json(folder, &["--allow-truncated"]);
        assert_eq!(info["messages"], complete, "{}", folder.display());
        assert_eq!(info["synchronised_frames"], frames);
        let tr = &info["truncated"];
        assert!(tr["file"].as_str().unwrap().ends_with(&last), "{tr}");
        assert_eq!(tr["bytes_total"], cut);
    }
    let reference = d.join("reference.mcap");
    write_log_in_time_order(&reference, frames, 64, 48, ChunkCompression::None, 8 << 10);
    let want = fuse(d, &reference, "reference.surfmap", &[]);
    let got = fuse(d, &bag, "bag.surfmap", &["--allow-truncated"]);
    assert_same_map(&want, &got, "bag folder with a cut last file");

    // a cut file in the middle of the recording is named, with the flag too
    let middle = bag.join("run_1.mcap");
    let bytes = std::fs::read(&middle).unwrap();
    std::fs::write(&middle, &bytes[..bytes.len() / 2]).unwrap();
    let (code, err) = run_surfmap(&["log", "info", bag.to_str().unwrap(), "--allow-truncated"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("run_1.mcap")
            && err.contains("not the last file of the bag ('run_2.mcap' follows)"),
        "{err}"
    );
}
