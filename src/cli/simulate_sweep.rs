//! `surfmap simulate sweep --robot robots/<arm>.urdf --structure maps/<structure> --out
//! datasets/<name>.mcap`: render an inspection sweep of a structure from joint configurations
//! along a boustrophedon of views into a rosbag2 MCAP log, with the ground truth beside it
//! (`<name>.truth.json`: structure, poses, light). `--image-transport png|jpeg` writes colour and
//! depth as image_transport's compressed topics instead of raw images. `--depth-camera d435|FILE`
//! renders depth from a separate depth camera in its own frame (not registered to colour), with
//! its camera info and the static colour → depth transform, as a RealSense without
//! `align_depth` records it.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use surfmap::frame::LensDistortion;
use surfmap::log::writer::ImageCompression;
use surfmap::plan::coverage::CoverageOptions;
use surfmap::robot::RobotModel;
use surfmap::sim::render::{RenderOptions, DEFAULT_EXPOSURE};
use surfmap::sim::scene::Scene;
use surfmap::sim::sweep::{simulate_sweep_with_progress, DepthCamera, SweepLayout, SweepOptions};
use surfmap::sim::truth::PoseJson;
use surfmap::CameraIntrinsics;

/// Arguments of `surfmap simulate sweep`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inner: Box<SweepArgs>,
}

