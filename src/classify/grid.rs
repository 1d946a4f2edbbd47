//! Fast per-pixel posteriors: a lazily filled, adaptively refined lookup grid over the (scaled)
//! 2–3-D feature space. The space is cut into cubes of edge `h`; a cube is filled once enough
//! pixels have fallen into it. Filling computes, exactly ([`super::exact`]), the pairwise
//! decision values and the posteriors at its 3^D lattice points (2^D corners, edge midpoints,
//! face centres and centre; cached per point and shared between cubes and levels, the inner
//! points being the corners of the next level), and then decides how the cube's pixels are
//! computed, checking interpolation from the corners at the other lattice points:
//!
//! 1. **posterior interpolation** — multilinear interpolation of the corner posteriors, if it
//!    agrees with the exact posteriors at every check point to `check_tolerance` in every class
//!    and LIBSVM's coupling took the same number of iterations at all those points (flat,
//!    confidently classified regions; interpolated posteriors are convex combinations of exact
//!    ones, so they still sum to 1);
//! 2. **decision-value interpolation** — otherwise, multilinear interpolation of the corner
//!    *decision values* `f_ij` (sums of RBFs, smooth where the posteriors are steep), followed
//!    per pixel by LIBSVM's sigmoid and coupling ([`super::coupling::couple_fast`], LIBSVM's to
//!    rounding), if that agrees with
//!    the exact posteriors at the check points to `check_tolerance` with the same iteration
//!    counts. The coupling stops at a threshold (its output jumps where the iteration count
//!    changes), so a pixel whose stopping test came closer to the threshold than the cube's
//!    measured perturbation of that test (×2) is evaluated exactly instead;
//! 3. otherwise the cube is split into 2^D cubes of half the edge (when enough pixels have hit it,
//!    down to [`MAX_LEVEL`] levels) or its pixels are evaluated exactly (it is split later once
//!    enough pixels have hit it).
//!
//! A busy decision cube is split as well, keeping its decision values: each of its children,
//! once enough pixels have hit it, is decided the same way (a child whose posteriors
//! interpolate directly saves the per-pixel coupling; a child that interpolates no better
//! falls back on its parent's decision values, never on the exact path), and until then its
//! pixels use the parent's decision values.
//!
//! The checks (the midpoints see the curvature along every axis separately; checks at the
//! centre alone miss saddles, where the curvatures cancel) are an estimate of the cube's worst
//! error, not a proof: the largest deviation from the
//! exact posteriors is measured on real frames (`tests/posterior_lookup.rs`,
//! `benches/README.md`). Filled cubes persist across frames (the cache of one model). The cube
//! edge at level 0 is `κ / √γ` for the RBF kernel (the kernel's length scale) and `κ / max |w|`
//! for the linear kernel (the distance over which a decision value changes by κ).
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::RwLock;

use rayon::prelude::*;

use super::coupling::stop_tolerance;
use super::exact::{ExactScratch, ExactSvm, MAX_DIMS};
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
/// No child cube yet.
const NO_NODE: u32 = u32::MAX;
/// Largest number of cubes kept; the cache is emptied when it grows beyond.
const MAX_CUBES: usize = 2_000_000;
/// Pixels that must have fallen into a cube (over all frames) before it is filled: filling
/// costs up to 3^D exact evaluations (fewer where neighbours share lattice points).
const FILL_AFTER_HITS: usize = 24;
/// Pixels evaluated exactly in a cube (over all frames) after which it is split.
const SPLIT_AFTER_HITS: usize = 4 * FILL_AFTER_HITS;
/// Deepest refinement level (cube edge / 2^level).
pub const MAX_LEVEL: u32 = 4;
/// Level whose grid holds every point the cubes are evaluated at (corners and the midpoints
/// of the deepest cubes).
const POINT_LEVEL: u32 = MAX_LEVEL + 1;

/// 2^−s for s = 0..=MAX_LEVEL: deepest-cell units → units of the cube `s` levels up (exact).
const LEVEL_SCALE: [f64; MAX_LEVEL as usize + 1] = {
    let mut t = [1.0; MAX_LEVEL as usize + 1];
    let mut s = 1;
    while s <= MAX_LEVEL as usize {
        t[s] = t[s - 1] * 0.5;
        s += 1;
    }
    t
};

/// Default κ (cube edge in kernel length scales at level 0); chosen by measurement
/// (benches/README.md).
pub const DEFAULT_KAPPA: f64 = 0.1;
/// Default per-class tolerance of the check.
pub const DEFAULT_CHECK_TOLERANCE: f64 = 1e-4;

/// What one call did (for benchmarks and reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GridStats {
    /// Pixels whose posterior was interpolated (either way).
    pub interpolated: usize,
    /// Of those, pixels whose posteriors were interpolated directly.
    pub interpolated_posterior: usize,
    /// Of those, pixels whose decision values were interpolated (then sigmoid + coupling).
    pub interpolated_decision: usize,
    /// Pixels evaluated exactly (cube failed the check, not filled yet, out of range, or the
    /// coupling's stopping test too close to its threshold).
    pub exact: usize,
    /// Of those, pixels of decision-interpolated cubes sent to the exact path by the
    /// stopping-test margin.
    pub margin_fallbacks: usize,
    /// Cubes filled by this call.
    pub new_cubes: usize,
    /// Of those, cubes that failed the check and are evaluated exactly.
    pub new_exact_cubes: usize,
    /// Of those, cubes that failed the check and were split into 2^D finer cubes.
    pub new_refined_cubes: usize,
    /// Exact evaluations spent on corners and check points.
    pub fill_evaluations: usize,
}

