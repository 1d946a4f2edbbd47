//! One read of `surfmap fuse --follow` as a function of the recording's length: logs of 30, 300
//! and 1000 frames of 640×480 (noisy rgb8 colour and 16UC1 depth, so that zstd cannot shrink
//! them much, camera info per frame, six joints at 100 Hz, one frame a second, written in time
//! order in the writer's 4 MB zstd chunks, as a recorder writes them), each cut half way
//! through its last chunk, as the follower finds a file that `ros2 bag record` is still
//! writing. The logs are cached in `CARGO_TARGET_TMPDIR` (1.5 GB for 1000 frames) and read
//! from the page cache.
//!
//! The parts of one read (`<part>_<frames>`):
//! - `stream`: every message streamed from the start (zstd decompression, chunk CRCs), nothing
//!   decoded: the mcap crate's reader with the options `surfmap` uses;
//! - `pass_one`: `InspectionLog::open_with(.., UseCompleteMessages)`, what the follower calls
//!   on every read (stream + decode and check each image, keep the small messages);
//! - `synchronise`: planning the frames of that log;
//! - `pass_two_last_frame`: the second pass for the last planned frame alone (the follower
//!   reads the images of the frames a read decided: the file is streamed from its start up to
//!   them);
//! - `read`: pass one, synchronise and pass two of the last frame: one read of the follower
//!   (before fusing), as it read before `log::GrowingLog`;
//! - `incremental_pass_one`, `incremental_pass_two_last_frame`, `incremental_read`: the same
//!   with a `GrowingLog` that had read the log cut half way through the chunk before (so the
//!   read takes that chunk's second half and half of the last one, about 6 MB), as the
//!   follower reads now.
//!
//! `cargo bench --bench follow_read -- --warm-up-time 1 --measurement-time 5`
// criterion_group! generates an undocumented pub fn
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use criterion::BatchSize;
use criterion::{criterion_group, criterion_main, Criterion};
use surfmap::frame::{CameraIntrinsics, DepthImage, RgbImage};
use surfmap::log::{
    DepthEncoding, GrowingLog, InspectionLog, LogWriter, SyncOptions, SyncPlan, Topics,
    TruncatedLog,
};
use surfmap::robot::JointPositions;
use surfmap::sim::rng::mix64 as hash;

const SIZES: [usize; 3] = [30, 300, 1000];
const T0: i64 = 1_700_000_000_000_000_000;

/// A finished log of `n` frames (see the module documentation).
fn write_log(path: &Path, n: usize) {
    let (w, h) = (640usize, 480usize);
    let part = path.with_extension("part");
    let mut wr = LogWriter::create(&part, &Topics::default()).unwrap();
    let cam = CameraIntrinsics::centred(w as u32, h as u32, 525.0);
    let names = ["j1", "j2", "j3", "j4", "j5", "j6"];
    let q = JointPositions::from_pairs(names.iter().map(|n| (*n, 0.1)));
    for s in 0..=(n as i64 * 100) {
        wr.write_joint_state(T0 + s * 10_000_000, &q).unwrap();
        if s % 100 == 50 {
            let k = (s / 100) as u64;
            let t = T0 + s * 10_000_000;
            let mut rgb = RgbImage::new(w, h);
            for (i, b) in rgb.data.iter_mut().enumerate() {
                let x = (i / 3) % w;
                *b = ((x / 3) as u64 + (hash(i as u64 + k * 1_000_003) & 15)) as u8;
            }
            let mut depth = DepthImage::new(w, h);
            for (i, z) in depth.data.iter_mut().enumerate() {
                *z = (700 + (hash(i as u64 ^ (k << 40)) % 8)) as f32 * 1e-3;
            }
            wr.write_camera_info(t, &cam, "c").unwrap();
            wr.write_color(t, &rgb, "c").unwrap();
            wr.write_depth(t, &depth, DepthEncoding::Millimetres16, "c")
                .unwrap();
        }
    }
    wr.finish().unwrap();
    std::fs::rename(&part, path).unwrap();
}

/// The log of `n` frames cut half way through its last chunk (cached).
fn cut_log(n: usize) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("follow_read_bench");
    std::fs::create_dir_all(&dir).unwrap();
    let cut = dir.join(format!("cut_{n}.mcap"));
    if cut.is_file() {
        return cut;
    }
    let whole = dir.join(format!("frames_{n}.mcap"));
    if !whole.is_file() {
        write_log(&whole, n);
    }
    let bytes = std::fs::read(&whole).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    let end = (last.chunk_start_offset + last.chunk_length / 2) as usize;
    std::fs::write(&cut, &bytes[..end]).unwrap();
    std::fs::remove_file(&whole).unwrap();
    cut
}

fn open(path: &Path) -> InspectionLog {
    InspectionLog::open_with(path, &Topics::default(), TruncatedLog::UseCompleteMessages).unwrap()
}

