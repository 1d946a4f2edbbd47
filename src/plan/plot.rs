//! Line charts as PNG, drawn directly with the `image` crate: stacked panels sharing an x axis,
//! each with axes, tick labels, gridlines, one coloured polyline per series, optional horizontal
//! reference lines, and a legend. Text uses a built-in 5×7 bitmap font (upper case, digits and a
//! little punctuation), so no font file is needed. Used for the curves of
//! `surfmap simulate inspect`.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::error::{Error, Result};

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Line colour.
    pub colour: [u8; 3],
    /// (x, y) points in data units, drawn in order.
    pub points: Vec<(f64, f64)>,
}

/// One panel of the chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Text above the panel.
    pub title: String,
    /// Bottom and top of the y axis, data units.
    pub y_range: (f64, f64),
    /// The curves.
    pub series: Vec<Series>,
    /// Horizontal reference lines (y value, label), drawn dashed.
    pub references: Vec<(f64, String)>,
}

/// A chart of stacked panels sharing one x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Label of the shared x axis.
    pub x_label: String,
    /// Left and right of the x axis, data units.
    pub x_range: (f64, f64),
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

const GLYPHS: &[(char, [u8; 7])] = &[
    ('0', [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E]),
    ('1', [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('2', [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F]),
    ('3', [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E]),
    ('4', [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02]),
    ('5', [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E]),
    ('6', [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E]),
    ('7', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08]),
    ('8', [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E]),
    ('9', [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C]),
    ('A', [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11]),
    ('B', [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E]),
    ('C', [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E]),
    ('D', [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C]),
    ('E', [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F]),
    ('F', [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10]),
    ('G', [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F]),
    ('H', [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11]),
    ('I', [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('J', [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C]),
    ('K', [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11]),
    ('L', [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F]),
    ('M', [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11]),
    ('N', [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11]),
    ('O', [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E]),
    ('P', [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10]),
    ('Q', [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D]),
    ('R', [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11]),
    ('S', [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E]),
    ('T', [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04]),
    ('U', [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E]),
    ('V', [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04]),
    ('W', [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A]),
    ('X', [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11]),
    ('Y', [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04]),
    ('Z', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F]),
    ('%', [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03]),
    ('.', [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C]),
    (',', [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08]),
    ('-', [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00]),
    ('(', [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02]),
    (')', [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08]),
    ('/', [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00]),
    (':', [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00]),
    ('=', [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00]),
    ('+', [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00]),
];

/// Pixel scale of the font (each font dot is SCALE × SCALE pixels).
const SCALE: i64 = 2;
const CHAR_W: i64 = 6 * SCALE;

fn glyph(c: char) -> [u8; 7] {
    let c = c.to_ascii_uppercase();
    GLYPHS
        .iter()
        .find(|(g, _)| *g == c)
        .map_or([0; 7], |(_, b)| *b)
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// Draw `text` with its top-left corner at (x, y).
fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, c: [u8; 3]) {
    for (n, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    for dy in 0..SCALE {
                        for dx in 0..SCALE {
                            put(
                                img,
                                x + n as i64 * CHAR_W + col * SCALE + dx,
                                y + row as i64 * SCALE + dy,
                                c,
                            );
                        }
                    }
                }
            }
        }
    }
}

fn text_width(s: &str) -> i64 {
    s.chars().count() as i64 * CHAR_W
}

/// A line of the given thickness (Bresenham, square pen); `dash` > 0 draws dashes of that length.
fn line(img: &mut RgbImage, a: (i64, i64), b: (i64, i64), c: [u8; 3], thick: i64, dash: i64) {
    let (mut x, mut y) = a;
    let dx = (b.0 - a.0).abs();
    let dy = -(b.1 - a.1).abs();
    let sx = if a.0 < b.0 { 1 } else { -1 };
    let sy = if a.1 < b.1 { 1 } else { -1 };
    let mut err = dx + dy;
    let mut step = 0i64;
    loop {
        if dash == 0 || (step / dash) % 2 == 0 {
            for oy in -(thick / 2)..=(thick - 1) / 2 {
                for ox in -(thick / 2)..=(thick - 1) / 2 {
                    put(img, x + ox, y + oy, c);
                }
            }
        }
        step += 1;
        if x == b.0 && y == b.1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

fn fmt_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round() as i64)
    } else {
        format!("{v:.1}")
    }
}

