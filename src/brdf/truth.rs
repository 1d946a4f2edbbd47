//! Comparison of a stack fit with the truth written by the stack simulator
//! ([`crate::sim::stack`]): angular normal error, per-region relative errors of `R_s, R_d, n_x,
//! n_y` (medians and 90th percentiles over the region's fitted pixels) and the adjusted Rand
//! index of the K-means classes against the simulated regions.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::classes::{ClassMap, NO_CLASS};
use super::image_fit::StackFit;
use super::kmeans::adjusted_rand_index;
use crate::error::{Error, Result};

/// Region value of pixels without a sample in the truth.
const NO_REGION: u8 = 255;

/// The simulator's truth of a stack.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// `[R_s, R_d, n_x, n_y]` per pixel (NaN off the sample).
    pub params: Vec<[f32; 4]>,
    /// Normal per pixel (NaN off the sample).
    pub normals: Vec<[f32; 3]>,
    /// Region per pixel (255 off the sample).
    pub regions: Vec<u8>,
}

fn read_hw(path: &Path, channels: usize) -> Result<(usize, usize, Vec<f32>)> {
    let a = crate::npy::read(path)?;
    if a.shape.len() != 3 || a.shape[2] != channels {
        return Err(Error::invalid_file(
            path,
            format!("expected an H×W×{channels} array, got shape {:?}", a.shape),
        ));
    }
    Ok((a.shape[0], a.shape[1], a.data))
}

/// Read `truth_params.npy`, `truth_normals.npy` and `truth_regions.png` from `dir`.
pub fn read_truth(dir: &Path) -> Result<Truth> {
    let (h, w, p) = read_hw(&dir.join("truth_params.npy"), 4)?;
    let npath = dir.join("truth_normals.npy");
    let (h2, w2, n) = read_hw(&npath, 3)?;
    if (h2, w2) != (h, w) {
        return Err(Error::invalid_file(
            npath,
            "size differs from truth_params.npy",
        ));
    }
    let rpath = dir.join("truth_regions.png");
    let img = image::open(&rpath)
        .map_err(|e| Error::invalid_file(&rpath, format!("cannot read region map: {e}")))?;
    if img.color() != image::ColorType::L8
        || (img.width() as usize, img.height() as usize) != (w, h)
    {
        return Err(Error::invalid_file(
            &rpath,
            format!("region map must be 8-bit grey {w}x{h}"),
        ));
    }
    Ok(Truth {
        width: w,
        height: h,
        params: p
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
        normals: n.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        regions: img.into_luma8().into_raw(),
    })
}

/// Median and 90th percentile of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
}

/// Median and 90th percentile of `v` (NaN for an empty set).
pub fn spread(v: &mut [f64]) -> Spread {
    if v.is_empty() {
        return Spread {
            median: f64::NAN,
            p90: f64::NAN,
        };
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    Spread {
        median: q(0.5),
        p90: q(0.9),
    }
}

/// Accuracy of one simulated region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionAccuracy {
    /// Region index.
    pub region: usize,
    /// True parameters `[R_s, R_d, n_x, n_y]`.
    pub truth: [f64; 4],
    /// Fitted pixels of the region.
    pub pixels: usize,
    /// Relative error |fit − truth| / truth of R_s.
    pub rs_rel_error: Spread,
    /// Relative error of R_d.
    pub rd_rel_error: Spread,
    /// Relative error of n_x.
    pub nx_rel_error: Spread,
    /// Relative error of n_y.
    pub ny_rel_error: Spread,
}

/// The comparison with the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthComparison {
    /// Pixels fitted that have a truth.
    pub pixels_compared: usize,
    /// Angle between fitted and true normals, degrees.
    pub normal_error_deg: Spread,
    /// Per region.
    pub regions: Vec<RegionAccuracy>,
    /// Adjusted Rand index of the classes against the regions (over pixels with both).
    pub adjusted_rand_index: Option<f64>,
}

/// Compare `fit` (and its classes) with `truth`.
pub fn compare(
    fit: &StackFit,
    classes: Option<&ClassMap>,
    truth: &Truth,
) -> Result<TruthComparison> {
    if (fit.width, fit.height) != (truth.width, truth.height) {
        return Err(Error::InvalidInput(format!(
            "truth is {}x{} but the stack is {}x{}",
            truth.width, truth.height, fit.width, fit.height
        )));
    }
    let mut normal_err = Vec::new();
    let n_regions = truth
        .regions
        .iter()
        .filter(|&&r| r != NO_REGION)
        .map(|&r| r as usize + 1)
        .max()
        .unwrap_or(0);
    let mut errs: Vec<[Vec<f64>; 4]> = (0..n_regions).map(|_| Default::default()).collect();
    let mut region_truth = vec![[f64::NAN; 4]; n_regions];
    let (mut la, mut lb) = (Vec::new(), Vec::new());
    let mut compared = 0;
    for (i, p) in fit.pixels.iter().enumerate() {
        let (Some(p), r) = (p, truth.regions[i]) else {
            continue;
        };
        if r == NO_REGION {
            continue;
        }
        compared += 1;
        let tn = truth.normals[i];
        let tn = nalgebra::Vector3::new(tn[0] as f64, tn[1] as f64, tn[2] as f64);
        normal_err.push(p.normal.angle(&tn).to_degrees());
        let tp = truth.params[i].map(|v| v as f64);
        region_truth[r as usize] = tp;
        let fp = [
            p.fit.params.rs,
            p.fit.params.rd,
            p.fit.params.nx,
            p.fit.params.ny,
        ];
        for k in 0..4 {
            errs[r as usize][k].push((fp[k] - tp[k]).abs() / tp[k].abs().max(1e-12));
        }
        if let Some(c) = classes {
            if c.labels[i] != NO_CLASS {
                la.push(c.labels[i] as usize);
                lb.push(r as usize);
            }
        }
    }
    let regions = errs
        .into_iter()
        .enumerate()
        .filter(|(_, e)| !e[0].is_empty())
        .map(|(r, mut e)| RegionAccuracy {
            region: r,
            truth: region_truth[r],
            pixels: e[0].len(),
            rs_rel_error: spread(&mut e[0]),
            rd_rel_error: spread(&mut e[1]),
            nx_rel_error: spread(&mut e[2]),
            ny_rel_error: spread(&mut e[3]),
        })
        .collect();
    Ok(TruthComparison {
        pixels_compared: compared,
        normal_error_deg: spread(&mut normal_err),
        regions,
        adjusted_rand_index: (!la.is_empty()).then(|| adjusted_rand_index(&la, &lb)),
    })
}