/// The plan of the last planned frame alone.
fn last_frame(plan: &SyncPlan) -> SyncPlan {
    SyncPlan {
        frames: plan.frames.last().cloned().into_iter().collect(),
        dropped: Vec::new(),
    }
}

fn pass_two(log: &InspectionLog, plan: &SyncPlan) -> usize {
    let mut n = 0;
    for f in log.frames(&last_frame(plan)).unwrap() {
        f.unwrap();
        n += 1;
    }
    n
}

/// (start, length) of every whole chunk of the MCAP file at `path`, from its record framing.
fn chunks(path: &Path) -> Vec<(u64, u64)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path).unwrap();
    let len = f.metadata().unwrap().len();
    let (mut pos, mut out) = (8u64, Vec::new());
    while pos + 9 <= len {
        let mut head = [0u8; 9];
        f.seek(SeekFrom::Start(pos)).unwrap();
        f.read_exact(&mut head).unwrap();
        let end = pos + 9 + u64::from_le_bytes(head[1..].try_into().unwrap());
        if end > len {
            break;
        }
        if head[0] == 0x06 {
            out.push((pos, end - pos));
        }
        pos = end;
    }
    out
}

/// A [`GrowingLog`] that has read the log at `path` cut half way through its last whole chunk,
/// the file then grown to `path`'s length (the next read's new bytes: that chunk's second half
/// and half of the next one); the live file's path.
fn primed(path: &Path, n: usize) -> (GrowingLog, PathBuf) {
    let bytes = std::fs::read(path).unwrap();
    let (start, length) = *chunks(path).last().unwrap();
    let live = path.with_file_name(format!("live_{n}.mcap"));
    std::fs::write(&live, &bytes[..(start + length / 2) as usize]).unwrap();
    let mut growing = GrowingLog::new(&live, &Topics::default());
    growing.read().unwrap();
    std::fs::write(&live, &bytes).unwrap();
    (growing, live)
}

fn bench(c: &mut Criterion) {
    let sync = SyncOptions::default();
    let mut g = c.benchmark_group("follow_read");
    g.sample_size(10);
    for n in SIZES {
        let path = cut_log(n);
        let log = open(&path);
        let plan = log.synchronise(&sync).unwrap();
        eprintln!(
            "{n} frames: {} bytes cut at byte {}, {} messages, {} frames planned, {} dropped",
            std::fs::metadata(&path).unwrap().len(),
            log.truncated.as_ref().unwrap().bytes_read,
            log.message_count,
            plan.frames.len(),
            plan.dropped.len()
        );
        assert!(plan.frames.len() + 3 >= n, "{} frames", plan.frames.len());
        g.bench_function(format!("stream_{n}"), |b| {
            b.iter(|| {
                let file = std::fs::File::open(&path).unwrap();
                let options = mcap::sans_io::LinearReaderOptions::default()
                    .with_validate_chunk_crcs(true)
                    .with_record_length_limit(surfmap::log::reader::MAX_RECORD_BYTES);
                let reader = mcap::io::MessageReader::new_with_options(
                    std::io::BufReader::with_capacity(1 << 20, file),
                    options,
                );
                reader.take_while(|m| m.is_ok()).count()
            })
        });
        g.bench_function(format!("pass_one_{n}"), |b| b.iter(|| open(&path)));
        g.bench_function(format!("synchronise_{n}"), |b| {
            b.iter(|| log.synchronise(&sync).unwrap())
        });
        g.bench_function(format!("pass_two_last_frame_{n}"), |b| {
            b.iter(|| pass_two(&log, &plan))
        });
        g.bench_function(format!("read_{n}"), |b| {
            b.iter(|| {
                let log = open(&path);
                let plan = log.synchronise(&sync).unwrap();
                pass_two(&log, &plan)
            })
        });
        let (growing, live) = primed(&path, n);
        let mut probe = growing.clone();
        let read = probe.read().unwrap();
        eprintln!(
            "{n} frames, incremental: {} new bytes read ({} messages), {} frames planned",
            probe.last_read().bytes,
            probe.last_read().messages,
            read.synchronise(&sync).unwrap().frames.len()
        );
        g.bench_function(format!("incremental_pass_one_{n}"), |b| {
            b.iter_batched(
                || growing.clone(),
                |mut g| g.read().unwrap(),
                BatchSize::LargeInput,
            )
        });
        let incremental = probe.read().unwrap();
        let incremental_plan = incremental.synchronise(&sync).unwrap();
        g.bench_function(format!("incremental_pass_two_last_frame_{n}"), |b| {
            b.iter(|| pass_two(&incremental, &incremental_plan))
        });
        g.bench_function(format!("incremental_read_{n}"), |b| {
            b.iter_batched(
                || growing.clone(),
                |mut g| {
                    let log = g.read().unwrap();
                    let plan = log.synchronise(&sync).unwrap();
                    pass_two(&log, &plan)
                },
                BatchSize::LargeInput,
            )
        });
        std::fs::remove_file(&live).unwrap();
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
