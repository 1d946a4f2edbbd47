//! Log-space Bayesian fusion of per-pixel class posteriors (the first paper's future work, §V):
//! the rule that turns one frame's pixels inside one surfel into an additive log-likelihood, and
//! the maths that reads a fused belief back as probabilities and entropy.
//!
//! # The rule
//!
//! A surfel's belief over the K classes is kept as a vector of log-weights `ℓ_k`; the posterior
//! is `P(k) = exp ℓ_k / Σ_j exp ℓ_j` (uniform prior, so a belief with no observation is uniform).
//! Frame `f` adds, for the set `S_f` of its `n` pixels that fall inside the surfel,
//!
//! ```text
//!   Δℓ_k = (n_eff / n) · Σ_{i ∈ S_f} q_i · ln clamp(p_ik, ε, 1 − ε)
//!   n_eff = n / (1 + (n − 1) ρ)                           (design effect of equicorrelated samples)
//!   q_i   = cos θ_i · min(1, (z_ref / z_i)²)              (view quality, 0 beyond θ_max)
//! ```
//!
//! and the frame's observation weight of the surfel is `W_f = (n_eff / n) Σ q_i`.
//!
//! Why each factor:
//! - **Log space**: the product of independent likelihoods is a sum of logs — no underflow after
//!   hundreds of frames, and addition is commutative and associative, so the fused belief is the
//!   same whatever the frame order, and maps of separate runs merge by adding (see `merge`).
//!   Nothing is clamped *after* summing (an OctoMap-style cap on the sum would make the result
//!   depend on the order).
//! - **Clamping** every probability to `[ε, 1 − ε]` (default ε = 0.02) bounds what one pixel can
//!   say: the log-ratio between two classes from one observation is at most `ln((1 − ε)/ε)`
//!   (3.9 for ε = 0.02), so one confidently wrong frame cannot outvote several agreeing frames and
//!   a surfel can never be locked by a posterior of exactly 0.
//! - **Tempering by the correlation of neighbouring pixels**: the pixels of one frame inside one
//!   surfel see the same patch, from the same pose, with the same light and the same classifier
//!   error; they are not `n` independent observations. With an intra-surfel correlation `ρ`
//!   (default 0.5) the variance of their mean equals that of `n_eff = n / (1 + (n − 1)ρ) < 1/ρ`
//!   independent ones (Kish's design effect). So a frame counts as at most `1/ρ` observations of a
//!   surfel however many pixels it has there — a close-up view does not outvote a distant one by
//!   sheer pixel count. `ρ = 1` makes each frame exactly one vote, `ρ = 0` treats pixels as
//!   independent (the naive rule).
//! - **View quality** `q_i`: K_d is `I r² / cos θ` (paper 1, eq. 10), so its error from a normal
//!   error grows like `tan θ`, and the depth noise of a structured-light/ToF camera grows like `z²`;
//!   `q = cos θ · min(1, (z_ref/z)²)` down-weights grazing and distant pixels smoothly (proportional
//!   to the inverse depth standard deviation beyond `z_ref`), and pixels beyond `θ_max` (default
//!   75°) are not used at all. The caller may multiply in its own per-pixel quality (e.g. the
//!   planarity of the PCA normal) through `Observation::pixel_quality`.

use serde::{Deserialize, Serialize};

/// The parameters of the fusion rule (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FusionRule {
    /// Probabilities are clamped to `[ε, 1 − ε]` before the log.
    pub clamp_epsilon: f32,
    /// Correlation ρ ∈ [0, 1] of the pixels of one frame inside one surfel.
    pub neighbour_correlation: f32,
    /// Distance (metres) up to which the range factor of the view quality is 1.
    pub reference_distance_m: f32,
    /// Pixels seen at a larger incidence angle (degrees, view ray vs. normal) are not used.
    pub max_incidence_deg: f32,
}

impl Default for FusionRule {
    fn default() -> Self {
        FusionRule {
            clamp_epsilon: 0.02,
            neighbour_correlation: 0.5,
            reference_distance_m: 0.6,
            max_incidence_deg: 75.0,
        }
    }
}