/// The options of `surfmap simulate sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Robot description with the camera mount (URDF).
    #[arg(long)]
    pub robot: PathBuf,
    /// Structure description (maps/*.json); its world frame is the robot base frame unless
    /// --base-pose says otherwise.
    #[arg(long)]
    pub structure: PathBuf,
    /// Output log (rosbag2 MCAP).
    #[arg(long)]
    pub out: PathBuf,
    /// Ground-truth sidecar (default: the log path with .truth.json).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Camera link of the URDF.
    #[arg(long, default_value = "camera_color_optical_frame")]
    pub camera_link: String,
    /// Folder holding ROS packages, for `package://` collision meshes in the URDF (repeatable;
    /// ROS_PACKAGE_PATH and AMENT_PREFIX_PATH are searched after it): `--layout coverage` keeps
    /// the arm's links clear of the structure.
    #[arg(long)]
    pub package_path: Vec<PathBuf>,
    /// Light link of the URDF ("none": the renderer's default offset).
    #[arg(long, default_value = "light_link")]
    pub light_link: String,
    /// View layout: `grid` (columns × rows over the structure's view target) or `coverage` (the
    /// planner's coverage sweep of the whole structure: passes per face at several standoffs and
    /// tilts, chosen by set cover; --columns, --rows, --span-m, --distances-m, --tilts-deg are
    /// then unused).
    #[arg(long, default_value = "grid")]
    pub layout: String,
    /// Coverage layers of the coverage layout (every coverable surfel seen once per layer).
    #[arg(long, default_value_t = 1)]
    pub coverage_layers: usize,
    /// View columns along the structure.
    #[arg(long, default_value_t = 15)]
    pub columns: usize,
    /// View rows.
    #[arg(long, default_value_t = 2)]
    pub rows: usize,
    /// Extent of the columns, metres.
    #[arg(long, default_value_t = 1.6)]
    pub span_m: f64,
    /// Standoffs cycled through, metres (0.5–1.0 m).
    #[arg(long, value_delimiter = ',', default_value = "0.55,0.7,0.85,1.0")]
    pub distances_m: Vec<f64>,
    /// Tilts cycled through, degrees.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,15,-15"
    )]
    pub tilts_deg: Vec<f64>,
    /// Robot base pose in the structure frame: x,y,z (m),roll,pitch,yaw (rad).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,0,0,0,0,0"
    )]
    pub base_pose: Vec<f64>,
    /// Image width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Focal length, pixels.
    #[arg(long, default_value_t = 525.0)]
    pub focal_px: f64,
    /// Lens distortion of the camera, `K1,K2,P1,P2,K3` (ROS plumb_bob) or eight values
    /// K1,K2,P1,P2,K3,K4,K5,K6 (rational_polynomial): the frames are rendered through it and
    /// it is recorded with them (default: a pinhole camera).
    #[arg(long, allow_hyphen_values = true)]
    pub distortion: Option<LensDistortion>,
    /// Joint state rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub joint_rate_hz: f64,
    /// Seed of the sensor noise (view i uses seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render without colour noise, depth noise or depth holes.
    #[arg(long)]
    pub no_noise: bool,
    /// Exposure, DN·m².
    #[arg(long, default_value_t = DEFAULT_EXPOSURE)]
    pub exposure: f64,
    /// How colour and depth are written: `raw` (sensor_msgs/msg/Image on
    /// /camera/color/image_raw, 16UC1 on /camera/depth/image_raw), or as image_transport's
    /// compressed topics (sensor_msgs/msg/CompressedImage): `png` (lossless PNG colour on
    /// /camera/color/image_raw/compressed) or `jpeg` (lossy JPEG colour, 4:2:0, at
    /// --jpeg-quality), with depth as compressedDepth 16-bit PNG on
    /// /camera/depth/image_raw/compressedDepth in both.
    #[arg(long, default_value = "raw")]
    pub image_transport: String,
    /// JPEG quality 1–100 of `--image-transport jpeg` (image_transport's default: 95).
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// Render depth from a separate depth camera, not registered to colour: `d435` (a
    /// RealSense D435-like depth camera for the colour camera: same image size, focal length
    /// 0.7 × the colour one, principal point 2 px right and 1.5 px up per 640 px of width, 15 mm
    /// to the right of the colour camera) or a camera.json with the depth camera's intrinsics
    /// (any size, lens distortion allowed). The depth images are written in frame
    /// camera_depth_optical_frame with their camera info on /camera/depth/camera_info and the
    /// transform from the colour optical frame on /tf_static (what `fuse` registers them with).
    #[arg(long)]
    pub depth_camera: Option<String>,
    /// Pose of the depth camera's optical frame in the colour optical frame with
    /// --depth-camera: x,y,z (m),roll,pitch,yaw (rad) (default: 0.015,0,0,0,0,0, the D435's
    /// 15 mm).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "depth_camera"
    )]
    pub depth_to_color: Option<Vec<f64>>,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let a = *args.inner;
    let started = Instant::now();
    let truth_path = a
        .truth
        .clone()
        .unwrap_or_else(|| a.out.with_extension("truth.json"));
    let truth_flag = if a.truth.is_some() {
        "--truth"
    } else {
        "the truth sidecar"
    };
    let inputs = [
        ("--robot", Some(a.robot.as_path())),
        ("--structure", Some(a.structure.as_path())),
    ];
    for (flag, path) in [("--out", &a.out), (truth_flag, &truth_path)] {
        if path.is_dir() {
            anyhow::bail!("{}: cannot write {flag}: it is a folder", path.display());
        }
    }
    if a.out
        .parent()
        .is_none_or(|d| d.as_os_str().is_empty() || d.is_dir())
    {
        super::outputs::check(&[("--out", Some(&a.out))], &inputs)?;
    }
    if truth_path
        .parent()
        .is_none_or(|d| d.as_os_str().is_empty() || d.is_dir())
    {
        super::outputs::check(
            &[("--out", Some(&a.out)), (truth_flag, Some(&truth_path))],
            &inputs,
        )?;
    }
    if a.columns == 0 || a.rows == 0 {
        anyhow::bail!("--columns and --rows must be at least 1");
    }
    if !(a.span_m.is_finite() && a.span_m >= 0.0) {
        anyhow::bail!("--span-m {} must be 0 or a positive length", a.span_m);
    }
    if a.distances_m.is_empty() || a.tilts_deg.is_empty() {
        anyhow::bail!("--distances-m and --tilts-deg need at least one value each");
    }
    for &t in &a.tilts_deg {
        if !(t.is_finite() && t.abs() <= 89.0) {
            anyhow::bail!("--tilts-deg: {t}° must be within ±89°");
        }
    }
    let image_compression = match (a.image_transport.as_str(), a.jpeg_quality) {
        ("jpeg", q) => {
            let quality = q.unwrap_or(95);
            if !(1..=100).contains(&quality) {
                anyhow::bail!("--jpeg-quality {quality} must be in 1–100");
            }
            ImageCompression::Jpeg { quality }
        }
        (_, Some(_)) => {
            anyhow::bail!("--jpeg-quality needs --image-transport jpeg")
        }
        ("raw", None) => ImageCompression::Raw,
        ("png", None) => ImageCompression::Png,
        (other, None) => {
            anyhow::bail!("--image-transport '{other}' is not one of raw, png, jpeg")
        }
    };
    if !(a.exposure.is_finite() && a.exposure > 0.0) {
        anyhow::bail!("--exposure {} must be positive", a.exposure);
    }
    surfmap::sim::render::check_render_size(&CameraIntrinsics::centred(
        a.width, a.height, a.focal_px,
    ))
    .context("--width/--height/--focal-px")?;
    let color_camera = CameraIntrinsics::centred(a.width, a.height, a.focal_px)
        .with_distortion(a.distortion.unwrap_or_default());
    let depth_camera = match a.depth_camera.as_deref() {
        None => None,
        Some(spec) => {
            let mut d = if spec == "d435" {
                DepthCamera::d435_like(&color_camera)
            } else {
                let path = std::path::Path::new(spec);
                if !path.is_file() {
                    anyhow::bail!(
                        "--depth-camera {spec}: neither the preset d435 nor a camera.json file"
                    );
                }
                let camera = CameraIntrinsics::read(path)?;
                surfmap::sim::render::check_render_size(&camera)
                    .with_context(|| format!("{spec} (--depth-camera)"))?;
                DepthCamera {
                    camera,
                    ..DepthCamera::d435_like(&color_camera)
                }
            };
            if let Some(p) = &a.depth_to_color {
                if p.len() != 6 || !p.iter().all(|v| v.is_finite()) {
                    anyhow::bail!("--depth-to-color needs six finite numbers x,y,z,roll,pitch,yaw");
                }
                d.depth_to_color = PoseJson::from_isometry(&Isometry3::from_parts(
                    Translation3::new(p[0], p[1], p[2]),
                    UnitQuaternion::from_euler_angles(p[3], p[4], p[5]),
                ));
            }
            Some(d)
        }
    };
    let robot = RobotModel::from_file(&a.robot)?;
    let scene = Scene::load(&a.structure)?;
    if a.base_pose.len() != 6 || !a.base_pose.iter().all(|v| v.is_finite()) {
        anyhow::bail!("--base-pose needs six finite numbers x,y,z,roll,pitch,yaw");
    }
    for &d in &a.distances_m {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--distances-m: {d} is not a positive distance");
        }
    }
    if !(a.joint_rate_hz.is_finite() && a.joint_rate_hz > 0.0 && a.joint_rate_hz <= 10_000.0) {
        anyhow::bail!("--joint-rate-hz must be in (0, 10000]");
    }
    let p = &a.base_pose;
    let base_to_world = Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_euler_angles(p[3], p[4], p[5]),
    );
    let mut render = if a.no_noise {
        RenderOptions::noise_free()
    } else {
        RenderOptions::default()
    };
    render.seed = a.seed;
    render.exposure = a.exposure;
    let layout = match a.layout.as_str() {
        "grid" => SweepLayout::Grid,
        "coverage" => {
            if a.coverage_layers == 0 {
                anyhow::bail!("--coverage-layers must be at least 1");
            }
            SweepLayout::Coverage(CoverageOptions {
                layers: a.coverage_layers,
                ..Default::default()
            })
        }
        other => anyhow::bail!("--layout '{other}' is not one of grid, coverage"),
    };
    let options = SweepOptions {
        layout,
        columns: a.columns,
        rows: a.rows,
        span_m: a.span_m,
        distances_m: a.distances_m.clone(),
        tilts_deg: a.tilts_deg.clone(),
        camera: color_camera,
        joint_rate_hz: a.joint_rate_hz,
        base_to_world,
        render,
        camera_link: a.camera_link.clone(),
        light_link: (a.light_link != "none").then(|| a.light_link.clone()),
        image_compression,
        depth_camera,
        package_search: surfmap::robot::mesh::PackageSearch::from_env(&a.package_path),
        ..SweepOptions::default()
    };
    if matches!(options.layout, SweepLayout::Coverage(_)) {
        // the coverage layout keeps the arm's links clear of the structure: say which are not
        let chain = robot.chain(&a.camera_link)?;
        let body = surfmap::plan::arm_body::ArmBody::of(&robot, &chain, &options.package_search)?;
        super::planner_args::warn_unchecked(&body, &a.robot);
    }
    let mut folders = Vec::new();
    for path in [&a.out, &truth_path] {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            folders.push(super::outputs::OutputFolder::create(dir, "--out")?);
        }
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} views rendered {elapsed_precise} eta {eta}",
        )
        .expect("valid template"),
    );
    let truth = simulate_sweep_with_progress(
        &scene,
        &a.structure,
        &robot,
        &a.robot,
        &a.out,
        &options,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    );
    bar.finish_and_clear();
    let staged = truth?;
    let truth = staged.truth;
    // the log without its truth is half an output: both are written before either is renamed,
    // so a failure leaves any older log and truth at these paths as they were
    let truth_file = surfmap::atomic::stage_json(&truth_path, &truth)?;
    staged.log.commit()?;
    truth_file.commit()?;
    folders
        .into_iter()
        .for_each(super::outputs::OutputFolder::keep);
    let span = truth.frames.last().map(|f| f.stamp_ns).unwrap_or(0)
        - truth.frames.first().map(|f| f.stamp_ns).unwrap_or(0);
    println!(
        "wrote {} ({} {} images, {} joint states at {} Hz, {:.1} s of sweep; {} views skipped as unreachable) and {} in {:.1} s",
        a.out.display(),
        truth.frames.len(),
        truth.image_transport,
        truth.joint_states,
        truth.joint_rate_hz,
        span as f64 * 1e-9,
        truth.skipped.len(),
        truth_path.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
