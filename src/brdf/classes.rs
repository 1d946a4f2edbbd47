//! Reflectance class and anisotropy maps of a stack fit (paper 2, section 3.2.4 and figures 8–10):
//! K-means classes of the fitted parameters per pixel, and `n_diff = n_y − n_x` clamped at ±200 as
//! in the paper. Also their PNG encodings: classes as an 8-bit index image (255 = not fitted, as
//! `labels.png`), `n_diff` as an 8-bit RGB diverging map (blue for `n_x > n_y`, white for 0, red for
//! `n_y > n_x`, black where not fitted).

use serde::{Deserialize, Serialize};

use super::ashikhmin_shirley::BrdfParams;
use super::image_fit::StackFit;
use super::kmeans::{kmeans, parameter_features, KMeansOptions};
use crate::error::Result;

/// Class value of pixels that were not fitted.
pub const NO_CLASS: u8 = 255;

/// The paper's clamp of `n_diff`.
pub const NDIFF_CLAMP: f64 = 200.0;

/// Summary of one class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClassSummary {
    /// Class index.
    pub class: usize,
    /// Number of pixels.
    pub pixels: usize,
    /// Mean parameters.
    pub mean: BrdfParams,
    /// Standard deviation of the parameters.
    pub std: BrdfParams,
}

/// K-means classes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMap {
    /// Per pixel, row-major; [`NO_CLASS`] where not fitted.
    pub labels: Vec<u8>,
    /// Per class.
    pub classes: Vec<ClassSummary>,
}

/// Cluster the fitted pixels of `fit` into `opts.k` classes (at most 254). With fewer fitted
/// pixels than classes every pixel stays [`NO_CLASS`].
pub fn classify(fit: &StackFit, opts: &KMeansOptions) -> Result<ClassMap> {
    let mut labels = vec![NO_CLASS; fit.pixels.len()];
    let idx: Vec<usize> = (0..fit.pixels.len())
        .filter(|&i| fit.pixels[i].is_some())
        .collect();
    if idx.len() < opts.k.max(1) {
        return Ok(ClassMap {
            labels,
            classes: Vec::new(),
        });
    }
    let params: Vec<BrdfParams> = idx
        .iter()
        .map(|&i| fit.pixels[i].expect("fitted").fit.params)
        .collect();
    let clustering = kmeans(&parameter_features(&params), 4, opts)?;
    for (&i, &l) in idx.iter().zip(&clustering.labels) {
        labels[i] = l as u8;
    }
    let classes = (0..opts.k)
        .map(|c| {
            let members: Vec<&BrdfParams> = params
                .iter()
                .zip(&clustering.labels)
                .filter(|(_, &l)| l == c)
                .map(|(p, _)| p)
                .collect();
            let n = members.len().max(1) as f64;
            let mean = |f: fn(&BrdfParams) -> f64| members.iter().map(|p| f(p)).sum::<f64>() / n;
            let m = BrdfParams {
                rs: mean(|p| p.rs),
                rd: mean(|p| p.rd),
                nx: mean(|p| p.nx),
                ny: mean(|p| p.ny),
            };
            let sd = |f: fn(&BrdfParams) -> f64, mu: f64| {
                (members.iter().map(|p| (f(p) - mu).powi(2)).sum::<f64>() / n).sqrt()
            };
            ClassSummary {
                class: c,
                pixels: members.len(),
                mean: m,
                std: BrdfParams {
                    rs: sd(|p| p.rs, m.rs),
                    rd: sd(|p| p.rd, m.rd),
                    nx: sd(|p| p.nx, m.nx),
                    ny: sd(|p| p.ny, m.ny),
                },
            }
        })
        .collect();
    Ok(ClassMap { labels, classes })
}

/// `n_y − n_x` per pixel clamped to ±[`NDIFF_CLAMP`], NaN where not fitted.
pub fn ndiff(fit: &StackFit) -> Vec<f32> {
    fit.pixels
        .iter()
        .map(|p| {
            p.map_or(f32::NAN, |p| {
                (p.fit.params.ny - p.fit.params.nx).clamp(-NDIFF_CLAMP, NDIFF_CLAMP) as f32
            })
        })
        .collect()
}

/// The RGB diverging colours of an `n_diff` map (3 bytes a pixel).
pub fn ndiff_rgb(ndiff: &[f32]) -> Vec<u8> {
    ndiff
        .iter()
        .flat_map(|&d| {
            if d.is_nan() {
                return [0, 0, 0];
            }
            let t = (d as f64 / NDIFF_CLAMP).clamp(-1.0, 1.0);
            let fade = (255.0 * (1.0 - t.abs())).round() as u8;
            if t >= 0.0 {
                [255, fade, fade]
            } else {
                [fade, fade, 255]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ndiff_colours_are_diverging() {
        let c = ndiff_rgb(&[0.0, 200.0, -200.0, f32::NAN, 100.0]);
        assert_eq!(&c[0..3], &[255, 255, 255]);
        assert_eq!(&c[3..6], &[255, 0, 0]);
        assert_eq!(&c[6..9], &[0, 0, 255]);
        assert_eq!(&c[9..12], &[0, 0, 0]);
        assert_eq!(&c[12..15], &[255, 128, 128]);
    }
}
