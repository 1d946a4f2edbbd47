//! Per-pixel feature images and the feature kinds a classifier can be trained on: diffuse
//! reflectance K_d (paper 1, eqs. 10–12, 3 channels), linear RGB (3), CIE a*b* (eqs. 13–16, 2)
//! and the surface normal in the camera optical frame (3). Undefined pixels are NaN.
//!
//! [`SurfaceSamples`] holds the per-pixel products of one pass over a frame — points, PCA normals,
//! curvature and K_d — so that callers that need several of them (map fusion needs the point,
//! normal and K_d of every pixel) compute each once; [`compute`] turns a frame into one feature
//! image.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::frame::{Frame, PixelRays};
use crate::geometry::normals::NormalEstimator;
use crate::geometry::{NormalImage, NormalParams, OrganizedCloud};
use crate::reflectance::kd::kd_image_into;
use crate::reflectance::{KdParams, LightSource};

/// Which per-pixel feature a model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeatureKind {
    /// Diffuse reflectance per colour channel, `K_d = I r² / cos θ_i` (paper 1, eq. 10).
    Kd,
    /// Linear RGB in [0, 1].
    Rgb,
    /// CIE a*, b* from linear sRGB primaries with the D65 white (paper 1, eqs. 13–16).
    Ab,
    /// Unit surface normal (x, y, z) in the camera optical frame.
    Normal,
}

impl FeatureKind {
    /// Number of channels of this feature.
    pub fn channels(self) -> usize {
        match self {
            FeatureKind::Kd | FeatureKind::Rgb | FeatureKind::Normal => 3,
            FeatureKind::Ab => 2,
        }
    }
    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            FeatureKind::Kd => "kd",
            FeatureKind::Rgb => "rgb",
            FeatureKind::Ab => "ab",
            FeatureKind::Normal => "normal",
        }
    }
    /// Whether this feature needs the light position.
    pub fn needs_light(self) -> bool {
        self == FeatureKind::Kd
    }
}

impl std::fmt::Display for FeatureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FeatureKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "kd" => Ok(FeatureKind::Kd),
            "rgb" => Ok(FeatureKind::Rgb),
            "ab" => Ok(FeatureKind::Ab),
            "normal" => Ok(FeatureKind::Normal),
            _ => Err(Error::InvalidInput(format!(
                "unknown feature kind '{s}' (expected kd, rgb, ab or normal)"
            ))),
        }
    }
}

/// An H×W×C float image, row-major, channels interleaved; NaN where undefined.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Channels per pixel.
    pub channels: usize,
    /// `width × height × channels` values.
    pub data: Vec<f32>,
}

impl FeatureImage {
    /// An image with every value NaN.
    pub fn nan(width: usize, height: usize, channels: usize) -> Self {
        FeatureImage {
            width,
            height,
            channels,
            data: vec![f32::NAN; width * height * channels],
        }
    }
    /// The channels of pixel index `i` (= v × width + u).
    #[inline]
    pub fn pixel(&self, i: usize) -> &[f32] {
        &self.data[i * self.channels..(i + 1) * self.channels]
    }
    /// Whether every channel of pixel `i` is finite.
    #[inline]
    pub fn is_defined(&self, i: usize) -> bool {
        self.pixel(i).iter().all(|v| v.is_finite())
    }
    /// Write as an H×W×C float32 `.npy` file, atomically.
    pub fn write_npy(&self, path: &std::path::Path) -> Result<()> {
        crate::npy::write_f32(path, &[self.height, self.width, self.channels], &self.data)
    }
}

/// Settings of the per-pixel geometry and reflectance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeatureParams {
    /// PCA normal estimation.
    pub normals: NormalParams,
    /// K_d validity limits.
    pub kd: KdParams,
}

/// The per-pixel products of one frame, computed in one pass: back-projected points, PCA
/// normals with curvature, and K_d when the light is known. All images are row-major
/// `width × height` (pixel index `v × width + u`) and NaN where undefined.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceSamples {
    /// Points in the camera optical frame, metres.
    pub cloud: OrganizedCloud,
    /// Unit normals towards the camera and surface variation per pixel.
    pub normals: NormalImage,
    /// K_d per pixel and channel (intensity · m²), `None` when no light was given.
    pub kd: Option<FeatureImage>,
}

impl SurfaceSamples {
    /// Points, normals and (with a light) K_d of `frame`.
    pub fn compute(frame: &Frame, light: Option<&LightSource>, params: &FeatureParams) -> Self {
        let mut out = SurfaceSamples::default();
        SurfaceSampler::new(*params).sample_into(frame, light, &mut out);
        out
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.cloud.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.cloud.height
    }

    /// The point of pixel index `i`, `None` where there is no depth.
    #[inline]
    pub fn point(&self, i: usize) -> Option<Point3<f32>> {
        let p = self.cloud.points[i];
        crate::geometry::cloud::is_valid_point(&p).then_some(p)
    }

    /// The unit normal (towards the camera) of pixel index `i`, `None` where undefined.
    #[inline]
    pub fn normal(&self, i: usize) -> Option<Vector3<f32>> {
        self.normals.get(i)
    }

