//! Pictures of the map: orthographic splats of the surfels seen from the structure's main views
//! (front: from −x looking along +x, the robot's side for structures in front of a robot base;
//! top: from above; side: from −y), coloured by class (the paper's colours) or by confidence
//! (max posterior on a viridis ramp from 1/K to 1), with a title and a legend drawn in the
//! built-in bitmap font. The nearest surfel to the viewer wins each pixel.

use std::path::{Path, PathBuf};

use super::colour::{class_colour, ramp};
use super::font::{draw_text, text_width, GLYPH};
use super::table::SurfelRow;
use crate::error::{Error, Result};
use crate::frame::RgbImage;

/// A main view of the structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From −x looking along +x (image right = −y, up = +z).
    Front,
    /// From above looking down (image right = −y, up = +x).
    Top,
    /// From −y looking along +y (image right = +x, up = +z).
    Side,
}

impl View {
    /// All views.
    pub const ALL: [View; 3] = [View::Front, View::Top, View::Side];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Top => "top",
            View::Side => "side",
        }
    }

    /// (image right, image up, nearness) of a point: larger nearness is closer to the viewer.
    fn project(self, p: &[f64; 3]) -> (f64, f64, f64) {
        match self {
            View::Front => (-p[1], p[2], -p[0]),
            View::Top => (-p[1], p[0], p[2]),
            View::Side => (p[0], p[2], -p[1]),
        }
    }
}

/// What the colours show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colouring {
    /// The most probable class.
    Class,
    /// The max posterior.
    Confidence,
}

impl Colouring {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Colouring::Class => "class",
            Colouring::Confidence => "confidence",
        }
    }
}

const BLACK: [u8; 3] = [0, 0, 0];

fn fill(img: &mut RgbImage, x0: usize, y0: usize, w: usize, h: usize, c: [u8; 3]) {
    for y in y0..(y0 + h).min(img.height) {
        for x in x0..(x0 + w).min(img.width) {
            let i = 3 * (y * img.width + x);
            img.data[i..i + 3].copy_from_slice(&c);
        }
    }
}

