//! Fast per-pixel posteriors: a lazily filled lookup grid over the (scaled) 2–3-D feature space.
//! The space is cut into cubes of edge `h`. When a cube is filled, the exact posteriors
//! ([`super::exact`]) are computed at its 2^D corners and at check points inside (the centre and
//! the 2^D octant centres). A cube is used for multilinear interpolation of the posterior vector
//! only if (a) the interpolation agrees with the exact posteriors at every check point to
//! `check_tolerance` in every class and (b) LIBSVM's coupling took the same number of iterations
//! at all those points (its stopping rule makes the exact posterior jump by up to ~6e-4 where
//! that count changes); otherwise the cube is split into 2^D cubes of half the edge (when many
//! pixels fall into it, down to 5 levels) or all its pixels are evaluated exactly. The check is
//! an estimate of the cube's worst error, not a proof: the largest deviation from the exact
//! posteriors is measured on real frames (`tests/posterior_lookup.rs`, `benches/README.md`).
//! Interpolated posteriors are convex combinations of exact ones, so they still sum to 1. A cube
//! is filled only after 24 pixels (over all frames) have fallen into it, since filling costs about
//! 2^(D+1) + 1 exact evaluations; filled cubes persist across frames (the cache of one model).
//!
//! The cube edge is `κ / √γ` for the RBF kernel (the kernel's length scale) and `κ / max |w|`
//! for the linear kernel (the distance over which a decision value changes by κ).
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::RwLock;

use rayon::prelude::*;

use super::exact::{ExactSvm, MAX_DIMS};
use super::posterior::PosteriorImage;
use crate::features::FeatureImage;

/// splitmix64 finaliser as a hasher for grid keys (std's SipHash is several times slower here).
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = self.0.rotate_left(8) ^ *b as u64;
        }
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = i;
    }
}

type KeyMap<V> = HashMap<u64, V, BuildHasherDefault<KeyHasher>>;

/// Bits per dimension of a packed cube index.
const KEY_BITS: u32 = 20;
const KEY_OFFSET: i64 = 1 << (KEY_BITS - 1);
/// Bit position of the refinement level in a key.
const LEVEL_SHIFT: u32 = 60;
/// Pixel has no defined feature or is finished.
const DONE: u64 = u64::MAX;
/// Largest number of cubes kept; the cache is emptied when it grows beyond.
const MAX_CUBES: usize = 4_000_000;
/// Pixels that must have fallen into a cube (over all frames) before it is filled: filling
/// costs about 2^D + 2^D + 1 exact evaluations.
const FILL_AFTER_HITS: usize = 24;
/// Deepest refinement level (cube edge / 2^level).
pub const MAX_LEVEL: u32 = 5;

/// Default κ (cube edge in kernel length scales); chosen by measurement (benches/README.md).
pub const DEFAULT_KAPPA: f64 = 0.25;
/// Default per-class tolerance of the centre check.
pub const DEFAULT_CHECK_TOLERANCE: f64 = 1e-4;

/// What one call did (for benchmarks and reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GridStats {
    /// Pixels whose posterior was interpolated.
    pub interpolated: usize,
    /// Pixels evaluated exactly (cube failed the check or feature out of range).
    pub exact: usize,
    /// Cubes filled by this call.
    pub new_cubes: usize,
    /// Of those, cubes that failed the check and are evaluated exactly.
    pub new_exact_cubes: usize,
    /// Of those, cubes that failed the check and were split into 2^D finer cubes.
    pub new_refined_cubes: usize,
    /// Exact evaluations spent on corners and centres.
    pub fill_evaluations: usize,
}

/// A filled cube.
#[derive(Debug, Clone)]
enum Cube {
    /// Interpolate these corner posteriors (2^D × K).
    Interpolate(Box<[f32]>),
    /// Look in the 2^D cubes of the next level.
    Refined,
    /// Evaluate every pixel exactly.
    Exact,
}

/// Exact posterior at a grid corner and the coupling iterations it took.
#[derive(Debug, Clone)]
struct Corner {
    posterior: Box<[f32]>,
    iterations: usize,
}

