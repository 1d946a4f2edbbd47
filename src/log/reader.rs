//! Reading a rosbag2 MCAP log (a file or a bag folder, [`super::bag`]), first pass: every message is streamed once (zstd or lz4 chunks are
//! decompressed one at a time, chunk CRCs checked), the small messages (camera info, joint states,
//! transforms) are decoded and kept, and each image is decoded (borrowing its pixels) and checked —
//! size, encoding, step × height = data length — but only its stamp and size are kept. The result,
//! [`InspectionLog`], answers `log info`, plans the synchronisation ([`super::sync`]) and drives the
//! second pass that decodes the images of the planned frames ([`super::frames`]). Colour and
//! depth topics may be raw or compressed ([`super::transport`]: decided per channel by its
//! schema, with the fallback to image_transport's `<topic>/compressed` and
//! `<topic>/compressedDepth` when the topic asked for has no message).
//! Stamps are `header.stamp` in nanoseconds (the MCAP log time when a header stamp is zero).
//! Each image keeps its `header.frame_id`, and the depth camera's infos are kept beside the
//! colour camera's, so that the synchronisation can register depth that is in another optical
//! frame than colour ([`super::sync`], [`crate::frame::registration`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

pub(crate) use super::bag::open_messages;
use super::camera_info::CameraInfoMsg;
use super::cdr;
use super::compressed::CompressedColor;
use super::joint_state::JointStateMsg;
use super::schema;
use super::tf::{TfBuffer, TfMessage};
use super::topics::Topics;
use super::transport::{self, ImageRole, ImageSource, ImageTransport, TopicFallback};
use super::truncation::{TruncatedLog, Truncation};
use crate::error::{Error, Result};
use crate::frame::CameraIntrinsics;

/// Largest MCAP record (chunk or message) accepted, bytes: bounds every allocation the reader
/// makes for a corrupt or hostile file.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Message count and time span of one topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicStats {
    /// Topic name.
    pub topic: String,
    /// Schema (message type) name.
    pub schema: String,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Number of messages.
    pub count: u64,
    /// First log time, ns.
    pub first_ns: u64,
    /// Last log time, ns.
    pub last_ns: u64,
}

/// What pass one keeps of an image message.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageEntry {
    /// Index among the messages of its topic, in file order.
    pub ordinal: usize,
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Raw encoding, or the compressed format string.
    pub encoding: String,
    /// Raw or compressed.
    pub transport: ImageTransport,
    /// `header.frame_id` (the image's optical frame; may be empty).
    pub frame_id: String,
}

/// A camera info message, reduced to what is used.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfoEntry {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// Pinhole intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// Whether D has non-zero coefficients.
    pub distorted: bool,
    /// `header.frame_id` (the camera's optical frame).
    pub frame_id: String,
}

/// Position samples of one joint, sorted by stamp.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointSeries {
    /// Stamps, ns.
    pub stamps_ns: Vec<i64>,
    /// Positions (rad or m).
    pub positions: Vec<f64>,
}

/// A log after the first pass.
#[derive(Debug, Clone)]
pub struct InspectionLog {
    /// The file.
    pub path: PathBuf,
    /// The topics read (with a [`TopicFallback`] applied: the compressed topic read).
    pub topics: Topics,
    /// Topics read instead of the ones asked for ([`super::transport`]).
    pub fallbacks: Vec<TopicFallback>,
    /// Every topic of the file, by name.
    pub stats: Vec<TopicStats>,
    /// Colour images in stamp order.
    pub color: Vec<ImageEntry>,
    /// Depth images in stamp order.
    pub depth: Vec<ImageEntry>,
    /// Label images in stamp order (simulated logs only).
    pub labels: Vec<ImageEntry>,
    /// Colour camera infos in stamp order.
    pub camera_info: Vec<CameraInfoEntry>,
    /// Depth camera infos in stamp order (used only for depth in another frame than colour).
    pub depth_camera_info: Vec<CameraInfoEntry>,
    /// Joint position series by joint name.
    pub joints: BTreeMap<String, JointSeries>,
    /// Transforms from `/tf` and `/tf_static`.
    pub tf: TfBuffer,
    /// Total number of messages.
    pub message_count: u64,
    /// What was done with a file cut before it was closed (read again by the second pass).
    pub truncated_policy: TruncatedLog,
    /// Where the log's last file was cut (None: every file is whole).
    pub truncated: Option<Truncation>,
    /// Where the images are in the files, when the log was read by a [`super::GrowingLog`]:
    /// the second pass then starts at the first image it needs, not at the start of the log.
    pub(crate) positions: Option<std::sync::Arc<super::growing::ImagePositions>>,
}

