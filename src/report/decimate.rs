//! Decimation of a large surfel map for display: a uniform random subset of at most `max` surfels,
//! chosen deterministically (Knuth's selection sampling, Algorithm S, with a fixed-seed SplitMix64
//! stream), so every surfel has the same chance `max / n` and the same map always gives the same
//! page. The subset is then put in a random order (Fisher–Yates), so that every prefix of it is
//! itself a uniform subset: while the user orbits, the viewer draws only a prefix sized to keep the
//! frame rate up, and the whole set when the view is still. Only the 3D view is decimated; the area
//! table is computed from every surfel.

use crate::rng::SplitMix64;

/// Default upper bound on the number of surfels drawn in the 3D view.
pub const DEFAULT_MAX_DISPLAY_POINTS: usize = 200_000;

/// Increasing indices of a uniform random subset of `min(n, max)` of `0..n`.
pub fn display_indices(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let mut rng = SplitMix64::new(0x5u64 << 32 | n as u64);
    let mut out = Vec::with_capacity(max);
    let mut needed = max;
    for i in 0..n {
        if needed == 0 {
            break;
        }
        let remaining = n - i;
        // Select i with probability needed / remaining (Algorithm S): exactly `max` are chosen.
        if (remaining as f64) * rng.uniform() < needed as f64 {
            out.push(i);
            needed -= 1;
        }
    }
    out
}

/// [`display_indices`] in a deterministic random order (every prefix is a uniform subset).
pub fn display_order(n: usize, max: usize) -> Vec<usize> {
    let mut idx = display_indices(n, max);
    let mut rng = SplitMix64::new(0x9e37_79b9 ^ (idx.len() as u64) << 20);
    for i in (1..idx.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        idx.swap(i, j);
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn small_sets_are_kept_whole() {
        assert_eq!(display_indices(5, 10), vec![0, 1, 2, 3, 4]);
        assert_eq!(display_indices(0, 10), Vec::<usize>::new());
    }

    #[test]
    fn subset_is_uniform_over_halves() {
        // 1e6 surfels → 2e5 shown: each half of the index range gets ~1e5 (binomial sd ≈ 200).
        let idx = display_indices(1_000_000, 200_000);
        assert_eq!(idx.len(), 200_000);
        let first_half = idx.iter().filter(|&&i| i < 500_000).count() as f64;
        assert!((first_half - 100_000.0).abs() < 1_500.0, "{first_half}");
    }

    #[test]
    fn display_order_prefixes_are_uniform() {
        let order = display_order(100_000, 20_000);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, display_indices(100_000, 20_000)); // same set, new order
                                                              // the first 2000 of the order cover both halves of the index range evenly
        let low = order[..2000].iter().filter(|&&i| i < 50_000).count() as f64;
        assert!((low - 1000.0).abs() < 120.0, "{low}");
    }

    proptest! {
        #[test]
        fn exact_count_increasing_in_range(n in 0usize..5000, max in 0usize..3000) {
            let idx = display_indices(n, max);
            prop_assert_eq!(idx.len(), n.min(max));
            prop_assert!(idx.windows(2).all(|w| w[0] < w[1]));
            prop_assert!(idx.iter().all(|&i| i < n));
            prop_assert_eq!(display_indices(n, max), idx); // deterministic
        }
    }
}