impl GridStats {
    fn add(&mut self, o: &PassCounts) {
        self.interpolated += o.posterior + o.decision;
        self.interpolated_posterior += o.posterior;
        self.interpolated_decision += o.decision;
        self.exact += o.exact;
        self.margin_fallbacks += o.margin;
    }
}

/// How a filled cube is computed, as [`LookupGrid::decide`] finds it (stored as a [`Node`]).
#[derive(Debug)]
enum Decided {
    /// Interpolate these corner posteriors (2^D × K).
    Posterior(Box<[f32]>),
    /// Interpolate these corner decision values (2^D × pairs), then couple; evaluate exactly
    /// where the coupling's stopping test comes within `margin` of its threshold. A busy cube
    /// also has `children` (the 2^D cubes of the next level, [`NO_NODE`] if not filled yet):
    /// a filled child is cheaper or tighter (its posteriors may interpolate directly), a
    /// missing one falls back on this cube's decision values.
    Decision {
        values: Box<[f32]>,
        margin: f64,
        children: bool,
    },
    /// A child of a decision cube that interpolates no better than its parent: use the
    /// parent's decision values.
    Parent,
    /// Look in the 2^D cubes of the next level.
    Refined,
    /// Evaluate every pixel exactly.
    Exact,
}

/// What a [`Node`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// A child slot of a refined or busy decision cube, not filled yet.
    Missing,
    /// Interpolate the corner posteriors at `values`.
    Posterior,
    /// Interpolate the corner decision values at `values`, then couple ([`Decided::Decision`]);
    /// with `children` if busy.
    Decision,
    /// Use the enclosing decision cube's values ([`Decided::Parent`]).
    Parent,
    /// Look in the `children`.
    Refined,
    /// Evaluate every pixel exactly.
    Exact,
}

/// A cube of the grid, compact (16 bytes) so that the walk down the levels touches little
/// memory: the corner values live in one arena ([`Cache::values`]) and the 2^D children of a
/// cube are consecutive nodes (child `o` of a cube is node `children + o`), so each level costs
/// one load.
#[derive(Debug, Clone, Copy)]
struct Node {
    kind: Kind,
    /// Offset of the corner values in [`Cache::values`] (posterior or decision cubes).
    values: u32,
    /// First of the 2^D consecutive child nodes, [`NO_NODE`] if none.
    children: u32,
    /// Stopping-test margin of a decision cube (rounded up to f32).
    margin: f32,
}

impl Node {
    const MISSING: Node = Node {
        kind: Kind::Missing,
        values: 0,
        children: NO_NODE,
        margin: 0.0,
    };
}

/// Exact values at a lattice point (keyed on the [`POINT_LEVEL`] grid, so shared between
/// cubes and levels): decision values, posteriors, coupling iterations and stopping-test values.
#[derive(Debug, Clone)]
struct Corner {
    decision: Box<[f32]>,
    posterior: Box<[f32]>,
    iterations: usize,
    trace: Box<[f64]>,
}

#[derive(Debug, Default)]
struct Cache {
    /// Every cube (filled, or a child slot not filled yet).
    nodes: Vec<Node>,
    /// Corner values of the posterior and decision cubes.
    values: Vec<f32>,
    /// Level-0 cubes → node.
    roots: KeyMap<u32>,
    /// Any filled cube's key → node (to find parents).
    index: KeyMap<u32>,
    /// Exact values at lattice points.
    points: KeyMap<Corner>,
    /// Pixels seen so far in cubes not filled yet (filling pays off only for busy cubes).
    hits: KeyMap<usize>,
    /// Pixels evaluated so far in exact cubes above the deepest level (node → count).
    exact_hits: HashMap<u32, usize>,
}

/// The lazily filled lookup grid of one model.
#[derive(Debug)]
pub struct LookupGrid {
    dims: usize,
    classes: usize,
    pairs: usize,
    edge: f64,
    /// 2^MAX_LEVEL / edge: scaled features → deepest-cell units.
    inv_deep_edge: f64,
    check_tolerance: f64,
    cache: RwLock<Cache>,
}

/// What one pass over the pixels reads.
#[derive(Clone, Copy)]
struct Pass<'a> {
    exact: &'a ExactSvm,
    features: &'a FeatureImage,
    cache: &'a Cache,
    /// Cubes whose pixels this call evaluates without waiting for them to be filled.
    deferred: &'a KeyMap<()>,
    last_round: bool,
    /// The coupling's stopping tolerance.
    eps: f64,
}

/// The deepest-level cell holding a feature vector (see [`LookupGrid::deep_cell`]).
struct DeepCell {
    q: [i64; MAX_DIMS],
    s: [f64; MAX_DIMS],
}