fn fallback_slot(
    slots: &mut [(Vec<ImageEntry>, Option<HeldError>); 2],
    role: ImageRole,
) -> &mut (Vec<ImageEntry>, Option<HeldError>) {
    &mut slots[usize::from(role != ImageRole::Color)]
}

/// The stamp of a header, or the log time when the header stamp is zero.
fn stamp_or_log_time(stamp_ns: i64, log_time: u64) -> i64 {
    if stamp_ns == 0 {
        log_time as i64
    } else {
        stamp_ns
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Role {
    /// An image topic; `fallback` for image_transport's compressed topic of the one asked for.
    Image {
        role: ImageRole,
        fallback: bool,
    },
    CameraInfo,
    DepthCameraInfo,
    JointStates,
    Tf,
    TfStatic,
}

impl Role {
    fn type_names(self) -> &'static [&'static str] {
        match self {
            Role::Image {
                role: ImageRole::Labels,
                ..
            } => &[schema::IMAGE],
            Role::Image { .. } => &[schema::IMAGE, schema::COMPRESSED_IMAGE],
            Role::CameraInfo | Role::DepthCameraInfo => &[schema::CAMERA_INFO],
            Role::JointStates => &[schema::JOINT_STATE],
            Role::Tf | Role::TfStatic => &[schema::TF_MESSAGE],
        }
    }
}

impl Topics {
    /// True for the colour, depth and label topics and image_transport's compressed topics of
    /// the colour and depth topics (the topics whose messages the second pass may read).
    pub(crate) fn is_image_topic(&self, topic: &str) -> bool {
        matches!(self.role(topic), Some(Role::Image { .. }))
    }

    fn role(&self, topic: &str) -> Option<Role> {
        let image = |role| Role::Image {
            role,
            fallback: false,
        };
        let asked = [
            (&self.color, image(ImageRole::Color)),
            (&self.depth, image(ImageRole::Depth)),
            (&self.labels, image(ImageRole::Labels)),
            (&self.camera_info, Role::CameraInfo),
            (&self.depth_camera_info, Role::DepthCameraInfo),
            (&self.joint_states, Role::JointStates),
            (&self.tf, Role::Tf),
            (&self.tf_static, Role::TfStatic),
        ];
        if let Some((_, r)) = asked.into_iter().find(|(t, _)| t.as_str() == topic) {
            return Some(r);
        }
        [
            (&self.color, ImageRole::Color),
            (&self.depth, ImageRole::Depth),
        ]
        .into_iter()
        .find(|(t, role)| role.compressed_topic(t).as_deref() == Some(topic))
        .map(|(_, role)| Role::Image {
            role,
            fallback: true,
        })
    }
}

/// Check that an image channel is raw or (`compressed_ok`) compressed and CDR; its transport.
pub(crate) fn check_image_channel(
    path: &Path,
    ch: &mcap::Channel,
    compressed_ok: bool,
) -> Result<ImageTransport> {
    let schema = ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
    if compressed_ok && schema::same_type(schema, schema::COMPRESSED_IMAGE) {
        check_channel(path, ch, &[schema::COMPRESSED_IMAGE])?;
        return Ok(ImageTransport::Compressed);
    }
    check_channel(path, ch, &[schema::IMAGE])?;
    Ok(ImageTransport::Raw)
}

/// Check a channel's encoding and type (one of `want`) for the role it plays.
pub(crate) fn check_channel(path: &Path, ch: &mcap::Channel, want: &[&str]) -> Result<()> {
    let schema = ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
    if !want.iter().any(|w| schema::same_type(schema, w)) {
        return Err(Error::Log {
            path: path.to_path_buf(),
            message: format!(
                "topic '{}' has type '{schema}', expected {} (choose the topic with an option)",
                ch.topic,
                want.join(" or ")
            ),
        });
    }
    if ch.message_encoding != "cdr" {
        return Err(Error::Log {
            path: path.to_path_buf(),
            message: format!(
                "topic '{}' has message encoding '{}', expected cdr (a ROS 2 bag)",
                ch.topic, ch.message_encoding
            ),
        });
    }
    Ok(())
}

impl InspectionLog {
    /// First pass over the log at `path`, reading `topics`. Errors name the file and, for a bad
    /// message, its topic and index; a file cut before it was closed is one of them.
    pub fn open(path: &Path, topics: &Topics) -> Result<InspectionLog> {
        Self::open_with(path, topics, TruncatedLog::Refuse)
    }

    /// [`InspectionLog::open`], with `truncated` saying what to do with a last file that was
    /// cut before it was closed ([`super::truncation`]; where it was cut is then
    /// [`InspectionLog::truncated`]).
    pub fn open_with(
        path: &Path,
        topics: &Topics,
        truncated: TruncatedLog,
    ) -> Result<InspectionLog> {
        let mut pass = PassOne::new(path, topics, truncated);
        let mut messages = open_messages(path, truncated)?;
        for m in messages.by_ref() {
            pass.add(&m?)?;
        }
        pass.finish(messages.truncation().cloned())
    }

    /// First and last log time over all topics, ns (None for an empty log).
    pub fn time_span_ns(&self) -> Option<(u64, u64)> {
        let first = self.stats.iter().map(|s| s.first_ns).min()?;
        let last = self.stats.iter().map(|s| s.last_ns).max()?;
        Some((first, last))
    }

    /// How the colour images are stored.
    pub fn color_source(&self) -> ImageSource {
        self.image_source(&self.color, &self.topics.color)
    }

    /// How the depth images are stored.
    pub fn depth_source(&self) -> ImageSource {
        self.image_source(&self.depth, &self.topics.depth)
    }

    fn image_source(&self, entries: &[ImageEntry], topic: &str) -> ImageSource {
        let mut formats: Vec<String> = Vec::new();
        for e in entries {
            if !formats.contains(&e.encoding) {
                formats.push(e.encoding.clone());
            }
        }
        let transport = entries.first().map(|e| e.transport);
        let lossy = transport == Some(ImageTransport::Compressed)
            && formats
                .iter()
                .any(|f| CompressedColor::parse(f).is_ok_and(|c| c.lossy()));
        ImageSource {
            topic: topic.to_string(),
            fallback_from: self
                .fallbacks
                .iter()
                .find(|f| f.used == topic)
                .map(|f| f.asked.clone()),
            transport,
            formats,
            lossy,
        }
    }

    /// The distinct `header.frame_id`s of the colour images, in stamp order of first use.
    pub fn color_frame_ids(&self) -> Vec<String> {
        distinct_frame_ids(&self.color)
    }

    /// The distinct `header.frame_id`s of the depth images, in stamp order of first use.
    pub fn depth_frame_ids(&self) -> Vec<String> {
        distinct_frame_ids(&self.depth)
    }

    /// Statistics of `topic`, if present.
    pub fn topic(&self, topic: &str) -> Option<&TopicStats> {
        self.stats.iter().find(|s| s.topic == topic)
    }
}

/// Pass one's state: what the messages read so far gave, in file order, before the log is
/// put in stamp order ([`PassOne::finish`]). Streaming a log is [`PassOne::add`] per message;
/// a reader of a growing log ([`super::growing`]) keeps it between reads and adds the new
/// messages only, which gives what one pass over the whole log gives.
#[derive(Debug, Clone)]
pub(crate) struct PassOne {
    /// The log so far, in file order.
    log: InspectionLog,
    stats: BTreeMap<String, TopicStats>,
    checked: BTreeMap<u16, ImageTransport>,
    /// image_transport's compressed topics of the colour and depth topics, used only when the
    /// topic asked for has no message; their first error counts only then
    fallbacks: [(Vec<ImageEntry>, Option<HeldError>); 2],
    /// a camera publishes the same info with every image: check a lens once, not per message
    /// (colour, depth)
    last_info: [Option<(CameraInfoMsg, CameraIntrinsics)>; 2],
}

/// An [`Error::Log`] held back (the first error of a fallback topic), to be raised if that
/// topic is used.
#[derive(Debug, Clone)]
pub(crate) struct HeldError {
    path: PathBuf,
    message: String,
}

impl HeldError {
    fn hold(e: Error, path: &Path) -> Self {
        match e {
            Error::Log { path, message } => HeldError { path, message },
            other => HeldError {
                path: path.to_path_buf(),
                message: other.to_string(),
            },
        }
    }

    fn raise(self) -> Error {
        Error::Log {
            path: self.path,
            message: self.message,
        }
    }
}

impl PassOne {
    /// Before the first message of the log at `path`.
    pub(crate) fn new(path: &Path, topics: &Topics, truncated: TruncatedLog) -> Self {
        PassOne {
            log: InspectionLog {
                path: path.to_path_buf(),
                topics: topics.clone(),
                fallbacks: Vec::new(),
                stats: Vec::new(),
                color: Vec::new(),
                depth: Vec::new(),
                labels: Vec::new(),
                camera_info: Vec::new(),
                depth_camera_info: Vec::new(),
                joints: BTreeMap::new(),
                tf: TfBuffer::default(),
                message_count: 0,
                truncated_policy: truncated,
                truncated: None,
                positions: None,
            },
            stats: BTreeMap::new(),
            checked: BTreeMap::new(),
            fallbacks: Default::default(),
            last_info: [None, None],
        }
    }

    /// The topics asked for.
    pub(crate) fn topics(&self) -> &Topics {
        &self.log.topics
    }

    /// Add the log's next message (file order).
    pub(crate) fn add(&mut self, m: &mcap::Message<'_>) -> Result<()> {
        self.log.message_count += 1;
        let ch = &m.channel;
        let st = self
            .stats
            .entry(ch.topic.clone())
            .or_insert_with(|| TopicStats {
                topic: ch.topic.clone(),
                schema: ch
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                message_encoding: ch.message_encoding.clone(),
                count: 0,
                first_ns: m.log_time,
                last_ns: m.log_time,
            });
        let ordinal = st.count as usize;
        st.count += 1;
        st.first_ns = st.first_ns.min(m.log_time);
        st.last_ns = st.last_ns.max(m.log_time);
        let Some(role) = self.log.topics.role(&ch.topic) else {
            return Ok(());
        };
        let path = self.log.path.clone();
        let bad = |what: String| Error::Log {
            path: path.clone(),
            message: format!("topic '{}' message {ordinal}: {what}", ch.topic),
        };
        let image_transport = match role {
            Role::Image { role: r, fallback } => {
                let checked_transport = match self.checked.get(&ch.id) {
                    Some(&t) => Ok(t),
                    None => check_image_channel(&path, ch, r != ImageRole::Labels),
                };
                let t = match (checked_transport, fallback) {
                    (Ok(t), _) => t,
                    (Err(e), false) => return Err(e),
                    (Err(e), true) => {
                        let slot = &mut fallback_slot(&mut self.fallbacks, r).1;
                        slot.get_or_insert_with(|| HeldError::hold(e, &path));
                        return Ok(());
                    }
                };
                self.checked.insert(ch.id, t);
                Some(t)
            }
            _ => {
                if self.checked.insert(ch.id, ImageTransport::Raw).is_none() {
                    check_channel(&path, ch, role.type_names())?;
                }
                None
            }
        };
        match role {
            Role::Image { role: r, fallback } => {
                let t = image_transport.expect("image channel checked");
                let entry = transport::peek(r, t, &m.data).map(|p| ImageEntry {
                    ordinal,
                    stamp_ns: stamp_or_log_time(p.stamp.to_nanos(), m.log_time),
                    width: p.width,
                    height: p.height,
                    encoding: p.encoding,
                    transport: t,
                    frame_id: p.frame_id,
                });
                match (entry, fallback) {
                    (Ok(e), false) => match r {
                        ImageRole::Color => self.log.color.push(e),
                        ImageRole::Depth => self.log.depth.push(e),
                        ImageRole::Labels => self.log.labels.push(e),
                    },
                    (Ok(e), true) => fallback_slot(&mut self.fallbacks, r).0.push(e),
                    (Err(what), false) => return Err(bad(what)),
                    (Err(what), true) => {
                        let held = HeldError::hold(bad(what), &path);
                        fallback_slot(&mut self.fallbacks, r).1.get_or_insert(held);
                    }
                }
            }
            Role::CameraInfo | Role::DepthCameraInfo => {
                let depth = role == Role::DepthCameraInfo;
                let last = &mut self.last_info[usize::from(depth)];
                let ci: CameraInfoMsg = cdr::decode(&m.data).map_err(bad)?;
                let intrinsics = match last {
                    Some((prev, c)) if prev.same_camera(&ci) => *c,
                    _ => ci.intrinsics().map_err(bad)?,
                };
                let entry = CameraInfoEntry {
                    stamp_ns: stamp_or_log_time(ci.header.stamp.to_nanos(), m.log_time),
                    intrinsics,
                    distorted: ci.is_distorted(),
                    frame_id: ci.header.frame_id.clone(),
                };
                if depth {
                    self.log.depth_camera_info.push(entry);
                } else {
                    self.log.camera_info.push(entry);
                }
                *last = Some((ci, intrinsics));
            }
            Role::JointStates => {
                let js: JointStateMsg = cdr::decode(&m.data).map_err(bad)?;
                let t = stamp_or_log_time(js.header.stamp.to_nanos(), m.log_time);
                for (name, v) in js.positions().map_err(bad)?.iter() {
                    let s = self.log.joints.entry(name.to_string()).or_default();
                    s.stamps_ns.push(t);
                    s.positions.push(v);
                }
            }
            Role::Tf | Role::TfStatic => {
                let tf: TfMessage = cdr::decode(&m.data).map_err(bad)?;
                self.log.tf.add(&tf, role == Role::TfStatic).map_err(bad)?;
            }
        }
        Ok(())
    }

    /// The log: fallback topics applied, everything in stamp order; `truncated`: where its last
    /// file was cut.
    pub(crate) fn finish(self, truncated: Option<Truncation>) -> Result<InspectionLog> {
        let mut log = self.log;
        log.truncated = truncated;
        log.tf.finish();
        let [color_fallback, depth_fallback] = self.fallbacks;
        for (role, (entries, error)) in [
            (ImageRole::Color, color_fallback),
            (ImageRole::Depth, depth_fallback),
        ] {
            let (images, topic) = match role {
                ImageRole::Color => (&mut log.color, &mut log.topics.color),
                _ => (&mut log.depth, &mut log.topics.depth),
            };
            if !images.is_empty() || (entries.is_empty() && error.is_none()) {
                continue;
            }
            if let Some(e) = error {
                return Err(e.raise());
            }
            let used = role.compressed_topic(topic).expect("colour or depth");
            log.fallbacks.push(TopicFallback {
                asked: std::mem::replace(topic, used.clone()),
                used,
            });
            *images = entries;
        }
        for v in [&mut log.color, &mut log.depth, &mut log.labels] {
            v.sort_by_key(|e| (e.stamp_ns, e.ordinal));
        }
        log.camera_info.sort_by_key(|c| c.stamp_ns);
        log.depth_camera_info.sort_by_key(|c| c.stamp_ns);
        for s in log.joints.values_mut() {
            let mut idx: Vec<usize> = (0..s.stamps_ns.len()).collect();
            idx.sort_by_key(|&i| s.stamps_ns[i]);
            *s = JointSeries {
                stamps_ns: idx.iter().map(|&i| s.stamps_ns[i]).collect(),
                positions: idx.iter().map(|&i| s.positions[i]).collect(),
            };
        }
        log.stats = self.stats.into_values().collect();
        Ok(log)
    }
}

fn distinct_frame_ids(entries: &[ImageEntry]) -> Vec<String> {
    let mut ids: Vec<String> = Vec::new();
    for e in entries {
        if !ids.contains(&e.frame_id) {
            ids.push(e.frame_id.clone());
        }
    }
    ids
}
