//! A simulated inspection sweep written as a ROS 2 log (`surfmap simulate sweep`). Two layouts:
//! **grid** lays views out over the structure's view target (`maps/*.json` `view`): a
//! boustrophedon of `columns × rows` target points on the face (along `tilt_towards`, then along
//! `up`), each looked at from a standoff cycling through `distances_m` (0.5–1.0 m) and tilts
//! cycling through `tilts_deg`; each camera pose is put in the robot base frame (`base_to_world`)
//! and solved by IK for the camera link, seeded with the previous view's joints; a view no
//! standoff can reach is skipped and reported. **coverage** flies the coverage sweep of the whole
//! structure that the planner plans from scratch ([`crate::plan::coverage`]: boustrophedon passes
//! per face at several standoffs and tilts, chosen by set cover until every surfel a feasible view
//! sees is seen, `layers` times), over the part of the structure a pool of random feasible views
//! sees (feasible: reached by IK, the camera and the arm's links — the URDF's collision shapes,
//! [`crate::plan::arm_body`] — clear of the structure). The arm follows a [`DwellTrajectory`] through the solutions; joint states are written
//! at `joint_rate_hz`, and each image (rendered from the FK pose of the logged joints, so log and
//! truth agree exactly) in the middle of its dwell, with camera info and ground-truth labels.
//! Colour and depth are written raw (`sensor_msgs/msg/Image`) or, with
//! [`SweepOptions::image_compression`], on image_transport's compressed topics (JPEG or PNG
//! colour on `/camera/color/image_raw/compressed`, compressedDepth PNG depth on
//! `/camera/depth/image_raw/compressedDepth`).
//! With [`SweepOptions::depth_camera`] the depth comes from a separate depth camera, as a
//! RealSense without `align_depth` records it: rendered by the same renderer from the depth
//! camera's pose (`camera_to_world · depth_to_color`) through its own intrinsics, written in its
//! own `frame_id` (`camera_depth_optical_frame`) with its camera info on
//! `/camera/depth/camera_info` and the static transform colour → depth on `/tf_static`; the
//! reader registers it back to colour ([`crate::frame::registration`]).
//! The truth sidecar ([`SweepTruth`]) records the structure, the poses and the light.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::render::{render, RenderOptions};
use super::scene::Scene;
use super::truth::PoseJson;
use super::view::camera_looking_at_up;
use crate::error::{Error, Result};
use crate::frame::CameraIntrinsics;
use crate::log::compressed_depth::DepthCodec;
use crate::log::tf::TransformStampedMsg;
use crate::log::writer::ImageCompression;
use crate::log::{header::Time, DepthEncoding, LogWriter, Topics};
use crate::reflectance::LightSource;
use crate::robot::{DwellTrajectory, IkOptions, JointPositions, RobotModel};

/// How the views of a sweep are laid out.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepLayout {
    /// A boustrophedon grid over the view target (`columns`, `rows`, `span_m`, `distances_m`,
    /// `tilts_deg`).
    Grid,
    /// The planner's coverage sweep of the whole structure.
    Coverage(crate::plan::coverage::CoverageOptions),
}