/// A decision cube a pixel is interpolated in: corner decision values, stopping-test margin and
/// the pixel's position in the cube.
#[derive(Clone, Copy)]
struct DecisionCube<'a> {
    values: &'a [f32],
    margin: f64,
    t: [f64; MAX_DIMS],
}

/// Where a pixel's walk down the levels ended.
enum Walk<'a> {
    Posterior(&'a [f32], [f64; MAX_DIMS]),
    Decision(DecisionCube<'a>),
    /// Exact, in this node (`NO_NODE`: outside the grid's range or at the deepest level).
    Exact(u32),
    /// The cube with this key is not filled yet; until it is, the pixel is interpolated in the
    /// enclosing decision cube if there is one, else evaluated exactly.
    Missing(u64, Option<DecisionCube<'a>>),
}

/// Per-row counters of one pass.
#[derive(Debug, Default)]
struct PassCounts {
    posterior: usize,
    decision: usize,
    exact: usize,
    margin: usize,
    exact_nodes: Vec<u32>,
    /// Pixels whose cube is not filled yet.
    waiting: Vec<Waiting>,
    /// Pixels finished in a pass over waiting pixels, with their posteriors (`classes` each).
    finished: Vec<usize>,
    values: Vec<f32>,
}

/// A pixel (index) waiting for the cube `key` to be filled.
#[derive(Debug, Clone, Copy)]
struct Waiting {
    pixel: usize,
    key: u64,
}

/// Multilinear interpolation weights of the 2^D corners at position `t` (0..1 per axis).
#[inline]
fn corner_weights(dims: usize, t: &[f64; MAX_DIMS], w: &mut [f64; 8]) {
    if dims == 3 {
        let (a, b, c) = ([1.0 - t[0], t[0]], [1.0 - t[1], t[1]], [1.0 - t[2], t[2]]);
        for k in 0..8 {
            w[k] = a[k & 1] * b[k >> 1 & 1] * c[k >> 2];
        }
        return;
    }
    for c in 0..(1usize << dims) {
        let mut v = 1.0f64;
        for d in 0..dims {
            v *= if c >> d & 1 == 1 { t[d] } else { 1.0 - t[d] };
        }
        w[c] = v;
    }
}

/// `out[j] = Σ_c w_c values[c · n + j]` for the 2^D corners.
#[inline]
fn interpolate(dims: usize, values: &[f32], t: &[f64; MAX_DIMS], out: &mut [f64]) {
    let mut w = [0.0f64; 8];
    corner_weights(dims, t, &mut w);
    let corners = 1usize << dims;
    // fixed sizes of the common cases (4 classes: 4 posteriors, 6 pairs) unroll and vectorise
    match out.len() {
        3 => interpolate_fixed::<3>(&w[..corners], values, out),
        4 => interpolate_fixed::<4>(&w[..corners], values, out),
        6 => interpolate_fixed::<6>(&w[..corners], values, out),
        n => {
            out.iter_mut().for_each(|v| *v = 0.0);
            for (c, wc) in w[..corners].iter().enumerate() {
                for (o, v) in out.iter_mut().zip(&values[c * n..(c + 1) * n]) {
                    *o += wc * *v as f64;
                }
            }
        }
    }
}

/// [`interpolate`] of corner posteriors straight into the f32 output `out` (f32 weights: the
/// output is stored in f32, and a convex combination of posteriors rounds to within a few f32
/// ulps of the f64 one).
#[inline]
fn interpolate_posterior(dims: usize, values: &[f32], t: &[f64; MAX_DIMS], out: &mut [f32]) {
    let corners = 1usize << dims;
    let mut w = [0.0f32; 8];
    if dims == 3 {
        let t = [t[0] as f32, t[1] as f32, t[2] as f32];
        let (a, b, c) = ([1.0 - t[0], t[0]], [1.0 - t[1], t[1]], [1.0 - t[2], t[2]]);
        for k in 0..8 {
            w[k] = a[k & 1] * b[k >> 1 & 1] * c[k >> 2];
        }
    } else {
        let mut w64 = [0.0f64; 8];
        corner_weights(dims, t, &mut w64);
        for (a, b) in w.iter_mut().zip(&w64[..corners]) {
            *a = *b as f32;
        }
    }
    match out.len() {
        4 => {
            let values = &values[..corners * 4];
            let mut acc = [0.0f32; 4];
            for (wc, v) in w[..corners].iter().zip(values.chunks_exact(4)) {
                for j in 0..4 {
                    acc[j] += wc * v[j];
                }
            }
            out.copy_from_slice(&acc);
        }
        n => {
            out.iter_mut().for_each(|v| *v = 0.0);
            for (c, wc) in w[..corners].iter().enumerate() {
                for (o, v) in out.iter_mut().zip(&values[c * n..(c + 1) * n]) {
                    *o += wc * v;
                }
            }
        }
    }
}

/// [`interpolate`] for `N` values per corner.
#[inline(always)]
fn interpolate_fixed<const N: usize>(w: &[f64], values: &[f32], out: &mut [f64]) {
    let mut acc = [0.0f64; N];
    for (wc, v) in w.iter().zip(values.chunks_exact(N)) {
        for j in 0..N {
            acc[j] += wc * v[j] as f64;
        }
    }
    out[..N].copy_from_slice(&acc);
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
            pairs: exact.pairs(),
            edge,
            inv_deep_edge: (1u64 << MAX_LEVEL) as f64 / edge,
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
        self.cache.read().map_or(0, |c| c.index.len())
    }

    fn level_edge(&self, level: u32) -> f64 {
        self.edge / (1u64 << level) as f64
    }

    fn key_level(key: u64) -> u32 {
        (key >> LEVEL_SHIFT) as u32
    }

    /// Signed cube indices of a key.
    fn key_index(&self, key: u64) -> [i64; MAX_DIMS] {
        let mask = (1u64 << KEY_BITS) - 1;
        let mut idx = [0i64; MAX_DIMS];
        for (d, v) in idx.iter_mut().enumerate().take(self.dims) {
            *v = ((key >> (KEY_BITS * d as u32)) & mask) as i64 - KEY_OFFSET;
        }
        idx
    }

    fn pack(&self, level: u32, idx: &[i64; MAX_DIMS]) -> u64 {
        let mut key = (level as u64) << LEVEL_SHIFT;
        for (d, v) in idx.iter().enumerate().take(self.dims) {
            key |= (((v + KEY_OFFSET) as u64) & ((1u64 << KEY_BITS) - 1)) << (KEY_BITS * d as u32);
        }
        key
    }

    /// Which of its parent's 2^D children a cube is.
    fn octant(&self, key: u64) -> usize {
        let idx = self.key_index(key);
        (0..self.dims).map(|d| ((idx[d] & 1) as usize) << d).sum()
    }

    fn parent(&self, key: u64) -> u64 {
        let mut idx = self.key_index(key);
        idx.iter_mut().for_each(|v| *v >>= 1);
        self.pack(Self::key_level(key) - 1, &idx)
    }

    /// Key of the lattice point of cube `key` at `half[d]` half-edges (0, 1 or 2) from its
    /// origin along each axis, on the [`POINT_LEVEL`] grid (so shared between cubes and levels).
    fn point_key(&self, key: u64, half: &[i64; MAX_DIMS]) -> u64 {
        let shift = POINT_LEVEL - 1 - Self::key_level(key);
        let mut idx = self.key_index(key);
        for (d, v) in idx.iter_mut().enumerate().take(self.dims) {
            *v = (2 * *v + half[d]) << shift;
        }
        self.pack(POINT_LEVEL, &idx)
    }

    /// The 3^D lattice of cube `key` (half-edge steps 0, 1, 2 per axis, axis 0 fastest).
    fn lattice(&self, i: usize) -> [i64; MAX_DIMS] {
        let mut half = [0i64; MAX_DIMS];
        let mut r = i;
        for h in half.iter_mut().take(self.dims) {
            *h = (r % 3) as i64;
            r /= 3;
        }
        half
    }

    /// Corner `c` (bit d = +1 along axis d) in half-edge steps.
    fn corner_half(&self, c: usize) -> [i64; MAX_DIMS] {
        let mut half = [0i64; MAX_DIMS];
        for (d, h) in half.iter_mut().enumerate().take(self.dims) {
            *h = 2 * (c >> d & 1) as i64;
        }
        half
    }

    /// Lattice point key → position in scaled feature space.
    fn point_position(&self, point: u64) -> [f64; MAX_DIMS] {
        let edge = self.level_edge(POINT_LEVEL);
        let idx = self.key_index(point);
        let mut x = [0.0; MAX_DIMS];
        for d in 0..self.dims {
            x[d] = idx[d] as f64 * edge;
        }
        x
    }

    /// The cell of the deepest level ([`MAX_LEVEL`]) containing `x`: its integer indices and
    /// `x` in deepest-cell units; `None` outside the packable range. A cube of level `l`
    /// holding `x` has indices `q >> (MAX_LEVEL − l)` (floor division by a power of two).
    #[inline]
    fn deep_cell<const D: usize>(&self, x: &[f64; MAX_DIMS]) -> Option<DeepCell> {
        // corner indices must fit at the point level, one level below the deepest
        let limit = (1i64 << (KEY_BITS - 3)) as f64 - 1.0;
        let mut cell = DeepCell {
            q: [0; MAX_DIMS],
            s: [0.0; MAX_DIMS],
        };
        for d in 0..D {
            let s = x[d] * self.inv_deep_edge;
            // also rejects NaN; keeps the integer conversion exact
            if s.is_nan() || s.abs() >= limit {
                return None;
            }
            // floor without a libm call (baseline x86-64 has no rounding instruction)
            let i = s as i64;
            cell.q[d] = i - ((i as f64) > s) as i64;
            cell.s[d] = s;
        }
        Some(cell)
    }

    /// Key of the cube of `level` holding `cell`.
    #[inline]
    fn cell_key<const D: usize>(&self, cell: &DeepCell, level: u32) -> u64 {
        let shift = MAX_LEVEL - level;
        let mut key = (level as u64) << LEVEL_SHIFT;
        for d in 0..D {
            key |= (((cell.q[d] >> shift) + KEY_OFFSET) as u64) << (KEY_BITS * d as u32);
        }
        key
    }

    /// Which child (octant) of its parent the cube of `level` holding `cell` is.
    #[inline]
    fn cell_octant<const D: usize>(&self, cell: &DeepCell, level: u32) -> usize {
        let shift = MAX_LEVEL - level;
        let mut o = 0;
        for d in 0..D {
            o |= (((cell.q[d] >> shift) & 1) as usize) << d;
        }
        o
    }

    /// Position (0..1 per axis) of the cell's point in its cube of `level`.
    #[inline]
    fn cell_t<const D: usize>(&self, cell: &DeepCell, level: u32) -> [f64; MAX_DIMS] {
        let shift = MAX_LEVEL - level;
        let scale = LEVEL_SCALE[shift as usize];
        let mut t = [0.0; MAX_DIMS];
        for d in 0..D {
            t[d] = (cell.s[d] * scale - (cell.q[d] >> shift) as f64).clamp(0.0, 1.0);
        }
        t
    }

    #[inline]
    fn walk<'a, const D: usize>(&self, cache: &'a Cache, x: &[f64; MAX_DIMS]) -> Walk<'a> {
        let Some(cell) = self.deep_cell::<D>(x) else {
            return Walk::Exact(NO_NODE);
        };
        let key = self.cell_key::<D>(&cell, 0);
        let Some(&root) = cache.roots.get(&key) else {
            return Walk::Missing(key, None);
        };
        let mut node = root;
        let mut level = 0;
        // the deepest decision cube on the way down (its values, margin and level; the pixel's
        // position in it is computed only if it is used)
        let mut enclosing: Option<(&'a [f32], f64, u32)> = None;
        let decision = |(values, margin, level): (&'a [f32], f64, u32)| DecisionCube {
            values,
            margin,
            t: self.cell_t::<D>(&cell, level),
        };
        let (corners, k, np) = (1usize << D, self.classes, self.pairs);
        loop {
            let n = cache.nodes[node as usize];
            let values = |len: usize| &cache.values[n.values as usize..n.values as usize + len];
            match n.kind {
                Kind::Posterior => {
                    return Walk::Posterior(values(corners * k), self.cell_t::<D>(&cell, level))
                }
                Kind::Decision => {
                    let here = (values(corners * np), n.margin as f64, level);
                    if n.children == NO_NODE {
                        return Walk::Decision(decision(here));
                    }
                    enclosing = Some(here);
                }
                Kind::Parent => {
                    return match enclosing {
                        Some(d) => Walk::Decision(decision(d)),
                        None => Walk::Exact(NO_NODE),
                    }
                }
                Kind::Exact => {
                    return Walk::Exact(if level < MAX_LEVEL { node } else { NO_NODE });
                }
                Kind::Missing => {
                    return Walk::Missing(self.cell_key::<D>(&cell, level), enclosing.map(decision))
                }
                Kind::Refined => {}
            }
            level += 1;
            node = n.children + self.cell_octant::<D>(&cell, level) as u32;
        }
    }

    /// Posteriors of every pixel of `features` (NaN where a feature is undefined).
    pub fn posteriors(
        &self,
        exact: &ExactSvm,
        features: &FeatureImage,
    ) -> (PosteriorImage, GridStats) {
        let mut post = PosteriorImage::unclassified(0, 0, self.classes);
        let stats = self.posteriors_into(exact, features, &mut post);
        (post, stats)
    }

    /// [`LookupGrid::posteriors`] into `post`, reusing its allocation (a stream of frames).
    pub fn posteriors_into(
        &self,
        exact: &ExactSvm,
        features: &FeatureImage,
        post: &mut PosteriorImage,
    ) -> GridStats {
        let k = self.classes;
        post.reset(features.width, features.height, k);
        let mut stats = GridStats::default();
        if features.width == 0 || features.height == 0 {
            return stats;
        }
        let eps = stop_tolerance(k);
        // cubes whose pixels this call evaluates exactly because too few pixels have hit them
        let mut deferred: KeyMap<()> = KeyMap::default();
        // pixels waiting for a cube to be filled (every pixel walks in round 0, only these after)
        let mut waiting: Vec<Waiting> = vec![];
        for round in 0..=MAX_LEVEL + 2 {
            let last_round = round == MAX_LEVEL + 2;
            let counts = {
                let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
                let pass = Pass {
                    exact,
                    features,
                    cache: &cache,
                    deferred: &deferred,
                    last_round,
                    eps,
                };
                // the feature dimension as a constant: the per-pixel loops unroll
                match (self.dims, round) {
                    (1, 0) => self.pass_rows::<1>(&pass, &mut post.data),
                    (2, 0) => self.pass_rows::<2>(&pass, &mut post.data),
                    (_, 0) => self.pass_rows::<3>(&pass, &mut post.data),
                    (1, _) => self.pass_waiting::<1>(&pass, &waiting),
                    (2, _) => self.pass_waiting::<2>(&pass, &waiting),
                    _ => self.pass_waiting::<3>(&pass, &waiting),
                }
            };
            let mut exact_nodes: Vec<u32> = vec![];
            waiting.clear();
            for c in &counts {
                stats.add(c);
                exact_nodes.extend_from_slice(&c.exact_nodes);
                waiting.extend_from_slice(&c.waiting);
                // pixels finished by a pass over the waiting ones
                for (&i, v) in c.finished.iter().zip(c.values.chunks_exact(k)) {
                    post.data[i * k..(i + 1) * k].copy_from_slice(v);
                }
            }
            drop(counts);
            if !exact_nodes.is_empty() {
                self.count_exact_hits(&exact_nodes);
            }
            if waiting.is_empty() {
                break;
            }
            let mut missing: Vec<u64> = waiting.iter().map(|p| p.key).collect();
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
            // the waiting pixels walk again: into the cubes just filled, or deferred
        }
        stats
    }

    /// Round 0: every pixel of the image, in rows (see [`LookupGrid::posteriors`]); pixels of
    /// cubes not filled yet are returned as waiting.
    fn pass_rows<const D: usize>(&self, pass: &Pass<'_>, out_data: &mut [f32]) -> Vec<PassCounts> {
        let (k, w) = (self.classes, pass.features.width);
        out_data
            .par_chunks_mut(k * w)
            .enumerate()
            .map_init(
                || (pass.exact.scratch(), vec![0.0f64; k]),
                |(scratch, p), (row, out)| {
                    let mut n = PassCounts::default();
                    for (u, o) in out.chunks_mut(k).enumerate() {
                        self.pixel::<D>(pass, row * w + u, o, scratch, p, &mut n);
                    }
                    n
                },
            )
            .collect()
    }

    /// Later rounds: the pixels still waiting; their posteriors are returned with them.
    fn pass_waiting<const D: usize>(
        &self,
        pass: &Pass<'_>,
        waiting: &[Waiting],
    ) -> Vec<PassCounts> {
        let k = self.classes;
        waiting
            .par_chunks(256)
            .map_init(
                || (pass.exact.scratch(), vec![0.0f64; k], vec![0.0f32; k]),
                |(scratch, p, o), chunk| {
                    let mut n = PassCounts::default();
                    for wp in chunk {
                        if self.pixel::<D>(pass, wp.pixel, o, scratch, p, &mut n) {
                            n.finished.push(wp.pixel);
                            n.values.extend_from_slice(o);
                        }
                    }
                    n
                },
            )
            .collect()
    }

    /// Posteriors of one pixel into `o`; `false` if the pixel has no defined feature (left
    /// unclassified) or waits for its cube to be filled (added to `n.waiting`).
    #[inline]
    fn pixel<const D: usize>(
        &self,
        pass: &Pass<'_>,
        pixel: usize,
        o: &mut [f32],
        scratch: &mut ExactScratch,
        p: &mut [f64],
        n: &mut PassCounts,
    ) -> bool {
        let Pass {
            exact,
            features,
            cache,
            deferred,
            last_round,
            eps,
        } = *pass;
        let raw = features.pixel(pixel);
        if !raw.iter().all(|v| v.is_finite()) {
            return false;
        }
        let x = exact.scale_fixed::<D>(raw);
        let exact_pixel = match self.walk::<D>(cache, &x) {
            Walk::Posterior(c, t) => {
                // in f32, the precision the posteriors are stored in
                interpolate_posterior(self.dims, c, &t, o);
                n.posterior += 1;
                return true;
            }
            Walk::Decision(d) => self.couple_interpolated(exact, &d, eps, scratch, p, n),
            Walk::Exact(node) => {
                if node != NO_NODE {
                    n.exact_nodes.push(node);
                }
                true
            }
            Walk::Missing(key, _) if !last_round && !deferred.contains_key(&key) => {
                n.waiting.push(Waiting { pixel, key });
                return false;
            }
            Walk::Missing(_, Some(d)) => self.couple_interpolated(exact, &d, eps, scratch, p, n),
            Walk::Missing(_, None) => true,
        };
        if exact_pixel {
            exact.posterior_scaled(&x, scratch, p);
            n.exact += 1;
        }
        for (o, v) in o.iter_mut().zip(p.iter()) {
            *o = *v as f32;
        }
        true
    }

    /// Posteriors `p` of a pixel in decision cube `d`: interpolated decision values, LIBSVM's
    /// sigmoid and coupling. Returns `true` (and counts a margin fallback) when a stopping test
    /// came within the cube's margin of the threshold `eps`: the pixel must then be evaluated
    /// exactly.
    #[inline]
    fn couple_interpolated(
        &self,
        exact: &ExactSvm,
        d: &DecisionCube<'_>,
        eps: f64,
        scratch: &mut ExactScratch,
        p: &mut [f64],
        n: &mut PassCounts,
    ) -> bool {
        interpolate(self.dims, d.values, &d.t, exact.decision_buffer(scratch));
        let mut closest = f64::INFINITY;
        exact.couple_scratch_fast(scratch, p, &mut |e| closest = closest.min((e - eps).abs()));
        if closest < d.margin {
            n.margin += 1;
            true
        } else {
            n.decision += 1;
            false
        }
    }

    /// Count pixels evaluated exactly per exact cube; split a cube once enough have hit it.
    fn count_exact_hits(&self, nodes: &[u32]) {
        let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
        let cache = &mut *cache;
        for &node in nodes {
            let seen = cache.exact_hits.entry(node).or_insert(0);
            *seen += 1;
            if *seen >= SPLIT_AFTER_HITS {
                cache.exact_hits.remove(&node);
                if cache.nodes.get(node as usize).map(|n| n.kind) == Some(Kind::Exact) {
                    let children = Self::new_children(cache);
                    cache.nodes[node as usize] = Node {
                        kind: Kind::Refined,
                        children,
                        ..Node::MISSING
                    };
                }
            }
        }
    }

    /// Decide how cube `key` (with `n` pixels waiting) is computed, from the cached exact values
    /// at its 3^D lattice points: interpolation from the 2^D corners is checked at the other
    /// 3^D − 2^D points (edge midpoints, face centres, centre), which see the curvature along
    /// every axis and face separately.
    ///
    /// A child of a decision cube (`under_decision`) that would be neither a posterior nor a
    /// decision cube becomes [`Decided::Parent`]: its parent's decision values serve it.
    fn decide(
        &self,
        exact: &ExactSvm,
        cache: &Cache,
        key: u64,
        n: usize,
        under_decision: bool,
        scratch: &mut ExactScratch,
    ) -> Decided {
        let (k, np) = (self.classes, self.pairs);
        let corners = 1usize << self.dims;
        let mut post = vec![0f32; corners * k].into_boxed_slice();
        let mut dec = vec![0f32; corners * np].into_boxed_slice();
        let mut iters = None;
        let mut same_iters = true;
        for c in 0..corners {
            let Some(corner) = cache.points.get(&self.point_key(key, &self.corner_half(c))) else {
                return if under_decision {
                    Decided::Parent
                } else {
                    Decided::Exact
                };
            };
            same_iters &= *iters.get_or_insert(corner.iterations) == corner.iterations;
            post[c * k..(c + 1) * k].copy_from_slice(&corner.posterior);
            dec[c * np..(c + 1) * np].copy_from_slice(&corner.decision);
        }
        let mut p_interp = vec![0.0f64; k];
        let mut trace_interp = vec![];
        let (mut post_err, mut dec_err, mut test_shift) = (0.0f64, 0.0f64, 0.0f64);
        let mut dec_same_iters = true;
        for i in 0..3usize.pow(self.dims as u32) {
            let half = self.lattice(i);
            if half.iter().take(self.dims).all(|h| h % 2 == 0) {
                continue; // a corner
            }
            let Some(probe) = cache.points.get(&self.point_key(key, &half)) else {
                return if under_decision {
                    Decided::Parent
                } else {
                    Decided::Exact
                };
            };
            let mut t = [0.0; MAX_DIMS];
            for d in 0..self.dims {
                t[d] = half[d] as f64 * 0.5;
            }
            same_iters &= iters == Some(probe.iterations);
            interpolate(self.dims, &post, &t, &mut p_interp);
            for (a, b) in p_interp.iter().zip(probe.posterior.iter()) {
                post_err = post_err.max((a - *b as f64).abs());
            }
            interpolate(self.dims, &dec, &t, exact.decision_buffer(scratch));
            trace_interp.clear();
            let it =
                exact.couple_scratch_fast(scratch, &mut p_interp, &mut |e| trace_interp.push(e));
            dec_same_iters &= it == probe.iterations;
            for (a, b) in p_interp.iter().zip(probe.posterior.iter()) {
                dec_err = dec_err.max((a - *b as f64).abs());
            }
            for (a, b) in trace_interp.iter().zip(probe.trace.iter()) {
                test_shift = test_shift.max((a - b).abs());
            }
        }
        let tol = self.check_tolerance;
        let level = Self::key_level(key);
        // splitting pays off only when more pixels wait than the next level costs
        let busy = level < MAX_LEVEL && n > 2 * FILL_AFTER_HITS;
        if same_iters && post_err <= tol {
            Decided::Posterior(post)
        } else if dec_same_iters && dec_err <= tol {
            Decided::Decision {
                values: dec,
                margin: 2.0 * test_shift + 1e-12,
                children: busy,
            }
        } else if under_decision {
            Decided::Parent
        } else if busy {
            Decided::Refined
        } else {
            Decided::Exact
        }
    }

    /// Fill the cubes `keys` (with `pixels[i]` pixels waiting in cube i): exact corners (cached)
    /// and check points, and the decision posterior / decision values / refine / exact.
    fn fill(&self, exact: &ExactSvm, keys: &[u64], pixels: &[usize], stats: &mut GridStats) {
        let k = self.classes;
        let lattice = 3usize.pow(self.dims as u32);
        // lattice points not cached yet
        let mut need: Vec<u64> = {
            let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
            keys.iter()
                .flat_map(|&key| (0..lattice).map(move |i| (key, i)))
                .map(|(key, i)| self.point_key(key, &self.lattice(i)))
                .filter(|pk| !cache.points.contains_key(pk))
                .collect()
        };
        need.par_sort_unstable();
        need.dedup();
        let evaluated: Vec<Corner> = need
            .par_iter()
            .map_init(
                || (exact.scratch(), vec![0.0f64; k]),
                |(scratch, p), &pk| {
                    let x = self.point_position(pk);
                    let mut trace = vec![];
                    exact.decision_values(&x, scratch);
                    let iterations = exact.couple_scratch(scratch, p, &mut |e| trace.push(e));
                    Corner {
                        trace: trace.into_boxed_slice(),
                        decision: exact
                            .decision_buffer(scratch)
                            .iter()
                            .map(|v| *v as f32)
                            .collect(),
                        posterior: p.iter().map(|v| *v as f32).collect(),
                        iterations,
                    }
                },
            )
            .collect();
        stats.fill_evaluations += need.len();
        let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
        if cache.nodes.len() + keys.len() > MAX_CUBES {
            // start afresh; pixels waiting for finer cubes of dropped parents walk again
            *cache = Cache::default();
        }
        for (pk, c) in need.into_iter().zip(evaluated) {
            cache.points.insert(pk, c);
        }
        drop(cache);
        let cache = self.cache.read().unwrap_or_else(|e| e.into_inner());
        let decided: Vec<Decided> = keys
            .par_iter()
            .zip(pixels.par_iter())
            .map_init(
                || exact.scratch(),
                |scratch, (&key, &n)| {
                    let under_decision = Self::key_level(key) > 0
                        && cache
                            .index
                            .get(&self.parent(key))
                            .is_some_and(|&p| cache.nodes[p as usize].kind == Kind::Decision);
                    self.decide(exact, &cache, key, n, under_decision, scratch)
                },
            )
            .collect();
        drop(cache);
        stats.new_cubes += keys.len();
        stats.new_exact_cubes += decided
            .iter()
            .filter(|c| matches!(c, Decided::Exact))
            .count();
        stats.new_refined_cubes += decided
            .iter()
            .filter(|c| matches!(c, Decided::Refined))
            .count();
        let mut cache = self.cache.write().unwrap_or_else(|e| e.into_inner());
        let cache = &mut *cache;
        for (&key, decided) in keys.iter().zip(decided) {
            if cache.index.contains_key(&key) {
                continue;
            }
            let id = if Self::key_level(key) == 0 {
                let id = cache.nodes.len() as u32;
                cache.nodes.push(Node::MISSING);
                cache.roots.insert(key, id);
                id
            } else {
                let Some(&parent) = cache.index.get(&self.parent(key)) else {
                    continue; // the parent was dropped with the cache
                };
                let children = cache.nodes[parent as usize].children;
                if children == NO_NODE {
                    continue;
                }
                children + self.octant(key) as u32
            };
            let node = match decided {
                Decided::Posterior(v) => Node {
                    kind: Kind::Posterior,
                    values: Self::push_values(cache, &v),
                    ..Node::MISSING
                },
                Decided::Decision {
                    values,
                    margin,
                    children,
                } => Node {
                    kind: Kind::Decision,
                    values: Self::push_values(cache, &values),
                    children: if children {
                        Self::new_children(cache)
                    } else {
                        NO_NODE
                    },
                    margin: round_up_f32(margin),
                },
                Decided::Parent => Node {
                    kind: Kind::Parent,
                    ..Node::MISSING
                },
                Decided::Refined => Node {
                    kind: Kind::Refined,
                    children: Self::new_children(cache),
                    ..Node::MISSING
                },
                Decided::Exact => Node {
                    kind: Kind::Exact,
                    ..Node::MISSING
                },
            };
            cache.nodes[id as usize] = node;
            cache.index.insert(key, id);
        }
    }

    /// 2^D new child slots (consecutive, not filled yet); the index of the first.
    fn new_children(cache: &mut Cache) -> u32 {
        let first = cache.nodes.len() as u32;
        cache.nodes.extend([Node::MISSING; 8]);
        first
    }

    /// Append corner values to the arena; their offset.
    fn push_values(cache: &mut Cache, values: &[f32]) -> u32 {
        let at = cache.values.len() as u32;
        cache.values.extend_from_slice(values);
        at
    }
}

/// The smallest f32 not below `v` (a margin must not shrink when stored).
fn round_up_f32(v: f64) -> f32 {
    let r = v as f32;
    if (r as f64) < v {
        r.next_up()
    } else {
        r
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
        // call once enough pixels have hit them, and exact cubes are split once enough pixels
        // have fallen into them: every pass stays within the bound.
        let mut share = 0.0;
        for _pass in 0..12 {
            let (again, s) = clf.posteriors_with(&img, PredictionMode::Lookup).unwrap();
            let (d, m) = max_posterior_deviation(&exact, &again);
            assert_eq!(m, 0);
            assert!(d <= 1e-3, "max deviation {d} on a later pass");
            let s = s.unwrap();
            share = s.interpolated as f64 / (s.interpolated + s.exact) as f64;
        }
        eprintln!("interpolated after 12 passes: {:.1} %", 100.0 * share);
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
