//! Depth images in compressed_depth_image_transport's "compressedDepth" transport
//! (ros-perception/image_transport_plugins, `compressed_depth_image_transport/src/codec.cpp`,
//! `compressed_depth_publisher.cpp`, `include/.../compression_common.h`), the
//! `<topic>/compressedDepth` topics (`sensor_msgs/msg/CompressedImage`).
//!
//! `format` is `"<raw encoding>; compressedDepth <png|rvl>"` (`"16UC1; compressedDepth png"`);
//! the older publisher wrote `"<raw encoding>; compressedDepth"` or just the encoding, both PNG.
//! `data` begins with the publisher's `ConfigHeader` struct copied from memory: an `int32`
//! `compressionFormat` (always `INV_DEPTH` = 0; `UNDEFINED` = −1) and `float depthParam[2]`
//! (`depthQuantA`, `depthQuantB`), 12 bytes, little endian as on the x86/ARM hosts that record;
//! the decoder needs more than 12 bytes. Then:
//! - `16UC1` (or `mono16`): a 16-bit grey PNG (or RVL) of the raw millimetres, 0 = no depth (the
//!   publisher zeroes depths beyond `depth_max`, default 10 m); the quantisation parameters are 0.
//! - `32FC1` (metres): the inverse depth quantised to 16 bits, `v = A / z + B` (truncated), with
//!   `A = z₀ (z₀ + 1)`, `B = 1 − A / z_max` (`depth_quantization` z₀ = 100, `depth_max`
//!   z_max = 10 m by default); decoded as `z = A / (v − B)`, `v = 0` meaning no depth
//!   (the subscriber writes NaN; the crate's depth images use 0).
//! - RVL (`compressedDepth rvl`, [`super::rvl`]): after the header, `uint32 cols`, `uint32 rows`,
//!   then the RVL stream of the same 16-bit values.
//!
//! A 16UC1 depth topic published through the plain "compressed" transport instead
//! (`compressed_publisher.cpp` with format `png`: `"16UC1; png compressed "`, a 16-bit grey PNG
//! of the millimetres with no ConfigHeader) is read too, as [`DepthCodec::BarePng`]; its JPEG
//! (8-bit `mono8`) is refused.
//!
//! Every step checks sizes: the header, the PNG's size and bit depth (an 8-bit PNG cannot hold
//! depth and is refused), the quantisation parameters (finite, `A > 0`, `B < 1`, so every
//! `v ≥ 1` gives a positive depth), the RVL size and stream. Errors are one line saying what is
//! wrong.

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ColorType, ExtendedColorType, ImageDecoder, ImageEncoder};

use super::compressed::{check_complete, check_side, png_decoder, ColorCodec};
use super::rvl;
use crate::frame::DepthImage;

/// Bytes of the `ConfigHeader` before the compressed depth.
pub const CONFIG_HEADER_BYTES: usize = 12;

/// `compressionFormat::INV_DEPTH`, the only value the publisher writes.
pub const INV_DEPTH: i32 = 0;

/// The publisher's `ConfigHeader`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigHeader {
    /// `compressionFormat` (0 = `INV_DEPTH`).
    pub format: i32,
    /// Inverse-depth quantisation (`depthQuantA`, `depthQuantB`; 0 for 16-bit depth).
    pub quantisation: InverseDepthQuantisation,
}

impl ConfigHeader {
    /// Read the header at the start of `data` (which must hold more than the header).
    pub fn parse(data: &[u8]) -> Result<Self, String> {
        if data.len() <= CONFIG_HEADER_BYTES {
            return Err(format!(
                "compressedDepth data of {} bytes is too short for its {CONFIG_HEADER_BYTES}-byte \
                 ConfigHeader and an image",
                data.len()
            ));
        }
        let word = |i: usize| [data[i], data[i + 1], data[i + 2], data[i + 3]];
        let format = i32::from_le_bytes(word(0));
        if format != INV_DEPTH {
            return Err(format!(
                "compressedDepth ConfigHeader has compression format {format}, expected \
                 {INV_DEPTH} (INV_DEPTH){}",
                if data.starts_with(&[0x89, b'P', b'N', b'G']) {
                    "; the data is a bare PNG without the header, as the plain 'compressed' \
                     transport writes with format '16UC1; png compressed '"
                } else {
                    ""
                }
            ));
        }
        Ok(ConfigHeader {
            format,
            quantisation: InverseDepthQuantisation {
                a: f32::from_le_bytes(word(4)),
                b: f32::from_le_bytes(word(8)),
            },
        })
    }