#[derive(Debug, Default)]
struct Cache {
    cubes: KeyMap<Cube>,
    corners: KeyMap<Corner>,
    /// Pixels seen so far in cubes not filled yet (filling pays off only for busy cubes).
    hits: KeyMap<usize>,
}

/// The lazily filled lookup grid of one model.
#[derive(Debug)]
pub struct LookupGrid {
    dims: usize,
    classes: usize,
    edge: f64,
    check_tolerance: f64,
    cache: RwLock<Cache>,
}

/// Where a pixel's walk down the levels ended.
enum Walk<'a> {
    Interpolate(&'a [f32], [f64; MAX_DIMS]),
    Exact,
    Missing(u64),
}

impl LookupGrid {
    /// A grid for `exact` with cube edge κ × the kernel length scale.
    pub fn new(exact: &ExactSvm, kappa: f64, check_tolerance: f64) -> Self {
        let edge = match exact.gamma() {
            Some(g) if g > 0.0 => kappa / g.sqrt(),
            _ => kappa / exact.linear_weight_norm().max(1e-12),
        };
        LookupGrid {
            dims: exact.dims(),
            classes: exact.classes(),
            edge,
            check_tolerance,
            cache: RwLock::new(Cache::default()),
        }
    }

    /// Cube edge at level 0, in scaled feature units.
    pub fn edge(&self) -> f64 {
        self.edge
    }

    /// Number of cubes filled so far (all levels).
    pub fn cube_count(&self) -> usize {
        self.cache.read().map_or(0, |c| c.cubes.len())
    }

    /// Key of the cube at `level` containing `x` and the position inside it (0..1 per axis);
    /// `None` outside the packable range.
    fn key(&self, x: &[f64; MAX_DIMS], level: u32) -> Option<(u64, [f64; MAX_DIMS])> {
        let edge = self.edge / (1u64 << level) as f64;
        let mut key = (level as u64) << LEVEL_SHIFT;
        let mut t = [0.0; MAX_DIMS];
        for d in 0..self.dims {
            let s = x[d] / edge;
            if !s.is_finite() {
                return None;
            }
            let f = s.floor();
            t[d] = s - f;
            let i = f as i64 + KEY_OFFSET;
            if !(0..(1i64 << KEY_BITS)).contains(&i) {
                return None;
            }
            key |= (i as u64) << (KEY_BITS * d as u32);
        }
        Some((key, t))
    }

    fn key_level(key: u64) -> u32 {
        (key >> LEVEL_SHIFT) as u32
    }

    fn key_index(&self, key: u64) -> [i64; MAX_DIMS] {
        let mask = (1u64 << KEY_BITS) - 1;
        let mut idx = [0i64; MAX_DIMS];
        for (d, v) in idx.iter_mut().enumerate().take(self.dims) {
            *v = ((key >> (KEY_BITS * d as u32)) & mask) as i64;
        }
        idx
    }

    fn pack(&self, level: u32, idx: &[i64; MAX_DIMS]) -> u64 {
        let mut key = (level as u64) << LEVEL_SHIFT;
        for (d, v) in idx.iter().enumerate().take(self.dims) {
            key |= ((*v as u64) & ((1u64 << KEY_BITS) - 1)) << (KEY_BITS * d as u32);
        }
        key
    }

    /// Grid point (corner) key → position in scaled feature space.
    fn corner_position(&self, key: u64) -> [f64; MAX_DIMS] {
        let edge = self.edge / (1u64 << Self::key_level(key)) as f64;
        let idx = self.key_index(key);
        let mut x = [0.0; MAX_DIMS];
        for d in 0..self.dims {
            x[d] = (idx[d] - KEY_OFFSET) as f64 * edge;
        }
        x
    }

    /// Key of corner `c` (bit d = +1 along axis d) of cube `key`.
    fn corner_key(&self, key: u64, c: usize) -> u64 {
        let mut idx = self.key_index(key);
        for (d, v) in idx.iter_mut().enumerate().take(self.dims) {
            *v += (c >> d & 1) as i64;
        }
        self.pack(Self::key_level(key), &idx)
    }

