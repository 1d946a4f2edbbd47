//! The image-stack folder of paper 2 (section 3.2.1): images of one viewpoint, each under one
//! light, plus an optional dark and all-on image for the illuminated-pixel mask.
//!
//! Folder layout (this exact format):
//! - `camera.json` — pinhole intrinsics, as in a frame folder;
//! - `lights.json` — `{"images":[{"file":"led_a1.png","direction":[x,y,z],"intensity":1.0}, ...],
//!   "dark":"dark.png","all_on":"all_on.png","exclude":["led_b3.png"]}`. `direction` is the unit
//!   vector from the surface towards the light in the camera optical frame (the paper's collimated
//!   light); an entry may give `"position_m":[x,y,z]` (optical frame, metres) instead, for a
//!   near-field light, whose intensity at a point at distance r is `intensity / r²`. `dark`,
//!   `all_on`, `exclude`, `intensity` (default 1) are optional; an optional `"working_distance_m"`
//!   gives the depth at which near-field lights are evaluated;
//! - the images: grey or RGB PNG, 8 or 16 bit, linear. RGB is reduced to Rec. 709 luminance
//!   unless a single channel is asked for.
//!
//! In memory every image is a plane of f32 values scaled to [0, 1] (full scale = 1), with the dark
//! image subtracted; saturated samples (raw value at full scale in any channel) are NaN.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use image::ColorType;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::frame::CameraIntrinsics;

/// How far a `direction` may be from unit length.
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// Where a light is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LightGeometry {
    /// Collimated light: unit vector from the surface towards the light, optical frame.
    Direction(Vector3<f64>),
    /// Near-field point light at this position, optical frame, metres.
    Position(Vector3<f64>),
}

/// One single-light image of the stack as described in `lights.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct StackLight {
    /// Image file name, relative to the stack folder.
    pub file: String,
    /// Direction or position of the light.
    pub geometry: LightGeometry,
    /// Intensity (pixel value of a white Lambertian surface facing the light; for a near-field
    /// light the same at 1 m).
    pub intensity: f64,
}

/// The parsed `lights.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct LightsFile {
    /// All single-light images, in file order (excluded ones included).
    pub images: Vec<StackLight>,
    /// Dark image (all lights off), if any.
    pub dark: Option<String>,
    /// All-on image, if any.
    pub all_on: Option<String>,
    /// Images to leave out (faulty lights).
    pub exclude: Vec<String>,
    /// Depth of the surface for near-field lights, metres.
    pub working_distance_m: Option<f64>,
}

/// Which image channel becomes the pixel value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Channel {
    /// Rec. 709 luminance `0.2126 R + 0.7152 G + 0.0722 B` (grey images as they are).
    #[default]
    Luminance,
    /// Red channel only.
    Red,
    /// Green channel only.
    Green,
    /// Blue channel only.
    Blue,
}

/// How to read a stack.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StackOptions {
    /// Image channel.
    pub channel: Channel,
    /// More images to exclude, in addition to `lights.json`'s `exclude`.
    pub exclude: Vec<String>,
    /// Threshold on `all_on − dark` (full scale 1) for the illuminated-pixel mask; default 0.02.
    pub mask_threshold: Option<f64>,
}

/// A loaded stack.
#[derive(Debug, Clone)]
pub struct Stack {
    /// The folder.
    pub dir: PathBuf,
    /// Camera intrinsics.
    pub camera: CameraIntrinsics,
    /// The lights in use (excluded ones removed), parallel to `images`.
    pub lights: Vec<StackLight>,
    /// Names of the images left out.
    pub excluded: Vec<String>,
    /// One plane per light: `width × height` values, dark-subtracted, full scale 1, NaN saturated.
    pub images: Vec<Vec<f32>>,
    /// Illuminated-pixel mask (`all_on − dark` above the threshold; all true without both images).
    pub mask: Vec<bool>,
    /// Depth of the surface for near-field lights, metres.
    pub working_distance_m: Option<f64>,
}

impl Stack {
    /// Image width.
    pub fn width(&self) -> usize {
        self.camera.width as usize
    }
    /// Image height.
    pub fn height(&self) -> usize {
        self.camera.height as usize
    }
}

fn vec3(path: &Path, what: &str, v: &serde_json::Value) -> Result<Vector3<f64>> {
    let arr: Vec<f64> = serde_json::from_value(v.clone()).map_err(|_| {
        Error::invalid_file(path, format!("{what} must be an array of three numbers"))
    })?;
    if arr.len() != 3 || !arr.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid_file(
            path,
            format!("{what} must be an array of three finite numbers"),
        ));
    }
    Ok(Vector3::new(arr[0], arr[1], arr[2]))
}