    /// The 12 bytes of the header.
    pub fn to_bytes(&self) -> [u8; CONFIG_HEADER_BYTES] {
        let mut b = [0u8; CONFIG_HEADER_BYTES];
        b[..4].copy_from_slice(&self.format.to_le_bytes());
        b[4..8].copy_from_slice(&self.quantisation.a.to_le_bytes());
        b[8..].copy_from_slice(&self.quantisation.b.to_le_bytes());
        b
    }
}

/// The inverse-depth quantisation of 32FC1 depth: `v = A / z + B`, `z = A / (v − B)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseDepthQuantisation {
    /// `depthQuantA` (m).
    pub a: f32,
    /// `depthQuantB`.
    pub b: f32,
}

impl InverseDepthQuantisation {
    /// The publisher's parameters from `depth_max` (m) and `depth_quantization` (z₀).
    pub fn from_publisher(depth_max_m: f32, depth_quantization: f32) -> Self {
        let a = depth_quantization * (depth_quantization + 1.0);
        InverseDepthQuantisation {
            a,
            b: 1.0 - a / depth_max_m,
        }
    }

    /// The publisher's defaults: `depth_max` 10 m, `depth_quantization` 100.
    pub fn publisher_default() -> Self {
        Self::from_publisher(10.0, 100.0)
    }

    fn check(&self) -> Result<(), String> {
        let InverseDepthQuantisation { a, b } = *self;
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b < 1.0) {
            return Err(format!(
                "compressedDepth quantisation parameters A = {a}, B = {b} cannot give depths \
                 (need finite A > 0 and B < 1)"
            ));
        }
        Ok(())
    }

    /// The quantised inverse depth of `z` metres (0 for no depth or beyond `A / (1 − B)`),
    /// truncated as the publisher's float-to-`unsigned short` assignment does; saturates at
    /// 65535 for depths nearer than the code range.
    #[inline]
    pub fn quantise(&self, z: f32) -> u16 {
        let z_max = self.a / (1.0 - self.b);
        if !(z.is_finite() && z > 0.0 && z < z_max) {
            return 0;
        }
        (self.a / z + self.b).clamp(0.0, u16::MAX as f32) as u16
    }

    /// The depth of code `v`, metres (0 = no depth).
    #[inline]
    pub fn depth(&self, v: u16) -> f32 {
        if v == 0 {
            0.0
        } else {
            self.a / (v as f32 - self.b)
        }
    }
}

/// The raw encoding a compressedDepth image was made from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthValues {
    /// `16UC1` / `mono16`: millimetres.
    Millimetres16,
    /// `32FC1`: metres, stored as quantised inverse depth.
    InverseDepth32,
}

/// The codec after the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthCodec {
    /// 16-bit grey PNG.
    Png,
    /// RVL ([`super::rvl`]).
    Rvl,
    /// A 16-bit grey PNG without ConfigHeader (the "compressed" transport's `png` of 16UC1).
    BarePng,
}

/// What the `format` string of a compressedDepth image says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompressedDepth {
    /// The raw encoding.
    pub values: DepthValues,
    /// The codec.
    pub codec: DepthCodec,
}

impl CompressedDepth {
    /// Parse a compressed_depth_image_transport format string.
    pub fn parse(format: &str) -> Result<Self, String> {
        let (encoding, rest) = match format.split_once(';') {
            Some((e, r)) => (e.trim(), Some(r.trim())),
            None => (format.trim(), None),
        };
        let codec = match rest {
            None | Some("compressedDepth") | Some("compressedDepth png") => DepthCodec::Png,
            Some("compressedDepth rvl") => DepthCodec::Rvl,
            Some("png compressed") | Some("png compressed mono16") => DepthCodec::BarePng,
            Some(r) if r.contains("jpeg") => {
                return Err(format!(
                    "compressed depth format '{format}': JPEG cannot carry depth (lossy, 8-bit)"
                ))
            }
            Some(_) => {
                return Err(format!(
                    "unknown compressed depth format '{format}' (expected \
                     '16UC1; compressedDepth png', '32FC1; compressedDepth png' or \
                     '<encoding>; compressedDepth rvl')"
                ))
            }
        };
        let values = match encoding {
            "16UC1" | "mono16" => DepthValues::Millimetres16,
            "32FC1" => DepthValues::InverseDepth32,
            e => {
                return Err(format!(
                    "compressed depth format '{format}': raw encoding '{e}' is not depth \
                     (expected 16UC1 or 32FC1)"
                ))
            }
        };
        if (values, codec) == (DepthValues::InverseDepth32, DepthCodec::BarePng) {
            return Err(format!(
                "compressed depth format '{format}': 32FC1 depth has no plain PNG form (use \
                 compressedDepth)"
            ));
        }
        Ok(CompressedDepth { values, codec })
    }

