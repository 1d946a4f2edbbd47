//! The RGB-D renderer: one ray per pixel through the pinhole camera into the scene's parry3d mesh,
//! shaded by paper 1's eq. 3, `I = E / r² · (k_d cos θ_i + k_s / cos θ_r · exp(−α² / 2σ²))`, with a
//! near-field point light rigidly offset from the camera (position in the optical frame), no
//! ambient light, a shadow ray to the light, a fixed exposure `E` (DN·m²), sensor shot and read
//! noise, 8-bit quantisation with saturation at 255; depth is z along the optical axis with
//! Kinect-like axial noise growing with z² (Nguyen, Izadi & Lovell 2012, σ_z = 1.2 mm +
//! 1.9 mm·(z − 0.4 m)² plus an incidence term), 1 mm quantisation, and holes at grazing incidence,
//! at depth edges and outside the sensor's range. All randomness is a hash of (seed, pixel), so the
//! same seed gives identical bytes on any thread count.

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use super::material::Material;
use super::rng::PixelRng;
use super::scene::Scene;
use crate::frame::{CameraIntrinsics, DepthImage, Frame, LabelImage, RgbImage, IGNORE_LABEL};
use crate::reflectance::LightSource;

/// Default exposure: the pixel value of a white Lambertian surface facing the light at 1 m, DN·m².
/// Chosen so the default materials stay between black and saturation over 0.5–1.0 m (except the
/// glossy paint's highlight, which saturates at 0.5 m as the light calibration needs).
pub const DEFAULT_EXPOSURE: f64 = 90.0;

/// Default light offset in the camera optical frame, metres (7.2 cm off the optical axis).
pub const DEFAULT_LIGHT_OFFSET_M: [f64; 3] = [0.06, -0.04, 0.0];

/// Largest image (pixels) the command line renders: a render holds about 150 bytes per pixel.
pub const MAX_RENDER_PIXELS: usize = 8 << 20;

/// Check that `camera` is valid and small enough to render (≤ [`MAX_RENDER_PIXELS`]).
pub fn check_render_size(camera: &CameraIntrinsics) -> crate::Result<()> {
    camera
        .validate()
        .map_err(|m| crate::Error::InvalidInput(format!("camera: {m}")))?;
    if camera.pixel_count() > MAX_RENDER_PIXELS {
        return Err(crate::Error::InvalidInput(format!(
            "camera: {}x{} is more than {MAX_RENDER_PIXELS} pixels to render",
            camera.width, camera.height
        )));
    }
    Ok(())
}

/// How a frame is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Exposure `E`, DN·m² (see [`DEFAULT_EXPOSURE`]); fix it for a whole data set.
    pub exposure: f64,
    /// Add shot and read noise to the colour image.
    pub rgb_noise: bool,
    /// Photo-electrons per DN (shot noise σ = √(I / this) DN).
    pub electrons_per_dn: f64,
    /// Read noise, DN (standard deviation).
    pub read_noise_dn: f64,
    /// Add axial depth noise.
    pub depth_noise: bool,
    /// Drop depth at grazing incidence, at depth edges and outside the range.
    pub depth_holes: bool,
    /// Incidence (view ray to normal) beyond which depth is always missing, degrees.
    pub grazing_limit_deg: f64,
    /// Nearest measurable depth, metres.
    pub min_range_m: f64,
    /// Farthest measurable depth, metres.
    pub max_range_m: f64,
    /// Cast shadow rays to the light.
    pub shadows: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            seed: 0,
            exposure: DEFAULT_EXPOSURE,
            rgb_noise: true,
            electrons_per_dn: 40.0,
            read_noise_dn: 0.8,
            depth_noise: true,
            depth_holes: true,
            grazing_limit_deg: 78.0,
            min_range_m: 0.3,
            max_range_m: 5.0,
            shadows: true,
        }
    }
}

impl RenderOptions {
    /// No colour noise, no depth noise, no holes (quantisation to 8 bits and 1 mm remains).
    pub fn noise_free() -> Self {
        RenderOptions {
            rgb_noise: false,
            depth_noise: false,
            depth_holes: false,
            ..Default::default()
        }
    }

    /// These options with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
}