    #[inline]
    fn interpolate(&self, corners: &[f32], t: &[f64; MAX_DIMS], out: &mut [f32]) {
        let k = self.classes;
        out.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..(1usize << self.dims) {
            let mut w = 1.0f64;
            for (d, td) in t.iter().enumerate().take(self.dims) {
                w *= if c >> d & 1 == 1 { *td } else { 1.0 - td };
            }
            let w = w as f32;
            for (o, v) in out.iter_mut().zip(&corners[c * k..(c + 1) * k]) {
                *o += w * v;
            }
        }
    }

    #[inline]
    fn walk<'a>(&self, cubes: &'a KeyMap<Cube>, x: &[f64; MAX_DIMS]) -> Walk<'a> {
        for level in 0..=MAX_LEVEL {
            let Some((key, t)) = self.key(x, level) else {
                return Walk::Exact;
            };
            match cubes.get(&key) {
                None => return Walk::Missing(key),
                Some(Cube::Exact) => return Walk::Exact,
                Some(Cube::Interpolate(c)) => return Walk::Interpolate(c, t),
                Some(Cube::Refined) => {}
            }
        }
        Walk::Exact
    }

    /// Posteriors of every pixel of `features` (NaN where a feature is undefined).
    pub fn posteriors(
        &self,
        exact: &ExactSvm,
        features: &FeatureImage,
    ) -> (PosteriorImage, GridStats) {
        let k = self.classes;
        let n = features.width * features.height;
        let mut post = PosteriorImage::unclassified(features.width, features.height, k);
        // u64::MAX - 1 marks "not visited yet"
        let mut pending = vec![DONE - 1; n];
        let mut stats = GridStats::default();
        // cubes whose pixels this call evaluates exactly because too few pixels have hit them
        let mut deferred: KeyMap<()> = KeyMap::default();
        for _round in 0..=MAX_LEVEL + 2 {
            let counts: (usize, usize) = {
                let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
                let cubes = &cache.cubes;
                let deferred = &deferred;
                post.data
                    .par_chunks_mut(k)
                    .zip(pending.par_iter_mut())
                    .enumerate()
                    .filter(|(_, (_, p))| **p != DONE)
                    .map_init(
                        || (exact.scratch(), vec![0.0f64; k]),
                        |(scratch, p), (i, (out, pend))| {
                            let raw = features.pixel(i);
                            if !raw.iter().all(|v| v.is_finite()) {
                                *pend = DONE;
                                return (0, 0);
                            }
                            let x = exact.scale(raw);
                            match self.walk(cubes, &x) {
                                Walk::Interpolate(c, t) => {
                                    self.interpolate(c, &t, out);
                                    *pend = DONE;
                                    (1, 0)
                                }
                                Walk::Exact => {
                                    exact.posterior_scaled(&x, scratch, p);
                                    for (o, v) in out.iter_mut().zip(p.iter()) {
                                        *o = *v as f32;
                                    }
                                    *pend = DONE;
                                    (0, 1)
                                }
                                Walk::Missing(key) if deferred.contains_key(&key) => {
                                    exact.posterior_scaled(&x, scratch, p);
                                    for (o, v) in out.iter_mut().zip(p.iter()) {
                                        *o = *v as f32;
                                    }
                                    *pend = DONE;
                                    (0, 1)
                                }
                                Walk::Missing(key) => {
                                    *pend = key;
                                    (0, 0)
                                }
                            }
                        },
                    )
                    .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
            };
            stats.interpolated += counts.0;
            stats.exact += counts.1;
            let mut missing: Vec<u64> = pending
                .iter()
                .copied()
                .filter(|&key| key < DONE - 1)
                .collect();
            if missing.is_empty() {
                break;
            }
            missing.par_sort_unstable();
            // run lengths = pixels per missing cube
            let mut keys = Vec::new();
            let mut pixels = Vec::new();
            for key in missing {
                if keys.last() == Some(&key) {
                    *pixels.last_mut().unwrap_or(&mut 0) += 1;
                } else {
                    keys.push(key);
                    pixels.push(1usize);
                }
            }
            // fill a cube only once enough pixels (this call and earlier ones) have hit it
            let (mut fill_keys, mut fill_pixels) = (Vec::new(), Vec::new());
            {
                let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
                for (key, n) in keys.into_iter().zip(pixels) {
                    let seen = cache.hits.entry(key).or_insert(0);
                    *seen += n;
                    if *seen >= FILL_AFTER_HITS {
                        let total = *seen;
                        cache.hits.remove(&key);
                        fill_keys.push(key);
                        fill_pixels.push(total);
                    } else {
                        deferred.insert(key, ());
                    }
                }
            }
            if !fill_keys.is_empty() {
                self.fill(exact, &fill_keys, &fill_pixels, &mut stats);
            }
        }
        (post, stats)
    }

    /// Fill the cubes `keys` (with `pixels[i]` pixels waiting in cube i): exact corners (cached)
    /// and centre, the check, and the decision interpolate / refine / exact.
    fn fill(&self, exact: &ExactSvm, keys: &[u64], pixels: &[usize], stats: &mut GridStats) {
        let k = self.classes;
        let corners = 1usize << self.dims;
        // corners not cached yet
        let mut need: Vec<u64> = {
            let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
            keys.iter()
                .flat_map(|&key| (0..corners).map(move |c| (key, c)))
                .map(|(key, c)| self.corner_key(key, c))
                .filter(|ck| !cache.corners.contains_key(ck))
                .collect()
        };
        need.par_sort_unstable();
        need.dedup();
        let evaluated: Vec<Corner> = need
            .par_iter()
            .map_init(
                || (exact.scratch(), vec![0.0f64; k]),
                |(scratch, p), &ck| {
                    let x = self.corner_position(ck);
                    let iterations = exact.posterior_scaled(&x, scratch, p);
                    Corner {
                        posterior: p.iter().map(|v| *v as f32).collect(),
                        iterations,
                    }
                },
            )
            .collect();
        stats.fill_evaluations += need.len() + keys.len() * (corners + 1);
        let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
        if cache.cubes.len() + keys.len() > MAX_CUBES {
            cache.cubes.clear();
            cache.corners.clear();
        }
        for (ck, c) in need.into_iter().zip(evaluated) {
            cache.corners.insert(ck, c);
        }
        drop(cache);
        let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
        let decided: Vec<Cube> = keys
            .par_iter()
            .zip(pixels.par_iter())
            .map_init(
                || (exact.scratch(), vec![0.0f64; k], vec![0f32; k]),
                |(scratch, p, interp), (&key, &n)| {
                    let mut values = vec![0f32; corners * k].into_boxed_slice();
                    let mut iters = None;
                    let mut same_iters = true;
                    for c in 0..corners {
                        let Some(corner) = cache.corners.get(&self.corner_key(key, c)) else {
                            return Cube::Exact;
                        };
                        same_iters &= *iters.get_or_insert(corner.iterations) == corner.iterations;
                        values[c * k..(c + 1) * k].copy_from_slice(&corner.posterior);
                    }
                    let origin = self.corner_position(self.corner_key(key, 0));
                    let edge = self.edge / (1u64 << Self::key_level(key)) as f64;
                    // check at the centre and at the 2^D octant centres (t = 1/4 or 3/4 per axis)
                    let mut err = 0.0f64;
                    for probe in 0..=corners {
                        let mut t = [0.5; MAX_DIMS];
                        if probe < corners {
                            for (d, td) in t.iter_mut().enumerate().take(self.dims) {
                                *td = if probe >> d & 1 == 1 { 0.75 } else { 0.25 };
                            }
                        }
                        let mut x = origin;
                        for d in 0..self.dims {
                            x[d] += t[d] * edge;
                        }
                        let it = exact.posterior_scaled(&x, scratch, p);
                        same_iters &= iters == Some(it);
                        self.interpolate(&values, &t, interp);
                        for (a, b) in interp.iter().zip(p.iter()) {
                            err = err.max((*a as f64 - b).abs());
                        }
                    }
                    if same_iters && err <= self.check_tolerance {
                        Cube::Interpolate(values)
                    } else if Self::key_level(key) < MAX_LEVEL && n > 2 * FILL_AFTER_HITS {
                        // splitting pays off only when more pixels wait than the next level costs
                        Cube::Refined
                    } else {
                        Cube::Exact
                    }
                },
            )
            .collect();
        drop(cache);
        stats.new_cubes += keys.len();
        stats.new_exact_cubes += decided.iter().filter(|c| matches!(c, Cube::Exact)).count();
        stats.new_refined_cubes += decided
            .iter()
            .filter(|c| matches!(c, Cube::Refined))
            .count();
        let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
        for (key, cube) in keys.iter().zip(decided) {
            cache.cubes.insert(*key, cube);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{
        max_posterior_deviation, train, Classifier, PredictionMode, TrainOptions, TrainingSet,
    };
    use crate::features::{FeatureImage, FeatureKind};

    /// Deterministic pseudo-random numbers in [0, 1).
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    fn blobs() -> (TrainingSet, Vec<[f64; 3]>) {
        let centres = vec![
            [0.3, 0.35, 0.6],
            [0.55, 0.4, 0.25],
            [0.5, 0.3, 0.15],
            [0.4, 0.4, 0.4],
        ];
        let mut set = TrainingSet::new(3);
        let mut s = 7u64;
        for i in 0..400 {
            let c = i % 4;
            let x: Vec<f64> = (0..3)
                .map(|d| centres[c][d] + 0.06 * (lcg(&mut s) - 0.5))
                .collect();
            set.push(&x, c);
        }
        (set, centres)
    }

    #[test]
    fn grid_matches_exact_within_1e_3_and_sums_to_one() {
        for spread in [0.06, 0.3] {
            check_grid(spread);
        }
    }

    #[allow(non_snake_case)]
    fn check_grid(SPREAD: f64) {
        let (set, centres) = blobs();
        let classes: Vec<String> = ["painted", "timber", "rusted", "blasted"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let opts = TrainOptions {
            c: Some(8.0),
            gamma: Some(30.0),
            ..Default::default()
        };
        let model = train(&set, FeatureKind::Kd, &classes, &opts).unwrap();
        let clf = Classifier::new(model);
        // an image of noisy blob samples plus a few undefined pixels
        let (w, h) = (320, 240);
        let mut img = FeatureImage::nan(w, h, 3);
        let mut s = 99u64;
        for i in 0..w * h {
            if i % 97 == 0 {
                continue;
            }
            let c = (i / w) * 4 / h;
            for d in 0..3 {
                img.data[i * 3 + d] = (centres[c][d] + SPREAD * (lcg(&mut s) - 0.5)) as f32;
            }
        }
        let (exact, _) = clf.posteriors_with(&img, PredictionMode::Exact).unwrap();
        let (fast, stats) = clf.posteriors_with(&img, PredictionMode::Lookup).unwrap();
        let stats = stats.unwrap();
        let (dev, mismatch) = max_posterior_deviation(&exact, &fast);
        assert_eq!(mismatch, 0);
        eprintln!("max deviation {dev:.2e} {stats:?}");
        assert!(dev <= 1e-3, "max deviation {dev} ({stats:?})");
        // Cubes hit by too few pixels are deferred (evaluated exactly) and filled on a later
        // call once enough pixels have hit them; every pass stays within the bound, and once no
        // new cube is filled a further pass comes from the cache with the same numbers.
        let mut last = fast.clone();
        let mut settled = false;
        for _pass in 0..8 {
            let (again, s) = clf.posteriors_with(&img, PredictionMode::Lookup).unwrap();
            let (d, m) = max_posterior_deviation(&exact, &again);
            assert_eq!(m, 0);
            assert!(d <= 1e-3, "max deviation {d} on a later pass");
            let filled = s.unwrap().new_cubes;
            if filled == 0 {
                assert_eq!(max_posterior_deviation(&last, &again).0, 0.0);
                settled = true;
                break;
            }
            last = again;
        }
        assert!(
            settled,
            "the lookup cache kept filling cubes after 8 passes"
        );
        for i in 0..w * h {
            match fast.get(i) {
                Some(p) => {
                    let sum: f32 = p.iter().sum();
                    assert!((sum - 1.0).abs() < 1e-5, "pixel {i} sums to {sum}");
                }
                None => assert!(i % 97 == 0),
            }
        }
    }
}