/// Settings of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// How views are laid out.
    pub layout: SweepLayout,
    /// Target points along the face (`tilt_towards`).
    pub columns: usize,
    /// Rows of target points (along `up`).
    pub rows: usize,
    /// Extent of the columns, metres (centred on the view point).
    pub span_m: f64,
    /// Distance between rows, metres.
    pub row_spacing_m: f64,
    /// Standoffs cycled through, metres.
    pub distances_m: Vec<f64>,
    /// Tilts cycled through, degrees (towards `tilt_towards`).
    pub tilts_deg: Vec<f64>,
    /// Image size and focal length (principal point at the centre).
    pub camera: CameraIntrinsics,
    /// Joint state rate, Hz.
    pub joint_rate_hz: f64,
    /// Rest at each view, seconds.
    pub dwell_s: f64,
    /// Shortest move between views, seconds.
    pub min_move_s: f64,
    /// Fastest joint speed of the moves, rad/s.
    pub max_joint_speed: f64,
    /// Robot base pose in the structure's world frame.
    pub base_to_world: Isometry3<f64>,
    /// Renderer options (the seed of view i is `render.seed + i`).
    pub render: RenderOptions,
    /// Start time of the log, ns since the epoch.
    pub start_ns: i64,
    /// Camera link of the URDF.
    pub camera_link: String,
    /// Light link (its pose in the camera frame is the light position); None = the renderer's
    /// default offset.
    pub light_link: Option<String>,
    /// How colour and depth are stored (raw by default).
    pub image_compression: ImageCompression,
    /// A separate depth camera (None: depth registered to colour, rendered through the colour
    /// camera).
    pub depth_camera: Option<DepthCamera>,
    /// Where `package://` collision meshes of the URDF are looked for (the coverage layout keeps
    /// the arm's links clear of the structure, [`crate::plan::arm_body`]).
    pub package_search: crate::robot::mesh::PackageSearch,
}

/// A depth camera beside the colour camera (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthCamera {
    /// Its intrinsics (any size; lens distortion allowed).
    pub camera: CameraIntrinsics,
    /// Pose of its optical frame in the colour optical frame.
    pub depth_to_color: PoseJson,
    /// Its optical frame's name (`header.frame_id` of the depth images and camera info).
    pub frame_id: String,
}

impl DepthCamera {
    /// Name of the RealSense driver's depth optical frame.
    pub const FRAME_ID: &'static str = "camera_depth_optical_frame";

    /// A D435-like depth camera for the colour camera `color`: the same image size, a wider
    /// field of view (focal length 0.7 × the colour one: the D435's depth is 87° × 58° wide
    /// against colour's 69° × 42°), a principal point 2 px right and 1.5 px up of the colour
    /// one (at 640 px width, scaled with the width: a calibrated sensor is not centred
    /// exactly), no lens distortion, and 15 mm to the right of the colour camera (realsense-ros'
    /// `d435_cam_depth_to_color_offset`: colour is 15 mm along camera_link's +y, to the left,
    /// so depth is at x = +0.015 m in the colour optical frame), axes parallel.
    pub fn d435_like(color: &CameraIntrinsics) -> Self {
        let s = color.width as f64 / 640.0;
        let camera = CameraIntrinsics {
            fx: 0.7 * color.fx,
            fy: 0.7 * color.fy,
            cx: color.cx + 2.0 * s,
            cy: color.cy - 1.5 * s,
            distortion: crate::frame::LensDistortion::NONE,
            ..*color
        };
        DepthCamera {
            camera,
            depth_to_color: PoseJson::from_isometry(&Isometry3::translation(0.015, 0.0, 0.0)),
            frame_id: Self::FRAME_ID.into(),
        }
    }
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            layout: SweepLayout::Grid,
            columns: 15,
            rows: 2,
            span_m: 1.6,
            row_spacing_m: 0.14,
            distances_m: vec![0.55, 0.7, 0.85, 1.0],
            tilts_deg: vec![0.0, 15.0, -15.0],
            camera: CameraIntrinsics::centred(640, 480, 525.0),
            joint_rate_hz: 100.0,
            dwell_s: 0.5,
            min_move_s: 0.8,
            max_joint_speed: 0.8,
            base_to_world: Isometry3::identity(),
            render: RenderOptions::default(),
            start_ns: 1_750_000_000_000_000_000,
            camera_link: "camera_color_optical_frame".into(),
            light_link: Some("light_link".into()),
            image_compression: ImageCompression::Raw,
            depth_camera: None,
            package_search: Default::default(),
        }
    }
}

