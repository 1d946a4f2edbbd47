//! CIE 1976 L*a*b* from linear RGB (paper 1, section II.D, eqs. 13–16): linear RGB with the sRGB
//! (ITU-R BT.709) primaries is mapped to CIE XYZ for the D65 white point, then to L*a*b* relative
//! to that white. The frame's `rgb.png` is already linear (no gamma), so no transfer function is
//! applied. The paper's eqs. 14–15 have a typesetting slip (`Y/Y0`, `Z/Z0` instead of `f(Y/Y0)`,
//! `f(Z/Z0)`); the standard CIE formulas are implemented, with the exact rationals
//! ε = 216/24389 ≈ 0.008856 and κ/116 = 24389/3132 ≈ 7.787 of eq. 16.

use rayon::prelude::*;

use crate::features::FeatureImage;
use crate::frame::RgbImage;

/// D65 reference white (X0, Y0, Z0), Y normalised to 1 (CIE 1931 2° observer).
pub const D65_WHITE: [f64; 3] = [0.95047, 1.0, 1.08883];

/// Linear sRGB → XYZ (D65), derived from the sRGB primaries and the D65 white point.
pub const SRGB_TO_XYZ: [[f64; 3]; 3] = [
    [0.412_456_4, 0.357_576_1, 0.180_437_5],
    [0.212_672_9, 0.715_152_2, 0.072_175_0],
    [0.019_333_9, 0.119_192_0, 0.950_304_1],
];

/// A colour in CIE L*a*b*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lab {
    /// Lightness L*, 0 (black) to 100 (white).
    pub l: f64,
    /// Green (−) to red (+).
    pub a: f64,
    /// Blue (−) to yellow (+).
    pub b: f64,
}

/// CIE XYZ (Y of the white = 1) of linear RGB in [0, 1].
#[inline]
pub fn linear_rgb_to_xyz(rgb: [f64; 3]) -> [f64; 3] {
    let m = &SRGB_TO_XYZ;
    [
        m[0][0] * rgb[0] + m[0][1] * rgb[1] + m[0][2] * rgb[2],
        m[1][0] * rgb[0] + m[1][1] * rgb[1] + m[1][2] * rgb[2],
        m[2][0] * rgb[0] + m[2][1] * rgb[1] + m[2][2] * rgb[2],
    ]
}

/// Eq. 16: the cube root with its linear segment near black.
#[inline]
fn f(t: f64) -> f64 {
    const EPSILON: f64 = 216.0 / 24389.0;
    const SLOPE: f64 = 24389.0 / 27.0 / 116.0;
    if t > EPSILON {
        t.cbrt()
    } else {
        SLOPE * t + 16.0 / 116.0
    }
}

/// Eqs. 13–15: L*a*b* of XYZ relative to the D65 white.
#[inline]
pub fn xyz_to_lab(xyz: [f64; 3]) -> Lab {
    let fx = f(xyz[0] / D65_WHITE[0]);
    let fy = f(xyz[1] / D65_WHITE[1]);
    let fz = f(xyz[2] / D65_WHITE[2]);
    Lab {
        l: 116.0 * fy - 16.0,
        a: 500.0 * (fx - fy),
        b: 200.0 * (fy - fz),
    }
}

/// L*a*b* of linear RGB in [0, 1] (sRGB primaries, D65).
#[inline]
pub fn linear_rgb_to_lab(rgb: [f64; 3]) -> Lab {
    xyz_to_lab(linear_rgb_to_xyz(rgb))
}

/// The a*, b* feature image (2 channels) of a linear 8-bit image (value / 255 = linear RGB).
pub fn ab_image(rgb: &RgbImage) -> FeatureImage {
    let mut out = FeatureImage::nan(rgb.width, rgb.height, 2);
    out.data
        .par_chunks_mut(2)
        .zip(rgb.data.par_chunks(3))
        .for_each(|(o, c)| {
            let lab = linear_rgb_to_lab([
                c[0] as f64 / 255.0,
                c[1] as f64 / 255.0,
                c[2] as f64 / 255.0,
            ]);
            o[0] = lab.a as f32;
            o[1] = lab.b as f32;
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sRGB transfer function (IEC 61966-2-1), to turn published 8-bit sRGB inputs into the
    /// linear values this module takes.
    fn srgb_decode(c: u8) -> f64 {
        let v = c as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    }

    /// Published sRGB (8-bit, D65, 2° observer) → CIE L*a*b* pairs, from Bruce Lindbloom's CIE
    /// colour calculator (http://www.brucelindbloom.com/index.html?ColorCalculator.html, sRGB
    /// working space, reference white D65), the values also tabulated by EasyRGB
    /// (https://www.easyrgb.com) for the sRGB primaries and secondaries.
    const REFERENCE: [([u8; 3], [f64; 3]); 8] = [
        ([255, 255, 255], [100.0, 0.0, 0.0]),
        ([255, 0, 0], [53.2408, 80.0925, 67.2032]),
        ([0, 255, 0], [87.7347, -86.1827, 83.1793]),
        ([0, 0, 255], [32.2970, 79.1875, -107.8602]),
        ([0, 255, 255], [91.1132, -48.0875, -14.1312]),
        ([255, 0, 255], [60.3242, 98.2343, -60.8249]),
        ([255, 255, 0], [97.1393, -21.5537, 94.4780]),
        ([128, 128, 128], [53.5850, 0.0, 0.0]),
    ];

    #[test]
    fn matches_published_srgb_lab_pairs_within_0_01() {
        for (srgb, lab) in REFERENCE {
            let lin = srgb.map(srgb_decode);
            let ours = linear_rgb_to_lab(lin);
            for (got, want, name) in [
                (ours.l, lab[0], "L*"),
                (ours.a, lab[1], "a*"),
                (ours.b, lab[2], "b*"),
            ] {
                assert!(
                    (got - want).abs() <= 0.01,
                    "sRGB {srgb:?}: {name} = {got:.4}, published {want}"
                );
            }
        }
    }

    #[test]
    fn black_and_the_linear_segment_are_continuous() {
        let black = linear_rgb_to_lab([0.0; 3]);
        assert!(black.l.abs() < 1e-12 && black.a.abs() < 1e-12 && black.b.abs() < 1e-12);
        let e = 216.0 / 24389.0;
        assert!((f(e * (1.0 - 1e-12)) - f(e * (1.0 + 1e-12))).abs() < 1e-9);
    }

    #[test]
    fn ab_is_independent_of_intensity_for_grey_and_image_matches_pixels() {
        let mut img = RgbImage::new(3, 1);
        img.data = vec![10, 10, 10, 200, 200, 200, 200, 30, 40];
        let ab = ab_image(&img);
        assert_eq!((ab.width, ab.height, ab.channels), (3, 1, 2));
        for i in 0..2 {
            assert!(ab.pixel(i)[0].abs() < 1e-3 && ab.pixel(i)[1].abs() < 1e-3);
        }
        let lab = linear_rgb_to_lab([200.0 / 255.0, 30.0 / 255.0, 40.0 / 255.0]);
        assert!((ab.pixel(2)[0] as f64 - lab.a).abs() < 1e-4);
        assert!((ab.pixel(2)[1] as f64 - lab.b).abs() < 1e-4);
    }
}
