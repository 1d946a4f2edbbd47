//! Synchronisation of a log's streams into RGB-D frames with joint positions. For each colour
//! image (stamp t): the depth image nearest in time within `depth_tolerance_ns`; the camera info
//! nearest in time; every joint's position linearly interpolated between the two samples around t
//! (no extrapolation; samples further apart than `max_joint_gap_ns` are not bridged); the joint
//! speed |Δq/Δt| of those samples (rad/s or m/s), and the image is dropped when the fastest joint
//! exceeds `max_joint_speed` (motion blur, and the pose at exposure is uncertain). Every dropped
//! image is kept with its reason, for the report.
//!
//! Depth is registered to colour when the depth image's `header.frame_id` is the colour image's
//! (or either is empty): it must then have the colour image's size, as RealSense's
//! `aligned_depth_to_color` has. When the frames differ (a depth camera in its own optical
//! frame, e.g. a D435 run without `align_depth`), the frame is planned with a
//! [`DepthRegistrationPlan`]: the depth camera's intrinsics from the depth camera info nearest
//! to the depth stamp (same size as the depth image), and `depth_to_color` from tf at the
//! colour stamp; the second pass registers the depth into the colour camera
//! ([`crate::frame::registration`], with the model of [`SyncOptions::depth_registration`]). Without a depth camera info or a tf path between the two
//! frames the image is dropped ([`DropReason::UnregisteredDepth`]) rather than fused with the
//! wrong geometry, unless [`SyncOptions::assume_registered_depth`] says the depth is registered
//! whatever its frame says.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use serde::Serialize;

use super::reader::{CameraInfoEntry, ImageEntry, InspectionLog, JointSeries};
use crate::error::{Error, Result};
use crate::frame::{CameraIntrinsics, RegistrationModel};
use crate::robot::JointPositions;

/// Settings of the synchronisation.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncOptions {
    /// Largest |t_depth − t_colour|, ns.
    pub depth_tolerance_ns: i64,
    /// Largest interval between two joint samples that is interpolated across, ns.
    pub max_joint_gap_ns: i64,
    /// Fastest joint speed at which an image is kept, rad/s (m/s for prismatic joints).
    pub max_joint_speed: f64,
    /// Joints that must be known at every frame (e.g. a chain's variables); None = every joint
    /// of the log's joint states.
    pub joints: Option<Vec<String>>,
    /// Frame of the structure (tf lookups of the base pose).
    pub world_frame: String,
    /// The robot's base frame in tf (usually the URDF root link); None = no base pose lookup.
    pub base_frame: Option<String>,
    /// Drop an image whose base pose tf cannot give ([`DropReason::NoBasePose`]) instead of
    /// keeping it without one (`surfmap fuse --world-frame`: the user asked for that frame).
    pub require_base_pose: bool,
    /// Treat the depth as registered to colour even when its `frame_id` is another frame
    /// (`surfmap fuse --assume-registered`: the behaviour before depth registration).
    pub assume_registered_depth: bool,
    /// How depth in another frame is resampled into the colour camera (`--depth-registration`).
    pub depth_registration: RegistrationModel,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            depth_tolerance_ns: 20_000_000,
            max_joint_gap_ns: 250_000_000,
            max_joint_speed: 0.02,
            joints: None,
            world_frame: "world".into(),
            base_frame: None,
            require_base_pose: false,
            assume_registered_depth: false,
            depth_registration: RegistrationModel::default(),
        }
    }
}

/// What is missing to register depth in another frame than colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RegistrationMissing {
    /// The log has no camera info on the depth camera info topic.
    DepthCameraInfo,
    /// tf has no path between the depth and the colour frame at the stamp.
    Transform,
}

/// How the second pass registers a frame's depth into the colour camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthRegistrationPlan {
    /// The depth images' `frame_id`.
    pub depth_frame: String,
    /// The colour images' `frame_id`.
    pub color_frame: String,
    /// Depth camera intrinsics (from the nearest depth camera info).
    pub depth_camera: CameraIntrinsics,
    /// Pose of the depth optical frame in the colour optical frame (tf at the colour stamp).
    pub depth_to_color: Isometry3<f64>,
    /// The model of the depth pixels ([`SyncOptions::depth_registration`]).
    pub model: RegistrationModel,
}

