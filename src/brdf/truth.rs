//! Comparison of a stack fit with the truth written by the stack simulator
//! ([`crate::sim::stack`]): angular normal error, per-region relative errors of `R_s, R_d, n_x,
//! n_y` (medians and 90th percentiles over the region's fitted pixels) and the agreement of the
//! K-means classes with the simulated regions over the pixels that have both
//! ([`super::rand_index`]): the adjusted Rand index, the plain Rand index and the share of the
//! pixels in the largest class. When those pixels have a single true region (a stack of one
//! material, `simulate stack --regions 1`) the adjusted Rand index is not reported (`null`, with
//! [`TruthComparison::adjusted_rand_index_reason`] saying why): its formula is then defined but
//! gives exactly 0 for any split into two or more classes and 1 for one class, so it says nothing
//! about how the classes split the material; the Rand index (the fraction of pixel pairs in the
//! same class) and the largest class's share still do, and are 1 for a single class.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::classes::{ClassMap, NO_CLASS};
use super::image_fit::StackFit;
use super::rand_index::PairCounts;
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
    /// Adjusted Rand index of the classes against the regions (over pixels with both); `None`
    /// when there are no such pixels or they have a single region
    /// ([`Self::adjusted_rand_index_reason`]).
    pub adjusted_rand_index: Option<f64>,
    /// Why [`Self::adjusted_rand_index`] is `None` (`None` when it is given).
    #[serde(default)]
    pub adjusted_rand_index_reason: Option<String>,
    /// Rand index of the classes against the regions: the fraction of pairs of pixels (with both)
    /// that are in the same class and the same region, or in different classes and different
    /// regions; for a single region, the fraction of pairs in the same class. `None` when no
    /// pixel has both.
    #[serde(default)]
    pub rand_index: Option<f64>,
    /// Fraction of the pixels with a class and a region that are in the most populous class.
    #[serde(default)]
    pub largest_class_fraction: Option<f64>,
}

