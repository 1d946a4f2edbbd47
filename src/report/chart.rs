//! The inline SVG bar chart of the area per surface type: one horizontal bar per class, its length
//! the class's area (m²), the part still uncertain drawn hatched at the bar's end, in the class's
//! colour; and the small inline SVG histograms of the fitted reflectance parameters
//! ([`histogram_svg`]). Pure text output; no script needed to see it.

use super::data::{ClassArea, ClassInfo};
use super::html::{escape, hex};

/// The SVG element (as text) of the area chart.
pub fn area_chart_svg(rows: &[ClassArea], classes: &[ClassInfo]) -> String {
    let bar_h = 26.0;
    let gap = 12.0;
    let label_w = 130.0;
    let plot_w = 300.0;
    let value_w = 150.0;
    let width = label_w + plot_w + value_w;
    let height = rows.len() as f64 * (bar_h + gap) + gap + 24.0;
    let max_area = rows.iter().map(|r| r.area_m2).fold(0.0f64, f64::max);
    let scale = if max_area > 0.0 {
        plot_w / max_area
    } else {
        0.0
    };
    let mut s = format!(
        "<svg class=\"chart\" viewBox=\"0 0 {width} {height}\" role=\"img\" \
         aria-label=\"Area per surface type\" xmlns=\"http://www.w3.org/2000/svg\">\
         <defs><pattern id=\"hatch\" width=\"6\" height=\"6\" patternUnits=\"userSpaceOnUse\" \
         patternTransform=\"rotate(45)\"><rect width=\"6\" height=\"6\" fill=\"#fff\" opacity=\"0.55\"/>\
         <line x1=\"0\" y1=\"0\" x2=\"0\" y2=\"6\" stroke=\"#333\" stroke-width=\"2\" opacity=\"0.35\"/>\
         </pattern></defs>"
    );
    for (i, r) in rows.iter().enumerate() {
        let y = gap + i as f64 * (bar_h + gap);
        let colour = classes
            .iter()
            .find(|c| c.name == r.class)
            .map(|c| hex(c.colour))
            .unwrap_or_else(|| "#888888".into());
        let w = r.area_m2 * scale;
        let wu = r.uncertain_area_m2.clamp(0.0, r.area_m2) * scale;
        s += &format!(
            "<text x=\"{lx}\" y=\"{ty}\" text-anchor=\"end\" class=\"chart-label\">{name}</text>\
             <rect x=\"{label_w}\" y=\"{y}\" width=\"{w:.2}\" height=\"{bar_h}\" rx=\"3\" fill=\"{colour}\"/>\
             <rect x=\"{ux:.2}\" y=\"{y}\" width=\"{wu:.2}\" height=\"{bar_h}\" fill=\"url(#hatch)\"/>\
             <text x=\"{vx:.2}\" y=\"{ty}\" class=\"chart-value\">{area} m² · {share}</text>",
            lx = label_w - 8.0,
            ty = y + bar_h * 0.68,
            name = escape(&r.class),
            ux = label_w + w - wu,
            vx = label_w + w + 6.0,
            area = format_sig(r.area_m2),
            share = format_percent(r.share),
        );
    }
    let ly = height - 10.0;
    s += &format!(
        "<rect x=\"{label_w}\" y=\"{ry}\" width=\"14\" height=\"10\" fill=\"#999\"/>\
         <rect x=\"{label_w}\" y=\"{ry}\" width=\"14\" height=\"10\" fill=\"url(#hatch)\"/>\
         <text x=\"{tx}\" y=\"{ly}\" class=\"chart-note\">hatched: still uncertain</text></svg>",
        ry = ly - 9.0,
        tx = label_w + 20.0,
    );
    s
}

/// A number with about four significant digits, no exponent for everyday sizes.
pub fn format_sig(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let v = if v == 0.0 { 0.0 } else { v }; // no "-0"
    let a = v.abs();
    let decimals = if a == 0.0 || a >= 1000.0 {
        0
    } else if a >= 100.0 {
        1
    } else if a >= 10.0 {
        2
    } else if a >= 1.0 {
        3
    } else if a >= 0.01 {
        4
    } else {
        6
    };
    format!("{v:.decimals$}")
}

/// A fraction in [0, 1] as a percentage with one decimal.
pub fn format_percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", v * 100.0)
    } else {
        "–".into()
    }
}

/// A small inline SVG histogram (`counts` bars of equal width, heights relative to the largest, in
/// `colour`), with `title` as its tooltip.
pub fn histogram_svg(counts: &[usize], colour: &str, title: &str) -> String {
    let (w, h) = (80.0, 22.0);
    let max = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let bw = w / counts.len().max(1) as f64;
    let mut s = format!(
        "<svg class=\"hist\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" role=\"img\" \
         aria-label=\"{t}\" xmlns=\"http://www.w3.org/2000/svg\"><title>{t}</title>\
         <line x1=\"0\" y1=\"{h}\" x2=\"{w}\" y2=\"{h}\" stroke=\"#999\" stroke-width=\"1\"/>",
        t = escape(title)
    );
    for (i, &c) in counts.iter().enumerate() {
        let bh = (h - 1.0) * c as f64 / max;
        s += &format!(
            "<rect x=\"{x:.2}\" y=\"{y:.2}\" width=\"{bw1:.2}\" height=\"{bh:.2}\" fill=\"{colour}\"/>",
            x = i as f64 * bw,
            y = h - bh,
            bw1 = (bw - 1.0).max(0.5),
        );
    }
    s + "</svg>"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats() {
        assert_eq!(format_sig(0.0), "0");
        assert_eq!(format_sig(-0.0), "0");
        assert_eq!(format_sig(1.23456), "1.235");
        assert_eq!(format_sig(0.0123456), "0.0123");
        assert_eq!(format_sig(1234.4), "1234");
        assert_eq!(format_percent(0.4567), "45.7 %");
        assert_eq!(format_percent(f64::NAN), "–");
    }

    #[test]
    fn bars_scale_with_area() {
        let rows = vec![
            ClassArea {
                class: "painted".into(),
                area_m2: 2.0,
                share: 2.0 / 3.0,
                mean_confidence: 0.9,
                uncertain_area_m2: 0.5,
            },
            ClassArea {
                class: "rusted".into(),
                area_m2: 1.0,
                share: 1.0 / 3.0,
                mean_confidence: 0.8,
                uncertain_area_m2: 0.0,
            },
        ];
        let classes = vec![
            ClassInfo {
                name: "painted".into(),
                colour: [1, 2, 3],
            },
            ClassInfo {
                name: "rusted".into(),
                colour: [4, 5, 6],
            },
        ];
        let svg = area_chart_svg(&rows, &classes);
        assert!(svg.contains("width=\"300.00\" height=\"26\" rx=\"3\" fill=\"#010203\""));
        assert!(svg.contains("width=\"150.00\" height=\"26\" rx=\"3\" fill=\"#040506\""));
        // uncertain part of painted: 0.5 m² of 2 m² → 75 px at the end of the 300 px bar
        assert!(svg.contains("x=\"355.00\" y=\"12\" width=\"75.00\""));
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    }
}
