//! Procedural albedo textures of the four surface types, as functions of a point's coordinates on
//! its face (metres along the face's u and v edges): nearly uniform glossy paint, timber grain
//! (warped growth rings along u, fibre streaks), mottled rust with dark pits, and speckled
//! grit-blasted steel. Textures depend only on the point and the face's texture seed (never on the
//! render seed), so a surface looks the same from every viewpoint of a data set. Values are
//! multipliers of the material's mean linear albedo, per channel.

use super::rng::{hash3, unit_f64};
use serde::{Deserialize, Serialize};

/// Which procedural pattern a material uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    /// Constant albedo (the `texture` strength is ignored).
    Uniform,
    /// Paint: very low-contrast, low-frequency mottling (orange peel, uneven film).
    Paint,
    /// Timber: growth rings across v, warped, with fibre streaks along u (the grain direction).
    Grain,
    /// Rust: large mottles between orange and dark brown, and small dark pits.
    Rust,
    /// Grit-blasted steel: fine random speckle of grey with occasional bright grit glints.
    Speckle,
}

/// Smooth value noise in [0, 1] on the integer lattice, bilinear with a smoothstep blend.
#[inline]
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (ix, iy) = (xf as i64, yf as i64);
    let (tx, ty) = (x - xf, y - yf);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let h = |i: i64, j: i64| unit_f64(hash3(seed, i as u64, j as u64));
    let a = h(ix, iy);
    let b = h(ix + 1, iy);
    let c = h(ix, iy + 1);
    let d = h(ix + 1, iy + 1);
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

/// Fractal sum of `octaves` value-noise layers, normalised to [0, 1].
#[inline]
fn fbm(x: f64, y: f64, seed: u64, octaves: u32) -> f64 {
    let (mut sum, mut amp, mut norm, mut f) = (0.0, 1.0, 0.0, 1.0);
    for o in 0..octaves {
        sum += amp * value_noise(x * f, y * f, seed.wrapping_add(o as u64 * 7919));
        norm += amp;
        amp *= 0.5;
        f *= 2.03;
    }
    sum / norm
}

