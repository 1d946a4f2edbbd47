//! The gaps a fresh-user audit of every command found in the bad-input rules (DESIGN.md: one line
//! on stderr naming the file or argument and what is wrong, exit status 2, no panic, nothing
//! half-written, an output that existed untouched, no new partial file or folder), each a case
//! of a table run against the real binary: an output that is one of the inputs (`export --ply
//! MAP` replaced the map, `classify --out FRAME` the frame's labels, `simulate sweep --out
//! STRUCTURE` the structure), two outputs naming one file, clap's multi-line usage errors,
//! nonsense values that were accepted or failed only after the work (a 10⁶-pixel picture width
//! aborted on memory), files with wrong content that loaded (duplicate class names, a NaN joint
//! origin), `--world-frame` silently ignored, a failed run leaving a new folder, and a closed
//! stdout panicking.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{fuse_args, model_and_light, succeeds, surfmap, write_log, SMALL_CAMERA};
use surfmap::log::{ChunkCompression, DepthEncoding};

/// One bad command line: what stderr's one line must name, which files must keep their bytes
/// and which paths must not exist afterwards.
struct Case<'a> {
    what: &'a str,
    args: Vec<String>,
    names: Vec<&'a str>,
    untouched: Vec<PathBuf>,
    absent: Vec<PathBuf>,
}

fn case<'a>(what: &'a str, args: &[&str], names: &[&'a str]) -> Case<'a> {
    Case {
        what,
        args: args.iter().map(|s| s.to_string()).collect(),
        names: names.to_vec(),
        untouched: Vec::new(),
        absent: Vec::new(),
    }
}

impl Case<'_> {
    fn untouched(mut self, paths: &[&Path]) -> Self {
        self.untouched.extend(paths.iter().map(|p| p.to_path_buf()));
        self
    }
    fn absent(mut self, paths: &[&Path]) -> Self {
        self.absent.extend(paths.iter().map(|p| p.to_path_buf()));
        self
    }
}

