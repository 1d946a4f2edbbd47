//! `surfmap log info LOG.mcap [--json]`: topics, message counts, time span, synchronised frames and
//! dropped frames (with reasons) of a ROS 2 MCAP log. With `--robot`, the joint states are also
//! checked against the URDF chain to the camera link. [`LogArgs`] (topics and synchronisation
//! options) is shared by every command that reads a log.

use std::path::{Path, PathBuf};

use anyhow::Context;
use surfmap::frame::RegistrationModel;
use surfmap::log::{InspectionLog, SyncOptions, Topics, TruncatedLog};
use surfmap::robot::RobotModel;

/// Topic and synchronisation options of a command that reads a log.
#[derive(clap::Args, Debug, Clone)]
pub struct LogArgs {
    /// Colour image topic: sensor_msgs/msg/Image (rgb8, bgr8, rgba8, bgra8) or CompressedImage (JPEG or PNG,
    /// image_transport "compressed"); when it has no message, `<topic>/compressed` is read.
    #[arg(long, default_value_t = Topics::default().color)]
    pub color_topic: String,
    /// Depth image topic: sensor_msgs/msg/Image (16UC1 mm, 32FC1 m) or CompressedImage
    /// (compressedDepth PNG or RVL); when it has no message, `<topic>/compressedDepth` is read.
    /// Depth in the colour images' frame_id (or with none) is taken as registered to colour;
    /// depth in another frame is registered through the depth camera info and tf.
    #[arg(long, default_value_t = Topics::default().depth)]
    pub depth_topic: String,
    /// Camera info topic of the colour camera.
    #[arg(long, default_value_t = Topics::default().camera_info)]
    pub camera_info_topic: String,
    /// Camera info topic of the depth camera, read to register depth images whose frame_id is
    /// not the colour images' (RealSense without align_depth).
    #[arg(long, default_value_t = Topics::default().depth_camera_info)]
    pub depth_camera_info_topic: String,
    /// Take the depth as registered to colour whatever its frame_id says (no registration;
    /// frames are then never dropped as unregistered_depth).
    #[arg(long)]
    pub assume_registered: bool,
    /// How depth in another frame than colour is resampled into the colour camera: `mesh` (a
    /// surface mesh through the depth pixel centres, cut at depth discontinuities; exact on
    /// planes) or `patch` (each depth pixel a fronto-parallel patch, the model before the mesh).
    #[arg(long, default_value_t = RegistrationModel::default())]
    pub depth_registration: RegistrationModel,
    /// Joint state topic.
    #[arg(long, default_value_t = Topics::default().joint_states)]
    pub joint_states_topic: String,
    /// Dynamic transform topic.
    #[arg(long, default_value_t = Topics::default().tf)]
    pub tf_topic: String,
    /// Static transform topic.
    #[arg(long, default_value_t = Topics::default().tf_static)]
    pub tf_static_topic: String,
    /// Ground-truth label topic (simulated logs).
    #[arg(long, default_value_t = Topics::default().labels)]
    pub labels_topic: String,
    /// Largest colour–depth stamp difference, milliseconds.
    #[arg(long, default_value_t = SyncOptions::default().depth_tolerance_ns as f64 * 1e-6)]
    pub depth_tolerance_ms: f64,
    /// Drop images taken while a joint moved faster than this, rad/s (m/s for prismatic joints).
    #[arg(long, default_value_t = SyncOptions::default().max_joint_speed)]
    pub max_joint_speed: f64,
    /// Largest interval between joint state samples that is interpolated across, milliseconds.
    #[arg(long, default_value_t = SyncOptions::default().max_joint_gap_ns as f64 * 1e-6)]
    pub max_joint_gap_ms: f64,
    /// The structure's frame in tf (for the robot base pose from /tf, /tf_static).
    #[arg(long, default_value_t = SyncOptions::default().world_frame)]
    pub world_frame: String,
    /// Read a log whose (last) file was cut before the bag was closed (robot lost power,
    /// `ros2 bag record` killed): use every message read whole, drop the frames the cut left
    /// incomplete (`truncated`), and say where the file was cut.
    #[arg(long)]
    pub allow_truncated: bool,
}

impl LogArgs {
    /// What to do with a file cut before it was closed.
    pub fn truncated(&self) -> TruncatedLog {
        truncated_policy(self.allow_truncated)
    }