/// Ground truth of one image of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepFrameTruth {
    /// Image index (order in the log).
    pub index: usize,
    /// Stamp of the colour, depth and label images, ns.
    pub stamp_ns: i64,
    /// Joint positions at the stamp (as logged).
    pub joints: JointPositions,
    /// Camera pose in the structure's world frame (from FK of `joints`).
    pub camera_to_world: PoseJson,
    /// The surface point aimed at, world frame, metres.
    pub target_m: [f64; 3],
    /// Standoff from the target, metres.
    pub distance_m: f64,
    /// Tilt from the face normal, degrees.
    pub tilt_deg: f64,
    /// Render seed.
    pub seed: u64,
    /// Pixels of each class in the label image.
    pub pixels_per_class: Vec<u64>,
}

/// A view no standoff could reach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkippedView {
    /// The target point, world frame, metres.
    pub target_m: [f64; 3],
    /// Why.
    pub reason: String,
}

/// The truth sidecar of a sweep log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepTruth {
    /// The log file.
    pub log: String,
    /// The structure file.
    pub structure: String,
    /// The structure description itself.
    pub scene: super::scene::SceneFile,
    /// The URDF.
    pub robot: String,
    /// Camera link.
    pub camera_link: String,
    /// Robot base frame (URDF root) and its pose in the world frame (also on /tf_static).
    pub base_frame: String,
    /// `base_to_world`.
    pub base_to_world: PoseJson,
    /// Light position in the camera optical frame, metres.
    pub light_position_m: [f64; 3],
    /// Intrinsics.
    pub camera: CameraIntrinsics,
    /// Class names (label value = index).
    pub classes: Vec<String>,
    /// Joint state rate, Hz.
    pub joint_rate_hz: f64,
    /// Joint state messages written.
    pub joint_states: usize,
    /// Render options: noise switches.
    pub rgb_noise: bool,
    /// Depth noise on.
    pub depth_noise: bool,
    /// Depth holes on.
    pub depth_holes: bool,
    /// How the images are stored: `raw`, `png` or `jpeg q<quality>` (older sidecars: raw).
    #[serde(default = "raw_transport")]
    pub image_transport: String,
    /// The separate depth camera, when depth was not rendered through the colour camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_camera: Option<DepthCamera>,
    /// The images.
    pub frames: Vec<SweepFrameTruth>,
    /// Views skipped as unreachable.
    pub skipped: Vec<SkippedView>,
}

fn raw_transport() -> String {
    ImageCompression::Raw.describe()
}

struct View {
    target: Point3<f64>,
    distance: f64,
    tilt: f64,
    joints: Vec<f64>,
}

/// The views of the grid layout and the grid points no standoff reaches (see the module doc).
fn grid_views(
    scene: &Scene,
    chain: &crate::robot::Chain,
    o: &SweepOptions,
) -> (Vec<View>, Vec<SkippedView>) {
    let view = scene.view();
    let n = Vector3::from(view.normal).normalize();
    let up_w = view.up.map(Vector3::from).unwrap_or_else(Vector3::z);
    let along = super::view::tilt_direction(view, &n);
    let up_face = {
        let u = up_w - n * up_w.dot(&n) - along * up_w.dot(&along);
        if u.norm() > 1e-9 {
            u.normalize()
        } else {
            n.cross(&along).normalize()
        }
    };
    let world_to_base = o.base_to_world.inverse();
    let ik = IkOptions::default();
    let mut views: Vec<View> = Vec::new();
    let mut skipped = Vec::new();
    let mut seed: Option<JointPositions> = None;
    let mut k = 0usize;
    for r in 0..o.rows {
        let b = (r as f64 - (o.rows as f64 - 1.0) / 2.0) * o.row_spacing_m;
        for c in 0..o.columns {
            let cc = if r % 2 == 0 { c } else { o.columns - 1 - c };
            let a = if o.columns > 1 {
                -o.span_m / 2.0 + o.span_m * cc as f64 / (o.columns as f64 - 1.0)
            } else {
                0.0
            };
            let target = Point3::from(view.point) + along * a + up_face * b;
            let tilt = o.tilts_deg[k % o.tilts_deg.len()];
            // The preferred standoff first, then the others nearest to it.
            let first = k % o.distances_m.len();
            let mut order: Vec<usize> = (0..o.distances_m.len()).collect();
            order.sort_by_key(|&i| (i as i64 - first as i64).abs());
            k += 1;
            let mut found = None;
            let mut last_err = String::new();
            for &di in &order {
                let d = o.distances_m[di];
                let t = tilt.to_radians();
                let from = target + (n * t.cos() + along * t.sin()) * d;
                let camera_to_world = camera_looking_at_up(&target, &from, &up_w);
                let camera_to_base = world_to_base * camera_to_world;
                match chain.inverse(&camera_to_base, seed.as_ref(), &ik) {
                    Ok(sol) => {
                        found = Some((d, sol));
                        break;
                    }
                    Err(e) => last_err = e.to_string(),
                }
            }
            match found {
                Some((d, sol)) => {
                    seed = Some(sol.positions.clone());
                    views.push(View {
                        target,
                        distance: d,
                        tilt,
                        joints: sol.variables,
                    });
                }
                None => skipped.push(SkippedView {
                    target_m: [target.x, target.y, target.z],
                    reason: last_err,
                }),
            }
        }
    }
    (views, skipped)
}