/// A "nice" tick step giving about `n` ticks over `span`.
fn tick_step(span: f64, n: f64) -> f64 {
    let raw = span / n;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Draw the chart (width × height pixels).
pub fn draw(chart: &Chart, width: u32, height: u32) -> RgbImage {
    let white = [255, 255, 255];
    let black = [0, 0, 0];
    let grey = [215, 215, 215];
    let mut img = RgbImage::from_pixel(width, height, Rgb(white));
    let (w, h) = (width as i64, height as i64);
    let left = 80;
    let right = w - 20;
    let legend_h = 36;
    let bottom_axis = 50;
    let top = legend_h;
    let n = chart.panels.len().max(1) as i64;
    let panel_h = (h - top - bottom_axis) / n;
    let (x0, x1) = chart.x_range;
    let xs = |x: f64| left + ((x - x0) / (x1 - x0) * (right - left) as f64).round() as i64;
    // Legend: the series of the first panel.
    if let Some(p) = chart.panels.first() {
        let mut lx = left;
        for s in &p.series {
            line(&mut img, (lx, 18), (lx + 30, 18), s.colour, 4, 0);
            text(&mut img, lx + 38, 11, &s.name, black);
            lx += 38 + text_width(&s.name) + 30;
        }
    }
    let xstep = tick_step(x1 - x0, 10.0);
    for (pi, p) in chart.panels.iter().enumerate() {
        let ptop = top + pi as i64 * panel_h + 22;
        let pbot = top + (pi as i64 + 1) * panel_h - 8;
        let (y0, y1) = p.y_range;
        let ys = |y: f64| {
            pbot - ((y.clamp(y0, y1) - y0) / (y1 - y0) * (pbot - ptop) as f64).round() as i64
        };
        text(&mut img, left, ptop - 18, &p.title, black);
        // grid and ticks
        let ystep = tick_step(y1 - y0, 4.0);
        let mut t = (y0 / ystep).ceil() * ystep;
        while t <= y1 + 1e-9 {
            let y = ys(t);
            line(&mut img, (left, y), (right, y), grey, 1, 0);
            let s = fmt_tick(t);
            text(&mut img, left - 8 - text_width(&s), y - 7, &s, black);
            t += ystep;
        }
        let mut t = (x0 / xstep).ceil() * xstep;
        while t <= x1 + 1e-9 {
            let x = xs(t);
            line(&mut img, (x, ptop), (x, pbot), grey, 1, 0);
            if pi + 1 == chart.panels.len() {
                let s = fmt_tick(t);
                text(&mut img, x - text_width(&s) / 2, pbot + 8, &s, black);
            }
            t += xstep;
        }
        for (v, label) in &p.references {
            let y = ys(*v);
            line(&mut img, (left, y), (right, y), [90, 90, 90], 1, 6);
            text(
                &mut img,
                right - text_width(label) - 4,
                y - 18,
                label,
                [90, 90, 90],
            );
        }
        line(&mut img, (left, ptop), (left, pbot), black, 2, 0);
        line(&mut img, (left, pbot), (right, pbot), black, 2, 0);
        for s in &p.series {
            for seg in s.points.windows(2) {
                line(
                    &mut img,
                    (xs(seg[0].0), ys(seg[0].1)),
                    (xs(seg[1].0), ys(seg[1].1)),
                    s.colour,
                    3,
                    0,
                );
            }
        }
    }
    let lbl = &chart.x_label;
    text(
        &mut img,
        (left + right) / 2 - text_width(lbl) / 2,
        h - 22,
        lbl,
        black,
    );
    img
}

/// Draw the chart and write it as PNG atomically.
pub fn write_png(chart: &Chart, width: u32, height: u32, path: &Path) -> Result<()> {
    let img = draw(chart, width, height);
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| Error::InvalidInput(format!("cannot encode {}: {e}", path.display())))?;
    crate::atomic::write_bytes(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_drawn_in_their_colour_where_the_data_are() {
        let chart = Chart {
            x_label: "views".into(),
            x_range: (0.0, 10.0),
            panels: vec![Panel {
                title: "coverage %".into(),
                y_range: (0.0, 100.0),
                series: vec![Series {
                    name: "nbv".into(),
                    colour: [200, 0, 0],
                    points: vec![(0.0, 50.0), (10.0, 50.0)],
                }],
                references: vec![(95.0, "95 %".into())],
            }],
        };
        let img = draw(&chart, 400, 300);
        // A horizontal red line at y = 50 %: the middle column has red pixels half way down the
        // plot area, and the legend has red too.
        let red = |x: u32, y0: u32, y1: u32| (y0..y1).any(|y| img.get_pixel(x, y).0 == [200, 0, 0]);
        assert!(red(240, 100, 200));
        assert!(red(90, 10, 30));
        assert!(!red(240, 200, 300));
    }

    #[test]
    fn every_letter_used_in_labels_has_a_glyph() {
        for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789%.-()/:=".chars() {
            assert!(glyph(c).iter().any(|&b| b != 0), "{c}");
        }
        assert!(glyph(' ').iter().all(|&b| b == 0));
    }
}
