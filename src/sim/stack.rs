//! Renders image stacks for the multi-illumination method of paper 2 (section 3.1): a hemisphere
//! of 42 LEDs in four rows around the camera (rows A–D, A outermost, like the paper's sensor) over
//! a circular sample whose Ashikhmin–Shirley parameters vary by region (a jittered Voronoi layout,
//! one material per region), seen by a pinhole camera. The sample is an analytic flat or gently
//! curved (spherical cap, convex towards the camera) surface, so no ray casting is needed.
//!
//! Frames: camera optical frame (x right, y down, z forward), metres. The sample's apex is at
//! depth `working_distance_m` on the optical axis; outside the sample's disc nothing reflects
//! (the illuminated-pixel mask must exclude it). Pixel values follow the model of
//! [`crate::brdf::ashikhmin_shirley`] (`E π f_r cos θ_i`), plus a constant ambient offset (present
//! in the dark image too), Gaussian noise (relative and absolute), quantisation to 8 or 16 bit and
//! clipping at full scale. Collimated lights (the paper's assumption) by default; with
//! `near_field` the LEDs are points on a hemisphere of radius `working_distance_m` around the
//! apex, with 1/r² fall-off. The truth (parameters, normals, regions per pixel) is written beside
//! the stack: `truth_params.npy`, `truth_normals.npy`, `truth_regions.png`, `truth.json`.

use std::path::Path;

use image::ColorType;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::brdf::ashikhmin_shirley::{pixel_value, BrdfParams, TangentFrame};
use crate::brdf::stack::{write_png16, write_png_bytes, LightGeometry, LightsFile, StackLight};
use crate::error::{Error, Result};
use crate::frame::CameraIntrinsics;
use crate::rng::SplitMix64;

/// Region value of pixels that see no sample.
pub const NO_REGION: u8 = 255;

/// The LED rows of the simulated sensor: name letter, polar angle from the optical axis (degrees),
/// number of LEDs. 14 + 12 + 10 + 6 = 42.
pub const LED_ROWS: [(char, f64, usize); 4] = [
    ('a', 65.0, 14),
    ('b', 50.0, 12),
    ('c', 35.0, 10),
    ('d', 20.0, 6),
];

/// One LED of the hemisphere.
#[derive(Debug, Clone, PartialEq)]
pub struct Led {
    /// Name, e.g. `led_a1` (row letter, 1-based position in the row).
    pub name: String,
    /// Unit vector from the working spot towards the LED, optical frame.
    pub direction: Vector3<f64>,
}

/// The 42 LEDs of [`LED_ROWS`], rows offset in azimuth so that no two rows line up.
pub fn led_hemisphere() -> Vec<Led> {
    let mut out = Vec::new();
    for (r, &(letter, theta_deg, count)) in LED_ROWS.iter().enumerate() {
        let t = theta_deg.to_radians();
        for k in 0..count {
            let phi = (k as f64 + 0.25 * r as f64) / count as f64 * std::f64::consts::TAU;
            out.push(Led {
                name: format!("led_{letter}{}", k + 1),
                direction: Vector3::new(t.sin() * phi.cos(), t.sin() * phi.sin(), -t.cos()),
            });
        }
    }
    out
}

/// The default materials, one per region: matte, two brushed (anisotropic both ways), semi-gloss.
pub fn default_materials() -> Vec<BrdfParams> {
    vec![
        BrdfParams {
            rs: 0.06,
            rd: 0.65,
            nx: 20.0,
            ny: 20.0,
        },
        BrdfParams {
            rs: 0.20,
            rd: 0.30,
            nx: 15.0,
            ny: 45.0,
        },
        BrdfParams {
            rs: 0.35,
            rd: 0.15,
            nx: 40.0,
            ny: 12.0,
        },
        BrdfParams {
            rs: 0.12,
            rd: 0.45,
            nx: 25.0,
            ny: 25.0,
        },
    ]
}

/// Settings of the stack simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StackSimConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Width of the field of view at the working distance, metres.
    pub field_of_view_m: f64,
    /// Depth of the sample's apex, metres.
    pub working_distance_m: f64,
    /// Radius of the spherical sample surface, metres; `None` = flat.
    pub curvature_radius_m: Option<f64>,
    /// Radius of the sample disc as a fraction of half the smaller image side.
    pub sample_radius_fraction: f64,
    /// Number of regions (Voronoi cells); region r has material `r % materials.len()`.
    pub regions: usize,
    /// Materials.
    pub materials: Vec<BrdfParams>,
    /// Light intensity E (pixel value of a white Lambertian surface facing the light).
    pub intensity: f64,
    /// Constant ambient offset in every image, dark included (full scale 1).
    pub ambient: f64,
    /// Relative Gaussian noise σ (fraction of the value).
    pub noise_relative: f64,
    /// Absolute Gaussian noise σ (full scale 1).
    pub noise_absolute: f64,
    /// 8 or 16.
    pub bit_depth: u8,
    /// Write RGB images (equal channels) instead of grey.
    pub rgb: bool,
    /// Near-field point LEDs instead of collimated light.
    pub near_field: bool,
    /// An LED rendered at this fraction of its intensity (a faulty light), by name.
    pub faulty: Option<(String, f64)>,
    /// Seed of the layout and the noise.
    pub seed: u64,
}