/// Per-pixel ground truth of a render (row-major like the images).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderTruth {
    /// Camera pose in the scene's world frame.
    pub camera_to_world: Isometry3<f64>,
    /// The light as rendered (optical frame).
    pub light: LightSource,
    /// Options used.
    pub options: RenderOptions,
    /// True z-depth, metres, 0 where no surface was hit.
    pub depth: Vec<f32>,
    /// Hit face index, `u32::MAX` where none.
    pub surface: Vec<u32>,
    /// Unit normal in the optical frame (facing the camera), NaN where none.
    pub normal: Vec<[f32; 3]>,
    /// Noise-free pixel value before quantisation and saturation, DN per channel.
    pub radiance: Vec<[f32; 3]>,
    /// Whether the pixel's surface point sees the light.
    pub lit: Vec<bool>,
}

/// A rendered frame and its truth.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The frame (rgb, depth, camera, labels).
    pub frame: Frame,
    /// The ground truth.
    pub truth: RenderTruth,
}

#[derive(Clone, Copy)]
struct PixelHit {
    z: f64,
    point: Point3<f64>,
    normal: Vector3<f64>,
    class: u8,
    surface: u32,
    uv: [f64; 2],
}

/// Render one frame of `scene` from `camera_to_world` with `light` (optical frame). Memory is
/// about 150 bytes per pixel; check untrusted sizes with [`check_render_size`] first.
pub fn render(
    scene: &Scene,
    camera: &CameraIntrinsics,
    camera_to_world: &Isometry3<f64>,
    light: &LightSource,
    options: &RenderOptions,
) -> Rendered {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let cam_pos = Point3::from(camera_to_world.translation.vector);
    let rot = camera_to_world.rotation;
    let light_w = camera_to_world * Point3::from(light.position_m);

    // pass 1: primary rays
    let hits: Vec<Option<PixelHit>> = (0..w * h)
        .into_par_iter()
        .with_min_len(w)
        .map(|i| {
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let ray_c = camera.ray(u, v);
            let dir = rot * ray_c;
            let hit = scene.cast_ray(&cam_pos, &dir)?;
            Some(PixelHit {
                z: hit.distance / ray_c.norm(),
                point: hit.point,
                normal: hit.normal.into_inner(),
                class: hit.class,
                surface: hit.surface as u32,
                uv: hit.uv,
            })
        })
        .collect();

    // pass 2: shading, noise, holes
    let grazing_cos = options.grazing_limit_deg.to_radians().cos();
    let inv_rot = rot.inverse();
    struct Out {
        rgb: [u8; 3],
        depth: f32,
        label: u8,
        true_depth: f32,
        surface: u32,
        normal: [f32; 3],
        radiance: [f32; 3],
        lit: bool,
    }
    let out: Vec<Out> = (0..w * h)
        .into_par_iter()
        .with_min_len(w)
        .map(|i| {
            let rng = PixelRng::new(options.seed, i as u64);
            let Some(hp) = hits[i] else {
                let rgb = noisy_rgb([0.0; 3], &rng, options);
                return Out {
                    rgb,
                    depth: 0.0,
                    label: IGNORE_LABEL,
                    true_depth: 0.0,
                    surface: u32::MAX,
                    normal: [f32::NAN; 3],
                    radiance: [0.0; 3],
                    lit: false,
                };
            };
            let n = hp.normal;
            let to_light = light_w - hp.point;
            let r = to_light.norm();
            let l = to_light / r;
            let to_cam = cam_pos - hp.point;
            let view_dist = to_cam.norm();
            let vdir = to_cam / view_dist;
            let cos_i = n.dot(&l);
            let cos_r = n.dot(&vdir);
            let lit = cos_i > 0.0
                && !(options.shadows && scene.occluded(&(hp.point + n * 1e-5), &light_w, 1e-4));
            let mut radiance = [0.0f64; 3];
            if lit {
                let mat: &Material = scene.material(hp.class);
                let face = &scene.faces()[hp.surface as usize];
                let kd = mat.albedo_at(hp.uv[0], hp.uv[1], face.texture_seed);
                let half = (l + vdir).normalize();
                let alpha = n.dot(&half).clamp(-1.0, 1.0).acos();
                let k = options.exposure / (r * r);
                for c in 0..3 {
                    radiance[c] = k * Material::torrance_sparrow(
                        kd[c],
                        mat.specular,
                        mat.roughness_rad,
                        cos_i,
                        cos_r,
                        alpha,
                    );
                }
            }
            let rgb = noisy_rgb(radiance, &rng, options);
            // depth
            let mut z = hp.z;
            if options.depth_noise {
                let theta = cos_r.clamp(-1.0, 1.0).acos().min(1.5);
                let sigma = 0.0012
                    + 0.0019 * (z - 0.4).powi(2)
                    + 0.0001 / z.sqrt() * theta * theta
                        / (std::f64::consts::FRAC_PI_2 - theta).powi(2);
                z += sigma * rng.gaussian(10);
            }
            let mut depth = quantise_mm(z);
            if options.depth_holes {
                let grazing =
                    cos_r < grazing_cos || (cos_r < grazing_cos + 0.1 && rng.uniform(20) < 0.5);
                let out_of_range = hp.z < options.min_range_m || hp.z > options.max_range_m;
                if grazing || out_of_range || is_depth_edge(&hits, w, h, i, hp.z) {
                    depth = 0.0;
                }
            }
            let nc = inv_rot * n;
            Out {
                rgb,
                depth,
                label: hp.class,
                true_depth: hp.z as f32,
                surface: hp.surface,
                normal: [nc.x as f32, nc.y as f32, nc.z as f32],
                radiance: radiance.map(|x| x as f32),
                lit,
            }
        })
        .collect();

    let mut rgb = RgbImage::new(w, h);
    let mut depth = DepthImage::new(w, h);
    let mut labels = LabelImage::new(w, h);
    let mut truth = RenderTruth {
        camera_to_world: *camera_to_world,
        light: *light,
        options: *options,
        depth: Vec::with_capacity(w * h),
        surface: Vec::with_capacity(w * h),
        normal: Vec::with_capacity(w * h),
        radiance: Vec::with_capacity(w * h),
        lit: Vec::with_capacity(w * h),
    };
    for (i, o) in out.into_iter().enumerate() {
        rgb.data[3 * i..3 * i + 3].copy_from_slice(&o.rgb);
        depth.data[i] = o.depth;
        labels.data[i] = o.label;
        truth.depth.push(o.true_depth);
        truth.surface.push(o.surface);
        truth.normal.push(o.normal);
        truth.radiance.push(o.radiance);
        truth.lit.push(o.lit);
    }
    Rendered {
        frame: Frame {
            camera: *camera,
            rgb,
            depth,
            labels: Some(labels),
        },
        truth,
    }
}