/// True when depth in `depth_frame` is not registered to colour in `color_frame`: both named
/// (a leading `/`, ROS 1 style, ignored) and different.
pub fn frames_differ(color_frame: &str, depth_frame: &str) -> bool {
    let (c, d) = (
        super::tf::frame_name(color_frame),
        super::tf::frame_name(depth_frame),
    );
    !c.is_empty() && !d.is_empty() && c != d
}

/// Why a colour image did not become a frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum DropReason {
    /// No depth image within the tolerance.
    NoDepth {
        /// |Δt| to the nearest depth image, ms (None: no depth at all).
        nearest_ms: Option<f64>,
    },
    /// The nearest depth image has another size (not registered to colour).
    DepthSize {
        /// Depth size.
        depth: [u32; 2],
        /// Colour size.
        color: [u32; 2],
    },
    /// The depth image is in another optical frame than the colour image and cannot be
    /// registered to it (no depth camera info, or no tf transform between the frames).
    UnregisteredDepth {
        /// The depth image's frame.
        depth_frame: String,
        /// The colour image's frame.
        color_frame: String,
        /// What is missing.
        missing: RegistrationMissing,
    },
    /// The depth camera info (needed to register depth) describes another size than the
    /// depth image's.
    DepthCameraInfoSize {
        /// Depth camera info size.
        depth_camera_info: [u32; 2],
        /// Depth image size.
        depth: [u32; 2],
    },
    /// No camera info in the log.
    NoCameraInfo,
    /// The camera info describes another image size.
    CameraInfoSize {
        /// Camera info size.
        camera_info: [u32; 2],
        /// Colour size.
        color: [u32; 2],
    },
    /// The image is before the first or after the last sample of a joint.
    NoJointState {
        /// The joint.
        joint: String,
    },
    /// The joint samples around the image are too far apart.
    JointGap {
        /// The joint.
        joint: String,
        /// Interval, ms.
        gap_ms: f64,
    },
    /// The arm moved too fast.
    Moving {
        /// The fastest joint.
        joint: String,
        /// Its speed, rad/s or m/s.
        speed: f64,
    },
    /// The log's last file was cut before it was closed ([`super::truncation`]) and the image
    /// needs a message of `topic` that may have been after the cut: no message of the topic
    /// was read at or after the image's stamp (after it, for joint states and /tf).
    Truncated {
        /// The topic whose messages around the image were cut off.
        topic: String,
    },
    /// tf gives no pose of the base frame in the world frame at the image's stamp (only with
    /// [`SyncOptions::require_base_pose`]).
    NoBasePose {
        /// The world frame asked for.
        world: String,
        /// The robot's base frame.
        base: String,
    },
}

impl DropReason {
    /// A short key for counting (`no_depth`, `moving`, ...).
    pub fn key(&self) -> &'static str {
        match self {
            DropReason::NoDepth { .. } => "no_depth",
            DropReason::DepthSize { .. } => "depth_size",
            DropReason::UnregisteredDepth { .. } => "unregistered_depth",
            DropReason::DepthCameraInfoSize { .. } => "depth_camera_info_size",
            DropReason::NoCameraInfo => "no_camera_info",
            DropReason::CameraInfoSize { .. } => "camera_info_size",
            DropReason::NoJointState { .. } => "no_joint_state",
            DropReason::JointGap { .. } => "joint_gap",
            DropReason::Moving { .. } => "moving",
            DropReason::NoBasePose { .. } => "no_base_pose",
            DropReason::Truncated { .. } => "truncated",
        }
    }
}

/// A colour image that was dropped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DroppedImage {
    /// Index of the colour message on its topic.
    pub color_ordinal: usize,
    /// Its stamp, ns.
    pub stamp_ns: i64,
    /// Why.
    #[serde(flatten)]
    pub reason: DropReason,
}