/// The views of the coverage layout (see the module doc), in the structure's world frame.
fn coverage_views(
    scene: &Scene,
    robot: &RobotModel,
    chain: &crate::robot::Chain,
    light: &LightSource,
    o: &SweepOptions,
    coverage: &crate::plan::coverage::CoverageOptions,
) -> Result<(Vec<View>, Vec<SkippedView>)> {
    use crate::plan::candidates::{feasible_candidates, propose_poses, CandidateOptions};
    use crate::plan::reach::{ArmReach, PlacedArm};
    let prior = crate::plan::prior::prior_from_scene(scene, 0.02)?;
    let surfels = &prior.surfels.surfels;
    let occluder = crate::plan::prior::occluder_of(scene);
    let sensor = crate::plan::Sensor {
        camera: o.camera,
        light: *light,
        border_px: 4.0,
    };
    let rules = crate::plan::VisibilityRules::default();
    let body = crate::plan::arm_body::ArmBody::of(robot, chain, &o.package_search)?;
    let own =
        crate::plan::self_collision::SelfCollision::new(&body, chain, &[], rules.self_clearance_m);
    let arm = PlacedArm {
        arm: ArmReach::new(chain.clone())
            .with_body(body)
            .with_self_collision(own),
        base_to_world: o.base_to_world,
    };
    let poses = propose_poses(
        surfels,
        &rules,
        &CandidateOptions {
            proposals: 600,
            seed: 0x5eed,
            cone_fraction: 1.0,
            workspace: None,
        },
    );
    let (pool, _) = feasible_candidates(&poses, surfels, &sensor, &occluder, &rules, &arm);
    let mut reachable = vec![false; surfels.len()];
    for c in &pool {
        for v in &c.seen {
            reachable[v.surfel] = true;
        }
    }
    let plan = crate::plan::coverage::plan_coverage_sweep(
        surfels,
        Some(&reachable),
        &sensor,
        &occluder,
        &rules,
        &arm,
        None,
        coverage,
    );
    let views = plan
        .views
        .into_iter()
        .map(|v| View {
            target: v.target,
            distance: v.standoff_m,
            tilt: v.tilt_deg,
            joints: v.reached.joints.0,
        })
        .collect();
    Ok((views, Vec::new()))
}

/// A rendered sweep whose log is written and synced but not yet in place (see
/// [`crate::atomic::Staged`]): the caller stages the truth sidecar too, then commits both.
pub struct StagedSweep {
    /// The finished log, renamed onto its path by `commit`.
    pub log: crate::atomic::Staged,
    /// The ground truth of the log.
    pub truth: SweepTruth,
}

