//! `sensor_msgs/msg/CompressedImage` (`header`, `string format`, `uint8[] data`) and colour images
//! in image_transport's "compressed" transport (ros-perception/image_transport_plugins,
//! `compressed_image_transport/src/compressed_publisher.cpp` and `compressed_subscriber.cpp`),
//! the `<topic>/compressed` topics rosbag2 records from cameras.
//!
//! The publisher converts the raw image with cv_bridge to `bgr8` and hands it to OpenCV's
//! `cv::imencode(".jpg" | ".png")`, which writes a standard JPEG/JFIF or PNG file (OpenCV stores
//! its BGR pixels as the file's RGB), so a standard decoder yields the true RGB colours. The
//! `format` string says what was done: `"<raw encoding>; jpeg compressed bgr8"` or
//! `"<raw encoding>; png compressed bgr8"` (e.g. `"rgb8; jpeg compressed bgr8"`); the oldest
//! publisher wrote only `"jpeg"` or `"png"` (the subscriber then assumes `bgr8`, i.e. a standard
//! file). A target of `rgb8` instead of `bgr8` means the encoder was given RGB memory as if it
//! were BGR (the subscriber then swaps channels back), so the file's red and blue are exchanged
//! and are swapped here too. Grey (`mono8`, or the empty target of the older publisher), 16-bit
//! colour (`png compressed bgr16`), TIFF and unknown format strings are refused with what they
//! say. The codec the format names must match the data's signature (JPEG `FF D8 FF`, PNG
//! `89 50 4E 47 0D 0A 1A 0A`).
//!
//! JPEG is lossy (8×8 DCT quantisation, and OpenCV's default 4:2:0 chroma subsampling), while
//! the K_d features assume the camera's linear response ([`CompressedColor::lossy`] tells the
//! caller; README "Robot kinematics and ROS 2 logs" has the measured cost). PNG is lossless.
//! Sizes come from the file headers (checked against [`MAX_IMAGE_SIDE`] before any pixel buffer
//! is allocated) in the reader's first pass; the second pass decodes and checks the size again.

use std::io::Cursor;

use image::codecs::jpeg::JpegDecoder;
use image::codecs::png::{CompressionType, FilterType, PngDecoder, PngEncoder};
use image::{ColorType, ExtendedColorType, ImageDecoder, ImageEncoder};
use serde::{Deserialize, Serialize};

use super::header::{Header, Time};
use crate::frame::{RgbImage, MAX_IMAGE_SIDE};

/// `sensor_msgs/msg/CompressedImage`, borrowing its data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompressedImageMsg<'a> {
    /// Stamp and frame.
    pub header: Header,
    /// What the data is (`"rgb8; jpeg compressed bgr8"`, `"16UC1; compressedDepth png"`, ...).
    pub format: String,
    /// The encoded image.
    #[serde(borrow, with = "serde_bytes")]
    pub data: &'a [u8],
}

impl<'a> CompressedImageMsg<'a> {
    /// A message with `stamp` and `frame_id`.
    pub fn new(stamp: Time, frame_id: &str, format: &str, data: &'a [u8]) -> Self {
        CompressedImageMsg {
            header: Header {
                stamp,
                frame_id: frame_id.to_string(),
            },
            format: format.to_string(),
            data,
        }
    }
}

/// The file format inside a compressed colour image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorCodec {
    /// JPEG/JFIF (lossy).
    Jpeg,
    /// PNG (lossless).
    Png,
}

/// What the `format` string of a compressed colour image says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompressedColor {
    /// The file format.
    pub codec: ColorCodec,
    /// The file's red and blue are exchanged (target `rgb8`, see the module documentation).
    pub swapped: bool,
}