impl FusionRule {
    /// Check the parameters; the message names the wrong one.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.clamp_epsilon >= f32::MIN_POSITIVE && self.clamp_epsilon < 0.5) {
            return Err(format!(
                "clamp epsilon {} must be in (0, 0.5)",
                self.clamp_epsilon
            ));
        }
        if !(0.0..=1.0).contains(&self.neighbour_correlation) {
            return Err(format!(
                "neighbour correlation {} must be in [0, 1]",
                self.neighbour_correlation
            ));
        }
        if !(self.reference_distance_m.is_finite() && self.reference_distance_m > 0.0) {
            return Err(format!(
                "reference distance {} m must be positive",
                self.reference_distance_m
            ));
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return Err(format!(
                "maximum incidence {}° must be in (0, 90]",
                self.max_incidence_deg
            ));
        }
        Ok(())
    }

    /// `ln clamp(p, ε, 1 − ε)`; a NaN probability counts as the uninformative ε.
    #[inline]
    pub fn clamped_log(&self, p: f32) -> f32 {
        self.clamped_log_f64(p) as f32
    }

    /// [`FusionRule::clamped_log`] in f64 (what integration sums).
    #[inline]
    pub fn clamped_log_f64(&self, p: f32) -> f64 {
        let e = self.clamp_epsilon;
        // `max` returns ε for a NaN p; no branch, so the per-class loop vectorises
        ln_positive(p.max(e).min(1.0 - e))
    }

    /// Effective number of independent observations of `n` correlated pixels.
    #[inline]
    pub fn effective_count(&self, n: usize) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let n = n as f64;
        n / (1.0 + (n - 1.0) * self.neighbour_correlation as f64)
    }

    /// View quality of a pixel seen at `cos_incidence` (view ray vs. normal) and `distance_m`;
    /// 0 when it must not be used.
    #[inline]
    pub fn view_quality(&self, cos_incidence: f32, distance_m: f32) -> f32 {
        self.view_quality_fn()(cos_incidence, distance_m)
    }

    /// [`FusionRule::view_quality`] with the cosine of the incidence limit computed once (for
    /// per-pixel loops).
    #[inline]
    pub fn view_quality_fn(&self) -> impl Fn(f32, f32) -> f32 + Copy {
        let cos_max = self.max_incidence_deg.to_radians().cos().max(1e-6);
        let reference = self.reference_distance_m;
        move |cos_incidence: f32, distance_m: f32| {
            if !(cos_incidence.is_finite() && distance_m.is_finite() && distance_m > 0.0)
                || cos_incidence < cos_max
            {
                return 0.0;
            }
            let r = reference / distance_m;
            cos_incidence.min(1.0) * (r * r).min(1.0)
        }
    }
}

/// Natural logarithm of a positive normal `x`, in f64 (within 2e-11 of `f64::ln`, see the
/// test), branch-free and inlined so that loops over classes vectorise: `x = 2^e m` with
/// `m ∈ [√½, √2)`, `ln m = 2 atanh s = 2 (s + s³/3 + … + s¹¹/11)`, `s = (m − 1)/(m + 1)`,
/// `|s| ≤ 0.172` (the next term is below 2e-11).
#[inline]
pub fn ln_positive(x: f32) -> f64 {
    const LN2: f64 = std::f64::consts::LN_2;
    let bits = x.to_bits() as i32;
    // exponent relative to √½ (bits 0x3F3504F3): m = x / 2^e lands in [√½, √2)
    let e = (bits - 0x3F35_04F3) >> 23;
    let m = f32::from_bits((bits - (e << 23)) as u32) as f64;
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let poly = 1.0
        + s2 * (1.0 / 3.0
            + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0)))));
    e as f64 * LN2 + 2.0 * s * poly
}

/// Turn log-weights into probabilities (a numerically safe softmax) written into `out`.
pub fn probabilities(log_belief: &[f64], out: &mut [f64]) {
    debug_assert_eq!(log_belief.len(), out.len());
    let max = log_belief.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for (o, &l) in out.iter_mut().zip(log_belief) {
        *o = (l - max).exp();
        sum += *o;
    }
    for o in out.iter_mut() {
        *o /= sum;
    }
}