fn opt_string(path: &Path, v: &serde_json::Value, key: &str) -> Result<Option<String>> {
    match v.get(key) {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(serde_json::Value::String(s)) => Ok(Some(s.clone())),
        Some(_) => Err(Error::invalid_file(
            path,
            format!("\"{key}\" must be a file name string"),
        )),
    }
}

impl LightsFile {
    /// Read and validate `lights.json`: every entry has a `file` and exactly one of `direction`
    /// (unit length within [`UNIT_TOLERANCE`]) or `position_m`; intensities are positive; file
    /// names are unique; `exclude` names only listed images.
    pub fn read(path: &Path) -> Result<Self> {
        let v: serde_json::Value = crate::atomic::read_json(path)?;
        Self::from_json(path, &v)
    }

    /// Validate an already parsed `lights.json` (`path` is used in error messages).
    pub fn from_json(path: &Path, v: &serde_json::Value) -> Result<Self> {
        let entries = v
            .get("images")
            .ok_or_else(|| Error::invalid_file(path, "missing key \"images\""))?
            .as_array()
            .ok_or_else(|| Error::invalid_file(path, "\"images\" must be an array"))?;
        let mut images = Vec::with_capacity(entries.len());
        let mut seen = HashSet::new();
        for (i, e) in entries.iter().enumerate() {
            let file = e
                .get("file")
                .ok_or_else(|| {
                    Error::invalid_file(path, format!("images[{i}]: missing key \"file\""))
                })?
                .as_str()
                .ok_or_else(|| {
                    Error::invalid_file(path, format!("images[{i}]: \"file\" must be a string"))
                })?
                .to_string();
            let what = |k: &str| format!("images[{i}] ({file}): \"{k}\"");
            let geometry = match (e.get("direction"), e.get("position_m")) {
                (Some(d), None) => {
                    let d = vec3(path, &what("direction"), d)?;
                    let n = d.norm();
                    if (n - 1.0).abs() > UNIT_TOLERANCE {
                        return Err(Error::invalid_file(
                            path,
                            format!(
                                "images[{i}] ({file}): \"direction\" [{}, {}, {}] has length {n:.4}, \
                                 must be a unit vector (surface towards light, optical frame)",
                                d.x, d.y, d.z
                            ),
                        ));
                    }
                    LightGeometry::Direction(d / n)
                }
                (None, Some(p)) => LightGeometry::Position(vec3(path, &what("position_m"), p)?),
                (Some(_), Some(_)) => {
                    return Err(Error::invalid_file(
                        path,
                        format!(
                            "images[{i}] ({file}): give \"direction\" or \"position_m\", not both"
                        ),
                    ))
                }
                (None, None) => {
                    return Err(Error::invalid_file(
                        path,
                        format!(
                            "images[{i}] ({file}): missing key \"direction\" (or \"position_m\")"
                        ),
                    ))
                }
            };
            let intensity = match e.get("intensity") {
                None => 1.0,
                Some(x) => x
                    .as_f64()
                    .filter(|x| x.is_finite() && *x > 0.0)
                    .ok_or_else(|| {
                        Error::invalid_file(
                            path,
                            format!("{} must be a positive number", what("intensity")),
                        )
                    })?,
            };
            if !seen.insert(file.clone()) {
                return Err(Error::invalid_file(
                    path,
                    format!("images[{i}]: \"{file}\" is listed twice"),
                ));
            }
            images.push(StackLight {
                file,
                geometry,
                intensity,
            });
        }
        let exclude = match v.get("exclude") {
            None | Some(serde_json::Value::Null) => Vec::new(),
            Some(x) => serde_json::from_value::<Vec<String>>(x.clone()).map_err(|_| {
                Error::invalid_file(path, "\"exclude\" must be an array of file names")
            })?,
        };
        for x in &exclude {
            if !seen.contains(x) {
                return Err(Error::invalid_file(
                    path,
                    format!("\"exclude\" names \"{x}\", which is not in \"images\""),
                ));
            }
        }
        let working_distance_m = match v.get("working_distance_m") {
            None | Some(serde_json::Value::Null) => None,
            Some(x) => Some(
                x.as_f64()
                    .filter(|d| d.is_finite() && *d > 0.0)
                    .ok_or_else(|| {
                        Error::invalid_file(
                            path,
                            "\"working_distance_m\" must be a positive number",
                        )
                    })?,
            ),
        };
        Ok(LightsFile {
            images,
            dark: opt_string(path, v, "dark")?,
            all_on: opt_string(path, v, "all_on")?,
            exclude,
            working_distance_m,
        })
    }