impl CompressedColor {
    /// Parse an image_transport "compressed" format string.
    pub fn parse(format: &str) -> Result<Self, String> {
        let unknown = || {
            format!(
                "unknown compressed colour format '{format}' (expected image_transport's \
                 '<encoding>; jpeg compressed bgr8', '<encoding>; png compressed bgr8', \
                 'jpeg' or 'png')"
            )
        };
        let codec_of = |s: &str| match s {
            "jpeg" | "jpg" => Some(ColorCodec::Jpeg),
            "png" => Some(ColorCodec::Png),
            _ => None,
        };
        let Some((_, rest)) = format.split_once(';') else {
            // The oldest publisher: the codec alone, standard (bgr8 → RGB file) channels.
            let codec = codec_of(format.trim()).ok_or_else(unknown)?;
            return Ok(CompressedColor {
                codec,
                swapped: false,
            });
        };
        let mut words = rest.split_whitespace();
        let (Some(codec), Some("compressed")) = (words.next(), words.next()) else {
            return Err(unknown());
        };
        let codec = match codec_of(codec) {
            Some(c) => c,
            None if codec == "tiff" || codec == "qoi" => {
                return Err(format!(
                "compressed colour format '{format}': {codec} is not supported (only jpeg and png)"
            ))
            }
            None => return Err(unknown()),
        };
        let swapped = match words.next() {
            Some("bgr8") => false,
            Some("rgb8") => true,
            None | Some("mono8") | Some("8UC1") => {
                return Err(format!(
                    "compressed colour format '{format}' is a grey image; the colour topic needs \
                     3-channel colour"
                ))
            }
            Some(t @ ("bgr16" | "rgb16")) => {
                return Err(format!(
                    "compressed colour format '{format}': 16-bit colour ({t}) is not supported \
                     (colour images are 8-bit)"
                ))
            }
            Some(_) => return Err(unknown()),
        };
        Ok(CompressedColor { codec, swapped })
    }

    /// Whether the codec loses information (JPEG).
    pub fn lossy(&self) -> bool {
        self.codec == ColorCodec::Jpeg
    }

    /// The format string the publisher writes for an `rgb8` camera image.
    pub fn format_for_rgb8(codec: ColorCodec) -> &'static str {
        match codec {
            ColorCodec::Jpeg => "rgb8; jpeg compressed bgr8",
            ColorCodec::Png => "rgb8; png compressed bgr8",
        }
    }

    /// Width and height from the file's header (no pixel is decoded).
    pub fn size(&self, data: &[u8]) -> Result<(u32, u32), String> {
        let (w, h) = match self.codec {
            ColorCodec::Jpeg => {
                check_signature(data, ColorCodec::Jpeg)?;
                check_complete(data, ColorCodec::Jpeg)?;
                let f = jpeg_frame(data)?;
                if f.components != 3 {
                    return Err(format!(
                        "the JPEG has {} colour component(s); the colour topic needs 3",
                        f.components
                    ));
                }
                (f.width, f.height)
            }
            ColorCodec::Png => {
                let d = png_decoder(data)?;
                check_complete(data, ColorCodec::Png)?;
                check_png_colour(&d)?;
                d.dimensions()
            }
        };
        check_side(w, h)?;
        Ok((w, h))
    }

    /// Decode the colour image.
    pub fn decode(&self, data: &[u8]) -> Result<RgbImage, String> {
        let (w, h) = self.size(data)?;
        let mut rgb = RgbImage {
            width: w as usize,
            height: h as usize,
            data: vec![0; 3 * w as usize * h as usize],
        };
        match self.codec {
            ColorCodec::Jpeg => {
                let d = JpegDecoder::new(Cursor::new(data))
                    .map_err(|e| format!("corrupt JPEG: {e}"))?;
                if d.color_type() != ColorType::Rgb8 || d.dimensions() != (w, h) {
                    return Err(format!(
                        "the JPEG decodes as {:?} {}x{}, its frame header said RGB {w}x{h}",
                        d.color_type(),
                        d.dimensions().0,
                        d.dimensions().1
                    ));
                }
                d.read_image(&mut rgb.data)
                    .map_err(|e| format!("corrupt JPEG: {e}"))?;
            }
            ColorCodec::Png => {
                let d = png_decoder(data)?;
                d.read_image(&mut rgb.data)
                    .map_err(|e| format!("corrupt PNG: {e}"))?;
            }
        }
        if self.swapped {
            for p in rgb.data.chunks_exact_mut(3) {
                p.swap(0, 2);
            }
        }
        Ok(rgb)
    }
}