/// The adjusted Rand index, or why it is not given, from the pair counts of the classes
/// against the regions (`None`: no pixel has both).
fn adjusted_or_reason(
    classes_given: bool,
    pairs: Option<&PairCounts>,
) -> (Option<f64>, Option<String>) {
    let Some(p) = pairs else {
        let reason = if classes_given {
            "no classified pixel has a region in the truth"
        } else {
            "no classes to compare"
        };
        return (None, Some(reason.into()));
    };
    if p.clusters_b < 2 {
        return (
            None,
            Some(format!(
                "the truth has a single region over the {} classified pixels, which are in {} \
                 class(es): the adjusted Rand index is then 0 for any split into 2 or more classes \
                 and 1 for a single class, whatever the split; see rand_index and \
                 largest_class_fraction",
                p.points, p.clusters_a
            )),
        );
    }
    (Some(p.adjusted_rand_index()), None)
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
    let pairs = (!la.is_empty()).then(|| PairCounts::new(&la, &lb));
    let (adjusted_rand_index, adjusted_rand_index_reason) =
        adjusted_or_reason(classes.is_some(), pairs.as_ref());
    Ok(TruthComparison {
        pixels_compared: compared,
        normal_error_deg: spread(&mut normal_err),
        regions,
        adjusted_rand_index,
        adjusted_rand_index_reason,
        rand_index: pairs.map(|p| p.rand_index()),
        largest_class_fraction: pairs.map(|p| p.largest_a as f64 / p.points as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::ashikhmin_shirley::BrdfParams;
    use crate::brdf::fit::BrdfFit;
    use crate::brdf::point::PointFit;

    const P: [f32; 4] = [0.2, 0.3, 15.0, 45.0];

    /// A 4×2 fit with every pixel fitted at the truth `P`, facing the camera.
    fn fit() -> StackFit {
        let point = PointFit {
            normal: nalgebra::Vector3::new(0.0, 0.0, -1.0),
            albedo: 0.3,
            fit: BrdfFit {
                params: BrdfParams {
                    rs: P[0] as f64,
                    rd: P[1] as f64,
                    nx: P[2] as f64,
                    ny: P[3] as f64,
                },
                rms_error: 0.0,
                repeatability: 1.0,
                samples: 42,
            },
        };
        StackFit {
            width: 4,
            height: 2,
            pixels: vec![Some(point); 8],
            selected: 8,
        }
    }

    fn truth(regions: [u8; 8]) -> Truth {
        Truth {
            width: 4,
            height: 2,
            params: vec![P; 8],
            normals: vec![[0.0, 0.0, -1.0]; 8],
            regions: regions.to_vec(),
        }
    }

    fn classes(labels: [u8; 8]) -> ClassMap {
        ClassMap {
            labels: labels.to_vec(),
            classes: Vec::new(),
        }
    }

    #[test]
    fn single_region_withholds_the_adjusted_index_and_reports_the_split() {
        // Pixel 7 is off the sample, pixel 6 has no class: 6 pixels compared, classes
        // {0,0,0,0,1,2}: pairs in one class C(4,2) = 6 of C(6,2) = 15.
        let t = truth([0, 0, 0, 0, 0, 0, 0, NO_REGION]);
        let c = classes([0, 0, 1, 0, 2, 0, NO_CLASS, 1]);
        let r = compare(&fit(), Some(&c), &t).unwrap();
        assert_eq!(r.pixels_compared, 7);
        assert_eq!(r.adjusted_rand_index, None);
        let reason = r.adjusted_rand_index_reason.unwrap();
        assert!(
            reason.contains("single region over the 6 classified pixels"),
            "{reason}"
        );
        assert!(reason.contains("in 3 class(es)"), "{reason}");
        assert!((r.rand_index.unwrap() - 6.0 / 15.0).abs() < 1e-12);
        assert!((r.largest_class_fraction.unwrap() - 4.0 / 6.0).abs() < 1e-12);

        // One class over one region: the index would be 1, still withheld; the others are 1.
        let r = compare(&fit(), Some(&classes([3; 8])), &t).unwrap();
        assert_eq!(r.adjusted_rand_index, None);
        assert!(r
            .adjusted_rand_index_reason
            .unwrap()
            .contains("in 1 class(es)"));
        assert_eq!(
            (r.rand_index, r.largest_class_fraction),
            (Some(1.0), Some(1.0))
        );
    }

    #[test]
    fn two_regions_give_the_adjusted_index() {
        // Regions {0,0,0,1,1,1} (pixels 6 and 7 off), classes {0,0,1,1,2,2}: ARI 0.8/3.3 as in
        // rand_index's hand-worked case; RI: tp 2, fp 1, fn 4, tn 8 → 10/15.
        let t = truth([0, 0, 0, 1, 1, 1, NO_REGION, NO_REGION]);
        let c = classes([0, 0, 1, 1, 2, 2, 0, 0]);
        let r = compare(&fit(), Some(&c), &t).unwrap();
        assert!((r.adjusted_rand_index.unwrap() - 0.8 / 3.3).abs() < 1e-12);
        assert_eq!(r.adjusted_rand_index_reason, None);
        assert!((r.rand_index.unwrap() - 10.0 / 15.0).abs() < 1e-12);
        assert!((r.largest_class_fraction.unwrap() - 2.0 / 6.0).abs() < 1e-12);
        assert_eq!(r.regions.len(), 2);
        assert_eq!(r.normal_error_deg.median, 0.0);
    }

    #[test]
    fn no_classes_or_no_classified_pixel_say_so() {
        let t = truth([0, 1, 0, 1, 0, 1, 0, 1]);
        let r = compare(&fit(), None, &t).unwrap();
        assert_eq!(
            (
                r.adjusted_rand_index,
                r.rand_index,
                r.largest_class_fraction
            ),
            (None, None, None)
        );
        assert_eq!(
            r.adjusted_rand_index_reason.as_deref(),
            Some("no classes to compare")
        );
        let r = compare(&fit(), Some(&classes([NO_CLASS; 8])), &t).unwrap();
        assert_eq!(r.adjusted_rand_index, None);
        assert_eq!(
            r.adjusted_rand_index_reason.as_deref(),
            Some("no classified pixel has a region in the truth")
        );
    }
}