/// Render a sweep of `scene` with `robot` into the log `out` (written atomically). Returns the
/// truth; the caller writes it beside the log.
pub fn simulate_sweep(
    scene: &Scene,
    structure_path: &Path,
    robot: &RobotModel,
    robot_path: &Path,
    out: &Path,
    options: &SweepOptions,
) -> Result<SweepTruth> {
    simulate_sweep_with_progress(
        scene,
        structure_path,
        robot,
        robot_path,
        out,
        options,
        &mut |_, _| {},
    )
    .and_then(|s| {
        s.log.commit()?;
        Ok(s.truth)
    })
}

/// [`simulate_sweep`], calling `progress(rendered, views)` after each rendered view (the views
/// are laid out and solved first; `views` is the number that will be rendered), with the log
/// left staged.
pub fn simulate_sweep_with_progress(
    scene: &Scene,
    structure_path: &Path,
    robot: &RobotModel,
    robot_path: &Path,
    out: &Path,
    options: &SweepOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<StagedSweep> {
    let o = options;
    if o.columns == 0 || o.rows == 0 || o.distances_m.is_empty() || o.tilts_deg.is_empty() {
        return Err(Error::InvalidInput(
            "a sweep needs at least one view, distance and tilt".into(),
        ));
    }
    o.camera
        .validate()
        .map_err(|m| Error::InvalidInput(format!("camera: {m}")))?;
    if let Some(d) = &o.depth_camera {
        super::render::check_render_size(&d.camera)
            .map_err(|e| Error::InvalidInput(format!("depth {e}")))?;
        if d.frame_id.is_empty() || d.frame_id == o.camera_link {
            return Err(Error::InvalidInput(format!(
                "the depth camera's frame '{}' must be named and differ from the colour camera's",
                d.frame_id
            )));
        }
    }
    let chain = robot.chain(&o.camera_link)?;
    let light = match &o.light_link {
        Some(l) if robot.has_link(l) => {
            let lc = robot.chain_between(&o.camera_link, l)?;
            LightSource {
                position_m: lc.forward_vec(&vec![0.0; lc.dof()]).translation.vector,
            }
        }
        Some(l) => {
            return Err(Error::Robot(format!(
                "light link '{l}' is not in the URDF (pass no light link to use the default offset)"
            )))
        }
        None => {
            let [x, y, z] = super::render::DEFAULT_LIGHT_OFFSET_M;
            LightSource::at(x, y, z)
        }
    };
    let (views, skipped) = match &o.layout {
        SweepLayout::Grid => grid_views(scene, &chain, o),
        SweepLayout::Coverage(c) => coverage_views(scene, robot, &chain, &light, o, c)?,
    };
    if views.is_empty() {
        return Err(Error::Robot(format!(
            "no view of '{}' is reachable by '{}' from the base pose given: {}",
            scene.name(),
            robot.name,
            skipped.first().map(|s| s.reason.as_str()).unwrap_or("")
        )));
    }
    let traj = DwellTrajectory::new(
        views.iter().map(|v| v.joints.clone()).collect(),
        o.dwell_s,
        o.min_move_s,
        o.max_joint_speed,
    )?;
    let names = chain.variable_names().to_vec();
    let topics = o.image_compression.topics(&Topics::default());
    let frame_id = o.camera_link.clone();
    let mut w = LogWriter::create(out, &topics)?;
    let mut statics = vec![TransformStampedMsg::new(
        "world",
        &robot.root,
        &o.base_to_world,
        Time::from_nanos(o.start_ns),
    )];
    if let Some(d) = &o.depth_camera {
        statics.push(TransformStampedMsg::new(
            &frame_id,
            &d.frame_id,
            &d.depth_to_color.to_isometry(),
            Time::from_nanos(o.start_ns),
        ));
    }
    w.write_tf(o.start_ns, statics, true)?;
    // the depth camera's pose in the colour optical frame and the light in its frame
    let depth_view = o.depth_camera.as_ref().map(|d| {
        let depth_to_color = d.depth_to_color.to_isometry();
        let light_d = LightSource {
            position_m: depth_to_color
                .inverse_transform_point(&Point3::from(light.position_m))
                .coords,
        };
        (d, depth_to_color, light_d)
    });
    let period_ns = (1e9 / o.joint_rate_hz).round() as i64;
    if period_ns <= 0 {
        return Err(Error::InvalidInput(format!(
            "joint rate {} Hz is out of range",
            o.joint_rate_hz
        )));
    }
    let mut frames = Vec::with_capacity(views.len());
    let mut next_view = 0;
    let mut joint_states = 0;
    let mut t = 0i64;
    while t <= traj.duration_ns() || next_view < views.len() {
        // Images due before this joint sample go first (log order = time order).
        while next_view < views.len() && traj.dwell_middle_ns(next_view) <= t {
            let i = next_view;
            let stamp = o.start_ns + traj.dwell_middle_ns(i);
            let q = traj.at(traj.dwell_middle_ns(i));
            let camera_to_world = o.base_to_world * chain.forward_vec(&q);
            let ro = o.render.with_seed(o.render.seed.wrapping_add(i as u64));
            let r = render(scene, &o.camera, &camera_to_world, &light, &ro);
            w.write_camera_info(stamp, &o.camera, &frame_id)?;
            w.write_color_as(stamp, &r.frame.rgb, o.image_compression, &frame_id)?;
            let rendered_depth;
            let (depth, depth_frame) = match &depth_view {
                None => (&r.frame.depth, &frame_id),
                Some((d, depth_to_color, light_d)) => {
                    let depth_to_world = camera_to_world * depth_to_color;
                    rendered_depth = render(scene, &d.camera, &depth_to_world, light_d, &ro);
                    w.write_camera_info_on(
                        &topics.depth_camera_info,
                        stamp,
                        &d.camera,
                        &d.frame_id,
                    )?;
                    (&rendered_depth.frame.depth, &d.frame_id)
                }
            };
            if o.image_compression == ImageCompression::Raw {
                w.write_depth(stamp, depth, DepthEncoding::Millimetres16, depth_frame)?;
            } else {
                w.write_depth_compressed(
                    stamp,
                    depth,
                    DepthEncoding::Millimetres16,
                    DepthCodec::Png,
                    depth_frame,
                )?;
            }
            let mut counts = vec![0u64; scene.class_names().len()];
            if let Some(l) = &r.frame.labels {
                w.write_labels(stamp, l, &frame_id)?;
                for &c in &l.data {
                    if let Some(n) = counts.get_mut(c as usize) {
                        *n += 1;
                    }
                }
            }
            let v = &views[i];
            frames.push(SweepFrameTruth {
                index: i,
                stamp_ns: stamp,
                joints: chain.positions_from(&q),
                camera_to_world: PoseJson::from_isometry(&camera_to_world),
                target_m: [v.target.x, v.target.y, v.target.z],
                distance_m: v.distance,
                tilt_deg: v.tilt,
                seed: ro.seed,
                pixels_per_class: counts,
            });
            next_view += 1;
            progress(next_view, views.len());
        }
        if t > traj.duration_ns() {
            break;
        }
        let q = traj.at(t);
        w.write_joint_state(
            o.start_ns + t,
            &JointPositions::from_pairs(names.iter().cloned().zip(q)),
        )?;
        joint_states += 1;
        t += period_ns;
    }
    let log = w.finish_staged()?;
    let truth = SweepTruth {
        log: out.display().to_string(),
        structure: structure_path.display().to_string(),
        scene: scene.description().clone(),
        robot: robot_path.display().to_string(),
        camera_link: o.camera_link.clone(),
        base_frame: robot.root.clone(),
        base_to_world: PoseJson::from_isometry(&o.base_to_world),
        light_position_m: light.position_m.into(),
        camera: o.camera,
        classes: scene.class_names().to_vec(),
        joint_rate_hz: o.joint_rate_hz,
        joint_states,
        rgb_noise: o.render.rgb_noise,
        depth_noise: o.render.depth_noise,
        depth_holes: o.render.depth_holes,
        image_transport: o.image_compression.describe(),
        depth_camera: o.depth_camera.clone(),
        frames,
        skipped,
    };
    Ok(StagedSweep { log, truth })
}