/// Refuse sizes that are empty or beyond [`MAX_IMAGE_SIDE`].
pub(crate) fn check_side(w: u32, h: u32) -> Result<(), String> {
    if w == 0 || h == 0 {
        return Err(format!("image size {w}x{h} is empty"));
    }
    if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(format!(
            "image declares {w}x{h} pixels, more than {MAX_IMAGE_SIDE} a side"
        ));
    }
    Ok(())
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Check that `data` starts as a `codec` file does.
pub(crate) fn check_signature(data: &[u8], codec: ColorCodec) -> Result<(), String> {
    let ok = match codec {
        ColorCodec::Jpeg => data.starts_with(&[0xff, 0xd8, 0xff]),
        ColorCodec::Png => data.starts_with(&PNG_SIGNATURE),
    };
    if ok {
        return Ok(());
    }
    let head: Vec<String> = data.iter().take(8).map(|b| format!("{b:02x}")).collect();
    Err(format!(
        "the format says {} but the {} bytes of data are not one (they start {})",
        match codec {
            ColorCodec::Jpeg => "JPEG",
            ColorCodec::Png => "PNG",
        },
        data.len(),
        if head.is_empty() {
            "with nothing".to_string()
        } else {
            head.join(" ")
        }
    ))
}

/// Check that the file ends as a complete one does: a JPEG with its end-of-image marker
/// `FF D9` (the decoder fills a cut JPEG's missing blocks without an error), a PNG with its
/// `IEND` chunk. Both are found in the first pass, before any pixel is decoded.
pub(crate) fn check_complete(data: &[u8], codec: ColorCodec) -> Result<(), String> {
    const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xae, 0x42, 0x60, 0x82];
    let (ok, what) = match codec {
        ColorCodec::Jpeg => (data.ends_with(&[0xff, 0xd9]), "JPEG"),
        ColorCodec::Png => (data.ends_with(&IEND), "PNG"),
    };
    if ok {
        return Ok(());
    }
    Err(format!(
        "the {what} of {} bytes is cut short: it does not end with its {} (truncated data)",
        data.len(),
        match codec {
            ColorCodec::Jpeg => "end-of-image marker FF D9",
            ColorCodec::Png => "IEND chunk",
        }
    ))
}

/// A PNG decoder past the header (size and colour type known, no pixel decoded).
pub(crate) fn png_decoder(data: &[u8]) -> Result<PngDecoder<Cursor<&[u8]>>, String> {
    check_signature(data, ColorCodec::Png)?;
    let d = PngDecoder::new(Cursor::new(data)).map_err(|e| format!("corrupt PNG: {e}"))?;
    let (w, h) = d.dimensions();
    check_side(w, h)?;
    Ok(d)
}

fn check_png_colour(d: &PngDecoder<Cursor<&[u8]>>) -> Result<(), String> {
    match d.color_type() {
        ColorType::Rgb8 => Ok(()),
        ColorType::L8 | ColorType::L16 | ColorType::La8 | ColorType::La16 => {
            Err("the PNG is a grey image; the colour topic needs 3-channel colour".to_string())
        }
        other => Err(format!(
            "the PNG holds {other:?} pixels; the colour topic needs 8-bit RGB without alpha"
        )),
    }
}

/// The frame header of a JPEG.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct JpegFrame {
    width: u32,
    height: u32,
    components: u8,
}