/// Render one picture `width_px` wide (the height follows the map's extent, at most `width_px`).
pub fn render(
    rows: &[SurfelRow],
    classes: &[String],
    cell_size_m: f64,
    view: View,
    colouring: Colouring,
    width_px: usize,
) -> RgbImage {
    let scale_text = 2;
    let line = (GLYPH.1 + 3) * scale_text;
    let margin = 10;
    let legend_h = match colouring {
        Colouring::Class => classes.len().div_ceil(3) * (line + 4) + 8,
        Colouring::Confidence => 2 * line + 16,
    };
    let width_px = width_px.max(200);
    let proj: Vec<(f64, f64, f64)> = rows.iter().map(|r| view.project(&r.position)).collect();
    let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(u, v, _) in &proj {
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    if proj.is_empty() {
        (u0, u1, v0, v1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (eu, ev) = ((u1 - u0).max(cell_size_m), (v1 - v0).max(cell_size_m));
    let inner = (width_px - 2 * margin) as f64;
    let scale = (inner / eu).min(inner / ev);
    let plot_w = width_px;
    let plot_h = (ev * scale).ceil() as usize + 2 * margin;
    let top = line + 6;
    let height = top + plot_h + legend_h;
    let mut img = RgbImage {
        width: plot_w,
        height,
        data: vec![255; 3 * plot_w * height],
    };
    let title = format!("{} view - {}", view.name(), colouring.name());
    draw_text(&mut img, margin, 4, &title, scale_text, BLACK);
    // z-buffered square splats
    let splat = (cell_size_m * scale).ceil() as usize + 1;
    let mut depth = vec![f64::NEG_INFINITY; plot_w * plot_h];
    let k = classes.len().max(1);
    for (r, &(u, v, near)) in rows.iter().zip(&proj) {
        let colour = match colouring {
            Colouring::Class => class_colour(classes, r.label as usize),
            Colouring::Confidence => {
                let lo = 1.0 / k as f64;
                ramp((r.confidence - lo) / (1.0 - lo).max(1e-9))
            }
        };
        let cx = margin as f64 + (u - u0) * scale;
        let cy = margin as f64 + (v1 - v) * scale;
        let x0 = (cx - splat as f64 / 2.0).round().max(0.0) as usize;
        let y0 = (cy - splat as f64 / 2.0).round().max(0.0) as usize;
        for y in y0..(y0 + splat).min(plot_h) {
            for x in x0..(x0 + splat).min(plot_w) {
                let d = &mut depth[y * plot_w + x];
                if near > *d {
                    *d = near;
                    let i = 3 * ((top + y) * plot_w + x);
                    img.data[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    // legend
    let ly = top + plot_h + 4;
    match colouring {
        Colouring::Class => {
            let col_w = (plot_w - 2 * margin) / 3;
            for (c, name) in classes.iter().enumerate() {
                let x = margin + (c % 3) * col_w;
                let y = ly + (c / 3) * (line + 4);
                let box_s = GLYPH.1 * scale_text + 2;
                fill(&mut img, x, y, box_s, box_s, BLACK);
                fill(
                    &mut img,
                    x + 1,
                    y + 1,
                    box_s - 2,
                    box_s - 2,
                    class_colour(classes, c),
                );
                draw_text(&mut img, x + box_s + 6, y + 1, name, scale_text, BLACK);
            }
        }
        Colouring::Confidence => {
            let lo = 1.0 / k as f64;
            let bar_w = plot_w - 2 * margin;
            for x in 0..bar_w {
                let t = x as f64 / (bar_w - 1).max(1) as f64;
                fill(&mut img, margin + x, ly, 1, line, ramp(t));
            }
            let left = format!("{lo:.2}");
            draw_text(&mut img, margin, ly + line + 4, &left, scale_text, BLACK);
            let mid = "max posterior";
            let mx = (plot_w.saturating_sub(text_width(mid, scale_text))) / 2;
            draw_text(&mut img, mx, ly + line + 4, mid, scale_text, BLACK);
            let right = "1.00";
            let rx = plot_w - margin - text_width(right, scale_text);
            draw_text(&mut img, rx, ly + line + 4, right, scale_text, BLACK);
        }
    }
    img
}

/// Narrowest picture, pixels (room for the legend and the scale bar).
pub const MIN_WIDTH_PX: usize = 200;
/// Widest picture, pixels (a 16384² RGB picture is 0.8 GB).
pub const MAX_WIDTH_PX: usize = 16384;

/// Check a picture width asked for: [`MIN_WIDTH_PX`]–[`MAX_WIDTH_PX`].
pub fn check_width(width_px: usize) -> Result<()> {
    if (MIN_WIDTH_PX..=MAX_WIDTH_PX).contains(&width_px) {
        Ok(())
    } else {
        Err(Error::InvalidInput(format!(
            "picture width {width_px} px must be {MIN_WIDTH_PX}–{MAX_WIDTH_PX}"
        )))
    }
}

/// The names of the six pictures [`write_all`] writes.
pub fn file_names() -> Vec<String> {
    let mut names = Vec::new();
    for colouring in [Colouring::Class, Colouring::Confidence] {
        for view in View::ALL {
            names.push(format!("{}_{}.png", colouring.name(), view.name()));
        }
    }
    names
}

/// Write the six pictures (`{class,confidence}_{front,top,side}.png`, [`file_names`]) into
/// `dir` (created if missing); returns their paths. The width must pass [`check_width`].
pub fn write_all(
    dir: &Path,
    rows: &[SurfelRow],
    classes: &[String],
    cell_size_m: f64,
    width_px: usize,
) -> Result<Vec<PathBuf>> {
    check_width(width_px)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for colouring in [Colouring::Class, Colouring::Confidence] {
        for view in View::ALL {
            let img = render(rows, classes, cell_size_m, view, colouring, width_px);
            let p = dir.join(format!("{}_{}.png", colouring.name(), view.name()));
            img.write_png(&p)?;
            out.push(p);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(x: f64, y: f64, z: f64, label: u8, confidence: f64) -> SurfelRow {
        SurfelRow {
            position: [x, y, z],
            normal: [-1.0, 0.0, 0.0],
            label,
            confidence,
            probabilities: vec![confidence, 1.0 - confidence],
            entropy: 0.0,
            observations: 1,
            pixels: 1,
            weight: 1.0,
            area_m2: 1e-4,
            kd: [0.0; 3],
            best_incidence_deg: 0.0,
            best_distance_m: 0.5,
        }
    }

    #[test]
    fn front_view_shows_nearest_surfel_in_class_colour() {
        let classes = vec!["painted".to_string(), "rusted".to_string()];
        // a near painted surfel hides a far rusted one at the same (y, z); another rusted one
        let rows = vec![
            row(1.0, 0.0, 0.0, 1, 0.9),
            row(0.5, 0.0, 0.0, 0, 0.9),
            row(0.5, -1.0, 1.0, 1, 0.9),
        ];
        let img = render(&rows, &classes, 0.01, View::Front, Colouring::Class, 400);
        let count = |c: [u8; 3]| {
            (0..img.width * img.height)
                .filter(|&i| img.data[3 * i..3 * i + 3] == c)
                .count()
        };
        let blue = class_colour(&classes, 0);
        let yellow = class_colour(&classes, 1);
        let legend_box = (GLYPH.1 * 2) * (GLYPH.1 * 2);
        // one visible splat of each colour plus its legend box: the hidden rusted one adds nothing
        assert!(
            count(blue) > legend_box,
            "the near painted surfel is visible"
        );
        assert_eq!(count(yellow), count(blue));
    }
}
