//! Writing rosbag2-compatible MCAP logs, as `ros2 bag record` does: header profile `ros2`, one
//! schema per message type with encoding `ros2msg` and the message definition text, channels with
//! message encoding `cdr` and the `offered_qos_profiles` metadata, little-endian CDR messages with
//! log time = header stamp, zstd (or lz4) compressed chunks, and the summary with statistics and
//! indexes. Colour and depth are raw `sensor_msgs/msg/Image` or, as image_transport publishes
//! them, `sensor_msgs/msg/CompressedImage` (JPEG/PNG colour on `<topic>/compressed`,
//! compressedDepth on `<topic>/compressedDepth`: [`ImageCompression`]). The file is written to a temporary file beside the target and renamed when finished,
//! so a log is there whole or not at all.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::camera_info::CameraInfoMsg;
use super::cdr;
use super::compressed::{self, ColorCodec, CompressedColor, CompressedImageMsg};
use super::compressed_depth::{CompressedDepth, DepthCodec, DepthValues};
use super::header::Time;
use super::image::{ColorEncoding, EncodedImage};
use super::joint_state::JointStateMsg;
use super::schema;
use super::tf::{TfMessage, TransformStampedMsg};
use super::topics::Topics;
use crate::error::{Error, Result};
use crate::frame::{CameraIntrinsics, DepthImage, LabelImage, RgbImage};
use crate::robot::JointPositions;

/// Chunk compression of a written log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    /// zstd (rosbag2's default for MCAP).
    Zstd,
    /// lz4.
    Lz4,
    /// No compression.
    None,
}

/// How depth is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthEncoding {
    /// `16UC1`, millimetres (what RGB-D drivers publish).
    Millimetres16,
    /// `32FC1`, metres (lossless for the crate's f32 depth).
    Metres32,
}

/// How the colour and depth images of a written log are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ImageCompression {
    /// `sensor_msgs/msg/Image` (rgb8; 16UC1 or 32FC1) on the raw topics.
    #[default]
    Raw,
    /// PNG colour (lossless) on `<colour>/compressed` and 16-bit compressedDepth PNG depth on
    /// `<depth>/compressedDepth`.
    Png,
    /// JPEG colour at `quality` (1–100, 4:2:0) on `<colour>/compressed`, depth as for `Png`.
    Jpeg {
        /// JPEG quality, 1–100 (image_transport's default is 95).
        quality: u8,
    },
}

impl ImageCompression {
    /// The topics image_transport would publish these images on, from the raw `topics`.
    pub fn topics(&self, topics: &Topics) -> Topics {
        match self {
            ImageCompression::Raw => topics.clone(),
            _ => Topics {
                color: format!("{}/compressed", topics.color),
                depth: format!("{}/compressedDepth", topics.depth),
                ..topics.clone()
            },
        }
    }

    /// `raw`, `png` or `jpeg q<quality>`.
    pub fn describe(&self) -> String {
        match self {
            ImageCompression::Raw => "raw".into(),
            ImageCompression::Png => "png".into(),
            ImageCompression::Jpeg { quality } => format!("jpeg q{quality}"),
        }
    }
}

const QOS_RELIABLE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// Chunk size of [`LogWriter::create`], bytes of uncompressed records.
pub const DEFAULT_CHUNK_BYTES: u64 = 4 << 20;

/// A log being written.
pub struct LogWriter {
    path: PathBuf,
    tmp: Option<tempfile::NamedTempFile>,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: Topics,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, u16>,
    latched: Vec<String>,
    sequence: u32,
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Log {
        path: path.to_path_buf(),
        message: format!("writing the log failed: {e}"),
    }
}

impl LogWriter {
    /// Start a log at `path` (written on [`LogWriter::finish`]) with zstd chunks.
    pub fn create(path: &Path, topics: &Topics) -> Result<Self> {
        Self::create_with(path, topics, ChunkCompression::Zstd)
    }

    /// Start a log with the given chunk compression.
    pub fn create_with(
        path: &Path,
        topics: &Topics,
        compression: ChunkCompression,
    ) -> Result<Self> {
        Self::create_with_chunk_size(path, topics, compression, DEFAULT_CHUNK_BYTES)
    }

