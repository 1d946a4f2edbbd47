//! The per-surfel Ashikhmin–Shirley fit in the exports (issue 7, part 5): every surfel of the map
//! fitted by [`crate::brdf::surfel::fit_map`] (rule, tangent frames and units in that module's
//! doc), in the canonical order of [`super::surfel_table`], and per class the distribution of each
//! parameter over the fitted surfels labelled with it (the exponents over those with a resolved
//! lobe only) (count, min, quartiles, 10th/90th
//! percentiles, max — nearest-rank, no interpolation — and a 10-bin histogram; linear bins for
//! R_s, R_d, the residual and the repeatability, bins even in `ln(1 + n)` for the exponents).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::table::SurfelRow;
use crate::brdf::surfel::{fit_map, principal_axes, LightScale, SurfelBrdf, SurfelFitOptions};
use crate::map::SurfelMap;

/// How the map is fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct BrdfSettings {
    /// The light intensity scale (sets `options.light_intensity`).
    pub scale: LightScale,
    /// Reference direction of `s_x` (root frame); `None`: the map's principal axes.
    pub tangent_axis: Option<[f64; 3]>,
    /// The fit (its `light_intensity` is replaced by `scale`).
    pub options: SurfelFitOptions,
}

impl Default for BrdfSettings {
    fn default() -> Self {
        BrdfSettings {
            scale: LightScale::unit(),
            tangent_axis: None,
            options: SurfelFitOptions::default(),
        }
    }
}

/// The fit of every surfel of a map, aligned with its surfel table.
#[derive(Debug, Clone, PartialEq)]
pub struct MapBrdf {
    /// One result per row of [`super::surfel_table`] (same order).
    pub fits: Vec<SurfelBrdf>,
    /// The light scale used.
    pub scale: LightScale,
    /// The two reference directions of the tangent frames, root frame.
    pub axes: [[f64; 3]; 2],
    /// The fit options used.
    pub options: SurfelFitOptions,
}

impl MapBrdf {
    /// Fit every surfel of `map` (in parallel).
    pub fn fit(map: &SurfelMap, settings: &BrdfSettings) -> Self {
        let axes = match settings.tangent_axis {
            Some(a) => {
                let a = Vector3::from(a).normalize();
                let other = if a.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                [a, (other - a * a.dot(&other)).normalize()]
            }
            None => principal_axes(map),
        };
        let mut options = settings.options;
        options.light_intensity = settings.scale.intensity;
        let by_surfel = fit_map(map, &axes, &options);
        let fits = map
            .sorted_indices()
            .into_iter()
            .map(|i| by_surfel[i])
            .collect();
        MapBrdf {
            fits,
            scale: settings.scale.clone(),
            axes: axes.map(|a| [a.x, a.y, a.z]),
            options,
        }
    }

    /// Number of fitted surfels.
    pub fn fitted(&self) -> usize {
        self.fits.iter().filter(|f| f.fit.is_some()).count()
    }

    /// Header comment lines for the PLY file (without `comment `).
    pub fn ply_comments(&self) -> Vec<String> {
        let clean = |s: &str| s.replace(['\n', '\r'], " ");
        let [a, b] = self.axes;
        vec![
            format!(
                "brdf ashikhmin_shirley channel {:?} light_intensity {} min_samples {} \
                 min_spread_deg {} tangent_axes {} {} {} / {} {} {}",
                self.options.channel,
                self.scale.intensity,
                self.options.fit.min_samples,
                self.options.min_spread_deg,
                a[0],
                a[1],
                a[2],
                b[0],
                b[1],
                b[2]
            ),
            format!("brdf light_intensity_source {}", clean(&self.scale.source)),
        ]
    }
}

/// Names of the distributed parameters, in report order.
pub const PARAMETERS: [&str; 6] = ["R_s", "R_d", "n_x", "n_y", "residual", "repeatability"];

fn values_of(f: &SurfelBrdf) -> Option<[f64; 6]> {
    f.fit.map(|b| {
        [
            b.params.rs,
            b.params.rd,
            b.params.nx,
            b.params.ny,
            b.rms_error,
            b.repeatability,
        ]
    })
}

/// A histogram: `counts[i]` values in `[edges[i], edges[i+1])` (the last bin closed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// `linear`, or `log1p` (edges even in `ln(1 + x)`).
    pub scale: String,
    /// Bin edges (`counts.len() + 1` values).
    pub edges: Vec<f64>,
    /// Values per bin.
    pub counts: Vec<usize>,
}

/// The distribution of one parameter over the fitted surfels of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterDistribution {
    /// Parameter name (one of [`PARAMETERS`]).
    pub parameter: String,
    /// Number of values.
    pub count: usize,
    /// Smallest value.
    pub min: f64,
    /// 10th percentile.
    pub p10: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest value.
    pub max: f64,
    /// 10-bin histogram from `min` to `max`.
    pub histogram: Histogram,
}

