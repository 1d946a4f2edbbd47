//! `surfmap fuse --log LOG.mcap --robot ROBOT.urdf --camera-frame LINK --model model.json
//! --light light.json --out MAP`: fuse a logged inspection run into a surface-type map (or into an
//! existing one with `--into`), with a progress bar, per-frame statistics and a summary; with
//! `--follow`, of a recording still being written, the map written to `--out` every
//! `--snapshot-every` fused frames ([`surfmap::map::follow`]).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::bail;
use indicatif::{ProgressBar, ProgressStyle};
use surfmap::classify::{Classifier, SurfaceModel};
use surfmap::frame::RegistrationModel;
use surfmap::log::{SyncOptions, Topics};
use surfmap::map::follow::{follow_log, FollowOptions, FollowReport};
use surfmap::map::fuse::{fuse_log, FuseInputs, FuseOptions, FuseReport};
use surfmap::map::same_pixel::SamePixelComparison;
use surfmap::map::{FusionRule, MapConfig, SurfelMap};
use surfmap::robot::RobotModel;
use surfmap::LightSource;

/// Arguments of `surfmap fuse`.
#[derive(clap::Args)]
pub struct Args {
    /// The ROS 2 log: an MCAP file, or a rosbag2 bag folder (metadata.yaml and its MCAP files,
    /// split recordings read as one log).
    #[arg(long)]
    log: PathBuf,
    /// The robot's URDF.
    #[arg(long)]
    robot: PathBuf,
    /// The camera's optical-frame link in the URDF.
    #[arg(long)]
    camera_frame: String,
    /// The classifier (`surfmap train`).
    #[arg(long)]
    model: PathBuf,
    /// The light calibration (`surfmap calibrate`).
    #[arg(long)]
    light: PathBuf,
    /// The map to write (map file format version 3; read by merge, export, evaluate, plan and
    /// report).
    #[arg(long)]
    out: PathBuf,
    /// Add the log to this existing map instead of starting an empty one.
    #[arg(long)]
    into: Option<PathBuf>,
    /// Per-frame statistics and the summary as JSON (with `same_pixel`, the single-view and the
    /// fused class of the same labelled pixels, when the log has label images).
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Name of the run in the map (default: the log's file name).
    #[arg(long)]
    run_name: Option<String>,
    /// Voxel edge of a new map, metres.
    #[arg(long, conflicts_with = "into", default_value_t = 0.01)]
    cell_size_m: f64,
    /// Reflectance samples kept per surfel (new map).
    #[arg(long, conflicts_with = "into", default_value_t = 16)]
    max_samples: u32,
    /// Probabilities are clamped to [ε, 1 − ε] before the log (new map).
    #[arg(long, conflicts_with = "into", default_value_t = FusionRule::default().clamp_epsilon)]
    clamp_epsilon: f32,
    /// Correlation of a frame's pixels inside one surfel, 0–1 (new map).
    #[arg(long, conflicts_with = "into", default_value_t = FusionRule::default().neighbour_correlation)]
    neighbour_correlation: f32,
    /// Pixels seen at a larger incidence (degrees) are not fused (new map).
    #[arg(long, conflicts_with = "into", default_value_t = FusionRule::default().max_incidence_deg)]
    max_incidence_deg: f32,
    /// Colour image topic: sensor_msgs/msg/Image (rgb8, bgr8, rgba8, bgra8) or CompressedImage (JPEG or PNG,
    /// image_transport "compressed"); when it has no message, `<topic>/compressed` is read.
    #[arg(long, default_value_t = Topics::default().color)]
    color_topic: String,
    /// Depth image topic: sensor_msgs/msg/Image (16UC1 mm, 32FC1 m) or CompressedImage
    /// (compressedDepth PNG or RVL); when it has no message, `<topic>/compressedDepth` is read.
    /// Depth whose frame_id is the colour images' (or empty) is fused as registered to colour;
    /// depth in another frame (a RealSense without align_depth) is first registered to colour
    /// through the depth camera info and tf, and dropped as unregistered_depth when either is
    /// missing.
    #[arg(long, default_value_t = Topics::default().depth)]
    depth_topic: String,
    /// Camera info topic (of the colour camera).
    #[arg(long, default_value_t = Topics::default().camera_info)]
    camera_info_topic: String,
    /// Camera info topic of the depth camera (its intrinsics and lens), read only to register
    /// depth in another frame than colour.
    #[arg(long, default_value_t = Topics::default().depth_camera_info)]
    depth_camera_info_topic: String,
    /// Fuse the depth as registered to colour pixel for pixel whatever its frame_id says (no
    /// registration, as before it existed): only for depth that is registered but mislabelled.
    #[arg(long)]
    assume_registered: bool,
    /// How depth in another frame than colour is resampled into the colour camera: `mesh` (a
    /// surface mesh through the depth pixel centres, cut at depth discontinuities; exact on
    /// planes) or `patch` (each depth pixel a fronto-parallel patch, the model before the mesh).
    #[arg(long, default_value_t = RegistrationModel::default())]
    depth_registration: RegistrationModel,
    /// Joint state topic.
    #[arg(long, default_value_t = Topics::default().joint_states)]
    joint_states_topic: String,
    /// Dynamic transform topic (the robot base's pose with --world-frame, the depth camera's
    /// pose for depth in another frame than colour).
    #[arg(long, default_value_t = Topics::default().tf)]
    tf_topic: String,
    /// Static transform topic.
    #[arg(long, default_value_t = Topics::default().tf_static)]
    tf_static_topic: String,
    /// Label image topic (ground truth of simulated logs, for the single-view accuracy).
    #[arg(long, default_value_t = Topics::default().labels)]
    labels_topic: String,
    /// Largest |t_depth − t_colour|, ms.
    #[arg(long, default_value_t = 20.0)]
    depth_tolerance_ms: f64,
    /// Fastest joint speed at which an image is fused, rad/s.
    #[arg(long, default_value_t = SyncOptions::default().max_joint_speed)]
    max_joint_speed: f64,
    /// Analyse the frames one after another (each still parallel per pixel) instead of a few at
    /// once, so that fusing the same log again on the same number of threads gives the same
    /// beliefs bit for bit (a few at once, the classifier's lookup grid fills its cache in
    /// another order each run: beliefs within its bound, about 3e-5 in probability on the demo).
    #[arg(long)]
    reproducible: bool,
    /// Largest interval between joint state samples that is interpolated across, ms: an image
    /// inside a longer gap has no pose and is dropped (`joint_gap`), as `log info` counts it.
    #[arg(long, default_value_t = SyncOptions::default().max_joint_gap_ns as f64 * 1e-6)]
    max_joint_gap_ms: f64,
    /// Fuse in this tf frame (the structure's) instead of the URDF root, using the base's pose
    /// from /tf; the URDF root link must be in tf.
    #[arg(long)]
    world_frame: Option<String>,
    /// Fuse a log whose (last) file was cut before the bag was closed (robot lost power,
    /// `ros2 bag record` killed): every message read whole is used, the frames the cut left
    /// incomplete are dropped (`truncated`), and the summary says where the file was cut.
    #[arg(long)]
    allow_truncated: bool,
    /// Follow the recording at --log while `ros2 bag record` is still writing it: fuse each
    /// frame once the log holds all it needs, write the map to --out every --snapshot-every
    /// frames, and end when the bag is closed or has not grown for --idle-timeout-s (then fused
    /// as --allow-truncated fuses a cut log, which --follow implies). --out must not be --into.
    #[arg(long)]
    follow: bool,
    /// With --follow: milliseconds between two looks at the log's size.
    #[arg(long, requires = "follow", default_value_t = 500)]
    poll_ms: u64,
    /// With --follow: write the map to --out (whole, temp file then rename) once this many
    /// frames were fused since the last snapshot.
    #[arg(long, requires = "follow", default_value_t = 10)]
    snapshot_every: usize,
    /// With --follow: end when the log has not grown for this many seconds (also the time the
    /// log has to appear).
    #[arg(long, requires = "follow", default_value_t = 30.0)]
    idle_timeout_s: f64,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.depth_tolerance_ms.is_finite() && args.depth_tolerance_ms >= 0.0) {
        bail!(
            "--depth-tolerance-ms {} must be ≥ 0",
            args.depth_tolerance_ms
        );
    }
    if !(args.max_joint_speed.is_finite() && args.max_joint_speed >= 0.0) {
        bail!(
            "--max-joint-speed {} must be ≥ 0 (rad/s)",
            args.max_joint_speed
        );
    }
    if !(args.max_joint_gap_ms.is_finite() && args.max_joint_gap_ms >= 0.0) {
        bail!(
            "--max-joint-gap-ms {} must be ≥ 0 (ms)",
            args.max_joint_gap_ms
        );
    }
    if args.follow {
        if let Some(into) = args
            .into
            .as_deref()
            .filter(|i| super::outputs::same_file(i, &args.out))
        {
            bail!(
                "{}: --follow writes snapshots to --out, which would replace the --into map before \
                 the recording is fused; write --out to another file",
                into.display()
            );
        }
        if args.poll_ms == 0 {
            bail!("--poll-ms must be at least 1 (milliseconds between two looks at the log)");
        }
        if args.snapshot_every == 0 {
            bail!("--snapshot-every must be at least 1 (frames between two snapshots of the map)");
        }
        if Duration::try_from_secs_f64(args.idle_timeout_s).is_err() {
            bail!(
                "--idle-timeout-s {} must be a number of seconds ≥ 0",
                args.idle_timeout_s
            );
        }
    }
    if args
        .run_name
        .as_deref()
        .is_some_and(|n| n.trim().is_empty())
    {
        bail!("--run-name must not be empty (it names the run in the map, e.g. for `merge --drop-log`)");
    }
    // --out may be --into (the map is read whole, then replaced whole); nothing else.
    super::outputs::check(
        &[
            ("--out", Some(&args.out)),
            ("--stats", args.stats.as_deref()),
        ],
        &[
            ("--log", Some(&args.log)),
            ("--robot", Some(&args.robot)),
            ("--model", Some(&args.model)),
            ("--light", Some(&args.light)),
        ],
    )?;
    super::outputs::check(
        &[("--stats", args.stats.as_deref())],
        &[("--into", args.into.as_deref())],
    )?;
    let robot = RobotModel::from_file(&args.robot)?;
    if !robot.has_link(&args.camera_frame) {
        bail!(
            "{}: no link named '{}' (--camera-frame)",
            args.robot.display(),
            args.camera_frame
        );
    }
    let model = SurfaceModel::read(&args.model)?;
    let light = LightSource::read(&args.light)?;
    let mut map = match &args.into {
        Some(p) => SurfelMap::read(p)?,
        None => SurfelMap::new(
            MapConfig {
                cell_size_m: args.cell_size_m,
                max_samples: args.max_samples,
                rule: FusionRule {
                    clamp_epsilon: args.clamp_epsilon,
                    neighbour_correlation: args.neighbour_correlation,
                    max_incidence_deg: args.max_incidence_deg,
                    ..FusionRule::default()
                },
            },
            model.classes.clone(),
        )?,
    };
    if model.classes != map.classes() {
        bail!(
            "{}: the model's classes {:?} differ from the map's {:?} ({})",
            args.model.display(),
            model.classes,
            map.classes(),
            args.into
                .as_ref()
                .map_or("new map".into(), |p| p.display().to_string())
        );
    }
    let classifier = Classifier::new(model);
    let root = Some(robot.root.clone());
    let options = FuseOptions {
        topics: Topics {
            color: args.color_topic.clone(),
            depth: args.depth_topic.clone(),
            camera_info: args.camera_info_topic.clone(),
            depth_camera_info: args.depth_camera_info_topic.clone(),
            joint_states: args.joint_states_topic.clone(),
            tf: args.tf_topic.clone(),
            tf_static: args.tf_static_topic.clone(),
            labels: args.labels_topic.clone(),
        },
        sync: SyncOptions {
            depth_tolerance_ns: (args.depth_tolerance_ms * 1e6) as i64,
            max_joint_speed: args.max_joint_speed,
            max_joint_gap_ns: (args.max_joint_gap_ms * 1e6).round() as i64,
            world_frame: args.world_frame.clone().unwrap_or_else(|| "world".into()),
            base_frame: args.world_frame.as_ref().and(root),
            require_base_pose: args.world_frame.is_some(),
            assume_registered_depth: args.assume_registered,
            depth_registration: args.depth_registration,
            ..SyncOptions::default()
        },
        run_name: args.run_name.clone(),
        truncated: super::log_info::truncated_policy(args.allow_truncated),
        frames_in_order: args.reproducible,
    };
    let inputs = FuseInputs {
        robot: &robot,
        camera_frame: &args.camera_frame,
        classifier: &classifier,
        light: &light,
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed_precise} eta {eta}")
            .expect("valid template"),
    );
    let on_frame = |f: &surfmap::map::fuse::FrameReport, total: usize| {
        bar.set_length(total as u64);
        bar.inc(1);
        let acc = f.single_view_accuracy.map_or(String::new(), |a| {
            format!(", single-view accuracy {:.1} %", 100.0 * a)
        });
        bar.println(format!(
            "frame {:>4} @ {} ns: {} px fused into {} surfels, mean pixel confidence {:.3}{acc}, {:.0} ms",
            f.index, f.stamp_ns, f.pixels_fused, f.surfels, f.mean_pixel_confidence, f.millis
        ));
    };
    // Most library errors already name the log; say which log only where they do not.
    let name_log = |e: surfmap::Error| {
        let log = args.log.display().to_string();
        let message = e.to_string();
        if message.contains(&log) {
            anyhow::Error::new(e)
        } else {
            anyhow::Error::new(e).context(format!("fusing {log}"))
        }
    };
    let outcome = if args.follow {
        let follow = FollowOptions {
            poll: Duration::from_millis(args.poll_ms),
            snapshot_every: args.snapshot_every,
            idle_timeout: Duration::try_from_secs_f64(args.idle_timeout_s)?,
        };
        // (snapshots written, frames in the last)
        let mut written = (0, 0);
        let snapshot = |map: &SurfelMap, frames: usize| {
            map.write(&args.out)?;
            written = (written.0 + 1, frames);
            // on stdout, also when the bar is hidden (not a terminal)
            bar.suspend(|| {
                println!(
                    "snapshot {}: {frames} frames fused so far, {} surfels -> {}",
                    written.0,
                    map.len(),
                    args.out.display()
                )
            });
            Ok(())
        };
        let r = follow_log(
            &mut map, &args.log, &inputs, &options, &follow, snapshot, on_frame,
        );
        match r {
            Ok(r) => Outcome::Followed(r),
            Err(e) if written.0 > 0 => {
                let e = name_log(e);
                bail!(
                    "{e:#} ({} holds the last snapshot, of {} frames)",
                    args.out.display(),
                    written.1
                )
            }
            Err(e) => return Err(name_log(e)),
        }
    } else {
        Outcome::Fused(
            fuse_log(&mut map, &args.log, &inputs, &options, on_frame).map_err(name_log)?,
        )
    };
    bar.finish_and_clear();
    map.write(&args.out)?;
    let report = match &outcome {
        Outcome::Fused(r) => r,
        Outcome::Followed(r) => {
            let how = if r.closed {
                "the bag was closed".to_string()
            } else {
                format!(
                    "it had not grown for {} s (--idle-timeout-s), fused as a cut log",
                    args.idle_timeout_s
                )
            };
            println!(
                "followed {}: ended as {how} ({} reads, {} snapshots before the end)",
                args.log.display(),
                r.reads,
                r.snapshots
            );
            if !r.deleted_files.is_empty() {
                println!(
                    "deleted while followed: {} (as `ros2 bag record --max-bag-files` deletes \
                     the oldest files): the frames fused from them stay in the map, though the \
                     bag no longer holds them",
                    r.deleted_files.join(", ")
                );
            }
            &r.fuse
        }
    };
    if let Some(t) = &report.truncated {
        println!("truncated: {}", t.describe());
    }
    println!("colour: {}", report.color_source.describe());
    println!("depth: {}", report.depth_source.describe());
    if report.registered_depth_frames > 0 {
        println!(
            "depth registered to colour (depth camera info on {}, tf) in {} frames, {} model (--depth-registration)",
            args.depth_camera_info_topic, report.registered_depth_frames, args.depth_registration
        );
    }
    let dropped: usize = report.frames_dropped.values().sum();
    let reasons: Vec<String> = report
        .frames_dropped
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    println!(
        "run {}: {} colour images, {} frames used, {} dropped{}",
        report.run,
        report.color_images,
        report.frames_used,
        dropped,
        if reasons.is_empty() {
            String::new()
        } else {
            format!(" ({})", reasons.join(", "))
        }
    );
    if let Some(a) = report.mean_single_view_accuracy {
        println!(
            "mean single-view accuracy of the fused frames: {:.2} %",
            100.0 * a
        );
    }
    if let Some(c) = &report.same_pixel {
        print_same_pixel(c);
    }
    let s = &report.summary;
    println!(
        "{}: {} frames, {} surfels, observed area {:.3} m², mean entropy {:.3} nats ({:.1} s)",
        args.out.display(),
        s.frames,
        s.surfels,
        s.observed_area_m2,
        s.mean_entropy_nats,
        report.seconds
    );
    if let Some(p) = &args.stats {
        match &outcome {
            Outcome::Fused(r) => surfmap::atomic::write_json(p, r)?,
            Outcome::Followed(r) => surfmap::atomic::write_json(p, r)?,
        }
        println!("{}", p.display());
    }
    Ok(())
}

/// What the command did: fused a log, or followed a recording.
enum Outcome {
    Fused(FuseReport),
    Followed(FollowReport),
}

/// The same-pixel comparison, two lines: the classified pixels, then every labelled pixel.
fn print_same_pixel(c: &SamePixelComparison) {
    let pct = |a: Option<f64>| a.map_or("-".to_string(), |a| format!("{:.2} %", 100.0 * a));
    let n = &c.counts;
    println!(
        "same pixels ({} labelled pixels the single view classified, {} frames): single-view {}, \
         fused map {} (per-frame means {} / {}; {} px without a surfel count wrong)",
        n.classified,
        c.frames,
        pct(c.single_view_accuracy),
        pct(c.fused_accuracy),
        pct(c.mean_frame_single_view_accuracy),
        pct(c.mean_frame_fused_accuracy),
        n.classified_without_surfel
    );
    println!(
        "all {} labelled pixels with depth: single-view {} (unclassified count wrong), fused map {} \
         ({} px without a surfel count wrong)",
        n.labelled,
        pct(c.single_view_accuracy_all),
        pct(c.fused_accuracy_all),
        n.without_surfel
    );
}