    /// The JSON form (as written by the simulator).
    pub fn to_json(&self) -> serde_json::Value {
        let images: Vec<serde_json::Value> = self
            .images
            .iter()
            .map(|l| {
                let mut m = serde_json::Map::new();
                m.insert("file".into(), l.file.clone().into());
                match l.geometry {
                    LightGeometry::Direction(d) => {
                        m.insert("direction".into(), serde_json::json!([d.x, d.y, d.z]));
                    }
                    LightGeometry::Position(p) => {
                        m.insert("position_m".into(), serde_json::json!([p.x, p.y, p.z]));
                    }
                }
                m.insert("intensity".into(), l.intensity.into());
                serde_json::Value::Object(m)
            })
            .collect();
        let mut out = serde_json::json!({ "images": images });
        if let Some(d) = &self.dark {
            out["dark"] = d.clone().into();
        }
        if let Some(a) = &self.all_on {
            out["all_on"] = a.clone().into();
        }
        if !self.exclude.is_empty() {
            out["exclude"] = serde_json::json!(self.exclude);
        }
        if let Some(w) = self.working_distance_m {
            out["working_distance_m"] = w.into();
        }
        out
    }
}

/// A decoded linear image plane: values scaled to [0, 1], and whether each sample is saturated.
struct Plane {
    width: usize,
    height: usize,
    values: Vec<f32>,
    saturated: Vec<bool>,
}

fn read_plane(path: &Path, channel: Channel) -> Result<Plane> {
    // the frame folders' PNG decoder and image size limit
    let img = crate::frame::decode_png(path)?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    let (channels, raw, full): (usize, Vec<u16>, f32) = match img.color() {
        ColorType::L8 | ColorType::La8 => (
            1,
            img.into_luma8()
                .into_raw()
                .into_iter()
                .map(u16::from)
                .collect(),
            255.0,
        ),
        ColorType::L16 | ColorType::La16 => (1, img.into_luma16().into_raw(), 65535.0),
        ColorType::Rgb8 | ColorType::Rgba8 => (
            3,
            img.into_rgb8()
                .into_raw()
                .into_iter()
                .map(u16::from)
                .collect(),
            255.0,
        ),
        ColorType::Rgb16 | ColorType::Rgba16 => (3, img.into_rgb16().into_raw(), 65535.0),
        other => {
            return Err(Error::invalid_file(
                path,
                format!("image must be grey or RGB, 8 or 16 bit; found {other:?}"),
            ))
        }
    };
    let full_raw = full as u16;
    let mut values = Vec::with_capacity(width * height);
    let mut saturated = Vec::with_capacity(width * height);
    for px in raw.chunks_exact(channels) {
        let sat = px.iter().any(|&c| c >= full_raw);
        let v = if channels == 1 {
            px[0] as f32
        } else {
            let (r, g, b) = (px[0] as f32, px[1] as f32, px[2] as f32);
            match channel {
                Channel::Luminance => 0.2126 * r + 0.7152 * g + 0.0722 * b,
                Channel::Red => r,
                Channel::Green => g,
                Channel::Blue => b,
            }
        };
        values.push(v / full);
        saturated.push(sat);
    }
    Ok(Plane {
        width,
        height,
        values,
        saturated,
    })
}

fn check_size(path: &Path, plane: &Plane, camera: &CameraIntrinsics) -> Result<()> {
    if plane.width != camera.width as usize || plane.height != camera.height as usize {
        return Err(Error::invalid_file(
            path,
            format!(
                "image is {}x{} but camera.json says {}x{}",
                plane.width, plane.height, camera.width, camera.height
            ),
        ));
    }
    Ok(())
}

/// Default threshold of the illuminated-pixel mask (`all_on − dark`, full scale 1).
pub const DEFAULT_MASK_THRESHOLD: f64 = 0.02;