/// Nearest-rank percentile `q` ∈ [0, 1] of sorted, non-empty `v`.
pub fn percentile(v: &[f64], q: f64) -> f64 {
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

const BINS: usize = 10;

/// A monotone map of values onto the histogram axis.
type Warp = fn(f64) -> f64;

impl ParameterDistribution {
    /// The distribution of the finite values of `values`; `None` when there are none.
    pub fn of(parameter: &str, values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_unstable_by(f64::total_cmp);
        let (min, max) = (v[0], v[v.len() - 1]);
        let log = parameter.starts_with("n_");
        let (fwd, inv): (Warp, Warp) = if log {
            (|x: f64| x.max(0.0).ln_1p(), |u: f64| u.exp_m1())
        } else {
            (|x| x, |u| u)
        };
        let (a, b) = (fwd(min), fwd(max));
        let width = (b - a) / BINS as f64;
        let edges: Vec<f64> = (0..=BINS)
            .map(|i| {
                if i == BINS {
                    max
                } else if i == 0 {
                    min
                } else {
                    inv(a + width * i as f64)
                }
            })
            .collect();
        let mut counts = vec![0usize; BINS];
        for &x in &v {
            let bin = if width > 0.0 {
                (((fwd(x) - a) / width) as usize).min(BINS - 1)
            } else {
                0
            };
            counts[bin] += 1;
        }
        Some(ParameterDistribution {
            parameter: parameter.to_string(),
            count: v.len(),
            min,
            p10: percentile(&v, 0.1),
            q1: percentile(&v, 0.25),
            median: percentile(&v, 0.5),
            q3: percentile(&v, 0.75),
            p90: percentile(&v, 0.9),
            max,
            histogram: Histogram {
                scale: if log { "log1p" } else { "linear" }.into(),
                edges,
                counts,
            },
        })
    }
}

/// One class's fitted parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassBrdf {
    /// Class name.
    pub class: String,
    /// Surfels labelled with the class.
    pub surfels: usize,
    /// Of those, the fitted ones.
    pub fitted: usize,
    /// Of those, the ones with a resolved specular lobe (the exponents are over these only).
    pub lobes: usize,
    /// Distribution per parameter (empty when none is fitted).
    pub parameters: Vec<ParameterDistribution>,
}

impl ClassBrdf {
    /// The distribution of `parameter`, if any surfel is fitted.
    pub fn parameter(&self, parameter: &str) -> Option<&ParameterDistribution> {
        self.parameters.iter().find(|p| p.parameter == parameter)
    }
}

/// The fit section of the export report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BrdfReport {
    /// `ashikhmin_shirley` (paper 2, section 2.1).
    pub model: String,
    /// Light intensity at 1 m used (sample units).
    pub light_intensity: f64,
    /// Where it came from.
    pub light_intensity_source: String,
    /// Channel fitted.
    pub channel: String,
    /// Reference directions of `s_x`, root frame.
    pub tangent_axes: [[f64; 3]; 2],
    /// Least usable samples of a fitted surfel.
    pub min_samples: usize,
    /// Least half-vector spread of a fitted surfel, degrees.
    pub min_spread_deg: f64,
    /// Surfels in the map.
    pub surfels: usize,
    /// Fitted surfels.
    pub fitted: usize,
    /// Fitted surfels with a resolved specular lobe.
    pub lobes: usize,
    /// Per class in the map's class order (class = max-posterior label).
    pub classes: Vec<ClassBrdf>,
}

impl BrdfReport {
    /// The report of `brdf`, whose fits are aligned with `rows`; `classes` are the map's.
    pub fn new(brdf: &MapBrdf, rows: &[SurfelRow], classes: &[String]) -> Self {
        let k = classes.len();
        let mut values: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); PARAMETERS.len()]; k];
        let mut surfels = vec![0usize; k];
        let mut lobes = vec![0usize; k];
        for (r, f) in rows.iter().zip(&brdf.fits) {
            let c = r.label as usize;
            if c >= k {
                continue;
            }
            surfels[c] += 1;
            lobes[c] += f.lobe as usize;
            if let Some(v) = values_of(f) {
                for (j, x) in v.into_iter().enumerate() {
                    values[c][j].push(x);
                }
            }
        }
        let classes = (0..k)
            .map(|c| ClassBrdf {
                class: classes[c].clone(),
                surfels: surfels[c],
                fitted: values[c][0].len(),
                lobes: lobes[c],
                parameters: PARAMETERS
                    .iter()
                    .zip(&values[c])
                    .filter_map(|(p, v)| ParameterDistribution::of(p, v))
                    .collect(),
            })
            .collect();
        BrdfReport {
            model: "ashikhmin_shirley".into(),
            light_intensity: brdf.scale.intensity,
            light_intensity_source: brdf.scale.source.clone(),
            channel: format!("{:?}", brdf.options.channel).to_lowercase(),
            tangent_axes: brdf.axes,
            min_samples: brdf.options.fit.min_samples,
            min_spread_deg: brdf.options.min_spread_deg,
            surfels: rows.len(),
            fitted: brdf.fitted(),
            lobes: brdf.fits.iter().filter(|f| f.lobe).count(),
            classes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distribution_hand_computed() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        let d = ParameterDistribution::of("R_d", &v).unwrap();
        assert_eq!(
            (d.count, d.min, d.p10, d.q1, d.median, d.q3, d.p90, d.max),
            (20, 1.0, 2.0, 5.0, 10.0, 15.0, 18.0, 20.0)
        );
        assert_eq!(d.histogram.counts, vec![2; 10]);
        assert_eq!(d.histogram.edges.len(), 11);
        assert!((d.histogram.edges[1] - 2.9).abs() < 1e-12);
        // exponents: bins even in ln(1 + n)
        let n = [0.0, 9.0, 99.0, 999.0, f64::NAN];
        let d = ParameterDistribution::of("n_x", &n).unwrap();
        assert_eq!(d.count, 4);
        assert_eq!(d.histogram.scale, "log1p");
        assert_eq!(d.histogram.counts.iter().sum::<usize>(), 4);
        assert!((d.histogram.edges[5] - (1000f64.ln() / 2.0).exp_m1()).abs() < 1e-9);
        assert!(ParameterDistribution::of("R_s", &[f64::NAN]).is_none());
        // one value: all in the first bin
        let d = ParameterDistribution::of("R_s", &[0.3, 0.3]).unwrap();
        assert_eq!(d.histogram.counts[0], 2);
    }
}