#[inline]
fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn lerp3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// The albedo multiplier (per channel, around 1) of `pattern` at face coordinates (u, v) metres.
/// `strength` scales the contrast (0 = uniform, 1 = the default look), `scale_m` the feature size.
pub fn multiplier(
    pattern: Pattern,
    u: f64,
    v: f64,
    seed: u64,
    strength: f64,
    scale_m: f64,
) -> [f64; 3] {
    if strength == 0.0 || pattern == Pattern::Uniform {
        return [1.0; 3];
    }
    let s = strength;
    let sc = scale_m.max(1e-4);
    let m = match pattern {
        Pattern::Uniform => [1.0; 3],
        Pattern::Paint => {
            let n = fbm(u / sc, v / sc, seed, 3) - 0.5;
            let k = 1.0 + 0.06 * n;
            [k, k, k]
        }
        Pattern::Grain => {
            // rings across v (spacing = scale), warped by low-frequency noise; fibres along u
            let warp = 2.5 * (fbm(u / (30.0 * sc), v / (6.0 * sc), seed, 3) - 0.5);
            let t = v / sc + warp;
            let ring = t - t.floor();
            let late = smoothstep(0.55, 0.8, ring) * (1.0 - smoothstep(0.9, 1.0, ring));
            let fibre = value_noise(u / (2.0 * sc), v / (0.08 * sc), seed ^ 0xF1B2) - 0.5;
            let board = fbm(u / (40.0 * sc), v / (40.0 * sc), seed ^ 0xB0A2, 2) - 0.5;
            let early = [1.12, 1.12, 1.14];
            let latewood = [0.70, 0.62, 0.56];
            let c = lerp3(early, latewood, late);
            let k = 1.0 + 0.10 * fibre + 0.12 * board;
            [c[0] * k, c[1] * k, c[2] * k]
        }
        Pattern::Rust => {
            // mottles: orange-red scale vs dark brown, two octaves of structure
            let mt = fbm(u / (4.0 * sc), v / (4.0 * sc), seed, 4);
            let t = smoothstep(0.3, 0.7, mt);
            let orange = [1.18, 1.25, 1.20];
            let dark = [0.62, 0.55, 0.55];
            let mut c = lerp3(dark, orange, t);
            // pits: at most one per cell of size `scale`, radius 0.1–0.25 of the cell
            let (cx, cy) = ((u / sc).floor(), (v / sc).floor());
            let h = hash3(seed ^ 0x9175, cx as i64 as u64, cy as i64 as u64);
            if unit_f64(h) < 0.35 {
                let px = cx + 0.2 + 0.6 * unit_f64(h.rotate_left(17));
                let py = cy + 0.2 + 0.6 * unit_f64(h.rotate_left(34));
                let r = 0.1 + 0.15 * unit_f64(h.rotate_left(51));
                let d = ((u / sc - px).powi(2) + (v / sc - py).powi(2)).sqrt();
                if d < r {
                    let depth = 1.0 - 0.6 * (1.0 - d / r);
                    c = [c[0] * depth * 0.8, c[1] * depth * 0.75, c[2] * depth * 0.75];
                }
            }
            let fine =
                1.0 + 0.08 * (value_noise(u / (0.3 * sc), v / (0.3 * sc), seed ^ 0x33) - 0.5);
            [c[0] * fine, c[1] * fine, c[2] * fine]
        }
        Pattern::Speckle => {
            // fine speckle at the grit scale, occasional bright glints, slight large-scale shading
            let (cx, cy) = ((u / sc).floor(), (v / sc).floor());
            let h = hash3(seed ^ 0x5BEC, cx as i64 as u64, cy as i64 as u64);
            let grit = unit_f64(h) - 0.5;
            let glint = if unit_f64(h.rotate_left(23)) < 0.04 {
                0.5
            } else {
                0.0
            };
            let tint = 0.03 * (unit_f64(h.rotate_left(41)) - 0.5);
            let broad = fbm(u / (60.0 * sc), v / (60.0 * sc), seed, 2) - 0.5;
            let k = 1.0 + 0.5 * grit + glint + 0.12 * broad;
            [k * (1.0 - tint), k, k * (1.0 + tint)]
        }
    };
    // blend towards 1 by strength
    [
        1.0 + (m[0] - 1.0) * s,
        1.0 + (m[1] - 1.0) * s,
        1.0 + (m[2] - 1.0) * s,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_zero_strength_are_one() {
        assert_eq!(
            multiplier(Pattern::Uniform, 0.3, 0.2, 1, 1.0, 0.01),
            [1.0; 3]
        );
        assert_eq!(multiplier(Pattern::Rust, 0.3, 0.2, 1, 0.0, 0.01), [1.0; 3]);
    }

    #[test]
    fn textures_vary_and_stay_positive() {
        for p in [
            Pattern::Paint,
            Pattern::Grain,
            Pattern::Rust,
            Pattern::Speckle,
        ] {
            let mut lo = f64::MAX;
            let mut hi = f64::MIN;
            for i in 0..2000 {
                let (u, v) = (i as f64 * 0.00137, (i * 7 % 113) as f64 * 0.0021);
                let m = multiplier(p, u, v, 42, 1.0, 0.006);
                for c in m {
                    assert!(c > 0.0 && c.is_finite(), "{p:?} {c}");
                    lo = lo.min(c);
                    hi = hi.max(c);
                }
            }
            assert!(hi - lo > 0.03, "{p:?} does not vary: {lo}..{hi}");
        }
    }

    #[test]
    fn deterministic_in_position() {
        let a = multiplier(Pattern::Grain, 0.123, 0.456, 7, 1.0, 0.008);
        let b = multiplier(Pattern::Grain, 0.123, 0.456, 7, 1.0, 0.008);
        assert_eq!(a, b);
    }
}
