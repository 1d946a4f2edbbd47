//! Counter-based pseudo-random numbers for the simulator: every draw is a pure hash of
//! (seed, pixel index, stream), so a render is bit-identical for the same seed whatever the thread
//! schedule (SplitMix64 finaliser, Steele et al. 2014; Gaussian draws by Box–Muller).

/// SplitMix64 finaliser: a bijective 64-bit mix with good avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of three words.
#[inline]
pub fn hash3(a: u64, b: u64, c: u64) -> u64 {
    mix64(mix64(mix64(a) ^ b) ^ c)
}

/// A uniform number in [0, 1) from a hash (53 random bits).
#[inline]
pub fn unit_f64(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The random draws of one pixel: independent streams keyed by (seed, pixel, stream).
#[derive(Debug, Clone, Copy)]
pub struct PixelRng {
    key: u64,
}

impl PixelRng {
    /// The generator of pixel `index` for render `seed`.
    #[inline]
    pub fn new(seed: u64, index: u64) -> Self {
        PixelRng {
            key: hash3(seed, index, 0x5EED),
        }
    }

    /// Uniform in [0, 1) for draw `stream`.
    #[inline]
    pub fn uniform(&self, stream: u64) -> f64 {
        unit_f64(mix64(self.key ^ mix64(stream)))
    }

    /// Standard normal for draw `stream` (Box–Muller on two uniforms).
    #[inline]
    pub fn gaussian(&self, stream: u64) -> f64 {
        let u1 = self.uniform(2 * stream + 1000).max(1e-300);
        let u2 = self.uniform(2 * stream + 1001);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_moments() {
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|i| PixelRng::new(3, i).gaussian(0)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }

    #[test]
    fn uniform_in_range_and_deterministic() {
        for i in 0..1000 {
            let r = PixelRng::new(9, i);
            let u = r.uniform(4);
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u, PixelRng::new(9, i).uniform(4));
        }
        assert_ne!(
            PixelRng::new(1, 5).uniform(0),
            PixelRng::new(2, 5).uniform(0)
        );
    }
}