/// A frame to be assembled in the second pass.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedFrame {
    /// Position in the plan (0, 1, ...), in stamp order.
    pub index: usize,
    /// Colour stamp, ns.
    pub stamp_ns: i64,
    /// Colour message index on its topic.
    pub color_ordinal: usize,
    /// Depth message index on its topic.
    pub depth_ordinal: usize,
    /// Label message index, when a label image has the colour stamp.
    pub labels_ordinal: Option<usize>,
    /// t_depth − t_colour, ns.
    pub depth_offset_ns: i64,
    /// Intrinsics from the nearest camera info.
    pub camera: CameraIntrinsics,
    /// Interpolated joint positions at the colour stamp.
    pub joints: JointPositions,
    /// Fastest joint speed around the stamp.
    pub joint_speed: f64,
    /// `base_to_world` from tf at the stamp (when a base frame was asked for and found).
    pub base_to_world: Option<Isometry3<f64>>,
    /// How to register the depth into the colour camera (None: it is registered already).
    pub depth_registration: Option<DepthRegistrationPlan>,
}

/// The synchronisation of a log: the frames to assemble and the images dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncPlan {
    /// Frames in stamp order.
    pub frames: Vec<PlannedFrame>,
    /// Dropped colour images in stamp order.
    pub dropped: Vec<DroppedImage>,
}

/// Counts of a [`SyncPlan`] for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SyncReport {
    /// Colour images in the log.
    pub color_images: usize,
    /// Frames kept.
    pub frames: usize,
    /// Images dropped.
    pub dropped: usize,
    /// Dropped images per reason key.
    pub dropped_by_reason: BTreeMap<String, usize>,
    /// Every dropped image with its reason.
    pub dropped_images: Vec<DroppedImage>,
}

impl SyncPlan {
    /// Frames whose depth the second pass registers to colour.
    pub fn registered_depth_frames(&self) -> usize {
        self.frames
            .iter()
            .filter(|f| f.depth_registration.is_some())
            .count()
    }

    /// When no frame is left and every dropped image lacks what depth registration needs, the
    /// one-line explanation (what is missing, where it was looked for, how to override).
    pub fn unregistered_depth_error(&self, topics: &super::Topics) -> Option<String> {
        if !self.frames.is_empty() || self.dropped.is_empty() {
            return None;
        }
        let mut first = None;
        for d in &self.dropped {
            match &d.reason {
                DropReason::UnregisteredDepth { .. } => first = first.or(Some(&d.reason)),
                _ => return None,
            }
        }
        let DropReason::UnregisteredDepth {
            depth_frame,
            color_frame,
            missing,
        } = first?
        else {
            return None;
        };
        let lacks = match missing {
            RegistrationMissing::DepthCameraInfo => format!(
                "the log has no depth camera info on '{}' (--depth-camera-info-topic)",
                topics.depth_camera_info
            ),
            RegistrationMissing::Transform => format!(
                "tf ('{}', '{}') has no transform between them (--tf-topic, --tf-static-topic)",
                topics.tf, topics.tf_static
            ),
        };
        Some(format!(
            "no usable frame: the depth images are in frame '{depth_frame}', the colour images in \
             '{color_frame}', and {lacks} to register depth to colour \
             ({} colour images dropped; --assume-registered fuses the depth as if it were registered)",
            self.dropped.len()
        ))
    }

    /// Counts by reason.
    pub fn report(&self) -> SyncReport {
        let mut by = BTreeMap::new();
        for d in &self.dropped {
            *by.entry(d.reason.key().to_string()).or_insert(0) += 1;
        }
        SyncReport {
            color_images: self.frames.len() + self.dropped.len(),
            frames: self.frames.len(),
            dropped: self.dropped.len(),
            dropped_by_reason: by,
            dropped_images: self.dropped.clone(),
        }
    }
}

/// Of `items` sorted by stamp, the one nearest in time to `t` (the earlier on a tie).
fn nearest_by_stamp<T>(items: &[T], t: i64, stamp: impl Fn(&T) -> i64) -> Option<&T> {
    let i = items.partition_point(|x| stamp(x) < t);
    let a = i.checked_sub(1).map(|j| &items[j]);
    let b = items.get(i);
    match (a, b) {
        (Some(a), Some(b)) => Some(if t - stamp(a) <= stamp(b) - t { a } else { b }),
        (x, y) => x.or(y),
    }
}

/// The image nearest in time to `t`.
fn nearest(entries: &[ImageEntry], t: i64) -> Option<&ImageEntry> {
    nearest_by_stamp(entries, t, |e| e.stamp_ns)
}

