//! An output path in a folder that does not exist is a one-line error naming the file, the flag
//! and the folder, exit status 2, given before any work: `fuse` does not analyse the log first,
//! `export` writes none of its other outputs, `merge` reads nothing into a map it cannot write.

mod common;

use common::{fuse_args, model_and_light, run_surfmap, write_log};
use surfmap::log::{ChunkCompression, DepthEncoding};

const MAP: &str = "tests/fixtures/map_v1/bridge_v1.surfmap";

#[test]
fn outputs_in_missing_folders_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_folder");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let (model, light) = model_and_light(dir.path());
    let log = dir.path().join("sweep.mcap");
    write_log(
        &log,
        3,
        32,
        24,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let out = dir.path().join("ok.map");
    let fuse = |out: &str, stats: &str| {
        let (log, model, light) = (s(&log), s(&model), s(&light));
        let mut args = fuse_args(&log, &model, &light, out);
        args.extend(["--stats", stats]);
        run_surfmap(&args)
    };
    let bad_map = missing.join("m.map");
    let (code, err) = fuse(&s(&bad_map), &s(&dir.path().join("stats.json")));
    assert_eq!(code, 2);
    assert!(
        err.contains(&format!("{}: cannot write --out", bad_map.display()))
            && err.contains(&format!("the folder {} does not exist", missing.display())),
        "{err}"
    );
    assert!(!dir.path().join("stats.json").exists());
    let (code, err) = fuse(&s(&out), &s(&missing.join("stats.json")));
    assert_eq!(code, 2);
    assert!(err.contains("cannot write --stats"), "{err}");
    assert!(!out.exists(), "no map written before the error");
    // the same log and outputs in existing folders fuse
    let (code, err) = fuse(&s(&out), &s(&dir.path().join("stats.json")));
    assert_eq!(code, 0, "{err}");

    let ply = dir.path().join("map.ply");
    let (code, err) = run_surfmap(&[
        "export",
        "--map",
        MAP,
        "--ply",
        &s(&ply),
        "--report",
        &s(&missing.join("areas.json")),
        "--no-brdf",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot write --report"), "{err}");
    assert!(
        !ply.exists(),
        "the PLY is not written when the report cannot be"
    );
    let (code, err) = run_surfmap(&["export", "--map", MAP, "--ply", &s(dir.path())]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot write --ply: it is a folder"), "{err}");

    let (code, err) = run_surfmap(&["merge", MAP, "--out", &s(&bad_map)]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot write --out"), "{err}");
    assert!(!missing.exists());
}