    /// The topics.
    pub fn topics(&self) -> Topics {
        Topics {
            color: self.color_topic.clone(),
            depth: self.depth_topic.clone(),
            camera_info: self.camera_info_topic.clone(),
            depth_camera_info: self.depth_camera_info_topic.clone(),
            joint_states: self.joint_states_topic.clone(),
            tf: self.tf_topic.clone(),
            tf_static: self.tf_static_topic.clone(),
            labels: self.labels_topic.clone(),
        }
    }

    /// The synchronisation options (no joint list, no base frame).
    pub fn sync_options(&self) -> anyhow::Result<SyncOptions> {
        for (name, v) in [
            ("--depth-tolerance-ms", self.depth_tolerance_ms),
            ("--max-joint-speed", self.max_joint_speed),
            ("--max-joint-gap-ms", self.max_joint_gap_ms),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                anyhow::bail!("{name} must be a non-negative number, got {v}");
            }
        }
        Ok(SyncOptions {
            depth_tolerance_ns: (self.depth_tolerance_ms * 1e6).round() as i64,
            max_joint_speed: self.max_joint_speed,
            max_joint_gap_ns: (self.max_joint_gap_ms * 1e6).round() as i64,
            joints: None,
            world_frame: self.world_frame.clone(),
            base_frame: None,
            require_base_pose: false,
            assume_registered_depth: self.assume_registered,
            depth_registration: self.depth_registration,
        })
    }
}

/// `--allow-truncated` as the reader's policy.
pub fn truncated_policy(allow_truncated: bool) -> TruncatedLog {
    if allow_truncated {
        TruncatedLog::UseCompleteMessages
    } else {
        TruncatedLog::Refuse
    }
}

/// Check that the log's joint states fit the robot: every joint they name is in the URDF, and
/// the chain to `camera_link` is fully covered (returns the chain's variables for the sync).
pub fn check_joints_against_robot(
    log: &InspectionLog,
    robot_path: &Path,
    camera_link: &str,
) -> anyhow::Result<(RobotModel, Vec<String>)> {
    let robot = RobotModel::from_file(robot_path)?;
    let chain = robot
        .chain(camera_link)
        .with_context(|| format!("{} (--camera-link)", robot_path.display()))?;
    for name in log.joints.keys() {
        if robot.joint(name).is_none() {
            anyhow::bail!(
                "{}: the joint states name joint '{name}', which {} lacks",
                log.path.display(),
                robot_path.display()
            );
        }
    }
    Ok((robot.clone(), chain.variable_names().to_vec()))
}