/// Read a stack folder. Errors name the file: a missing or undecodable image, an image of the
/// wrong size, a bad `lights.json`, or fewer than 3 lights left after exclusion.
pub fn read_stack(dir: &Path, opts: &StackOptions) -> Result<Stack> {
    let camera = CameraIntrinsics::read(&dir.join("camera.json"))?;
    let lights_path = dir.join("lights.json");
    let lights_file = LightsFile::read(&lights_path)?;
    let names: HashSet<&str> = lights_file.images.iter().map(|l| l.file.as_str()).collect();
    for x in &opts.exclude {
        if !names.contains(x.as_str()) {
            return Err(Error::invalid_file(
                &lights_path,
                format!("--exclude {x}: no such image in \"images\""),
            ));
        }
    }
    let excluded: Vec<String> = lights_file
        .images
        .iter()
        .filter(|l| lights_file.exclude.contains(&l.file) || opts.exclude.contains(&l.file))
        .map(|l| l.file.clone())
        .collect();
    let lights: Vec<StackLight> = lights_file
        .images
        .iter()
        .filter(|l| !excluded.contains(&l.file))
        .cloned()
        .collect();
    if lights.len() < 3 {
        return Err(Error::invalid_file(
            &lights_path,
            format!(
                "only {} usable light(s) after excluding {:?}: photometric stereo needs at least 3",
                lights.len(),
                excluded
            ),
        ));
    }
    let n = camera.pixel_count();
    let dark = match &lights_file.dark {
        Some(f) => {
            let p = dir.join(f);
            let plane = read_plane(&p, opts.channel)?;
            check_size(&p, &plane, &camera)?;
            Some(plane.values)
        }
        None => None,
    };
    let mut images = Vec::with_capacity(lights.len());
    for l in &lights {
        let p = dir.join(&l.file);
        let plane = read_plane(&p, opts.channel)?;
        check_size(&p, &plane, &camera)?;
        let mut v = plane.values;
        for (i, x) in v.iter_mut().enumerate() {
            if plane.saturated[i] {
                *x = f32::NAN;
            } else if let Some(d) = &dark {
                *x = (*x - d[i]).max(0.0);
            }
        }
        images.push(v);
    }
    let threshold = opts.mask_threshold.unwrap_or(DEFAULT_MASK_THRESHOLD) as f32;
    let mask = match &lights_file.all_on {
        Some(f) => {
            let p = dir.join(f);
            let plane = read_plane(&p, opts.channel)?;
            check_size(&p, &plane, &camera)?;
            (0..n)
                .map(|i| {
                    let d = dark.as_ref().map_or(0.0, |d| d[i]);
                    plane.saturated[i] || plane.values[i] - d > threshold
                })
                .collect()
        }
        None => vec![true; n],
    };
    Ok(Stack {
        dir: dir.to_path_buf(),
        camera,
        lights,
        excluded,
        images,
        mask,
        working_distance_m: lights_file.working_distance_m,
    })
}

/// Write a 16-bit grey PNG of values in [0, 1] (clipped; 1 → 65535), atomically.
pub fn write_png16(path: &Path, width: usize, height: usize, values: &[f32]) -> Result<()> {
    let mut bytes = Vec::with_capacity(values.len() * 2);
    for v in values {
        let q = (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
        bytes.extend_from_slice(&q.to_ne_bytes());
    }
    write_png_bytes(path, &bytes, width, height, ColorType::L16)
}

/// Encode raw PNG samples (16-bit samples in native byte order, as the encoder takes them) and
/// write atomically (the frame images' PNG writer).
pub fn write_png_bytes(
    path: &Path,
    data: &[u8],
    width: usize,
    height: usize,
    color: ColorType,
) -> Result<()> {
    crate::frame::write_png(path, data, width, height, color)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("lights.json")
    }

    #[test]
    fn parses_the_documented_example() {
        let v = serde_json::json!({"images":[
            {"file":"led_a1.png","direction":[0.0,0.6,-0.8],"intensity":1.0},
            {"file":"led_b3.png","position_m":[0.05,0.0,0.0]},
            {"file":"led_c1.png","direction":[0.0,0.0,-1.0]}],
            "dark":"dark.png","all_on":"all_on.png","exclude":["led_b3.png"]});
        let l = LightsFile::from_json(p(), &v).unwrap();
        assert_eq!(l.images.len(), 3);
        assert_eq!(l.images[1].intensity, 1.0);
        assert!(matches!(l.images[1].geometry, LightGeometry::Position(_)));
        assert_eq!(l.exclude, vec!["led_b3.png".to_string()]);
        assert_eq!(l.dark.as_deref(), Some("dark.png"));
        // Round trip through the JSON form.
        assert_eq!(LightsFile::from_json(p(), &l.to_json()).unwrap(), l);
    }

    #[test]
    fn rejects_bad_entries_with_the_reason() {
        let cases = [
            (serde_json::json!({"imgs":[]}), "missing key \"images\""),
            (
                serde_json::json!({"images":[{"direction":[0,0,-1]}]}),
                "missing key \"file\"",
            ),
            (
                serde_json::json!({"images":[{"file":"a.png"}]}),
                "missing key \"direction\"",
            ),
            (
                serde_json::json!({"images":[{"file":"a.png","direction":[0,0,-2]}]}),
                "must be a unit vector",
            ),
            (
                serde_json::json!({"images":[{"file":"a.png","direction":[0,-1]}]}),
                "three finite numbers",
            ),
            (
                serde_json::json!({"images":[{"file":"a.png","direction":[0,0,-1],"intensity":-1}]}),
                "positive",
            ),
            (
                serde_json::json!({"images":[{"file":"a.png","direction":[0,0,-1]}],"exclude":["b.png"]}),
                "not in \"images\"",
            ),
        ];
        for (v, want) in cases {
            let e = LightsFile::from_json(p(), &v).unwrap_err().to_string();
            assert!(e.contains(want) && e.starts_with("lights.json"), "{e}");
        }
    }
}
