//! The per-pixel fit of a whole image stack (paper 2, section 3.2): for every illuminated pixel
//! (every n-th in x and y if asked) gather its samples — light direction and intensity (the same
//! for all pixels with collimated lights; per pixel for near-field lights, evaluated at the
//! working distance along the pixel's ray), the view vector (orthographic `(0, 0, −1)` towards
//! the camera, or the pinhole ray `−normalize(K⁻¹ (u, v, 1))`, section 3.2.3) and the value —
//! drop shadowed (below a threshold) and saturated (NaN) samples, and run the per-point pipeline
//! [`super::point::fit_point`]. Parallel over pixels with rayon; results are independent of the
//! thread count (the random starts are seeded per pixel).

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fit::LightSample;
use super::point::{fit_point, PointFit, PointOptions, Scratch};
use super::stack::{LightGeometry, Stack};
use crate::error::{Error, Result};

/// How view vectors are computed (paper 2, section 3.2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ViewModel {
    /// Parallel to the optical axis for every pixel.
    Orthographic,
    /// Through the pinhole, from the camera intrinsics.
    #[default]
    Pinhole,
}

/// Settings of the stack fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StackFitOptions {
    /// The per-point pipeline.
    pub point: PointOptions,
    /// View vectors.
    pub view: ViewModel,
    /// Fit every n-th pixel in x and y (1 = all).
    pub every: usize,
    /// Samples at or below this value (full scale 1, after dark subtraction) count as shadowed.
    pub shadow_threshold: f64,
    /// Depth of the surface for near-field lights (overrides `lights.json`), metres.
    pub working_distance_m: Option<f64>,
}

impl Default for StackFitOptions {
    fn default() -> Self {
        StackFitOptions {
            point: PointOptions::default(),
            view: ViewModel::Pinhole,
            every: 1,
            shadow_threshold: 0.005,
            working_distance_m: None,
        }
    }
}

/// The fit of a stack: one entry per pixel, `None` where not fitted.
#[derive(Debug, Clone)]
pub struct StackFit {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Per pixel, row-major.
    pub pixels: Vec<Option<PointFit>>,
    /// Pixels selected (illuminated and on the every-n-th grid).
    pub selected: usize,
}

impl StackFit {
    /// Pixels fitted.
    pub fn fitted(&self) -> usize {
        self.pixels.iter().filter(|p| p.is_some()).count()
    }

    /// H×W×4 float32 `[R_s, R_d, n_x, n_y]`, NaN where not fitted.
    pub fn params_array(&self) -> Vec<f32> {
        self.pixels
            .iter()
            .flat_map(|p| match p {
                Some(p) => {
                    let b = p.fit.params;
                    [b.rs as f32, b.rd as f32, b.nx as f32, b.ny as f32]
                }
                None => [f32::NAN; 4],
            })
            .collect()
    }

    /// H×W×3 float32 normals (optical frame), NaN where not fitted.
    pub fn normals_array(&self) -> Vec<f32> {
        self.pixels
            .iter()
            .flat_map(|p| match p {
                Some(p) => [p.normal.x as f32, p.normal.y as f32, p.normal.z as f32],
                None => [f32::NAN; 3],
            })
            .collect()
    }

    /// H×W float32 RMS cosine-weighted error per pixel, NaN where not fitted.
    pub fn residual_array(&self) -> Vec<f32> {
        self.pixels
            .iter()
            .map(|p| p.map_or(f32::NAN, |p| p.fit.rms_error as f32))
            .collect()
    }

    /// H×W float32 repeatability per pixel (fraction of starts reaching the best), NaN where not
    /// fitted.
    pub fn repeatability_array(&self) -> Vec<f32> {
        self.pixels
            .iter()
            .map(|p| p.map_or(f32::NAN, |p| p.fit.repeatability as f32))
            .collect()
    }
}

/// Fit every selected pixel of `stack`. Errors: near-field lights without a working distance,
/// `every` = 0.
pub fn fit_stack(stack: &Stack, opts: &StackFitOptions) -> Result<StackFit> {
    fit_stack_with_progress(stack, opts, &|_, _| {})
}

/// [`fit_stack`], calling `progress(fitted, selected)` from the worker threads every 1024 fitted
/// pixels and once at the end.
pub fn fit_stack_with_progress(
    stack: &Stack,
    opts: &StackFitOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<StackFit> {
    if opts.every == 0 {
        return Err(Error::InvalidInput("--every must be at least 1".into()));
    }
    let near_field = stack
        .lights
        .iter()
        .any(|l| matches!(l.geometry, LightGeometry::Position(_)));
    let working_distance = opts.working_distance_m.or(stack.working_distance_m);
    if near_field && working_distance.is_none() {
        return Err(Error::invalid_file(
            stack.dir.join("lights.json"),
            "near-field lights (\"position_m\") need \"working_distance_m\" in lights.json or \
             --working-distance-m",
        ));
    }
    let (w, h) = (stack.width(), stack.height());
    let cam = stack.camera;
    let selected: Vec<usize> = (0..w * h)
        .filter(|&i| stack.mask[i] && (i % w) % opts.every == 0 && (i / w) % opts.every == 0)
        .collect();
    let reference = Vector3::new(1.0, 0.0, 0.0);
    let fitted = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(usize, Option<PointFit>)> = selected
        .par_iter()
        .map_init(
            || (Scratch::default(), Vec::with_capacity(stack.lights.len())),
            |(scratch, samples), &i| {
                let (u, v) = ((i % w) as f64, (i / w) as f64);
                let ray = cam.ray(u, v);
                let view = match opts.view {
                    ViewModel::Orthographic => Vector3::new(0.0, 0.0, -1.0),
                    ViewModel::Pinhole => -ray.normalize(),
                };
                let point = ray * working_distance.unwrap_or(0.0);
                samples.clear();
                for (light, img) in stack.lights.iter().zip(&stack.images) {
                    let value = img[i] as f64;
                    if !value.is_finite() || value <= opts.shadow_threshold {
                        continue;
                    }
                    let (light_dir, intensity) = match light.geometry {
                        LightGeometry::Direction(d) => (d, light.intensity),
                        LightGeometry::Position(p) => {
                            let to = p - point;
                            (to.normalize(), light.intensity / to.norm_squared())
                        }
                    };
                    samples.push(LightSample {
                        light_dir,
                        view_dir: view,
                        intensity,
                        value,
                    });
                }
                let fit = fit_point(samples, &reference, &opts.point, i as u64, scratch);
                let n = fitted.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if n.is_multiple_of(1024) {
                    progress(n, selected.len());
                }
                (i, fit)
            },
        )
        .collect();
    progress(selected.len(), selected.len());
    let mut pixels = vec![None; w * h];
    for (i, r) in results {
        pixels[i] = r;
    }
    Ok(StackFit {
        width: w,
        height: h,
        pixels,
        selected: selected.len(),
    })
}