/// Find the frame header (SOFn) of a JPEG by walking its marker segments.
pub(crate) fn jpeg_frame(data: &[u8]) -> Result<JpegFrame, String> {
    let truncated = || {
        format!(
            "the JPEG of {} bytes ends before its frame header",
            data.len()
        )
    };
    let mut i = 2; // after SOI
    loop {
        if *data.get(i).ok_or_else(truncated)? != 0xff {
            return Err(format!("corrupt JPEG: no marker at byte {i}"));
        }
        while data.get(i) == Some(&0xff) {
            i += 1;
        }
        let marker = *data.get(i).ok_or_else(truncated)?;
        i += 1;
        match marker {
            0x01 | 0xd0..=0xd7 => continue, // no length
            0xd9 | 0xda => return Err("corrupt JPEG: image data before a frame header".into()),
            _ => {}
        }
        let len = data.get(i..i + 2).ok_or_else(truncated)?;
        let len = u16::from_be_bytes([len[0], len[1]]) as usize;
        if len < 2 {
            return Err(format!("corrupt JPEG: segment length {len} at byte {i}"));
        }
        let seg = data.get(i + 2..i + len).ok_or_else(truncated)?;
        let is_frame = matches!(marker, 0xc0..=0xcf) && !matches!(marker, 0xc4 | 0xc8 | 0xcc);
        if is_frame {
            if seg.len() < 6 {
                return Err("corrupt JPEG: short frame header".into());
            }
            if seg[0] != 8 {
                return Err(format!(
                    "the JPEG has {}-bit samples; only 8-bit JPEG is supported",
                    seg[0]
                ));
            }
            return Ok(JpegFrame {
                height: u16::from_be_bytes([seg[1], seg[2]]) as u32,
                width: u16::from_be_bytes([seg[3], seg[4]]) as u32,
                components: seg[5],
            });
        }
        i += len;
    }
}

/// Encode as PNG (8-bit RGB), as `compressed_image_transport` with format `png` writes it.
pub fn encode_png(rgb: &RgbImage) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(
            &rgb.data,
            rgb.width as u32,
            rgb.height as u32,
            ExtendedColorType::Rgb8,
        )
        .map_err(|e| format!("PNG encoding failed: {e}"))?;
    Ok(out)
}

