//! Class colour pictures with paper 1's scheme (Fig. 9, 11): blue = painted, teal = timber,
//! yellow = rusted, red = blasted; any other class gets a distinct colour from a fixed list, and
//! unclassified pixels are black. Also the 8-bit label image (255 = unclassified).

use super::posterior::PosteriorImage;
use crate::frame::{LabelImage, RgbImage, IGNORE_LABEL};

/// Colours of the paper's four classes, by name.
const PAPER: [(&str, [u8; 3]); 4] = [
    ("painted", [0, 0, 255]),
    ("timber", [0, 160, 160]),
    ("rusted", [255, 230, 0]),
    ("blasted", [230, 0, 0]),
];

/// Colours for other classes, none close to the paper's or to black.
const OTHERS: [[u8; 3]; 10] = [
    [0, 200, 0],
    [220, 0, 220],
    [255, 140, 0],
    [255, 255, 255],
    [140, 90, 40],
    [120, 120, 255],
    [150, 150, 150],
    [120, 255, 170],
    [128, 0, 64],
    [200, 255, 100],
];

/// One colour per class: the paper's colour for its four class names, distinct others for the
/// rest (cycling after ten).
pub fn class_colours(classes: &[String]) -> Vec<[u8; 3]> {
    let mut next = 0;
    classes
        .iter()
        .map(|name| {
            let lower = name.to_ascii_lowercase();
            PAPER
                .iter()
                .find(|(n, _)| *n == lower)
                .map(|(_, c)| *c)
                .unwrap_or_else(|| {
                    let c = OTHERS[next % OTHERS.len()];
                    next += 1;
                    c
                })
        })
        .collect()
}

/// The most probable class per pixel (255 where unclassified).
pub fn label_image(posteriors: &PosteriorImage) -> LabelImage {
    let mut l = LabelImage::new(posteriors.width, posteriors.height);
    for (i, out) in l.data.iter_mut().enumerate() {
        *out = posteriors
            .argmax(i)
            .map_or(IGNORE_LABEL, |(c, _)| c.min(254) as u8);
    }
    l
}

/// Colour picture of a label image (black where unclassified).
pub fn class_picture(labels: &LabelImage, colours: &[[u8; 3]]) -> RgbImage {
    let mut img = RgbImage::new(labels.width, labels.height);
    for (px, &l) in img.data.chunks_exact_mut(3).zip(&labels.data) {
        if let Some(c) = colours.get(l as usize) {
            px.copy_from_slice(c);
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_colours_by_name_and_distinct_others() {
        let names: Vec<String> = ["timber", "moss", "painted", "concrete", "rusted", "blasted"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let c = class_colours(&names);
        assert_eq!(c[0], [0, 160, 160]);
        assert_eq!(c[2], [0, 0, 255]);
        assert_eq!(c[4], [255, 230, 0]);
        assert_eq!(c[5], [230, 0, 0]);
        for i in 0..c.len() {
            assert_ne!(c[i], [0, 0, 0]);
            for j in 0..i {
                assert_ne!(c[i], c[j]);
            }
        }
    }

    #[test]
    fn unclassified_is_black_and_255() {
        let mut p = PosteriorImage::unclassified(2, 1, 2);
        p.data[0..2].copy_from_slice(&[0.3, 0.7]);
        let l = label_image(&p);
        assert_eq!(l.data, vec![1, IGNORE_LABEL]);
        let img = class_picture(&l, &[[0, 0, 255], [0, 160, 160]]);
        assert_eq!(img.data, vec![0, 160, 160, 0, 0, 0]);
    }
}