/// Quantise a depth to whole millimetres, stored as the frame reader would decode it.
#[inline]
fn quantise_mm(z: f64) -> f32 {
    let mm = (z * 1000.0).round();
    if (1.0..=u16::MAX as f64).contains(&mm) {
        mm as u16 as f32 * 1e-3
    } else {
        0.0
    }
}

/// Sensor response: shot + read noise (if enabled), rounding, saturation at 255.
#[inline]
fn noisy_rgb(radiance: [f64; 3], rng: &PixelRng, o: &RenderOptions) -> [u8; 3] {
    let mut px = [0u8; 3];
    for c in 0..3 {
        let mut x = radiance[c];
        if o.rgb_noise {
            let shot = (x.max(0.0) / o.electrons_per_dn).sqrt();
            x += shot * rng.gaussian(c as u64) + o.read_noise_dn * rng.gaussian(3 + c as u64);
        }
        px[c] = x.round().clamp(0.0, 255.0) as u8;
    }
    px
}

/// A pixel on the far side of a depth jump (or next to empty space) returns no depth, as a
/// structured-light sensor's does.
#[inline]
fn is_depth_edge(hits: &[Option<PixelHit>], w: usize, h: usize, i: usize, z: f64) -> bool {
    let (x, y) = ((i % w) as isize, (i / w) as isize);
    let jump = (0.02f64).max(0.03 * z);
    for dy in -1..=1isize {
        for dx in -1..=1isize {
            if dx == 0 && dy == 0 {
                continue;
            }
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                continue;
            }
            match hits[ny as usize * w + nx as usize] {
                None => return true,
                Some(n) if n.z < z - jump => return true,
                _ => {}
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_size_is_capped() {
        assert!(check_render_size(&CameraIntrinsics::centred(640, 480, 525.0)).is_ok());
        let e = check_render_size(&CameraIntrinsics::centred(4000, 4000, 525.0)).unwrap_err();
        assert!(e.to_string().contains("4000x4000"), "{e}");
        let mut c = CameraIntrinsics::centred(64, 48, 50.0);
        c.fx = -1.0;
        assert!(check_render_size(&c)
            .unwrap_err()
            .to_string()
            .contains("fx"));
    }

    #[test]
    fn quantisation_matches_the_png_reader() {
        // what DepthImage::read_png gives back for 1234 mm
        assert_eq!(quantise_mm(1.2341), 1234_f32 * 1e-3);
        assert_eq!(quantise_mm(0.0002), 0.0);
        assert_eq!(quantise_mm(70.0), 0.0);
    }
}