/// Run every case; collect all failures and report them together.
fn run_all(cases: Vec<Case>) {
    let mut failures = Vec::new();
    for c in cases {
        let before: Vec<Vec<u8>> = c
            .untouched
            .iter()
            .map(|p| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
            .collect();
        let out = surfmap().args(&c.args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        let mut wrong = Vec::new();
        if out.status.code() != Some(2) {
            wrong.push(format!("exit status {:?}", out.status.code()));
        }
        if err.contains("panicked") || err.contains("backtrace") {
            wrong.push("panicked".into());
        }
        if lines.len() != 1 {
            wrong.push(format!("{} stderr lines", lines.len()));
        }
        for n in &c.names {
            if !err.contains(n) {
                wrong.push(format!("does not name '{n}'"));
            }
        }
        for (p, b) in c.untouched.iter().zip(&before) {
            if std::fs::read(p).ok().as_ref() != Some(b) {
                wrong.push(format!("{} changed", p.display()));
            }
        }
        for p in &c.absent {
            if p.exists() {
                wrong.push(format!("{} was created", p.display()));
            }
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{}: {} (stderr: {})",
                c.what,
                wrong.join(", "),
                err.trim()
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// Render a 64×48 frame of `maps/plane.json` in `material` into `dir`.
fn frame(dir: &Path, material: &str) {
    succeeds(
        surfmap()
            .args([
                "simulate",
                "frame",
                "--scene",
                "maps/plane.json",
                "--material",
                material,
            ])
            .args(SMALL_CAMERA)
            .arg("--out")
            .arg(dir),
    );
}

/// The inputs the cases share: two frames, an rgb model of them, a light, a small log, a map
/// fused from it, a copy of the bridge structure.
struct Inputs {
    dir: tempfile::TempDir,
    painted: PathBuf,
    timber: PathBuf,
    rgb_model: PathBuf,
    kd_model: PathBuf,
    light: PathBuf,
    log: PathBuf,
    map: PathBuf,
    structure: PathBuf,
}

fn inputs() -> Inputs {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (painted, timber) = (d.join("painted"), d.join("timber"));
    frame(&painted, "painted");
    frame(&timber, "timber");
    let rgb_model = d.join("rgb_model.json");
    succeeds(
        surfmap()
            .args([
                "train",
                "--features",
                "rgb",
                "--classes",
                "a,b",
                "--c",
                "1",
                "--gamma",
                "1",
            ])
            .args(["--stride", "4", "--train", &format!("{}:a", s(&painted))])
            .args([
                "--train",
                &format!("{}:b", s(&timber)),
                "--out",
                &s(&rgb_model),
            ]),
    );
    let (kd_model, light) = model_and_light(d);
    let log = d.join("run.mcap");
    write_log(
        &log,
        2,
        16,
        12,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let map = d.join("run.surfmap");
    succeeds(surfmap().args(fuse_args(&s(&log), &s(&kd_model), &s(&light), &s(&map))));
    let structure = d.join("bridge.json");
    std::fs::copy("maps/bridge_channel.json", &structure).unwrap();
    Inputs {
        dir,
        painted,
        timber,
        rgb_model,
        kd_model,
        light,
        log,
        map,
        structure,
    }
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_and_nothing_changes() {
    let i = inputs();
    let d = i.dir.path();
    let (map, log, light, kd, rgbm) = (
        s(&i.map),
        s(&i.log),
        s(&i.light),
        s(&i.kd_model),
        s(&i.rgb_model),
    );
    let (painted, timber) = (s(&i.painted), s(&i.timber));
    let labels = i.painted.join("labels.png");
    let height = d.join("h.csv");
    std::fs::write(&height, "1,2,3\n4,5,6\n7,8,10\n").unwrap();
    let a_ply = d.join("a.ply");
    let fuse = |out: &str, extra: &[&str]| {
        let mut v = fuse_args(&log, &kd, &light, out);
        v.extend(extra);
        v.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let fresh_map = s(&d.join("fresh.surfmap"));
    run_all(vec![
        case(
            "export --ply MAP",
            &["export", "--map", &map, "--ply", &map],
            &[&map, "--ply", "--map"],
        )
        .untouched(&[&i.map]),
        case(
            "export --report = --ply",
            &[
                "export",
                "--map",
                &map,
                "--ply",
                &s(&a_ply),
                "--report",
                &s(&a_ply),
            ],
            &["--ply and --report name the same file"],
        )
        .absent(&[&a_ply]),
        case(
            "export --csv = --report",
            &[
                "export",
                "--map",
                &map,
                "--report",
                &s(&d.join("r.json")),
                "--csv",
                &s(&d.join("r.json")),
            ],
            &["--report and --csv name the same file"],
        )
        .absent(&[&d.join("r.json")]),
        case(
            "evaluate --json MAP",
            &[
                "evaluate",
                "--map",
                &map,
                "--truth",
                "maps/plane.json",
                "--json",
                &map,
            ],
            &["--json would overwrite the input --map"],
        )
        .untouched(&[&i.map]),
        case(
            "report --out MAP",
            &["report", "--map", &map, "--out", &map],
            &["--out", "--map"],
        )
        .untouched(&[&i.map]),
        case(
            "plan --out MAP",
            &[
                "plan",
                "--map",
                &map,
                "--robot",
                "robots/ur5e_camera.urdf",
                "--camera-frame",
                "camera_color_optical_frame",
                "--views",
                "1",
                "--out",
                &map,
            ],
            &["--out would overwrite the input --map"],
        )
        .untouched(&[&i.map]),
        case(
            "fuse --out MODEL",
            &fuse(&kd, &[])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            &[&kd, "--model"],
        )
        .untouched(&[&i.kd_model]),
        case(
            "fuse --stats LOG",
            &fuse(&fresh_map, &["--stats", &log])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            &["--stats would overwrite the input --log"],
        )
        .untouched(&[&i.log])
        .absent(&[Path::new(&fresh_map)]),
        case(
            "fuse --stats INTO",
            &fuse(&fresh_map, &["--into", &map, "--stats", &map])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            &["--stats would overwrite the input --into"],
        )
        .untouched(&[&i.map]),
        case(
            "roughness --out HEIGHT",
            &[
                "roughness",
                "--height",
                &s(&height),
                "--spacing-um",
                "1",
                "--out",
                &s(&height),
            ],
            &["--out would overwrite the input --height"],
        )
        .untouched(&[&height]),
        case(
            "train --out FRAME/rgb.png",
            &[
                "train",
                "--features",
                "rgb",
                "--classes",
                "a,b",
                "--train",
                &format!("{painted}:a"),
                "--train",
                &format!("{timber}:b"),
                "--out",
                &s(&i.painted.join("rgb.png")),
            ],
            &["rgb.png", "--out would overwrite the input --train"],
        )
        .untouched(&[&i.painted.join("rgb.png")]),
        case(
            "train --export-libsvm = --out",
            &[
                "train",
                "--features",
                "rgb",
                "--classes",
                "a,b",
                "--train",
                &format!("{painted}:a"),
                "--train",
                &format!("{timber}:b"),
                "--out",
                &s(&d.join("m.json")),
                "--export-libsvm",
                &s(&d.join("m.json")),
            ],
            &["--out and --export-libsvm name the same file"],
        )
        .absent(&[&d.join("m.json")]),
        case(
            "classify --out FRAME (labels.png)",
            &[
                "classify", "--model", &rgbm, "--frame", &painted, "--out", &painted,
            ],
            &["labels.png", "--out would overwrite the input --frame"],
        )
        .untouched(&[&labels])
        .absent(&[&i.painted.join("posterior.npy")]),
        case(
            "calibrate --out FRAME/camera.json",
            &[
                "calibrate",
                "--frame",
                &painted,
                "--out",
                &s(&i.painted.join("camera.json")),
            ],
            &["camera.json", "--out would overwrite the input --frame"],
        )
        .untouched(&[&i.painted.join("camera.json")]),
        case(
            "features --out LIGHT",
            &[
                "features", "--frame", &painted, "--kind", "rgb", "--light", &light, "--out",
                &light,
            ],
            &["--out would overwrite the input --light"],
        )
        .untouched(&[&i.light]),
        case(
            "simulate sweep --out STRUCTURE",
            &[
                "simulate",
                "sweep",
                "--robot",
                "robots/ur5e_camera.urdf",
                "--structure",
                &s(&i.structure),
                "--out",
                &s(&i.structure),
                "--columns",
                "1",
                "--rows",
                "1",
            ],
            &["--out would overwrite the input --structure"],
        )
        .untouched(&[&i.structure]),
        case(
            "simulate sweep --truth = --out",
            &[
                "simulate",
                "sweep",
                "--robot",
                "robots/ur5e_camera.urdf",
                "--structure",
                &s(&i.structure),
                "--out",
                &s(&d.join("w.mcap")),
                "--truth",
                &s(&d.join("w.mcap")),
                "--columns",
                "1",
                "--rows",
                "1",
            ],
            &["--out and --truth name the same file"],
        )
        .absent(&[&d.join("w.mcap")]),
        case(
            "simulate frame --out with the scene's name inside",
            &[
                "simulate",
                "frame",
                "--scene",
                &s(&i.painted.join("camera.json")),
                "--out",
                &painted,
            ],
            &["--out would overwrite the input --scene"],
        )
        .untouched(&[&i.painted.join("camera.json")]),
    ]);
    // in place stays allowed where the command reads its input whole first: merge and fuse --into
    succeeds(surfmap().args(["merge", &map, "--out", &map]));
}

#[test]
fn usage_errors_are_one_line_naming_the_argument_and_the_help() {
    run_all(vec![
        case(
            "invalid value",
            &[
                "train",
                "--features",
                "hsv",
                "--classes",
                "a,b",
                "--out",
                "x.json",
            ],
            &[
                "'--features <FEATURES>'",
                "unknown feature kind 'hsv'",
                "see `surfmap train --help`",
            ],
        ),
        case(
            "missing argument",
            &["merge", "--out", "x.surfmap"],
            &[
                "required arguments were not provided: <MAPS>",
                "see `surfmap merge --help`",
            ],
        ),
        case(
            "misspelt flag with its tip",
            &[
                "simulate",
                "frame",
                "--sceen",
                "maps/plane.json",
                "--out",
                "x",
            ],
            &[
                "'--sceen'",
                "tip: a similar argument exists: '--scene'",
                "see `surfmap simulate frame --help`",
            ],
        ),
        case(
            "not a number",
            &[
                "plan",
                "--map",
                "m",
                "--robot",
                "r",
                "--camera-frame",
                "c",
                "--views",
                "x",
                "--out",
                "v.json",
            ],
            &["'--views <VIEWS>'", "see `surfmap plan --help`"],
        ),
        case(
            "demo step parsing",
            &[
                "demo",
                "--features",
                "hsv",
                "--out",
                "target/never_made_by_the_audit_test",
            ],
            &["--features 'hsv'"],
        )
        .absent(&[Path::new("target/never_made_by_the_audit_test")]),
    ]);
}

#[test]
fn options_that_would_be_ignored_are_refused() {
    let i = inputs();
    let d = i.dir.path();
    let (map, log, light, kd) = (s(&i.map), s(&i.log), s(&i.light), s(&i.kd_model));
    let out = d.join("out.surfmap");
    let out_s = s(&out);
    let mut into = fuse_args(&log, &kd, &light, &out_s);
    into.extend(["--into", &map, "--cell-size-m", "0.05"]);
    let ply = d.join("x.ply");
    run_all(vec![
        // a new map's settings with --into were silently the existing map's
        case(
            "fuse --into with --cell-size-m",
            &into,
            &["'--into <INTO>'", "'--cell-size-m <CELL_SIZE_M>'"],
        )
        .untouched(&[&i.map])
        .absent(&[&out]),
        case(
            "export --no-brdf with --light-intensity",
            &[
                "export",
                "--map",
                &map,
                "--ply",
                &s(&ply),
                "--no-brdf",
                "--light-intensity",
                "0.5",
            ],
            &["'--no-brdf'", "--light-intensity"],
        )
        .absent(&[&ply]),
        case(
            "train --libsvm-model with --c",
            &[
                "train",
                "--features",
                "rgb",
                "--classes",
                "a,b",
                "--libsvm-model",
                "m.txt",
                "--c",
                "1",
                "--out",
                &s(&d.join("m.json")),
            ],
            &["--libsvm-model", "'--c <C>'"],
        )
        .absent(&[&d.join("m.json")]),
        case(
            "log info --camera-link without --robot",
            &["log", "info", &log, "--camera-link", "tool0"],
            &["--robot <ROBOT>"],
        ),
    ]);
}

#[test]
fn nonsense_values_are_refused_before_any_work_or_output() {
    let i = inputs();
    let d = i.dir.path();
    let (map, log, light, kd) = (s(&i.map), s(&i.log), s(&i.light), s(&i.kd_model));
    let pics = d.join("pics");
    let html = d.join("r.html");
    let new_map = d.join("new.surfmap");
    let mcap = d.join("w.mcap");
    let stack = d.join("stack");
    let fuse = |extra: &[&str]| {
        let mut v = fuse_args(&log, &kd, &light, "PLACEHOLDER");
        v.extend(extra);
        v.iter()
            .map(|a| {
                if *a == "PLACEHOLDER" {
                    s(&new_map)
                } else {
                    a.to_string()
                }
            })
            .collect::<Vec<_>>()
    };
    let sweep = |extra: &[&str]| {
        let mut a = vec![
            "simulate",
            "sweep",
            "--robot",
            "robots/ur5e_camera.urdf",
            "--structure",
            "maps/bridge_channel.json",
        ];
        a.extend(extra);
        let mut a: Vec<String> = a.iter().map(|x| x.to_string()).collect();
        a.extend(["--out".to_string(), s(&mcap)]);
        a
    };
    let v = |a: &[&str]| a.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    let c = |what: &'static str, args: Vec<String>, names: &[&'static str]| Case {
        what,
        args,
        names: names.to_vec(),
        untouched: Vec::new(),
        absent: Vec::new(),
    };
    let ur5 = [
        "robot",
        "ik",
        "--robot",
        "robots/ur5e_camera.urdf",
        "--link",
        "tool0",
        "--position",
        "0.3,0.2,0.3",
        "--quaternion-xyzw",
        "0,0,0,1",
    ];
    let ik = |extra: &[&str]| {
        ur5.iter()
            .chain(extra)
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
    };
    let joints = "shoulder_pan_joint=0,shoulder_lift_joint=-1,elbow_joint=100,wrist_1_joint=0,wrist_2_joint=0,wrist_3_joint=0";
    let inspect = |extra: &[&str]| {
        let mut v = vec![
            "simulate".to_string(),
            "inspect".into(),
            "--out".into(),
            s(&d.join("inspect")),
        ];
        v.extend(extra.iter().map(|a| a.to_string()));
        v
    };
    let mut cases = vec![
        c(
            "export --picture-width 10⁶ (aborted on memory)",
            v(&[
                "export",
                "--map",
                &map,
                "--pictures",
                &s(&pics),
                "--picture-width",
                "1000000",
            ]),
            &[
                "--picture-width",
                "picture width 1000000 px must be 200–16384",
            ],
        ),
        c(
            "export --picture-width 0 (was 200 silently)",
            v(&[
                "export",
                "--map",
                &map,
                "--pictures",
                &s(&pics),
                "--picture-width",
                "0",
            ]),
            &["--picture-width"],
        ),
        c(
            "report --picture-width 10⁶",
            v(&[
                "report",
                "--map",
                &map,
                "--out",
                &s(&html),
                "--picture-width",
                "1000000",
            ]),
            &["--picture-width"],
        ),
        c(
            "fuse --world-frame not in tf (was ignored)",
            fuse(&["--world-frame", "no_such_frame"]),
            &[s(&i.log).leak(), "no_base_pose"],
        ),
        c(
            "fuse --max-joint-speed -1",
            fuse(&["--max-joint-speed=-1"]),
            &["--max-joint-speed -1"],
        ),
        c(
            "fuse --run-name ''",
            fuse(&["--run-name="]),
            &["--run-name"],
        ),
        c(
            "calibrate T_r > T_s",
            vec![
                "calibrate".into(),
                "--frame".into(),
                s(&i.painted),
                "--out".into(),
                s(&d.join("l.json")),
                "--diffuse-threshold".into(),
                "255".into(),
            ],
            &["--diffuse-threshold 255", "--saturation-threshold 250"],
        ),
        c(
            "sweep --span-m -1",
            sweep(&["--span-m=-1"]),
            &["--span-m -1"],
        ),
        c(
            "sweep --exposure 0",
            sweep(&["--exposure", "0"]),
            &["--exposure 0"],
        ),
        c(
            "sweep --tilts-deg 95",
            sweep(&["--tilts-deg", "95"]),
            &["--tilts-deg: 95°"],
        ),
        c(
            "sweep --columns 0",
            sweep(&["--columns", "0"]),
            &["--columns"],
        ),
        c(
            "sweep --focal-px 0",
            sweep(&["--focal-px", "0"]),
            &["--width/--height/--focal-px"],
        ),
        c(
            "stack --faulty unknown (was ignored)",
            vec![
                "simulate".into(),
                "stack".into(),
                "--out".into(),
                s(&stack),
                "--faulty".into(),
                "led_z9".into(),
            ],
            &["faulty LED 'led_z9'"],
        ),
        c(
            "stack --noise-relative -1 (was 0 silently)",
            vec![
                "simulate".into(),
                "stack".into(),
                "--out".into(),
                s(&stack),
                "--noise-relative=-1".into(),
            ],
            &["--noise-relative -1"],
        ),
        c(
            "ik --seeds 0 (was 1 silently)",
            ik(&["--seeds", "0"]),
            &["--seeds"],
        ),
        c(
            "ik --position-tolerance 0",
            ik(&["--position-tolerance", "0"]),
            &["--position-tolerance 0"],
        ),
        c(
            "fk beyond a joint limit",
            vec![
                "robot".into(),
                "fk".into(),
                "--robot".into(),
                "robots/ur5e_camera.urdf".into(),
                "--link".into(),
                "tool0".into(),
                "--joints".into(),
                joints.into(),
            ],
            &[
                "robots/ur5e_camera.urdf",
                "'elbow_joint' = 100 is outside its limits",
            ],
        ),
        c(
            "plan --candidates 0",
            vec![
                "plan".into(),
                "--map".into(),
                map.clone(),
                "--robot".into(),
                "robots/ur5e_camera.urdf".into(),
                "--camera-frame".into(),
                "camera_color_optical_frame".into(),
                "--views".into(),
                "1".into(),
                "--candidates".into(),
                "0".into(),
                "--out".into(),
                s(&d.join("v.json")),
            ],
            &["--candidates"],
        ),
        c(
            "inspect --target 2 (was not checked)",
            inspect(&["--target", "2"]),
            &["--target 2"],
        ),
        c(
            "inspect --sweep-layers 0 (was 1 silently)",
            inspect(&["--sweep-layers", "0"]),
            &["--sweep-layers"],
        ),
        c(
            "inspect --tail-at 0",
            inspect(&["--tail-at", "0", "--views", "3"]),
            &["--tail-at 0"],
        ),
        c(
            "inspect --measure-frames 0 (wrote an empty model)",
            inspect(&[
                "--measure-model",
                &s(&d.join("om.json")),
                "--measure-frames",
                "0",
            ]),
            &["--measure-frames"],
        ),
        c(
            "inspect with a model of another camera (failed after the set-up)",
            inspect(&["--model", &kd_sized(&i)]),
            &["trained on 64x48", "retrain"],
        ),
        c(
            "experiment --width 0 (failed after rendering)",
            vec!["experiment".into(), "--width".into(), "0".into()],
            &["--width/--height 0x480"],
        ),
        c(
            "experiment --c 0 (failed after rendering)",
            vec!["experiment".into(), "--c".into(), "0".into()],
            &["--c 0"],
        ),
    ];
    for case in cases.iter_mut() {
        case.absent = vec![
            pics.clone(),
            html.clone(),
            new_map.clone(),
            mcap.clone(),
            stack.clone(),
            d.join("inspect"),
            d.join("om.json"),
            d.join("v.json"),
            d.join("l.json"),
        ];
    }
    cases.push(
        c(
            "train labels beyond --classes (were dropped silently)",
            vec![
                "train".into(),
                "--features".into(),
                "rgb".into(),
                "--classes".into(),
                "a,b".into(),
                "--train".into(),
                s(&labelled_frame(&i, 3)),
                "--train".into(),
                format!("{}:b", s(&i.timber)),
                "--out".into(),
                s(&d.join("m.json")),
            ],
            &["labels.png: label 3", "--classes"],
        )
        .absent(&[&d.join("m.json")]),
    );
    let brdf_stack = d.join("ok_stack");
    succeeds(surfmap().args([
        "simulate",
        "stack",
        "--width",
        "16",
        "--height",
        "12",
        "--out",
        &s(&brdf_stack),
    ]));
    for (flag, v) in [
        ("--shadow-threshold", "2"),
        ("--mask-threshold", "-1"),
        ("--shadow-threshold", "NaN"),
    ] {
        cases.push(
            c(
                "brdf threshold outside [0, 1) (was accepted)",
                vec![
                    "brdf".into(),
                    "--stack".into(),
                    s(&brdf_stack),
                    "--out".into(),
                    s(&d.join("fit")),
                    format!("{flag}={v}"),
                ],
                &[flag],
            )
            .absent(&[&d.join("fit")]),
        );
    }
    run_all(cases);
}

/// A kd model file of `i`'s classes that says it was trained on 64×48 frames.
fn kd_sized(i: &Inputs) -> String {
    let p = i.dir.path().join("kd_64x48.json");
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&i.kd_model).unwrap()).unwrap();
    v["image_size"] = serde_json::json!([64, 48]);
    std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
    s(&p)
}

/// A copy of the painted frame whose labels are all `label`.
fn labelled_frame(i: &Inputs, label: u8) -> PathBuf {
    let dir = i.dir.path().join(format!("labelled_{label}"));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["rgb.png", "depth.png", "camera.json"] {
        std::fs::copy(i.painted.join(f), dir.join(f)).unwrap();
    }
    let mut l = surfmap::frame::LabelImage::new(64, 48);
    l.data.fill(label);
    l.write_png(&dir.join("labels.png")).unwrap();
    dir
}

#[test]
fn files_with_wrong_content_are_named() {
    let i = inputs();
    let d = i.dir.path();
    let model: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&i.kd_model).unwrap()).unwrap();
    let edit = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = model.clone();
        f(&mut v);
        let p = d.join(name);
        std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
        s(&p)
    };
    let dup = edit("dup.json", &|v| {
        v["classes"] = serde_json::json!(["a", "a", "b", "c"])
    });
    let normal = edit("normal.json", &|v| {
        v["feature"] = serde_json::json!("normal")
    });
    let urdf = std::fs::read_to_string("robots/ur5e_camera.urdf").unwrap();
    let first_joint = urdf.find("<joint ").unwrap();
    let first_origin =
        first_joint + urdf[first_joint..].find("<origin xyz=\"").unwrap() + "<origin xyz=\"".len();
    let nan_urdf = d.join("nan.urdf");
    std::fs::write(
        &nan_urdf,
        // the joint's x (its first number, "0") becomes NaN
        format!("{}nan{}", &urdf[..first_origin], &urdf[first_origin + 1..]),
    )
    .unwrap();
    let folder_log = d.join("run_folder");
    std::fs::create_dir(&folder_log).unwrap();
    let painted = s(&i.painted);
    let light = s(&i.light);
    let out = d.join("classified");
    run_all(vec![
        case("model with a class named twice", &["classify", "--model", &dup, "--light", &light, "--frame", &painted, "--out", &s(&out)],
             &[&dup, "class 'a' is named twice"]).absent(&[&out]),
        case("model of feature normal", &["classify", "--model", &normal, "--light", &light, "--frame", &painted, "--out", &s(&out)],
             &[&normal, "not a surface-type feature"]).absent(&[&out]),
        case("URDF with a NaN joint origin (gave NaN poses)",
             &["robot", "fk", "--robot", &s(&nan_urdf), "--link", "tool0", "--joints",
               "shoulder_pan_joint=0,shoulder_lift_joint=0,elbow_joint=0,wrist_1_joint=0,wrist_2_joint=0,wrist_3_joint=0"],
             &[&s(&nan_urdf), "non-finite origin"]),
        case("log info on a folder", &["log", "info", &s(&folder_log)], &[&s(&folder_log), "folder"]),
        case("demo --out a folder that is not the demo's (was deleted)", &["demo", "--out", &painted],
             &[&painted, "not an earlier demo's output"]).untouched(&[&i.painted.join("labels.png")]),
    ]);
}

#[test]
fn a_failed_run_leaves_no_new_folder() {
    let dir = tempfile::tempdir().unwrap();
    let new = dir.path().join("new");
    let mcap = new.join("deep").join("w.mcap");
    run_all(vec![case(
        "simulate sweep out of reach",
        &[
            "simulate",
            "sweep",
            "--robot",
            "robots/ur5e_camera.urdf",
            "--structure",
            "maps/bridge_channel.json",
            "--base-pose",
            "100,0,0,0,0,0",
            "--columns",
            "1",
            "--rows",
            "1",
            "--width",
            "32",
            "--height",
            "24",
            "--focal-px",
            "26",
            "--out",
            &s(&mcap),
        ],
        &["no view of 'bridge_channel' is reachable"],
    )
    .absent(&[&new])]);
}

#[test]
fn a_closed_stdout_ends_quietly_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    write_log(
        &log,
        2,
        16,
        12,
        ChunkCompression::Zstd,
        DepthEncoding::Millimetres16,
    );
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_surfmap"))
        .args(["log", "info", &s(&log), "--json"])
        .stdout(writer)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.trim().is_empty(), "{err}");
    assert_eq!(out.status.code(), Some(141));
}

#[test]
fn classify_of_a_frame_without_labels_leaves_no_earlier_report() {
    let i = inputs();
    let d = i.dir.path();
    let frame = d.join("unlabelled");
    std::fs::create_dir(&frame).unwrap();
    for f in ["rgb.png", "depth.png", "camera.json"] {
        std::fs::copy(i.painted.join(f), frame.join(f)).unwrap();
    }
    let out = d.join("classified");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("report.json"), b"{\"accuracy\": 1.0}").unwrap();
    succeeds(surfmap().args([
        "classify",
        "--model",
        &s(&i.rgb_model),
        "--frame",
        &s(&frame),
        "--out",
        &s(&out),
    ]));
    assert!(out.join("posterior.npy").is_file());
    assert!(
        !out.join("report.json").exists(),
        "the earlier run's report is still there"
    );
}