impl Default for StackSimConfig {
    fn default() -> Self {
        StackSimConfig {
            width: 96,
            height: 72,
            field_of_view_m: 0.012,
            working_distance_m: 0.125,
            curvature_radius_m: Some(0.05),
            sample_radius_fraction: 0.95,
            regions: 4,
            materials: default_materials(),
            intensity: 0.5,
            ambient: 0.01,
            noise_relative: 0.005,
            noise_absolute: 0.001,
            bit_depth: 16,
            rgb: false,
            near_field: false,
            faulty: None,
            seed: 1,
        }
    }
}

/// A rendered stack with its truth.
#[derive(Debug, Clone)]
pub struct SimulatedStack {
    /// Camera.
    pub camera: CameraIntrinsics,
    /// The `lights.json` content.
    pub lights: LightsFile,
    /// One image per light, values in [0, 1] after quantisation.
    pub images: Vec<Vec<f32>>,
    /// Dark image.
    pub dark: Vec<f32>,
    /// All-on image.
    pub all_on: Vec<f32>,
    /// True parameters per pixel (NaN off the sample), `[R_s, R_d, n_x, n_y]`.
    pub params: Vec<[f32; 4]>,
    /// True normals per pixel (NaN off the sample).
    pub normals: Vec<[f32; 3]>,
    /// Region per pixel, [`NO_REGION`] off the sample.
    pub regions: Vec<u8>,
}

/// The surface point and normal seen through pixel `(u, v)`, if the pixel sees the sample.
fn surface_point(
    cfg: &StackSimConfig,
    camera: &CameraIntrinsics,
    u: f64,
    v: f64,
) -> Option<(Point3<f64>, Vector3<f64>)> {
    let half = (cfg.width.min(cfg.height) as f64) / 2.0;
    let (du, dv) = (u - camera.cx, v - camera.cy);
    if (du * du + dv * dv).sqrt() > cfg.sample_radius_fraction * half {
        return None;
    }
    let d = camera.ray(u, v).normalize();
    let wd = cfg.working_distance_m;
    match cfg.curvature_radius_m {
        None => {
            let t = wd / d.z;
            Some((Point3::from(d * t), Vector3::new(0.0, 0.0, -1.0)))
        }
        Some(r) => {
            let c = Vector3::new(0.0, 0.0, wd + r);
            let b = d.dot(&c);
            let disc = b * b - c.norm_squared() + r * r;
            if disc < 0.0 {
                return None;
            }
            let t = b - disc.sqrt();
            let p = d * t;
            Some((Point3::from(p), (p - c) / r))
        }
    }
}

/// Region of pixel `(u, v)`: the nearest of `regions` seeds on a jittered grid.
fn region_seeds(cfg: &StackSimConfig, rng: &mut SplitMix64) -> Vec<(f64, f64)> {
    let k = cfg.regions.max(1);
    let cols = (k as f64).sqrt().ceil() as usize;
    let rows = k.div_ceil(cols);
    let (w, h) = (cfg.width as f64, cfg.height as f64);
    (0..k)
        .map(|i| {
            let (c, r) = (i % cols, i / cols);
            let x = (c as f64 + 0.5 + rng.range(-0.25, 0.25)) / cols as f64 * w;
            let y = (r as f64 + 0.5 + rng.range(-0.25, 0.25)) / rows as f64 * h;
            (x, y)
        })
        .collect()
}

