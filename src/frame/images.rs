//! The three per-pixel images of a frame and their PNG encodings: linear 8-bit RGB (`rgb.png`),
//! 16-bit z-depth in millimetres (`depth.png`, 0 = no depth; metres in memory) and 8-bit class
//! labels (`labels.png`, 255 = ignore). Pixels are stored row-major, top row first.

use std::path::Path;

use image::{ColorType, ImageEncoder};

use crate::error::{Error, Result};

/// Label value meaning "no class / ignore this pixel".
pub const IGNORE_LABEL: u8 = 255;

/// A linear 8-bit RGB image, interleaved `[r, g, b, r, g, b, ...]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `3 × width × height` bytes.
    pub data: Vec<u8>,
}

/// A z-depth image in metres; 0 (or any non-finite or negative value) means no depth.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` depths in metres.
    pub data: Vec<f32>,
}

/// Per-pixel class indices into a class list; [`IGNORE_LABEL`] = ignore.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` class indices.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        RgbImage {
            width,
            height,
            data: vec![0; width * height * 3],
        }
    }
    /// The colour of pixel (u, v).
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> [u8; 3] {
        let i = 3 * (v * self.width + u);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
    /// Read an 8-bit RGB PNG.
    pub fn read_png(path: &Path) -> Result<Self> {
        let img = decode_png(path)?;
        if img.color() != ColorType::Rgb8 {
            return Err(Error::invalid_file(
                path,
                format!("colour image must be 8-bit RGB, found {:?}", img.color()),
            ));
        }
        let (width, height) = (img.width() as usize, img.height() as usize);
        Ok(RgbImage {
            width,
            height,
            data: img.into_rgb8().into_raw(),
        })
    }
    /// Write as an 8-bit RGB PNG, atomically.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_png(path, &self.data, self.width, self.height, ColorType::Rgb8)
    }
}

impl DepthImage {
    /// An image with no depth anywhere.
    pub fn new(width: usize, height: usize) -> Self {
        DepthImage {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }
    /// Depth of pixel (u, v) in metres, `None` where there is no depth.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> Option<f32> {
        let z = self.data[v * self.width + u];
        (z.is_finite() && z > 0.0).then_some(z)
    }
    /// Read a 16-bit grey PNG in millimetres.
    pub fn read_png(path: &Path) -> Result<Self> {
        let img = decode_png(path)?;
        if img.color() != ColorType::L16 {
            return Err(Error::invalid_file(
                path,
                format!(
                    "depth image must be 16-bit grey in millimetres, found {:?}",
                    img.color()
                ),
            ));
        }
        let (width, height) = (img.width() as usize, img.height() as usize);
        let data = img
            .into_luma16()
            .into_raw()
            .into_iter()
            .map(|mm| mm as f32 * 1e-3)
            .collect();
        Ok(DepthImage {
            width,
            height,
            data,
        })
    }
    /// The depths as 16-bit millimetres (rounded; 0 where there is no depth or beyond 65.535 m).
    pub fn to_millimetres(&self) -> Vec<u16> {
        self.data
            .iter()
            .map(|&z| {
                if z.is_finite() && z > 0.0 {
                    let mm = (z as f64 * 1e3).round();
                    if mm >= 1.0 && mm <= u16::MAX as f64 {
                        mm as u16
                    } else {
                        0
                    }
                } else {
                    0
                }
            })
            .collect()
    }
    /// Write as a 16-bit grey PNG in millimetres, atomically.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let mm = self.to_millimetres();
        // image's PNG encoder takes 16-bit samples in native byte order
        let native: Vec<u8> = mm.iter().flat_map(|v| v.to_ne_bytes()).collect();
        write_png(path, &native, self.width, self.height, ColorType::L16)
    }
}

impl LabelImage {
    /// An image with every pixel ignored.
    pub fn new(width: usize, height: usize) -> Self {
        LabelImage {
            width,
            height,
            data: vec![IGNORE_LABEL; width * height],
        }
    }
    /// Read an 8-bit grey PNG.
    pub fn read_png(path: &Path) -> Result<Self> {
        let img = decode_png(path)?;
        if img.color() != ColorType::L8 {
            return Err(Error::invalid_file(
                path,
                format!(
                    "label image must be 8-bit grey class indices, found {:?}",
                    img.color()
                ),
            ));
        }
        let (width, height) = (img.width() as usize, img.height() as usize);
        Ok(LabelImage {
            width,
            height,
            data: img.into_luma8().into_raw(),
        })
    }
    /// Write as an 8-bit grey PNG, atomically.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_png(path, &self.data, self.width, self.height, ColorType::L8)
    }
}

/// Decode a PNG, naming the file in any error.
pub(crate) fn decode_png(path: &Path) -> Result<image::DynamicImage> {
    let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = reader
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(super::camera::MAX_IMAGE_SIDE);
    limits.max_image_height = Some(super::camera::MAX_IMAGE_SIDE);
    reader.limits(limits);
    if reader.format() != Some(image::ImageFormat::Png) {
        return Err(Error::invalid_file(path, "not a PNG file"));
    }
    reader
        .decode()
        .map_err(|e| Error::invalid_file(path, format!("cannot decode PNG: {e}")))
}

/// Encode raw samples as PNG (16-bit samples in native byte order, as the encoder takes them) and
/// write them atomically.
pub(crate) fn write_png(
    path: &Path,
    data: &[u8],
    width: usize,
    height: usize,
    color: ColorType,
) -> Result<()> {
    crate::atomic::write_with(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(data, width as u32, height as u32, color.into())
            .map_err(std::io::Error::other)
    })
}