    /// The surface variation of pixel index `i`, `None` where undefined.
    #[inline]
    pub fn curvature(&self, i: usize) -> Option<f32> {
        let c = self.normals.curvature[i];
        c.is_finite().then_some(c)
    }

    /// K_d (R, G, B) of pixel index `i`, `None` where undefined or without a light.
    #[inline]
    pub fn kd(&self, i: usize) -> Option<[f32; 3]> {
        let kd = self.kd.as_ref()?;
        kd.is_defined(i).then(|| {
            let p = kd.pixel(i);
            [p[0], p[1], p[2]]
        })
    }

    /// The feature image of `kind` for `frame` (the frame these samples were computed from).
    pub fn feature(&self, frame: &Frame, kind: FeatureKind) -> Result<FeatureImage> {
        let (w, h) = (frame.width(), frame.height());
        if (self.width(), self.height()) != (w, h) {
            return Err(Error::InvalidInput(format!(
                "surface samples are {}x{} but the frame is {w}x{h}",
                self.width(),
                self.height()
            )));
        }
        match kind {
            FeatureKind::Kd => self.kd.clone().ok_or_else(|| {
                Error::InvalidInput(
                    "feature kd needs the light position: calibrate it with `surfmap calibrate` \
                     and pass --light light.json"
                        .into(),
                )
            }),
            FeatureKind::Rgb => Ok(rgb_image(frame)),
            FeatureKind::Ab => Ok(crate::reflectance::lab::ab_image(&frame.rgb)),
            FeatureKind::Normal => {
                let mut out = FeatureImage::nan(w, h, 3);
                out.data
                    .par_chunks_mut(3)
                    .zip(self.normals.normals.par_iter())
                    .for_each(|(o, n)| o.copy_from_slice(&[n.x, n.y, n.z]));
                Ok(out)
            }
        }
    }
}

/// The one-pass pipeline with reusable buffers, for loops over many frames.
#[derive(Debug, Clone, Default)]
pub struct SurfaceSampler {
    params: FeatureParams,
    estimator: NormalEstimator,
    /// The ray table of the last distorted camera seen (frames of one camera share it).
    rays: Option<PixelRays>,
}

impl SurfaceSampler {
    /// A sampler with `params`.
    pub fn new(params: FeatureParams) -> Self {
        SurfaceSampler {
            params,
            estimator: NormalEstimator::new(params.normals),
            rays: None,
        }
    }

    /// Compute the samples of `frame` into `out`, reusing its allocations.
    pub fn sample_into(
        &mut self,
        frame: &Frame,
        light: Option<&LightSource>,
        out: &mut SurfaceSamples,
    ) {
        if frame.camera.distortion.is_none() {
            out.cloud.fill_from_depth(&frame.camera, &frame.depth);
        } else {
            if self
                .rays
                .as_ref()
                .is_none_or(|r| *r.camera() != frame.camera)
            {
                self.rays = Some(PixelRays::new(&frame.camera));
            }
            if let Some(rays) = &self.rays {
                out.cloud.fill_through(rays, &frame.depth);
            }
        }
        self.estimator.estimate(&out.cloud, &mut out.normals);
        match light {
            Some(light) => {
                let kd = out.kd.get_or_insert_with(|| FeatureImage::nan(0, 0, 3));
                kd_image_into(
                    &frame.rgb,
                    &out.cloud,
                    &out.normals,
                    light,
                    &self.params.kd,
                    kd,
                );
            }
            None => out.kd = None,
        }
    }
}

/// Linear RGB in [0, 1] (8-bit value / 255), defined everywhere.
fn rgb_image(frame: &Frame) -> FeatureImage {
    FeatureImage {
        width: frame.width(),
        height: frame.height(),
        channels: 3,
        data: frame
            .rgb
            .data
            .par_iter()
            .map(|&c| c as f32 / 255.0)
            .collect(),
    }
}