/// Render a stack.
pub fn render_stack(cfg: &StackSimConfig) -> Result<SimulatedStack> {
    if cfg.materials.is_empty() || cfg.regions == 0 || cfg.regions > 254 {
        return Err(Error::InvalidInput(
            "simulate stack: need 1–254 regions and at least one material".into(),
        ));
    }
    if !(cfg.bit_depth == 8 || cfg.bit_depth == 16) {
        return Err(Error::InvalidInput(format!(
            "simulate stack: bit depth {} must be 8 or 16",
            cfg.bit_depth
        )));
    }
    if cfg.width == 0 || cfg.height == 0 || cfg.width > 4096 || cfg.height > 4096 {
        return Err(Error::InvalidInput(format!(
            "simulate stack: image size {}x{} must be 1–4096 a side",
            cfg.width, cfg.height
        )));
    }
    let fx = cfg.width as f64 * cfg.working_distance_m / cfg.field_of_view_m;
    let camera = CameraIntrinsics::centred(cfg.width, cfg.height, fx);
    camera.validate().map_err(Error::InvalidInput)?;
    let leds = led_hemisphere();
    if let Some((name, f)) = &cfg.faulty {
        if !leds.iter().any(|l| &l.name == name) {
            return Err(Error::InvalidInput(format!(
                "simulate stack: faulty LED '{name}' is not one of the stack's LEDs ({} … {})",
                leds.first().map_or("", |l| l.name.as_str()),
                leds.last().map_or("", |l| l.name.as_str())
            )));
        }
        if !(f.is_finite() && (0.0..=1.0).contains(f)) {
            return Err(Error::InvalidInput(format!(
                "simulate stack: faulty LED intensity fraction {f} must be in [0, 1]"
            )));
        }
    }
    for (what, v) in [
        ("relative noise", cfg.noise_relative),
        ("absolute noise", cfg.noise_absolute),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::InvalidInput(format!(
                "simulate stack: {what} σ {v} must be 0 or positive"
            )));
        }
    }
    let wd = cfg.working_distance_m;
    let apex = Vector3::new(0.0, 0.0, wd);
    let lights: Vec<StackLight> = leds
        .iter()
        .map(|l| StackLight {
            file: format!("{}.png", l.name),
            geometry: if cfg.near_field {
                LightGeometry::Position(apex + l.direction * wd)
            } else {
                LightGeometry::Direction(l.direction)
            },
            // Near-field: the same irradiance at the apex as the collimated light.
            intensity: if cfg.near_field {
                cfg.intensity * wd * wd
            } else {
                cfg.intensity
            },
        })
        .collect();
    let n = camera.pixel_count();
    let mut rng = SplitMix64::new(cfg.seed);
    let seeds = region_seeds(cfg, &mut rng);
    let mut params = vec![[f32::NAN; 4]; n];
    let mut normals = vec![[f32::NAN; 3]; n];
    let mut regions = vec![NO_REGION; n];
    let mut clean = vec![vec![0.0f64; n]; lights.len()];
    for y in 0..cfg.height as usize {
        for x in 0..cfg.width as usize {
            let i = y * cfg.width as usize + x;
            let Some((p, normal)) = surface_point(cfg, &camera, x as f64, y as f64) else {
                continue;
            };
            let region = seeds
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let da = (a.1 .0 - x as f64).powi(2) + (a.1 .1 - y as f64).powi(2);
                    let db = (b.1 .0 - x as f64).powi(2) + (b.1 .1 - y as f64).powi(2);
                    da.total_cmp(&db)
                })
                .map(|(k, _)| k)
                .unwrap_or(0);
            let m = cfg.materials[region % cfg.materials.len()];
            regions[i] = region as u8;
            params[i] = [m.rs as f32, m.rd as f32, m.nx as f32, m.ny as f32];
            normals[i] = [normal.x as f32, normal.y as f32, normal.z as f32];
            let frame = TangentFrame::for_image(normal);
            let view = -p.coords.normalize();
            for (k, light) in lights.iter().enumerate() {
                let mut e = light.intensity;
                let l = match light.geometry {
                    LightGeometry::Direction(d) => d,
                    LightGeometry::Position(q) => {
                        let to = q - p.coords;
                        e /= to.norm_squared();
                        to.normalize()
                    }
                };
                if let Some((name, f)) = &cfg.faulty {
                    if light.file == format!("{name}.png") {
                        e *= f;
                    }
                }
                clean[k][i] = pixel_value(&m, &frame, &l, &view, e);
            }
        }
    }
    let full = if cfg.bit_depth == 8 { 255.0 } else { 65535.0 };
    let sense = |v: f64, rng: &mut SplitMix64| -> f32 {
        let noisy = v
            + cfg.ambient
            + cfg.noise_relative * v * rng.normal()
            + cfg.noise_absolute * rng.normal();
        ((noisy.clamp(0.0, 1.0) * full).round() / full) as f32
    };
    let images: Vec<Vec<f32>> = clean
        .iter()
        .map(|img| img.iter().map(|&v| sense(v, &mut rng)).collect())
        .collect();
    let dark: Vec<f32> = (0..n).map(|_| sense(0.0, &mut rng)).collect();
    let all_on: Vec<f32> = (0..n)
        .map(|i| {
            let sum: f64 = clean.iter().map(|img| img[i]).sum();
            sense(sum / 8.0, &mut rng)
        })
        .collect();
    Ok(SimulatedStack {
        camera,
        lights: LightsFile {
            images: lights,
            dark: Some("dark.png".into()),
            all_on: Some("all_on.png".into()),
            exclude: Vec::new(),
            working_distance_m: cfg.near_field.then_some(wd),
        },
        images,
        dark,
        all_on,
        params,
        normals,
        regions,
    })
}