/// Encode as baseline JPEG with IJG quantisation tables scaled to `quality` (1–100) and 4:2:0
/// chroma subsampling: what OpenCV's `imencode(".jpg")` writes by default.
pub fn encode_jpeg(rgb: &RgbImage, quality: u8) -> Result<Vec<u8>, String> {
    if !(1..=100).contains(&quality) {
        return Err(format!("JPEG quality {quality} is not in 1–100"));
    }
    let (w, h) = (
        u16::try_from(rgb.width).map_err(|_| "image too wide for JPEG".to_string())?,
        u16::try_from(rgb.height).map_err(|_| "image too tall for JPEG".to_string())?,
    );
    let mut out = Vec::new();
    let mut e = jpeg_encoder::Encoder::new(&mut out, quality);
    e.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_0);
    e.encode(&rgb.data, w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| format!("JPEG encoding failed: {e}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: usize, h: usize) -> RgbImage {
        let mut rgb = RgbImage::new(w, h);
        for (i, p) in rgb.data.chunks_exact_mut(3).enumerate() {
            let (x, y) = (i % w, i / w);
            p.copy_from_slice(&[(8 * x) as u8, (8 * y) as u8, 100]);
        }
        rgb
    }

    #[test]
    fn format_strings() {
        let p = CompressedColor::parse;
        let jpeg = CompressedColor {
            codec: ColorCodec::Jpeg,
            swapped: false,
        };
        assert_eq!(p("rgb8; jpeg compressed bgr8"), Ok(jpeg));
        assert_eq!(p("bgr8; jpeg compressed bgr8"), Ok(jpeg));
        assert_eq!(p("jpeg"), Ok(jpeg));
        assert_eq!(p("png").unwrap().codec, ColorCodec::Png);
        assert!(p("rgb8; png compressed rgb8").unwrap().swapped);
        assert!(!p("bgr8; png compressed bgr8").unwrap().swapped);
        assert!(p("mono8; jpeg compressed ").unwrap_err().contains("grey"));
        assert!(p("mono8; jpeg compressed mono8")
            .unwrap_err()
            .contains("grey"));
        assert!(p("rgb16; png compressed bgr16")
            .unwrap_err()
            .contains("16-bit"));
        assert!(p("rgb8; tiff compressed ")
            .unwrap_err()
            .contains("not supported"));
        assert!(p("h264").unwrap_err().contains("unknown"));
        assert!(p("16UC1; compressedDepth png")
            .unwrap_err()
            .contains("unknown"));
    }

    #[test]
    fn png_round_trip_is_exact_and_swap_exchanges_red_and_blue() {
        let rgb = gradient(13, 7);
        let png = encode_png(&rgb).unwrap();
        let c = CompressedColor::parse("rgb8; png compressed bgr8").unwrap();
        assert_eq!(c.size(&png).unwrap(), (13, 7));
        assert_eq!(c.decode(&png).unwrap(), rgb);
        let s = CompressedColor::parse("rgb8; png compressed rgb8").unwrap();
        let back = s.decode(&png).unwrap();
        assert_eq!(&back.data[3..6], &[rgb.data[5], rgb.data[4], rgb.data[3]]);
    }

    #[test]
    fn jpeg_frame_header_and_decode() {
        let rgb = gradient(24, 16);
        let jpg = encode_jpeg(&rgb, 95).unwrap();
        let f = jpeg_frame(&jpg).unwrap();
        assert_eq!(
            f,
            JpegFrame {
                width: 24,
                height: 16,
                components: 3
            }
        );
        let c = CompressedColor::parse("jpeg").unwrap();
        let back = c.decode(&jpg).unwrap();
        assert_eq!((back.width, back.height), (24, 16));
        // lossy, but close on a smooth gradient at quality 95
        let err = back
            .data
            .iter()
            .zip(&rgb.data)
            .map(|(a, b)| (*a as i32 - *b as i32).abs())
            .max()
            .unwrap();
        assert!(err > 0 && err <= 12, "max error {err}");
    }

    #[test]
    fn hand_made_jpeg_headers() {
        // SOI, an APP0 segment of 4 bytes, then SOF0: 8-bit, 3x2, 3 components.
        let mut d = vec![0xff, 0xd8, 0xff, 0xe0, 0x00, 0x04, 0xaa, 0xbb];
        d.extend_from_slice(&[0xff, 0xc0, 0x00, 0x11, 8, 0, 2, 0, 3, 3]);
        d.extend_from_slice(&[0; 9]);
        assert_eq!(
            jpeg_frame(&d).unwrap(),
            JpegFrame {
                width: 3,
                height: 2,
                components: 3
            }
        );
        // Cut inside the APP0 segment.
        assert!(jpeg_frame(&d[..7]).unwrap_err().contains("ends before"));
        // Scan data before any frame header.
        assert!(jpeg_frame(&[0xff, 0xd8, 0xff, 0xda, 0, 2])
            .unwrap_err()
            .contains("before a frame header"));
        // 12-bit samples.
        let mut d12 = d.clone();
        d12[12] = 12;
        assert!(jpeg_frame(&d12).unwrap_err().contains("12-bit"));
    }

    #[test]
    fn bad_data_is_refused() {
        let rgb = gradient(8, 8);
        let png = encode_png(&rgb).unwrap();
        let jpeg = CompressedColor::parse("jpeg").unwrap();
        assert!(jpeg.size(&png).unwrap_err().contains("not one"));
        let p = CompressedColor::parse("png").unwrap();
        assert!(p.size(&[]).unwrap_err().contains("with nothing"));
        let mut cut = png.clone();
        cut.truncate(png.len() / 2);
        assert!(p.size(&cut).unwrap_err().contains("cut short"));
        // A cut JPEG decodes without an error (its missing blocks filled): refused by its end.
        let jpg = encode_jpeg(&rgb, 90).unwrap();
        let j = CompressedColor::parse("jpeg").unwrap();
        assert!(j.decode(&jpg).is_ok());
        for cut in [jpg.len() - 1, jpg.len() - 2, jpg.len() / 2] {
            let e = j.size(&jpg[..cut]).unwrap_err();
            assert!(e.contains("end-of-image marker"), "{e}");
        }
        // A grey PNG on the colour topic.
        let mut grey = Vec::new();
        PngEncoder::new(&mut grey)
            .write_image(&[0u8; 4], 2, 2, ExtendedColorType::L8)
            .unwrap();
        assert!(p.size(&grey).unwrap_err().contains("grey"));
        assert!(encode_jpeg(&rgb, 0).is_err());
    }
}
