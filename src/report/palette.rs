//! Class colours: the colour scheme of paper 1 (Fig. 9 and Fig. 11: blue = painted, teal = timber,
//! yellow = rusted, red = blasted), so the report, the PLY and the pictures read like the paper's
//! figures; further classes get distinct colours from a fixed list. Colours are 8-bit sRGB.

/// The paper's colour for a class name (matched case-insensitively on the name's first word
/// stem: `painted`, `timber`/`wood`, `rust`, `blast`), or `None` for other names.
pub fn paper_colour(name: &str) -> Option<[u8; 3]> {
    let n = name.to_ascii_lowercase();
    if n.contains("paint") {
        Some([31, 94, 222]) // blue
    } else if n.contains("timber") || n.contains("wood") {
        Some([0, 160, 160]) // teal
    } else if n.contains("rust") {
        Some([240, 200, 0]) // yellow
    } else if n.contains("blast") {
        Some([215, 40, 40]) // red
    } else {
        None
    }
}

/// Colours for further classes, distinct from the paper's four.
const OTHERS: [[u8; 3]; 6] = [
    [140, 80, 200],
    [90, 170, 60],
    [230, 120, 30],
    [120, 120, 120],
    [200, 90, 160],
    [70, 50, 30],
];

/// The colour of each class in `names`: the paper's where it has one, then the fixed list.
pub fn class_colours<S: AsRef<str>>(names: &[S]) -> Vec<[u8; 3]> {
    let mut next = 0;
    names
        .iter()
        .map(|n| {
            paper_colour(n.as_ref()).unwrap_or_else(|| {
                let c = OTHERS[next % OTHERS.len()];
                next += 1;
                c
            })
        })
        .collect()
}

/// `#rrggbb` of a colour.
pub fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_scheme() {
        let c = class_colours(&["painted", "Timber", "rusted", "grit-blasted", "other"]);
        assert_eq!(hex(c[0]), "#1f5ede");
        assert!(c[0][2] > c[0][0] && c[0][2] > c[0][1]); // blue
        assert!(c[1][0] == 0 && c[1][1] == c[1][2]); // teal
        assert!(c[2][0] > 200 && c[2][1] > 150 && c[2][2] < 50); // yellow
        assert!(c[3][0] > 200 && c[3][1] < 60); // red
        assert_eq!(c[4], OTHERS[0]);
    }
}
