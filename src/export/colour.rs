//! Class and confidence colours. Classes follow the first paper's figures: blue painted steel,
//! teal timber, yellow rusted steel, red grit-blasted steel; other class names get distinct
//! colours from a fixed palette. Confidence uses a perceptually ordered dark-blue → yellow ramp
//! (viridis anchors).

/// Colour of a class by name (the paper's scheme) or, for other names, by its index.
pub fn class_colour(name: &str, index: usize) -> [u8; 3] {
    match name {
        "painted" => [30, 80, 220],
        "timber" => [0, 150, 150],
        "rusted" => [235, 200, 20],
        "blasted" => [210, 30, 30],
        _ => {
            const PALETTE: [[u8; 3]; 8] = [
                [150, 60, 190],
                [60, 170, 60],
                [240, 120, 20],
                [120, 120, 120],
                [230, 100, 170],
                [110, 70, 30],
                [0, 200, 255],
                [160, 200, 40],
            ];
            PALETTE[index % PALETTE.len()]
        }
    }
}

/// Colour of a value in [0, 1] on the viridis ramp (clamped).
pub fn ramp(t: f64) -> [u8; 3] {
    const ANCHORS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (ANCHORS.len() - 1) as f64;
    let i = (x.floor() as usize).min(ANCHORS.len() - 2);
    let f = x - i as f64;
    let mut out = [0u8; 3];
    for c in 0..3 {
        out[c] = (ANCHORS[i][c] * (1.0 - f) + ANCHORS[i + 1][c] * f).round() as u8;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_colours_and_ramp_ends() {
        let b = class_colour("painted", 0);
        assert!(b[2] > b[0] && b[2] > b[1]);
        let r = class_colour("blasted", 3);
        assert!(r[0] > r[1] && r[0] > r[2]);
        assert_ne!(class_colour("x", 0), class_colour("y", 1));
        assert_eq!(ramp(0.0), [68, 1, 84]);
        assert_eq!(ramp(1.0), [253, 231, 37]);
        assert_eq!(ramp(f64::NAN), [68, 1, 84]);
    }
}