/// Arguments of `surfmap log info`.
#[derive(clap::Args)]
pub struct Args {
    /// The log: a rosbag2 MCAP file, or a bag folder (metadata.yaml and its split MCAP files).
    pub log: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Check the joint states against this URDF.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Camera link of the URDF (with --robot).
    #[arg(long, default_value = "camera_color_optical_frame", requires = "robot")]
    pub camera_link: String,
    /// Topics and synchronisation.
    #[command(flatten)]
    pub log_args: LogArgs,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let topics = args.log_args.topics();
    let mut options = args.log_args.sync_options()?;
    let log = InspectionLog::open_with(&args.log, &topics, args.log_args.truncated())?;
    if let Some(robot_path) = &args.robot {
        let (robot, vars) = check_joints_against_robot(&log, robot_path, &args.camera_link)?;
        options.joints = Some(vars);
        options.base_frame = Some(robot.root.clone());
    }
    let (plan, sync_error) = match log.synchronise(&options) {
        Ok(p) => (Some(p), None),
        // Missing joints for the robot are an error; a log without images is still described.
        Err(e) if args.robot.is_some() && !log.color.is_empty() && !log.depth.is_empty() => {
            return Err(e.into())
        }
        Err(e) => (None, Some(e.to_string())),
    };
    let report = plan.as_ref().map(|p| p.report());
    let span = log.time_span_ns();
    let duration_s = span.map(|(a, b)| (b - a) as f64 * 1e-9).unwrap_or(0.0);
    if args.json {
        let v = serde_json::json!({
            "path": args.log.display().to_string(),
            "messages": log.message_count,
            "start_ns": span.map(|s| s.0),
            "end_ns": span.map(|s| s.1),
            "duration_s": duration_s,
            "topics": log.stats,
            "color_source": log.color_source(),
            "depth_source": log.depth_source(),
            "color_images": log.color.len(),
            "depth_images": log.depth.len(),
            "label_images": log.labels.len(),
            "camera_infos": log.camera_info.len(),
            "camera_info_distorted": log.camera_info.iter().any(|c| c.distorted),
            "depth_camera_infos": log.depth_camera_info.len(),
            "color_frame_ids": log.color_frame_ids(),
            "depth_frame_ids": log.depth_frame_ids(),
            "registered_depth_frames": plan.as_ref().map(|p| p.registered_depth_frames()).unwrap_or(0),
            "depth_registration": args.log_args.depth_registration.name(),
            "joints": log.joints.keys().collect::<Vec<_>>(),
            "tf_frames": log.tf.len(),
            "synchronised_frames": report.as_ref().map(|r| r.frames).unwrap_or(0),
            "dropped_frames": report.as_ref().map(|r| r.dropped).unwrap_or(0),
            "dropped_by_reason": report.as_ref().map(|r| r.dropped_by_reason.clone()).unwrap_or_default(),
            "dropped": report.as_ref().map(|r| r.dropped_images.clone()).unwrap_or_default(),
            "sync_error": sync_error,
            "truncated": log.truncated,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("log: {}", args.log.display());
    if let Some(t) = &log.truncated {
        println!("truncated: {}", t.describe());
    }
    println!(
        "messages: {}, time span {duration_s:.3} s",
        log.message_count
    );
    println!("topics:");
    for s in &log.stats {
        println!(
            "  {:<40} {:<32} {:>7} msgs  {:.3} s",
            s.topic,
            s.schema,
            s.count,
            (s.last_ns - s.first_ns) as f64 * 1e-9
        );
    }
    println!("colour: {}", log.color_source().describe());
    println!("depth: {}", log.depth_source().describe());
    println!(
        "colour images: {}, depth images: {}, label images: {}, camera infos: {}{}",
        log.color.len(),
        log.depth.len(),
        log.labels.len(),
        log.camera_info.len(),
        if log.camera_info.iter().any(|c| c.distorted) {
            " (with lens distortion: back-projection undoes it per pixel)"
        } else {
            ""
        }
    );
    println!(
        "depth camera infos on {}: {}",
        topics.depth_camera_info,
        log.depth_camera_info.len()
    );
    println!("{}", frames_line(&log, plan.as_ref(), &args.log_args));
    println!(
        "joints: {}",
        log.joints
            .iter()
            .map(|(k, s)| format!("{k} ({} samples)", s.stamps_ns.len()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    match (&report, &sync_error) {
        (Some(r), _) => {
            println!("synchronised frames: {}", r.frames);
            let by: Vec<String> = r
                .dropped_by_reason
                .iter()
                .map(|(k, n)| format!("{k}: {n}"))
                .collect();
            println!(
                "dropped frames: {}{}",
                r.dropped,
                if by.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", by.join(", "))
                }
            );
            for d in &r.dropped_images {
                println!(
                    "  colour #{} at {:.3} s: {}",
                    d.color_ordinal,
                    d.stamp_ns as f64 * 1e-9,
                    serde_json::to_string(&d.reason)?
                );
            }
        }
        (None, Some(e)) => println!("synchronised frames: 0 ({e})"),
        _ => {}
    }
    Ok(())
}

/// The image frames and what the reader does with them: registered already (same frame or
/// none), or registered through the depth camera info and tf in so many frames.
fn frames_line(
    log: &InspectionLog,
    plan: Option<&surfmap::log::SyncPlan>,
    log_args: &LogArgs,
) -> String {
    let quote = |ids: Vec<String>| {
        ids.iter()
            .map(|i| format!("'{i}'"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (color, depth) = (log.color_frame_ids(), log.depth_frame_ids());
    let differ = color.iter().any(|c| {
        depth
            .iter()
            .any(|d| surfmap::log::sync::frames_differ(c, d))
    });
    let what = match (differ, plan) {
        (false, _) => "depth taken as registered to colour".to_string(),
        (true, _) if log_args.assume_registered => {
            "depth in another frame than colour, taken as registered (--assume-registered)"
                .to_string()
        }
        (true, Some(p)) => format!(
            "depth registered to colour through the depth camera info and tf in {} of {} frames, {} model",
            p.registered_depth_frames(),
            p.frames.len(),
            log_args.depth_registration
        ),
        (true, None) => "depth in another frame than colour".to_string(),
    };
    format!(
        "image frames: colour {}, depth {} ({what})",
        quote(color),
        quote(depth)
    )
}
