//! Class and confidence colours. Classes follow the first paper's figures (blue painted steel,
//! teal timber, yellow rusted steel, red grit-blasted steel; others distinct), from the shared
//! `classify::palette`. Confidence uses a perceptually ordered dark-blue → yellow ramp
//! (viridis anchors).

/// Colour of class `index` of `classes`: the paper's colour for its four names, distinct others
/// for the rest (the same colours as `surfmap classify`'s pictures, `classify::palette`).
pub fn class_colour(classes: &[String], index: usize) -> [u8; 3] {
    crate::classify::palette::class_colours(classes)
        .get(index)
        .copied()
        .unwrap_or([0, 0, 0])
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
        let names: Vec<String> = ["painted", "timber", "rusted", "blasted", "x", "y"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let b = class_colour(&names, 0);
        assert!(b[2] > b[0] && b[2] > b[1]);
        let r = class_colour(&names, 3);
        assert!(r[0] > r[1] && r[0] > r[2]);
        assert_ne!(class_colour(&names, 4), class_colour(&names, 5));
        assert_eq!(ramp(0.0), [68, 1, 84]);
        assert_eq!(ramp(1.0), [253, 231, 37]);
        assert_eq!(ramp(f64::NAN), [68, 1, 84]);
    }
}