    /// The format string the publisher writes.
    pub fn format_string(&self) -> &'static str {
        match (self.values, self.codec) {
            (DepthValues::Millimetres16, DepthCodec::Png) => "16UC1; compressedDepth png",
            (DepthValues::Millimetres16, DepthCodec::Rvl) => "16UC1; compressedDepth rvl",
            (DepthValues::InverseDepth32, DepthCodec::Png) => "32FC1; compressedDepth png",
            (DepthValues::InverseDepth32, DepthCodec::Rvl) => "32FC1; compressedDepth rvl",
            (_, DepthCodec::BarePng) => "16UC1; png compressed ",
        }
    }

    /// Check the header (and, for 32FC1, its parameters); the quantisation and the rest.
    fn split<'a>(&self, data: &'a [u8]) -> Result<(InverseDepthQuantisation, &'a [u8]), String> {
        if self.codec == DepthCodec::BarePng {
            return Ok((InverseDepthQuantisation { a: 0.0, b: 0.0 }, data));
        }
        let header = ConfigHeader::parse(data)?;
        if self.values == DepthValues::InverseDepth32 {
            header.quantisation.check()?;
        }
        Ok((header.quantisation, &data[CONFIG_HEADER_BYTES..]))
    }

    /// Width and height (from the PNG header or the RVL size; no pixel is decoded).
    pub fn size(&self, data: &[u8]) -> Result<(u32, u32), String> {
        let (_, body) = self.split(data)?;
        match self.codec {
            DepthCodec::Png | DepthCodec::BarePng => {
                let d = png_decoder(body)?;
                check_complete(body, ColorCodec::Png)?;
                if d.color_type() != ColorType::L16 {
                    return Err(format!(
                        "the depth PNG holds {:?} pixels; depth needs 16-bit grey (L16)",
                        d.color_type()
                    ));
                }
                Ok(d.dimensions())
            }
            DepthCodec::Rvl => rvl_size(body),
        }
    }

    /// Decode the depth image, metres (0 = no depth).
    pub fn decode(&self, data: &[u8]) -> Result<DepthImage, String> {
        let (q, body) = self.split(data)?;
        let (w, h) = self.size(data)?;
        let mut codes = vec![0u16; w as usize * h as usize];
        match self.codec {
            DepthCodec::Png | DepthCodec::BarePng => {
                let d = png_decoder(body)?;
                let mut bytes = vec![0u8; 2 * codes.len()];
                d.read_image(&mut bytes)
                    .map_err(|e| format!("corrupt depth PNG: {e}"))?;
                // image gives 16-bit samples in native byte order
                for (c, b) in codes.iter_mut().zip(bytes.chunks_exact(2)) {
                    *c = u16::from_ne_bytes([b[0], b[1]]);
                }
            }
            DepthCodec::Rvl => rvl::decode(&body[8..], &mut codes)?,
        }
        let data = match self.values {
            DepthValues::Millimetres16 => codes.iter().map(|&mm| mm as f32 * 1e-3).collect(),
            DepthValues::InverseDepth32 => codes.iter().map(|&v| q.depth(v)).collect(),
        };
        Ok(DepthImage {
            width: w as usize,
            height: h as usize,
            data,
        })
    }

    /// Encode `depth` as the publisher does (32FC1 with its default quantisation).
    pub fn encode(&self, depth: &DepthImage) -> Result<Vec<u8>, String> {
        if (self.values, self.codec) == (DepthValues::InverseDepth32, DepthCodec::BarePng) {
            return Err("32FC1 depth has no plain PNG form".into());
        }
        let (q, codes) = match self.values {
            DepthValues::Millimetres16 => (
                InverseDepthQuantisation { a: 0.0, b: 0.0 },
                depth.to_millimetres(),
            ),
            DepthValues::InverseDepth32 => {
                let q = InverseDepthQuantisation::publisher_default();
                (q, depth.data.iter().map(|&z| q.quantise(z)).collect())
            }
        };
        let mut out = match self.codec {
            DepthCodec::BarePng => Vec::new(),
            _ => ConfigHeader {
                format: INV_DEPTH,
                quantisation: q,
            }
            .to_bytes()
            .to_vec(),
        };
        let (w, h) = (depth.width as u32, depth.height as u32);
        match self.codec {
            DepthCodec::Png | DepthCodec::BarePng => {
                let native: Vec<u8> = codes.iter().flat_map(|v| v.to_ne_bytes()).collect();
                PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
                    .write_image(&native, w, h, ExtendedColorType::L16)
                    .map_err(|e| format!("PNG encoding failed: {e}"))?;
            }
            DepthCodec::Rvl => {
                out.extend_from_slice(&w.to_le_bytes());
                out.extend_from_slice(&h.to_le_bytes());
                out.extend_from_slice(&rvl::encode(&codes));
            }
        }
        Ok(out)
    }
}