/// The camera info nearest in time to `t`.
fn nearest_info(infos: &[CameraInfoEntry], t: i64) -> Option<&CameraInfoEntry> {
    nearest_by_stamp(infos, t, |c| c.stamp_ns)
}

/// Position and speed of one joint at `t`.
fn interpolate(
    s: &JointSeries,
    t: i64,
    max_gap: i64,
) -> std::result::Result<(f64, f64), Option<f64>> {
    let ts = &s.stamps_ns;
    if ts.is_empty() || t < ts[0] || t > *ts.last().unwrap() {
        return Err(None);
    }
    let i = ts.partition_point(|&x| x <= t); // ts[i-1] <= t < ts[i]
    let seg = |k: usize| -> std::result::Result<(f64, f64, i64), Option<f64>> {
        let dt = ts[k + 1] - ts[k];
        if dt > max_gap {
            return Err(Some(dt as f64 * 1e-6));
        }
        let speed = if dt > 0 {
            (s.positions[k + 1] - s.positions[k]).abs() / (dt as f64 * 1e-9)
        } else {
            0.0
        };
        Ok((speed, 0.0, dt))
    };
    if ts[i - 1] == t {
        // On a sample: its value, and the faster of the two adjacent segments.
        let mut speed: f64 = 0.0;
        if i >= 2 {
            speed = speed.max(seg(i - 2)?.0);
        }
        if i < ts.len() {
            speed = speed.max(seg(i - 1)?.0);
        }
        return Ok((s.positions[i - 1], speed));
    }
    let (speed, _, dt) = seg(i - 1)?;
    let f = (t - ts[i - 1]) as f64 / dt as f64;
    Ok((
        s.positions[i - 1] + f * (s.positions[i] - s.positions[i - 1]),
        speed,
    ))
}

/// For a log whose last file was cut before it was closed: the latest stamp read on each stream
/// a frame depends on. The messages of one topic are recorded in the order of their stamps (one
/// publisher, one subscription), so a message lost after the cut is stamped at or after the
/// latest one read on its topic. An image is kept only where no such message could change what
/// the complete log would give it: its nearest depth image, camera info and label image (a
/// tie goes to the earlier message) need t ≤ the latest read; joint interpolation (and the
/// speed on a sample, from both neighbours) and a dynamic tf lookup (the latest transform not
/// after t) need t < the latest read. Otherwise the image is dropped as
/// [`DropReason::Truncated`], naming the topic.
struct CutHorizon<'a> {
    log: &'a InspectionLog,
    depth: i64,
    camera_info: i64,
    labels: Option<i64>,
    depth_camera_info: i64,
    /// Latest dynamic transform (None: no `/tf` message was read).
    tf: Option<i64>,
    joints: Vec<(&'a str, i64)>,
}

impl<'a> CutHorizon<'a> {
    /// The horizon of a cut log (None for a whole one), for the joints a frame needs.
    fn of(log: &'a InspectionLog, joints: &[(&'a str, &JointSeries)]) -> Option<Self> {
        log.truncated.as_ref()?;
        let last = |stamps: &mut dyn Iterator<Item = i64>| stamps.max().unwrap_or(i64::MIN);
        Some(CutHorizon {
            log,
            depth: last(&mut log.depth.iter().map(|e| e.stamp_ns)),
            camera_info: last(&mut log.camera_info.iter().map(|c| c.stamp_ns)),
            labels: log.labels.iter().map(|e| e.stamp_ns).max(),
            depth_camera_info: last(&mut log.depth_camera_info.iter().map(|c| c.stamp_ns)),
            tf: log.tf.last_dynamic_ns(),
            joints: joints
                .iter()
                .map(|(n, s)| (*n, last(&mut s.stamps_ns.iter().copied())))
                .collect(),
        })
    }

    /// The topic whose lost messages could change the frame of a colour image at `t` (its
    /// base pose looked up in tf when `base_pose`).
    fn cut_off(&self, t: i64, base_pose: bool) -> Option<String> {
        let topics = &self.log.topics;
        if t > self.depth {
            return Some(topics.depth.clone());
        }
        if t > self.camera_info {
            return Some(topics.camera_info.clone());
        }
        if self.labels.is_some_and(|l| t > l) {
            return Some(topics.labels.clone());
        }
        if self.joints.iter().any(|&(_, last)| t >= last) {
            return Some(topics.joint_states.clone());
        }
        if base_pose {
            return self.tf_cut_off(t);
        }
        None
    }

    /// For depth registered through the depth camera info (nearest to the depth stamp
    /// `t_depth`) and tf at `t`.
    fn registration_cut_off(&self, t: i64, t_depth: i64) -> Option<String> {
        if t_depth > self.depth_camera_info {
            return Some(self.log.topics.depth_camera_info.clone());
        }
        self.tf_cut_off(t)
    }

    fn tf_cut_off(&self, t: i64) -> Option<String> {
        self.tf
            .is_some_and(|last| t >= last)
            .then(|| self.log.topics.tf.clone())
    }
}