/// The feature image of `kind` for `frame`. K_d needs `light`; the geometry is only computed for
/// the kinds that need it (kd, normal).
pub fn compute(
    frame: &Frame,
    kind: FeatureKind,
    light: Option<&LightSource>,
    params: &FeatureParams,
) -> Result<FeatureImage> {
    frame.check_sizes()?;
    match kind {
        FeatureKind::Rgb => Ok(rgb_image(frame)),
        FeatureKind::Ab => Ok(crate::reflectance::lab::ab_image(&frame.rgb)),
        FeatureKind::Kd if light.is_none() => Err(Error::InvalidInput(
            "feature kd needs the light position: calibrate it with `surfmap calibrate` and \
             pass --light light.json"
                .into(),
        )),
        FeatureKind::Kd | FeatureKind::Normal => {
            let light = if kind == FeatureKind::Kd { light } else { None };
            SurfaceSamples::compute(frame, light, params).feature(frame, kind)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::CameraIntrinsics;
    use crate::geometry::test_scene::{median, PlaneScene};

    /// Relative quantiles |K_d/truth − 1| of one channel over the defined pixels.
    fn relative_errors(kd: &FeatureImage, c: usize, truth: f64) -> Vec<f64> {
        (0..kd.width * kd.height)
            .filter(|&i| kd.is_defined(i))
            .map(|i| kd.pixel(i)[c] as f64 / truth - 1.0)
            .collect()
    }

    #[test]
    fn kd_is_constant_over_distance_and_angle_while_rgb_is_not() {
        let truth = [0.20, 0.12, 0.06];
        let light = LightSource::at(0.08, 0.0, 0.0);
        let mut medians_kd = Vec::new();
        let mut medians_red = Vec::new();
        for z in [0.5, 0.75, 1.0] {
            for tilt in [0.0f64, 20.0, 45.0] {
                let t = tilt.to_radians();
                let scene = PlaneScene {
                    camera: CameraIntrinsics::centred(640, 480, 525.0),
                    point: Vector3::new(0.0, 0.0, z),
                    normal: Vector3::new(t.sin(), 0.0, -t.cos()),
                    light: light.position_m,
                    kd: truth,
                    ks: 0.0,
                    roughness: 0.1,
                    depth_noise: None,
                    quantise_depth: true,
                };
                let frame = scene.render();
                let kd = compute(
                    &frame,
                    FeatureKind::Kd,
                    Some(&light),
                    &FeatureParams::default(),
                )
                .unwrap();
                let rgb =
                    compute(&frame, FeatureKind::Rgb, None, &FeatureParams::default()).unwrap();
                for (c, &tc) in truth.iter().enumerate() {
                    let e = relative_errors(&kd, c, tc);
                    assert!(e.len() > 200_000, "{} pixels", e.len());
                    let med = median(e.clone());
                    let mut abs: Vec<f64> = e.iter().map(|x| x.abs()).collect();
                    abs.sort_by(|a, b| a.partial_cmp(b).unwrap());
                    let p90 = abs[abs.len() * 9 / 10];
                    eprintln!(
                        "z {z} m, tilt {tilt}°, channel {c}: median K_d error {:+.3} %, 90 % of \
                         pixels within {:.3} %",
                        med * 100.0,
                        p90 * 100.0
                    );
                    assert!(med.abs() <= 0.02, "median K_d off by {:.2} %", med * 100.0);
                    if c == 0 {
                        medians_kd.push(tc * (1.0 + med));
                        let red: Vec<f64> = (0..frame.width() * frame.height())
                            .filter(|&i| kd.is_defined(i))
                            .map(|i| rgb.pixel(i)[0] as f64)
                            .collect();
                        medians_red.push(median(red));
                    }
                }
            }
        }
        let spread = |v: &[f64]| {
            v.iter().cloned().fold(f64::MIN, f64::max) / v.iter().cloned().fold(f64::MAX, f64::min)
        };
        eprintln!(
            "max/min of median red K_d {:.4}, of median red RGB {:.2}",
            spread(&medians_kd),
            spread(&medians_red)
        );
        assert!(spread(&medians_kd) <= 1.02);
        assert!(spread(&medians_red) >= 3.0);
    }

    #[test]
    fn kinds_have_their_channels_and_kd_needs_a_light() {
        let scene = PlaneScene {
            camera: CameraIntrinsics::centred(40, 30, 40.0),
            point: Vector3::new(0.0, 0.0, 0.6),
            normal: Vector3::new(0.0, 0.0, -1.0),
            light: Vector3::new(0.05, 0.0, 0.0),
            kd: [0.1, 0.1, 0.1],
            ks: 0.0,
            roughness: 0.1,
            depth_noise: None,
            quantise_depth: false,
        };
        let mut frame = scene.render();
        frame.depth.data[7] = 0.0;
        let p = FeatureParams::default();
        let light = LightSource::at(0.05, 0.0, 0.0);
        for kind in [
            FeatureKind::Kd,
            FeatureKind::Rgb,
            FeatureKind::Ab,
            FeatureKind::Normal,
        ] {
            let f = compute(&frame, kind, Some(&light), &p).unwrap();
            assert_eq!((f.width, f.height, f.channels), (40, 30, kind.channels()));
            assert_eq!(
                f.is_defined(7),
                matches!(kind, FeatureKind::Rgb | FeatureKind::Ab)
            );
            assert!(f.is_defined(8));
        }
        let e = compute(&frame, FeatureKind::Kd, None, &p).unwrap_err();
        assert!(e.to_string().contains("--light"), "{e}");
        // the one-pass samples agree with the single features
        let s = SurfaceSamples::compute(&frame, Some(&light), &p);
        let n = compute(&frame, FeatureKind::Normal, None, &p).unwrap();
        let bits = |f: &FeatureImage| f.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&s.feature(&frame, FeatureKind::Normal).unwrap()),
            bits(&n)
        );
        assert_eq!(
            s.kd(8).unwrap().to_vec(),
            s.kd.as_ref().unwrap().pixel(8).to_vec()
        );
        assert!(s.point(7).is_none() && s.normal(7).is_none() && s.kd(7).is_none());
        assert!(s.curvature(8).unwrap() < 1e-4);
    }
}