/// Shannon entropy in nats of a probability vector (0 ln 0 = 0).
pub fn entropy_nats(p: &[f64]) -> f64 {
    p.iter().filter(|&&x| x > 0.0).map(|&x| -x * x.ln()).sum()
}

/// Index and value of the largest probability (the first one on ties).
pub fn argmax(p: &[f64]) -> (usize, f64) {
    p.iter()
        .copied()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |best, (k, v)| {
            if v > best.1 {
                (k, v)
            } else {
                best
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_log_bounds_one_observation() {
        let r = FusionRule::default();
        assert!((r.clamped_log(0.0) - 0.02f32.ln()).abs() < 1e-7);
        assert!((r.clamped_log(1.0) - 0.98f32.ln()).abs() < 1e-7);
        assert!((r.clamped_log(0.5) - 0.5f32.ln()).abs() < 1e-7);
        // the largest log-ratio one observation can produce
        let ratio = r.clamped_log(1.0) - r.clamped_log(0.0);
        assert!((ratio - (0.98f32 / 0.02).ln()).abs() < 1e-6);
    }

    #[test]
    fn ln_positive_matches_std() {
        let mut worst = 0f64;
        let mut x = 1e-6f32;
        while x < 4.0 {
            worst = worst.max((ln_positive(x) - (x as f64).ln()).abs());
            x *= 1.000_37;
        }
        for x in [
            0.02f32,
            0.5,
            0.98,
            1.0,
            std::f32::consts::FRAC_1_SQRT_2,
            2.0,
        ] {
            worst = worst.max((ln_positive(x) - (x as f64).ln()).abs());
        }
        assert!(worst < 2e-11, "{worst}");
        let r = FusionRule::default();
        assert_eq!(r.clamped_log_f64(f32::NAN), ln_positive(0.02));
        assert_eq!(r.clamped_log_f64(-1.0), ln_positive(0.02));
    }

    #[test]
    fn effective_count_is_design_effect() {
        let mut r = FusionRule {
            neighbour_correlation: 0.5,
            ..Default::default()
        };
        // n / (1 + (n-1)/2): 1 → 1, 3 → 1.5, 100 → 100/50.5
        assert!((r.effective_count(1) - 1.0).abs() < 1e-12);
        assert!((r.effective_count(3) - 1.5).abs() < 1e-12);
        assert!((r.effective_count(100) - 100.0 / 50.5).abs() < 1e-12);
        assert!(r.effective_count(1_000_000) < 2.0);
        r.neighbour_correlation = 1.0;
        assert!((r.effective_count(57) - 1.0).abs() < 1e-12);
        r.neighbour_correlation = 0.0;
        assert!((r.effective_count(57) - 57.0).abs() < 1e-12);
        assert_eq!(r.effective_count(0), 0.0);
    }

    #[test]
    fn view_quality_falls_with_angle_and_range() {
        let r = FusionRule::default();
        assert!((r.view_quality(1.0, 0.5) - 1.0).abs() < 1e-6);
        assert!((r.view_quality(0.5, 0.6) - 0.5).abs() < 1e-6);
        // at twice the reference distance: a quarter
        assert!((r.view_quality(1.0, 1.2) - 0.25).abs() < 1e-6);
        // beyond 75°: unused
        assert_eq!(r.view_quality(80f32.to_radians().cos(), 0.5), 0.0);
        assert_eq!(r.view_quality(f32::NAN, 0.5), 0.0);
    }

    #[test]
    fn probabilities_sum_to_one_and_survive_huge_logs() {
        let mut p = [0.0; 3];
        probabilities(&[-1e6, -1e6 + 2f64.ln(), -1e6], &mut p);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((p[1] - 0.5).abs() < 1e-9 && (p[0] - 0.25).abs() < 1e-9);
        assert!((entropy_nats(&[0.5, 0.5]) - 2f64.ln()).abs() < 1e-12);
        assert_eq!(entropy_nats(&[1.0, 0.0]), 0.0);
        assert_eq!(argmax(&p), (1, p[1]));
    }

    #[test]
    fn rule_validation_names_parameter() {
        let r = FusionRule {
            clamp_epsilon: 0.0,
            ..Default::default()
        };
        assert!(r.validate().unwrap_err().contains("epsilon"));
        assert!(FusionRule::default().validate().is_ok());
    }
}
