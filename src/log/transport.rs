//! How a log stores its colour and depth images: image_transport's "raw" transport
//! (`sensor_msgs/msg/Image`, [`super::image`]) or a compressed one (`sensor_msgs/msg/CompressedImage`:
//! "compressed" JPEG/PNG colour, [`super::compressed`]; "compressedDepth" depth,
//! [`super::compressed_depth`]). The transport is decided per channel by its schema name, so a
//! topic option simply accepts a compressed topic. When the colour (depth) topic asked for has
//! no message but image_transport's `<topic>/compressed` (`<topic>/compressedDepth`) has, the
//! reader uses that topic instead and records a [`TopicFallback`], which `surfmap log info` and
//! `surfmap fuse` print: a bag recorded with only the compressed topics then works with the
//! default topics. Each image is peeked (size, stamp, format) in the first pass and decoded in
//! the second; [`ImageSource`] summarises a topic for reports, saying when it is lossy.

use serde::Serialize;

use super::cdr;
use super::compressed::{CompressedColor, CompressedImageMsg};
use super::compressed_depth::CompressedDepth;
use super::header::Time;
use super::image::{ColorEncoding, ImageMsg};
use crate::frame::{DepthImage, LabelImage, RgbImage};

/// The message type an image topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageTransport {
    /// `sensor_msgs/msg/Image`.
    Raw,
    /// `sensor_msgs/msg/CompressedImage` ("compressed" colour, "compressedDepth" depth).
    Compressed,
}

/// What an image topic is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageRole {
    /// Colour (rgb8/bgr8, or compressed JPEG/PNG).
    Color,
    /// Depth (16UC1 mm / 32FC1 m, or compressedDepth).
    Depth,
    /// Ground-truth labels (mono8, raw only).
    Labels,
}

impl ImageRole {
    /// image_transport's topic for the compressed images of raw topic `topic`.
    pub fn compressed_topic(self, topic: &str) -> Option<String> {
        match self {
            ImageRole::Color => Some(format!("{topic}/compressed")),
            ImageRole::Depth => Some(format!("{topic}/compressedDepth")),
            ImageRole::Labels => None,
        }
    }
}

/// A topic the reader used instead of the one asked for (see the module documentation).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicFallback {
    /// The topic asked for, which has no message.
    pub asked: String,
    /// image_transport's compressed topic that was read instead.
    pub used: String,
}

/// What the first pass keeps of an image's message.
#[derive(Debug, Clone, PartialEq)]
pub struct ImagePeek {
    /// Header stamp.
    pub stamp: Time,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Raw encoding, or the compressed format string.
    pub encoding: String,
    /// `header.frame_id`: the optical frame the image is in.
    pub frame_id: String,
}

/// Check an image message of `role` without decoding its pixels.
pub fn peek(role: ImageRole, transport: ImageTransport, bytes: &[u8]) -> Result<ImagePeek, String> {
    match transport {
        ImageTransport::Raw => {
            let img: ImageMsg = cdr::decode(bytes)?;
            img.validate()?;
            let ok = match role {
                ImageRole::Color => ColorEncoding::from_name(&img.encoding).is_some(),
                ImageRole::Depth => matches!(img.encoding.as_str(), "16UC1" | "mono16" | "32FC1"),
                ImageRole::Labels => matches!(img.encoding.as_str(), "mono8" | "8UC1"),
            };
            if !ok {
                let want = match role {
                    ImageRole::Color => ColorEncoding::names(),
                    ImageRole::Depth => "16UC1 (mm) or 32FC1 (m)",
                    ImageRole::Labels => "mono8",
                };
                return Err(format!(
                    "image encoding '{}' cannot be used here; expected {want}",
                    img.encoding
                ));
            }
            Ok(ImagePeek {
                stamp: img.header.stamp,
                width: img.width,
                height: img.height,
                encoding: img.encoding,
                frame_id: img.header.frame_id,
            })
        }
        ImageTransport::Compressed => {
            let msg: CompressedImageMsg = cdr::decode(bytes)?;
            let (width, height) = match role {
                ImageRole::Color => CompressedColor::parse(&msg.format)?.size(msg.data)?,
                ImageRole::Depth => CompressedDepth::parse(&msg.format)?.size(msg.data)?,
                ImageRole::Labels => {
                    return Err("label images must be raw sensor_msgs/msg/Image (mono8)".into())
                }
            };
            Ok(ImagePeek {
                stamp: msg.header.stamp,
                width,
                height,
                encoding: msg.format,
                frame_id: msg.header.frame_id,
            })
        }
    }
}

/// Decode a colour image message.
pub fn decode_rgb(transport: ImageTransport, bytes: &[u8]) -> Result<RgbImage, String> {
    match transport {
        ImageTransport::Raw => cdr::decode::<ImageMsg>(bytes)?.to_rgb(),
        ImageTransport::Compressed => {
            let msg: CompressedImageMsg = cdr::decode(bytes)?;
            CompressedColor::parse(&msg.format)?.decode(msg.data)
        }
    }
}

/// Decode a depth image message (metres, 0 = no depth).
pub fn decode_depth(transport: ImageTransport, bytes: &[u8]) -> Result<DepthImage, String> {
    match transport {
        ImageTransport::Raw => cdr::decode::<ImageMsg>(bytes)?.to_depth(),
        ImageTransport::Compressed => {
            let msg: CompressedImageMsg = cdr::decode(bytes)?;
            CompressedDepth::parse(&msg.format)?.decode(msg.data)
        }
    }
}

/// Decode a label image message (raw only).
pub fn decode_labels(transport: ImageTransport, bytes: &[u8]) -> Result<LabelImage, String> {
    match transport {
        ImageTransport::Raw => cdr::decode::<ImageMsg>(bytes)?.to_labels(),
        ImageTransport::Compressed => {
            Err("label images must be raw sensor_msgs/msg/Image (mono8)".into())
        }
    }
}

/// How a log's colour or depth images are stored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageSource {
    /// The topic read.
    pub topic: String,
    /// The topic asked for, when the reader fell back from it to `topic`.
    pub fallback_from: Option<String>,
    /// The message type (None when the topic has no image).
    pub transport: Option<ImageTransport>,
    /// The distinct encodings / compressed format strings, in the order first seen.
    pub formats: Vec<String>,
    /// Whether any image is lossily compressed (JPEG colour).
    pub lossy: bool,
}

impl ImageSource {
    /// One line for a report: topic, message type, formats, the fallback and the JPEG caveat.
    pub fn describe(&self) -> String {
        let kind = match self.transport {
            Some(ImageTransport::Raw) => "raw sensor_msgs/msg/Image",
            Some(ImageTransport::Compressed) => "sensor_msgs/msg/CompressedImage",
            None => "no images",
        };
        let mut s = format!("{} ({kind}", self.topic);
        if !self.formats.is_empty() {
            s.push_str(&format!(", '{}'", self.formats.join("', '")));
        }
        s.push(')');
        if let Some(asked) = &self.fallback_from {
            s.push_str(&format!(
                "; the log has no message on '{asked}', so its image_transport topic is read"
            ));
        }
        if self.lossy {
            s.push_str(
                "; JPEG is lossy (quantised, chroma-subsampled) while K_d assumes the camera's \
                 linear response: expect lower accuracy than from raw or PNG images \
                 (README: \"Compressed image topics\", what it costs)",
            );
        }
        s
    }
}
