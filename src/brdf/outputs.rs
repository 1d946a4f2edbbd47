//! The output folder of `surfmap brdf` (this exact interface): `params.npy` (H×W×4 float32
//! `R_s, R_d, n_x, n_y`, NaN where not fitted), `normals.npy` (H×W×3 float32, optical frame),
//! `clusters.png` (8-bit class index, 255 = not fitted), `ndiff.png` (RGB diverging map of
//! `n_y − n_x` clamped ±200), `report.json`; plus `residual.npy`, `repeatability.npy` (H×W
//! float32) and `ndiff.npy` (H×W float32). Every file is written atomically; `report.json` last.

use std::path::Path;

use image::ColorType;
use serde::{Deserialize, Serialize};

use super::classes::{ndiff, ndiff_rgb, ClassMap, ClassSummary, NDIFF_CLAMP};
use super::image_fit::{StackFit, StackFitOptions};
use super::stack::{write_png_bytes, Stack};
use super::truth::{spread, Spread, TruthComparison};
use crate::error::{Error, Result};

/// The content of `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BrdfReport {
    /// The stack folder.
    pub stack: String,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Light images used.
    pub lights_used: usize,
    /// Light images excluded (faulty).
    pub lights_excluded: Vec<String>,
    /// Settings of the fit.
    pub options: StackFitOptions,
    /// Pixels in the illuminated-pixel mask.
    pub pixels_illuminated: usize,
    /// Pixels selected (mask and every-n-th grid).
    pub pixels_selected: usize,
    /// Pixels fitted.
    pub pixels_fitted: usize,
    /// RMS cosine-weighted error per pixel over the fitted pixels.
    pub residual_rms: Spread,
    /// Mean repeatability (fraction of starts that reach the best solution).
    pub repeatability_mean: f64,
    /// Fraction of fitted pixels where every start reached the best solution.
    pub repeatability_all_starts: f64,
    /// K-means classes.
    pub classes: Vec<ClassSummary>,
    /// How the PNG files encode their values.
    pub encodings: serde_json::Value,
    /// Wall time of the fit, seconds.
    pub fit_seconds: f64,
    /// Comparison with simulator truth, when asked for.
    pub truth: Option<TruthComparison>,
}

impl BrdfReport {
    /// The report of a fit.
    pub fn new(
        stack: &Stack,
        fit: &StackFit,
        opts: &StackFitOptions,
        classes: &ClassMap,
        fit_seconds: f64,
        truth: Option<TruthComparison>,
    ) -> Self {
        let fits: Vec<_> = fit.pixels.iter().flatten().collect();
        let mut residuals: Vec<f64> = fits.iter().map(|p| p.fit.rms_error).collect();
        let n = fits.len().max(1) as f64;
        BrdfReport {
            stack: stack.dir.display().to_string(),
            width: fit.width,
            height: fit.height,
            lights_used: stack.lights.len(),
            lights_excluded: stack.excluded.clone(),
            options: *opts,
            pixels_illuminated: stack.mask.iter().filter(|&&m| m).count(),
            pixels_selected: fit.selected,
            pixels_fitted: fits.len(),
            residual_rms: spread(&mut residuals),
            repeatability_mean: fits.iter().map(|p| p.fit.repeatability).sum::<f64>() / n,
            repeatability_all_starts: fits.iter().filter(|p| p.fit.repeatability >= 1.0).count()
                as f64
                / n,
            classes: classes.classes.clone(),
            encodings: serde_json::json!({
                "params.npy": "HxWx4 float32: R_s, R_d, n_x, n_y; NaN where not fitted",
                "normals.npy": "HxWx3 float32 unit normals, camera optical frame; NaN where not fitted",
                "clusters.png": "8-bit grey class index (classes[] below); 255 = not fitted",
                "ndiff.png": format!("8-bit RGB: n_y - n_x clamped to +-{NDIFF_CLAMP}; white 0, red +{NDIFF_CLAMP}, blue -{NDIFF_CLAMP}, black not fitted"),
                "ndiff.npy": "HxW float32 n_y - n_x clamped; NaN where not fitted",
                "residual.npy": "HxW float32 RMS of the cosine-weighted error e = (i - i_hat) cos theta_i",
                "repeatability.npy": "HxW float32 fraction of the starts that converged to the best solution"
            }),
            fit_seconds,
            truth,
        }
    }
}

/// Write the output folder (created if missing).
pub fn write_outputs(
    dir: &Path,
    fit: &StackFit,
    classes: &ClassMap,
    report: &BrdfReport,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let (w, h) = (fit.width, fit.height);
    crate::npy::write_f32(&dir.join("params.npy"), &[h, w, 4], &fit.params_array())?;
    crate::npy::write_f32(&dir.join("normals.npy"), &[h, w, 3], &fit.normals_array())?;
    crate::npy::write_f32(&dir.join("residual.npy"), &[h, w], &fit.residual_array())?;
    crate::npy::write_f32(
        &dir.join("repeatability.npy"),
        &[h, w],
        &fit.repeatability_array(),
    )?;
    let nd = ndiff(fit);
    crate::npy::write_f32(&dir.join("ndiff.npy"), &[h, w], &nd)?;
    write_png_bytes(
        &dir.join("ndiff.png"),
        &ndiff_rgb(&nd),
        w,
        h,
        ColorType::Rgb8,
    )?;
    write_png_bytes(
        &dir.join("clusters.png"),
        &classes.labels,
        w,
        h,
        ColorType::L8,
    )?;
    crate::atomic::write_json(&dir.join("report.json"), report)
}