/// The size an RVL body declares (`uint32 cols, rows`), within [`crate::frame::MAX_IMAGE_SIDE`];
/// the stream itself is checked while it is decoded.
fn rvl_size(body: &[u8]) -> Result<(u32, u32), String> {
    let b = body.get(..8).ok_or_else(|| {
        format!(
            "compressedDepth RVL data of {} bytes is too short for its size",
            body.len()
        )
    })?;
    let w = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let h = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
    check_side(w, h)?;
    if body.len() < 12 {
        return Err("compressedDepth RVL data has a size but no stream".into());
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth() -> DepthImage {
        let mut z = DepthImage::new(5, 3);
        z.data = vec![
            0.5, 0.0, 0.731, 1.2, 2.0, //
            0.25, 0.3, 0.0, 0.0, 9.5, //
            1.0, 1.0, 1.001, 0.999, 0.6,
        ];
        z
    }

    #[test]
    fn header_layout_is_int32_and_two_floats_little_endian() {
        let h = ConfigHeader {
            format: INV_DEPTH,
            quantisation: InverseDepthQuantisation { a: 2.0, b: -0.5 },
        };
        let b = h.to_bytes();
        assert_eq!(
            b,
            [0, 0, 0, 0, 0, 0, 0, 0x40, 0, 0, 0, 0xbf],
            "0 as int32, 2.0f and -0.5f little endian"
        );
        let mut data = b.to_vec();
        data.push(1);
        assert_eq!(ConfigHeader::parse(&data).unwrap(), h);
        // exactly the header, no image: refused (the decoder needs more than 12 bytes)
        assert!(ConfigHeader::parse(&b).unwrap_err().contains("too short"));
        // UNDEFINED = -1
        let mut undefined = data.clone();
        undefined[..4].copy_from_slice(&(-1i32).to_le_bytes());
        assert!(ConfigHeader::parse(&undefined)
            .unwrap_err()
            .contains("format -1"));
        // a bare PNG (the 'compressed' transport) is named as such
        let png = [0x89, b'P', b'N', b'G', 13, 10, 26, 10, 0, 0, 0, 13, 73];
        assert!(ConfigHeader::parse(&png).unwrap_err().contains("bare PNG"));
    }

    #[test]
    fn inverse_depth_formula() {
        // Defaults: A = 100·101 = 10100, B = 1 − 10100/10 = −1009.
        let q = InverseDepthQuantisation::publisher_default();
        assert_eq!((q.a, q.b), (10100.0, -1009.0));
        // z = 1 m: v = 10100 + (−1009) = 9091; back: 10100 / (9091 + 1009) = 1 m exactly.
        assert_eq!(q.quantise(1.0), 9091);
        assert_eq!(q.depth(9091), 1.0);
        // z = 2 m: v = 5050 − 1009 = 4041.
        assert_eq!(q.quantise(2.0), 4041);
        // truncation: z = 0.7 → 14428.57 − 1009 = 13419.57 → 13419 → 10100/14428 = 0.70003 m
        assert_eq!(q.quantise(0.7), 13419);
        assert!((q.depth(13419) - 10100.0 / 14428.0).abs() < 1e-6);
        // no depth, beyond z_max = 10 m, and 0 ↔ no depth
        assert_eq!(q.quantise(0.0), 0);
        assert_eq!(q.quantise(f32::NAN), 0);
        assert_eq!(q.quantise(10.0), 0);
        assert_eq!(q.depth(0), 0.0);
        // nearer than the code range saturates
        assert_eq!(q.quantise(0.1), u16::MAX);
    }

    #[test]
    fn format_strings() {
        let p = CompressedDepth::parse;
        let mm_png = CompressedDepth {
            values: DepthValues::Millimetres16,
            codec: DepthCodec::Png,
        };
        assert_eq!(p("16UC1; compressedDepth png"), Ok(mm_png));
        assert_eq!(p("16UC1; compressedDepth"), Ok(mm_png));
        assert_eq!(p("16UC1"), Ok(mm_png));
        assert_eq!(p("mono16; compressedDepth png"), Ok(mm_png));
        assert_eq!(
            p("32FC1; compressedDepth rvl"),
            Ok(CompressedDepth {
                values: DepthValues::InverseDepth32,
                codec: DepthCodec::Rvl
            })
        );
        assert_eq!(
            p("16UC1; png compressed "),
            Ok(CompressedDepth {
                values: DepthValues::Millimetres16,
                codec: DepthCodec::BarePng
            })
        );
        assert!(p("32FC1; png compressed ")
            .unwrap_err()
            .contains("no plain PNG"));
        assert!(p("16UC1; compressedDepth zstd")
            .unwrap_err()
            .contains("unknown"));
        assert!(p("rgb8; jpeg compressed bgr8")
            .unwrap_err()
            .contains("JPEG cannot"));
        assert!(p("8UC1; compressedDepth png")
            .unwrap_err()
            .contains("not depth"));
    }

    #[test]
    fn round_trips() {
        let z = depth();
        let bare = CompressedDepth::parse("16UC1; png compressed ").unwrap();
        let data = bare.encode(&z).unwrap();
        assert!(data.starts_with(&[0x89, b'P', b'N', b'G']), "no header");
        assert_eq!(
            bare.decode(&data).unwrap().to_millimetres(),
            z.to_millimetres()
        );
        for codec in [DepthCodec::Png, DepthCodec::Rvl] {
            let mm = CompressedDepth {
                values: DepthValues::Millimetres16,
                codec,
            };
            let data = mm.encode(&z).unwrap();
            assert_eq!(mm.size(&data).unwrap(), (5, 3));
            assert_eq!(
                mm.decode(&data).unwrap().to_millimetres(),
                z.to_millimetres()
            );
            let inv = CompressedDepth {
                values: DepthValues::InverseDepth32,
                codec,
            };
            let back = inv.decode(&inv.encode(&z).unwrap()).unwrap();
            let q = InverseDepthQuantisation::publisher_default();
            for (a, b) in back.data.iter().zip(&z.data) {
                if *b == 0.0 {
                    assert_eq!(*a, 0.0);
                } else {
                    // one code step at depth z is z²/A (truncation: the decoded depth is ≥ z)
                    assert!(
                        *a >= *b - 1e-6 && *a - *b <= b * b / q.a * 1.001,
                        "{a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_payloads_are_refused() {
        let z = depth();
        let mm = CompressedDepth::parse("16UC1; compressedDepth png").unwrap();
        let good = mm.encode(&z).unwrap();
        // a cut PNG: refused by its missing IEND before decoding; corrupt pixel data when decoded
        let cut = &good[..good.len() - 20];
        assert!(mm.size(cut).unwrap_err().contains("cut short"));
        let mut flipped = good.clone();
        let mid = CONFIG_HEADER_BYTES + (good.len() - CONFIG_HEADER_BYTES) / 2;
        flipped[mid] ^= 0x55;
        assert!(mm.size(&flipped).is_ok());
        assert!(mm
            .decode(&flipped)
            .unwrap_err()
            .contains("corrupt depth PNG"));
        // an 8-bit PNG after the header
        let mut eight = good[..CONFIG_HEADER_BYTES].to_vec();
        PngEncoder::new(&mut eight)
            .write_image(&[0u8; 15], 5, 3, ExtendedColorType::L8)
            .unwrap();
        assert!(mm.size(&eight).unwrap_err().contains("16-bit grey"));
        // 32FC1 with parameters that give no depth
        let inv = CompressedDepth::parse("32FC1; compressedDepth png").unwrap();
        let mut bad = good.clone();
        bad[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(inv.size(&bad).unwrap_err().contains("quantisation"));
        bad[4..8].copy_from_slice(&0.0f32.to_le_bytes());
        assert!(inv.decode(&bad).unwrap_err().contains("A > 0"));
        // RVL whose size exceeds what the stream codes
        let rvl = CompressedDepth::parse("16UC1; compressedDepth rvl").unwrap();
        let mut r = rvl.encode(&z).unwrap();
        r[12..16].copy_from_slice(&50u32.to_le_bytes());
        assert!(rvl.decode(&r).unwrap_err().contains("RVL"));
        r[12..16].copy_from_slice(&0u32.to_le_bytes());
        assert!(rvl.size(&r).unwrap_err().contains("empty"));
        assert!(rvl
            .size(&good[..CONFIG_HEADER_BYTES + 4])
            .unwrap_err()
            .contains("too short"));
    }
}