impl InspectionLog {
    /// Plan the synchronised frames. Fails when the log has no colour or no depth images, or
    /// lacks every sample of a joint listed in `options.joints`.
    pub fn synchronise(&self, options: &SyncOptions) -> Result<SyncPlan> {
        let err = |m: String| Error::Log {
            path: self.path.clone(),
            message: m,
        };
        let present = || {
            self.stats
                .iter()
                .map(|s| s.topic.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        if self.color.is_empty() {
            return Err(err(format!(
                "no colour images on '{}' (topics in the log: {})",
                self.topics.color,
                present()
            )));
        }
        if self.depth.is_empty() {
            return Err(err(format!(
                "no depth images on '{}' (topics in the log: {})",
                self.topics.depth,
                present()
            )));
        }
        let joints: Vec<(&str, &JointSeries)> = match &options.joints {
            None => self.joints.iter().map(|(k, v)| (k.as_str(), v)).collect(),
            Some(names) => names
                .iter()
                .map(|n| {
                    self.joints.get(n).map(|s| (n.as_str(), s)).ok_or_else(|| {
                        err(format!(
                            "the joint states on '{}' never give joint '{n}' (they name: {})",
                            self.topics.joint_states,
                            self.joints.keys().cloned().collect::<Vec<_>>().join(", ")
                        ))
                    })
                })
                .collect::<Result<_>>()?,
        };
        let mut plan = SyncPlan {
            frames: Vec::new(),
            dropped: Vec::new(),
        };
        let horizon = CutHorizon::of(self, &joints);
        'images: for c in &self.color {
            let t = c.stamp_ns;
            let drop = |plan: &mut SyncPlan, reason| {
                plan.dropped.push(DroppedImage {
                    color_ordinal: c.ordinal,
                    stamp_ns: t,
                    reason,
                })
            };
            let base_pose = options.base_frame.is_some();
            if let Some(topic) = horizon.as_ref().and_then(|h| h.cut_off(t, base_pose)) {
                drop(&mut plan, DropReason::Truncated { topic });
                continue;
            }
            let d = nearest(&self.depth, t).expect("depth not empty");
            let offset = d.stamp_ns - t;
            if offset.abs() > options.depth_tolerance_ns {
                drop(
                    &mut plan,
                    DropReason::NoDepth {
                        nearest_ms: Some(offset.abs() as f64 * 1e-6),
                    },
                );
                continue;
            }
            let mut depth_registration = None;
            if options.assume_registered_depth || !frames_differ(&c.frame_id, &d.frame_id) {
                if (d.width, d.height) != (c.width, c.height) {
                    drop(
                        &mut plan,
                        DropReason::DepthSize {
                            depth: [d.width, d.height],
                            color: [c.width, c.height],
                        },
                    );
                    continue;
                }
            } else {
                if let Some(topic) = horizon
                    .as_ref()
                    .and_then(|h| h.registration_cut_off(t, d.stamp_ns))
                {
                    drop(&mut plan, DropReason::Truncated { topic });
                    continue;
                }
                let unregistered = |missing| DropReason::UnregisteredDepth {
                    depth_frame: d.frame_id.clone(),
                    color_frame: c.frame_id.clone(),
                    missing,
                };
                let Some(di) = nearest_info(&self.depth_camera_info, d.stamp_ns) else {
                    drop(
                        &mut plan,
                        unregistered(RegistrationMissing::DepthCameraInfo),
                    );
                    continue;
                };
                if (di.intrinsics.width, di.intrinsics.height) != (d.width, d.height) {
                    drop(
                        &mut plan,
                        DropReason::DepthCameraInfoSize {
                            depth_camera_info: [di.intrinsics.width, di.intrinsics.height],
                            depth: [d.width, d.height],
                        },
                    );
                    continue;
                }
                let Some(depth_to_color) = self.tf.lookup(&c.frame_id, &d.frame_id, t) else {
                    drop(&mut plan, unregistered(RegistrationMissing::Transform));
                    continue;
                };
                depth_registration = Some(DepthRegistrationPlan {
                    depth_frame: d.frame_id.clone(),
                    color_frame: c.frame_id.clone(),
                    depth_camera: di.intrinsics,
                    depth_to_color,
                    model: options.depth_registration,
                });
            }
            let Some(ci) = nearest_info(&self.camera_info, t) else {
                drop(&mut plan, DropReason::NoCameraInfo);
                continue;
            };
            if (ci.intrinsics.width, ci.intrinsics.height) != (c.width, c.height) {
                drop(
                    &mut plan,
                    DropReason::CameraInfoSize {
                        camera_info: [ci.intrinsics.width, ci.intrinsics.height],
                        color: [c.width, c.height],
                    },
                );
                continue;
            }
            let mut q = JointPositions::new();
            let (mut fastest, mut fastest_joint) = (0.0f64, String::new());
            for (name, s) in &joints {
                match interpolate(s, t, options.max_joint_gap_ns) {
                    Ok((v, speed)) => {
                        q.insert(*name, v);
                        if speed > fastest {
                            fastest = speed;
                            fastest_joint = name.to_string();
                        }
                    }
                    Err(None) => {
                        drop(
                            &mut plan,
                            DropReason::NoJointState {
                                joint: name.to_string(),
                            },
                        );
                        continue 'images;
                    }
                    Err(Some(gap_ms)) => {
                        drop(
                            &mut plan,
                            DropReason::JointGap {
                                joint: name.to_string(),
                                gap_ms,
                            },
                        );
                        continue 'images;
                    }
                }
            }
            if fastest > options.max_joint_speed {
                drop(
                    &mut plan,
                    DropReason::Moving {
                        joint: fastest_joint,
                        speed: fastest,
                    },
                );
                continue;
            }
            let labels_ordinal = nearest(&self.labels, t)
                .filter(|l| {
                    (l.stamp_ns - t).abs() <= 1_000 && (l.width, l.height) == (c.width, c.height)
                })
                .map(|l| l.ordinal);
            let base_to_world = options
                .base_frame
                .as_deref()
                .and_then(|b| self.tf.lookup(&options.world_frame, b, t));
            if let (None, Some(base), true) = (
                base_to_world,
                options.base_frame.as_ref(),
                options.require_base_pose,
            ) {
                drop(
                    &mut plan,
                    DropReason::NoBasePose {
                        world: options.world_frame.clone(),
                        base: base.clone(),
                    },
                );
                continue;
            }
            plan.frames.push(PlannedFrame {
                index: plan.frames.len(),
                stamp_ns: t,
                color_ordinal: c.ordinal,
                depth_ordinal: d.ordinal,
                labels_ordinal,
                depth_offset_ns: offset,
                camera: ci.intrinsics,
                joints: q,
                joint_speed: fastest,
                base_to_world,
                depth_registration,
            });
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::transport::ImageTransport;
    use crate::log::{Topics, TruncatedLog, Truncation};

    const S: i64 = 1_000_000_000;

    /// A log with colour images at 1–4 s, depth at 1, 2 and 3.005 s, camera infos at the
    /// `info` stamps, one joint sampled every 0.1 s from 0 to `joints_until` s (at rest).
    fn log(info: &[i64], joints_until: i64, cut: bool) -> InspectionLog {
        let image = |(ordinal, stamp_ns): (usize, i64)| ImageEntry {
            ordinal,
            stamp_ns,
            width: 4,
            height: 3,
            encoding: "rgb8".into(),
            transport: ImageTransport::Raw,
            frame_id: String::new(),
        };
        let stamps: Vec<i64> = (0..=10 * joints_until / S).map(|k| k * S / 10).collect();
        InspectionLog {
            path: "r.mcap".into(),
            topics: Topics::default(),
            fallbacks: Vec::new(),
            stats: Vec::new(),
            color: [S, 2 * S, 3 * S, 4 * S]
                .into_iter()
                .enumerate()
                .map(image)
                .collect(),
            depth: [S, 2 * S, 3 * S + 5_000_000]
                .into_iter()
                .enumerate()
                .map(image)
                .collect(),
            labels: Vec::new(),
            camera_info: info
                .iter()
                .map(|&stamp_ns| CameraInfoEntry {
                    stamp_ns,
                    intrinsics: CameraIntrinsics::centred(4, 3, 3.0),
                    distorted: false,
                    frame_id: String::new(),
                })
                .collect(),
            depth_camera_info: Vec::new(),
            joints: BTreeMap::from([(
                "j".to_string(),
                JointSeries {
                    positions: vec![0.0; stamps.len()],
                    stamps_ns: stamps,
                },
            )]),
            tf: Default::default(),
            message_count: 0,
            truncated_policy: TruncatedLog::UseCompleteMessages,
            truncated: cut.then(|| Truncation {
                file: "r.mcap".into(),
                complete_messages: 0,
                bytes_read: 0,
                bytes_total: 0,
                cut_record: None,
                data_complete: false,
            }),
            positions: None,
        }
    }

    /// (colour ordinal, drop key and topic) of the dropped images.
    fn dropped(log: &InspectionLog) -> Vec<(usize, String)> {
        let plan = log.synchronise(&SyncOptions::default()).unwrap();
        plan.dropped
            .iter()
            .map(|d| {
                let topic = match &d.reason {
                    DropReason::Truncated { topic } => format!(" {topic}"),
                    _ => String::new(),
                };
                (d.color_ordinal, format!("{}{topic}", d.reason.key()))
            })
            .collect()
    }

    #[test]
    fn a_cut_log_drops_the_images_whose_partners_may_be_lost() {
        let infos = [S, 2 * S, 3 * S];
        // whole: the 4 s image has no depth within 20 ms; the 3 s one sits on the last joint
        // sample and is kept
        assert_eq!(
            dropped(&log(&infos, 3 * S, false)),
            vec![(3, "no_depth".into())]
        );
        // cut: the 4 s image is after the last depth image; the 3 s one needs a joint sample
        // after it (its speed and a later sample may be lost)
        let t = Topics::default();
        assert_eq!(
            dropped(&log(&infos, 3 * S, true)),
            vec![
                (2, format!("truncated {}", t.joint_states)),
                (3, format!("truncated {}", t.depth)),
            ]
        );
        // a joint sample after 3 s keeps it: its nearest depth (3.005 s) and camera info (3 s,
        // a tie with a later one goes to the earlier) cannot change
        assert_eq!(
            dropped(&log(&infos, 3 * S + S / 10, true)),
            vec![(3, format!("truncated {}", t.depth))]
        );
        // its camera info may be lost when the last one read is before it
        assert_eq!(
            dropped(&log(&infos[..2], 3 * S + S / 10, true))[0],
            (2, format!("truncated {}", t.camera_info))
        );
    }

    #[test]
    fn interpolation_and_speed() {
        let s = JointSeries {
            stamps_ns: vec![0, 100_000_000, 200_000_000],
            positions: vec![0.0, 0.0, 0.1],
        };
        // Between 0.1 s and 0.2 s the joint moves 0.1 rad in 0.1 s: 1 rad/s.
        let (v, sp) = interpolate(&s, 150_000_000, 1_000_000_000).unwrap();
        assert!((v - 0.05).abs() < 1e-12 && (sp - 1.0).abs() < 1e-9);
        // At rest in the first segment.
        assert_eq!(
            interpolate(&s, 50_000_000, 1_000_000_000).unwrap(),
            (0.0, 0.0)
        );
        // On the middle sample: the faster neighbour segment counts.
        assert!((interpolate(&s, 100_000_000, 1_000_000_000).unwrap().1 - 1.0).abs() < 1e-9);
        assert_eq!(interpolate(&s, -1, 1_000_000_000), Err(None));
        assert_eq!(interpolate(&s, 200_000_001, 1_000_000_000), Err(None));
        assert_eq!(interpolate(&s, 150_000_000, 50_000_000), Err(Some(100.0)));
    }
}