fn write_image(path: &Path, cfg: &StackSimConfig, values: &[f32]) -> Result<()> {
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    match (cfg.bit_depth, cfg.rgb) {
        (16, false) => write_png16(path, w, h, values),
        (16, true) => {
            let mut bytes = Vec::with_capacity(values.len() * 6);
            for v in values {
                let q = (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
                for _ in 0..3 {
                    bytes.extend_from_slice(&q.to_ne_bytes());
                }
            }
            write_png_bytes(path, &bytes, w, h, ColorType::Rgb16)
        }
        (_, rgb) => {
            let q: Vec<u8> = values
                .iter()
                .flat_map(|v| {
                    let b = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                    std::iter::repeat_n(b, if rgb { 3 } else { 1 })
                })
                .collect();
            let color = if rgb { ColorType::Rgb8 } else { ColorType::L8 };
            write_png_bytes(path, &q, w, h, color)
        }
    }
}

/// Write the stack folder (camera, lights, images) and the truth files into `dir` (created).
pub fn write_stack(dir: &Path, cfg: &StackSimConfig, s: &SimulatedStack) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    s.camera.write(&dir.join("camera.json"))?;
    for (light, img) in s.lights.images.iter().zip(&s.images) {
        write_image(&dir.join(&light.file), cfg, img)?;
    }
    write_image(&dir.join("dark.png"), cfg, &s.dark)?;
    write_image(&dir.join("all_on.png"), cfg, &s.all_on)?;
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let flat_params: Vec<f32> = s.params.iter().flatten().copied().collect();
    crate::npy::write_f32(&dir.join("truth_params.npy"), &[h, w, 4], &flat_params)?;
    let flat_normals: Vec<f32> = s.normals.iter().flatten().copied().collect();
    crate::npy::write_f32(&dir.join("truth_normals.npy"), &[h, w, 3], &flat_normals)?;
    write_png_bytes(
        &dir.join("truth_regions.png"),
        &s.regions,
        w,
        h,
        ColorType::L8,
    )?;
    let truth = serde_json::json!({
        "config": cfg,
        "regions": (0..cfg.regions).map(|r| {
            let m = cfg.materials[r % cfg.materials.len()];
            serde_json::json!({"region": r, "rs": m.rs, "rd": m.rd, "nx": m.nx, "ny": m.ny})
        }).collect::<Vec<_>>(),
        "files": {
            "params": "truth_params.npy (HxWx4 float32: R_s, R_d, n_x, n_y; NaN off the sample)",
            "normals": "truth_normals.npy (HxWx3 float32, optical frame; NaN off the sample)",
            "regions": "truth_regions.png (8-bit region index, 255 off the sample)"
        }
    });
    crate::atomic::write_json(&dir.join("truth.json"), &truth)?;
    // lights.json last: a folder without it is not a stack, so a failed run leaves none.
    crate::atomic::write_json(&dir.join("lights.json"), &s.lights.to_json())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hemisphere_has_42_unit_leds_in_four_rows() {
        let leds = led_hemisphere();
        assert_eq!(leds.len(), 42);
        for l in &leds {
            assert!((l.direction.norm() - 1.0).abs() < 1e-12);
            assert!(l.direction.z < 0.0, "LEDs are on the camera side");
        }
        assert_eq!(leds[0].name, "led_a1");
        assert_eq!(leds[41].name, "led_d6");
    }

    #[test]
    fn sphere_normals_face_the_camera_and_regions_cover_the_sample() {
        let cfg = StackSimConfig {
            width: 40,
            height: 30,
            ..StackSimConfig::default()
        };
        let s = render_stack(&cfg).unwrap();
        let centre = 15 * 40 + 20;
        let n = s.normals[centre];
        assert!(n[2] < -0.99);
        let mut seen = [false; 4];
        for &r in &s.regions {
            if r != NO_REGION {
                seen[r as usize] = true;
            }
        }
        assert!(seen.iter().all(|&x| x), "{seen:?}");
        // Off the sample nothing but ambient light and noise.
        assert_eq!(s.regions[0], NO_REGION);
        assert!(s.images[0][0] < 0.02);
    }
}