    /// Start a log whose chunks are closed once they hold more than `chunk_bytes` of
    /// (uncompressed) records ([`LogWriter::create`]: [`DEFAULT_CHUNK_BYTES`]); small chunks
    /// make many chunks of a small log, as a recorder's file has.
    pub fn create_with_chunk_size(
        path: &Path,
        topics: &Topics,
        compression: ChunkCompression,
        chunk_bytes: u64,
    ) -> Result<Self> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let tmp = crate::atomic::temp_builder(".mcap.part")
            .tempfile_in(&dir)
            .map_err(|e| Error::io(&dir, e))?;
        let file = tmp
            .as_file()
            .try_clone()
            .map_err(|e| Error::io(tmp.path(), e))?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("surfmap ", env!("CARGO_PKG_VERSION")))
            .compression(match compression {
                ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
                ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
                ChunkCompression::None => None,
            })
            .chunk_size(Some(chunk_bytes.max(1)))
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| io_err(path, e))?;
        Ok(LogWriter {
            path: path.to_path_buf(),
            tmp: Some(tmp),
            mcap: Some(mcap),
            topics: topics.clone(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            latched: Vec::new(),
            sequence: 0,
        })
    }

    /// Offer `topic` latched (QoS durability transient local, depth 1, as `/tf_static` is), so
    /// that a subscriber joining after `ros2 bag play` started still gets its last message. Call
    /// before the topic's first message.
    pub fn latch(&mut self, topic: &str) {
        self.latched.push(topic.to_string());
    }

    /// The topics this writer uses.
    pub fn topics(&self) -> &Topics {
        &self.topics
    }

    fn channel(&mut self, topic: &str, type_name: &'static str) -> Result<u16> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let w = self.mcap.as_mut().expect("writer open");
        let schema_id = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let def = schema::definition(type_name).expect("known type");
                let id = w
                    .add_schema(type_name, "ros2msg", def.as_bytes())
                    .map_err(|e| io_err(&self.path, e))?;
                self.schemas.insert(type_name, id);
                id
            }
        };
        let qos = if topic == self.topics.tf_static || self.latched.iter().any(|t| t == topic) {
            QOS_RELIABLE
                .replace("durability: 2", "durability: 1")
                .replace("depth: 0", "depth: 1")
        } else {
            QOS_RELIABLE.to_string()
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos)]);
        let id = w
            .add_channel(schema_id, topic, "cdr", &metadata)
            .map_err(|e| io_err(&self.path, e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Write one message of `type_name` on `topic` at log time `stamp_ns`.
    pub fn write_message<T: Serialize>(
        &mut self,
        topic: &str,
        type_name: &'static str,
        stamp_ns: i64,
        message: &T,
    ) -> Result<()> {
        let data = cdr::encode(message).map_err(|e| io_err(&self.path, e))?;
        self.write_raw(topic, type_name, stamp_ns, &data)
    }

    /// Write already serialised bytes (CDR with its encapsulation header) as a message.
    pub fn write_raw(
        &mut self,
        topic: &str,
        type_name: &'static str,
        stamp_ns: i64,
        data: &[u8],
    ) -> Result<()> {
        let channel_id = self.channel(topic, type_name)?;
        let t = stamp_ns.max(0) as u64;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t,
            publish_time: t,
        };
        self.mcap
            .as_mut()
            .expect("writer open")
            .write_to_known_channel(&header, data)
            .map_err(|e| io_err(&self.path, e))
    }

    /// An image on `topic`.
    pub fn write_image(
        &mut self,
        topic: &str,
        stamp_ns: i64,
        image: &EncodedImage,
        frame_id: &str,
    ) -> Result<()> {
        let msg = image.message(Time::from_nanos(stamp_ns), frame_id);
        self.write_message(topic, schema::IMAGE, stamp_ns, &msg)
    }

    /// A colour image (`rgb8`) on the colour topic.
    pub fn write_color(&mut self, stamp_ns: i64, rgb: &RgbImage, frame_id: &str) -> Result<()> {
        self.write_raw_color(stamp_ns, rgb, ColorEncoding::Rgb8, frame_id)
    }

    /// A raw colour image in `encoding` on the colour topic.
    pub fn write_raw_color(
        &mut self,
        stamp_ns: i64,
        rgb: &RgbImage,
        encoding: ColorEncoding,
        frame_id: &str,
    ) -> Result<()> {
        let topic = self.topics.color.clone();
        self.write_image(
            &topic,
            stamp_ns,
            &EncodedImage::color(rgb, encoding),
            frame_id,
        )
    }

    /// A `sensor_msgs/msg/CompressedImage` on `topic`.
    pub fn write_compressed_image(
        &mut self,
        topic: &str,
        stamp_ns: i64,
        format: &str,
        data: &[u8],
        frame_id: &str,
    ) -> Result<()> {
        let msg = CompressedImageMsg::new(Time::from_nanos(stamp_ns), frame_id, format, data);
        self.write_message(topic, schema::COMPRESSED_IMAGE, stamp_ns, &msg)
    }

    /// A colour image on the colour topic, raw (`rgb8`) or compressed as image_transport's
    /// "compressed" publisher does (format `rgb8; <codec> compressed bgr8`).
    pub fn write_color_as(
        &mut self,
        stamp_ns: i64,
        rgb: &RgbImage,
        compression: ImageCompression,
        frame_id: &str,
    ) -> Result<()> {
        let (codec, data) = match compression {
            ImageCompression::Raw => return self.write_color(stamp_ns, rgb, frame_id),
            ImageCompression::Png => (ColorCodec::Png, compressed::encode_png(rgb)),
            ImageCompression::Jpeg { quality } => {
                (ColorCodec::Jpeg, compressed::encode_jpeg(rgb, quality))
            }
        };
        let data = data.map_err(|e| io_err(&self.path, e))?;
        let topic = self.topics.color.clone();
        let format = CompressedColor::format_for_rgb8(codec);
        self.write_compressed_image(&topic, stamp_ns, format, &data, frame_id)
    }

    /// A depth image on the depth topic as compressed_depth_image_transport publishes it
    /// (`16UC1` or `32FC1`; PNG or RVL after the ConfigHeader), or with [`DepthCodec::BarePng`]
    /// as the plain "compressed" transport's `png` of 16UC1.
    pub fn write_depth_compressed(
        &mut self,
        stamp_ns: i64,
        depth: &DepthImage,
        encoding: DepthEncoding,
        codec: DepthCodec,
        frame_id: &str,
    ) -> Result<()> {
        let format = CompressedDepth {
            values: match encoding {
                DepthEncoding::Millimetres16 => DepthValues::Millimetres16,
                DepthEncoding::Metres32 => DepthValues::InverseDepth32,
            },
            codec,
        };
        let data = format.encode(depth).map_err(|e| io_err(&self.path, e))?;
        let topic = self.topics.depth.clone();
        self.write_compressed_image(&topic, stamp_ns, format.format_string(), &data, frame_id)
    }

    /// A depth image on the depth topic.
    pub fn write_depth(
        &mut self,
        stamp_ns: i64,
        depth: &DepthImage,
        encoding: DepthEncoding,
        frame_id: &str,
    ) -> Result<()> {
        let topic = self.topics.depth.clone();
        let e = match encoding {
            DepthEncoding::Millimetres16 => EncodedImage::depth_16uc1(depth),
            DepthEncoding::Metres32 => EncodedImage::depth_32fc1(depth),
        };
        self.write_image(&topic, stamp_ns, &e, frame_id)
    }

    /// A label image (`mono8`) on the labels topic.
    pub fn write_labels(
        &mut self,
        stamp_ns: i64,
        labels: &LabelImage,
        frame_id: &str,
    ) -> Result<()> {
        let topic = self.topics.labels.clone();
        self.write_image(&topic, stamp_ns, &EncodedImage::mono8(labels), frame_id)
    }

    /// The camera info of `camera` (its lens distortion included) on the camera info topic.
    pub fn write_camera_info(
        &mut self,
        stamp_ns: i64,
        camera: &CameraIntrinsics,
        frame_id: &str,
    ) -> Result<()> {
        let topic = self.topics.camera_info.clone();
        self.write_camera_info_on(&topic, stamp_ns, camera, frame_id)
    }

    /// The camera info of `camera` on `topic` (e.g. the depth camera info topic).
    pub fn write_camera_info_on(
        &mut self,
        topic: &str,
        stamp_ns: i64,
        camera: &CameraIntrinsics,
        frame_id: &str,
    ) -> Result<()> {
        let msg = CameraInfoMsg::from_intrinsics(camera, Time::from_nanos(stamp_ns), frame_id);
        self.write_message(topic, schema::CAMERA_INFO, stamp_ns, &msg)
    }

    /// Joint positions on the joint states topic.
    pub fn write_joint_state(&mut self, stamp_ns: i64, positions: &JointPositions) -> Result<()> {
        let topic = self.topics.joint_states.clone();
        let msg = JointStateMsg::from_positions(positions, Time::from_nanos(stamp_ns));
        self.write_message(&topic, schema::JOINT_STATE, stamp_ns, &msg)
    }

    /// Transforms on `/tf_static` (`is_static`) or `/tf`.
    pub fn write_tf(
        &mut self,
        stamp_ns: i64,
        transforms: Vec<TransformStampedMsg>,
        is_static: bool,
    ) -> Result<()> {
        let topic = if is_static {
            self.topics.tf_static.clone()
        } else {
            self.topics.tf.clone()
        };
        self.write_message(
            &topic,
            schema::TF_MESSAGE,
            stamp_ns,
            &TfMessage { transforms },
        )
    }

    /// Finish the MCAP (summary, footer) and move it to its path.
    pub fn finish(self) -> Result<()> {
        self.finish_staged()?.commit()
    }

    /// Finish the MCAP (summary, footer) and sync it, leaving it staged beside its path (renamed
    /// there by [`crate::atomic::Staged::commit`], removed if dropped).
    pub fn finish_staged(mut self) -> Result<crate::atomic::Staged> {
        let mut w = self.mcap.take().expect("writer open");
        w.finish().map_err(|e| io_err(&self.path, e))?;
        let buf = w.into_inner();
        let file = buf
            .into_inner()
            .map_err(|e| io_err(&self.path, e.error()))?;
        file.sync_all().map_err(|e| io_err(&self.path, e))?;
        drop(file);
        let tmp = self.tmp.take().expect("temp file");
        Ok(crate::atomic::Staged::new(tmp, &self.path))
    }
}
