//! Per surface type, the distribution of each fitted reflectance parameter over the surfels that
//! have one (mean K_d per channel of paper 1, eq. 10; Ashikhmin–Shirley R_s, R_d, n_x, n_y of
//! paper 2 when fitted): count, median and the 10th–90th percentile range. Percentiles are the
//! nearest-rank values of the sorted samples (no interpolation).

use super::data::{DisplayPoints, ReflectanceStats};

/// Nearest-rank percentile `q` in [0, 1] of sorted `v` (non-empty).
fn percentile(v: &[f32], q: f64) -> f64 {
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1] as f64
}

/// The distribution of every reflectance parameter of `points`, per class (class names in
/// class-index order); classes with no fitted surfel are left out.
pub fn reflectance_summary(
    points: &DisplayPoints,
    class_names: &[String],
) -> Vec<ReflectanceStats> {
    let m = points.reflectance_names.len();
    let mut out = Vec::new();
    if m == 0 {
        return out;
    }
    for (c, name) in class_names.iter().enumerate() {
        for (j, param) in points.reflectance_names.iter().enumerate() {
            let mut v: Vec<f32> = (0..points.len())
                .filter(|&i| points.class[i] as usize == c)
                .map(|i| points.reflectance[i * m + j])
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                continue;
            }
            v.sort_unstable_by(f32::total_cmp);
            out.push(ReflectanceStats {
                class: name.clone(),
                parameter: param.clone(),
                fitted: v.len(),
                median: percentile(&v, 0.5),
                p10: percentile(&v, 0.1),
                p90: percentile(&v, 0.9),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::data::DisplayPoint;

    #[test]
    fn nearest_rank_percentiles_per_class() {
        let mut pts = DisplayPoints::new(2, vec!["R_d".into()]);
        for i in 1..=10 {
            pts.push(&DisplayPoint {
                position_m: [0.0; 3],
                normal: [0.0, 0.0, 1.0],
                class: 0,
                confidence: 0.9,
                posteriors: vec![0.9, 0.1],
                observations: 1,
                reflectance: Some(vec![i as f32]),
            })
            .unwrap();
        }
        // a class-1 surfel without a fit: class 1 is left out
        pts.push(&DisplayPoint {
            position_m: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
            class: 1,
            confidence: 0.9,
            posteriors: vec![0.1, 0.9],
            observations: 1,
            reflectance: None,
        })
        .unwrap();
        let s = reflectance_summary(&pts, &["painted".into(), "timber".into()]);
        assert_eq!(s.len(), 1);
        assert_eq!(
            (s[0].fitted, s[0].median, s[0].p10, s[0].p90),
            (10, 5.0, 1.0, 9.0)
        );
    }
}
