//! The one-file HTML page of the report: summary, area table and chart, the WebGL 3D view of the
//! surfels (script in `viewer.js`, inline), pictures with the paper's colour legend, "where to look
//! next" and provenance. Everything is inline — styles, scripts, pictures as `data:` URIs, point
//! columns as base64 typed arrays (see [`super::encode`]) — so the file opens with no network.
//! Table cells carry their exact values in `data-value` (Rust's shortest round-trip form), so a test
//! can compare the page with `export --report` bit for bit.

use std::fmt::Write as _;

use serde_json::json;

use super::chart::{area_chart_svg, format_percent, format_sig, histogram_svg};
use super::data::{ReportData, UncertainRegion};
use super::encode;

const STYLE: &str = include_str!("style.css");
const VIEWER_JS: &str = include_str!("viewer.js");
/// Runs first: counts console errors, uncaught exceptions and rejected promises for the self-check.
const ERROR_CAPTURE_JS: &str = include_str!("error_capture.js");

/// How many uncertain regions the page lists.
pub const MAX_REGIONS_LISTED: usize = 25;

/// `#rrggbb` of an sRGB colour.
pub fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Escape text for HTML element content and double-quoted attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// JSON text safe inside a `<script>` element (no `</script>` or `<!--` can appear).
fn script_json(v: &serde_json::Value) -> String {
    v.to_string()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// A table cell with the exact value in `data-value` and a rounded text.
fn num_cell(key: &str, exact: f64, text: &str) -> String {
    let exact = if exact == 0.0 { 0.0 } else { exact }; // no "-0" on the page
    format!("<td class=\"num\" data-key=\"{key}\" data-value=\"{exact}\">{text}</td>")
}

fn class_name(data: &ReportData, c: u8) -> String {
    data.classes
        .get(c as usize)
        .map(|c| c.name.clone())
        .unwrap_or_else(|| format!("class {c}"))
}

fn swatch(colour: [u8; 3]) -> String {
    format!(
        "<span class=\"swatch\" style=\"background:{}\"></span>",
        hex(colour)
    )
}

fn legend(data: &ReportData) -> String {
    let mut s = String::from("<div class=\"legend\">");
    for c in &data.classes {
        let _ = write!(s, "<span>{}{}</span>", swatch(c.colour), escape(&c.name));
    }
    s + "</div>"
}

fn summary_section(data: &ReportData) -> String {
    let sm = &data.summary;
    let mut s = String::from("<section id=\"summary\"><h2>Summary</h2><div class=\"cards\">");
    let cards = [
        (
            format!("{} m²", format_sig(sm.observed_area_m2)),
            "observed area".to_string(),
        ),
        (
            sm.surfel_count.to_string(),
            format!("surfels ({} cm cells)", format_sig(sm.cell_size_m * 100.0)),
        ),
        (sm.runs.len().to_string(), "runs fused".to_string()),
        (sm.frames_used().to_string(), "frames used".to_string()),
        (
            sm.frames_dropped().to_string(),
            "frames dropped".to_string(),
        ),
    ];
    for (v, k) in cards {
        let _ = write!(
            s,
            "<div class=\"card\"><div class=\"v\">{}</div><div class=\"k\">{}</div></div>",
            escape(&v),
            escape(&k)
        );
    }
    s += "</div>";
    if !sm.runs.is_empty() {
        s += "<h3>Runs</h3><table id=\"runs-table\"><thead><tr><th>log</th><th>date</th>\
              <th class=\"num\">frames used</th><th class=\"num\">frames dropped</th></tr></thead><tbody>";
        for r in &sm.runs {
            let _ = write!(
                s,
                "<tr><td class=\"mono\">{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
                escape(&r.log),
                escape(r.date.as_deref().unwrap_or("–")),
                r.frames_used,
                r.frames_dropped
            );
        }
        s += "</tbody></table>";
    }
    s + "</section>"
}

fn area_section(data: &ReportData) -> String {
    let sm = &data.summary;
    let mut s = String::from(
        "<section id=\"areas\"><h2>Surface types</h2><div class=\"two\"><div>\
         <table id=\"area-table\"><thead><tr><th>surface type</th><th class=\"num\">area (m²)</th>\
         <th class=\"num\">share</th><th class=\"num\">mean confidence</th>\
         <th class=\"num\">uncertain area (m²)</th></tr></thead><tbody>",
    );
    for r in &data.area_rows {
        let colour = data
            .classes
            .iter()
            .find(|c| c.name == r.class)
            .map(|c| c.colour)
            .unwrap_or([136, 136, 136]);
        let _ = write!(
            s,
            "<tr data-class=\"{cls}\"><td>{sw}{cls}</td>{a}{sh}{mc}{u}</tr>",
            cls = escape(&r.class),
            sw = swatch(colour),
            a = num_cell("area_m2", r.area_m2, &format_sig(r.area_m2)),
            sh = num_cell("share", r.share, &format_percent(r.share)),
            mc = num_cell(
                "mean_confidence",
                r.mean_confidence,
                &format_percent(r.mean_confidence)
            ),
            u = num_cell(
                "uncertain_area_m2",
                r.uncertain_area_m2,
                &format_sig(r.uncertain_area_m2)
            ),
        );
    }
    let uncertain_total: f64 = data.area_rows.iter().map(|r| r.uncertain_area_m2).sum();
    let _ = write!(
        s,
        "</tbody><tfoot><tr class=\"total\"><td>observed</td>{}<td class=\"num\">100 %</td><td></td>\
         <td class=\"num\">{}</td></tr></tfoot></table>\
         <p class=\"muted\">A surfel is uncertain when its largest class posterior is below {}. \
         Areas are summed over all {} surfels of the map.</p></div>{}</div></section>",
        num_cell("observed_area_m2", sm.observed_area_m2, &format_sig(sm.observed_area_m2)),
        format_sig(uncertain_total),
        sm.uncertain_threshold,
        sm.surfel_count,
        area_chart_svg(&data.area_rows, &data.classes)
    );
    s
}

fn viewer_section(data: &ReportData) -> String {
    let shown = data.points.len();
    let total = data.summary.surfel_count.max(shown as u64);
    let note = if (shown as u64) < total {
        format!(
            "showing {shown} of {total} surfels (uniform subset for display; the table uses all)"
        )
    } else {
        format!("{shown} surfels")
    };
    format!(
        "<section id=\"map3d\"><h2>3D map</h2>\
         <div class=\"toolbar\"><label>colour by</label><div class=\"seg\" id=\"colour-mode\">\
         <button data-mode=\"class\" class=\"on\">class</button>\
         <button data-mode=\"confidence\">confidence</button>\
         <button data-mode=\"uncertain\">uncertain</button></div>\
         <label for=\"point-size\">point size</label><input type=\"range\" id=\"point-size\" min=\"0.5\" max=\"4\" step=\"0.1\" value=\"2\">\
         <button class=\"plain\" id=\"reset-view\">reset view</button>\
         <span class=\"muted\">drag: orbit · right-drag or shift-drag: pan · wheel: zoom · click a point: details</span></div>\
         <div class=\"viewer\"><canvas id=\"gl\" width=\"1200\" height=\"560\"></canvas>\
         <div class=\"legend3d\" id=\"legend3d\"></div>\
         <div class=\"info\" id=\"info\" hidden></div>\
         <div class=\"overlay\" id=\"overlay\">{}</div></div></section>",
        escape(&note)
    )
}

fn reflectance_section(data: &ReportData) -> String {
    if data.reflectance_summary.is_empty() {
        return String::new();
    }
    let mut params: Vec<&str> = Vec::new();
    for r in &data.reflectance_summary {
        if !params.contains(&r.parameter.as_str()) {
            params.push(&r.parameter);
        }
    }
    let mut s = String::from(
        "<section id=\"reflectance\"><h2>Reflectance per surface type</h2>\
         <p class=\"muted\">Median and 10–90 % range over the surfels with a fitted value.</p>\
         <table id=\"reflectance-table\"><thead><tr><th>surface type</th><th class=\"num\">fitted surfels</th>",
    );
    for p in &params {
        let _ = write!(s, "<th class=\"num\">{}</th>", escape(p));
    }
    s += "</tr></thead><tbody>";
    for c in &data.classes {
        let rows: Vec<_> = data
            .reflectance_summary
            .iter()
            .filter(|r| r.class == c.name)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let fitted = rows.iter().map(|r| r.fitted).max().unwrap_or(0);
        let _ = write!(
            s,
            "<tr><td>{}{}</td><td class=\"num\">{fitted}</td>",
            swatch(c.colour),
            escape(&c.name)
        );
        for p in &params {
            match rows.iter().find(|r| r.parameter == *p) {
                Some(r) => {
                    let _ = write!(
                        s,
                        "<td class=\"num\">{} <span class=\"muted\">({}–{})</span></td>",
                        format_sig(r.median),
                        format_sig(r.p10),
                        format_sig(r.p90)
                    );
                }
                None => s += "<td class=\"num\">–</td>",
            }
        }
        s += "</tr>";
    }
    s + "</tbody></table></section>"
}

fn brdf_section(data: &ReportData) -> String {
    let Some(b) = &data.brdf else {
        return String::new();
    };
    const SHOWN: [(&str, &str); 5] = [
        ("R_d", "R<sub>d</sub>"),
        ("R_s", "R<sub>s</sub>"),
        ("n_x", "n<sub>x</sub>"),
        ("n_y", "n<sub>y</sub>"),
        ("residual", "residual"),
    ];
    let mut s = String::new();
    let _ = write!(
        s,
        "<section id=\"brdf\"><h2>Reflectance model per surface type</h2>\
         <p class=\"muted\">Anisotropic Phong (Ashikhmin–Shirley) model fitted per surfel from the \
         reflectance samples the map kept: {fitted} of {n} surfels fitted ({lobes} with a resolved \
         specular lobe; elsewhere R<sub>s</sub> = 0 and the exponents are not shown). A surfel is \
         fitted with at least {ms} usable samples whose half-vectors spread over at least {sp}°. \
         Median and quartiles, and a histogram from the smallest to the largest value (exponents on \
         a log scale). Light intensity {li}: {src}.</p>\
         <table id=\"brdf-table\"><thead><tr><th>surface type</th><th class=\"num\">surfels</th>\
         <th class=\"num\">fitted</th><th class=\"num\">with lobe</th>",
        fitted = b.fitted,
        n = b.surfels,
        lobes = b.lobes,
        ms = b.min_samples,
        sp = format_sig(b.min_spread_deg),
        li = format_sig(b.light_intensity),
        src = escape(&b.light_intensity_source),
    );
    for (_, label) in SHOWN {
        let _ = write!(s, "<th>{label}</th>");
    }
    s += "</tr></thead><tbody>";
    for (ci, c) in b.classes.iter().enumerate() {
        let colour = data
            .classes
            .iter()
            .find(|x| x.name == c.class)
            .or(data.classes.get(ci))
            .map_or([128, 128, 128], |x| x.colour);
        let _ = write!(
            s,
            "<tr data-class=\"{}\"><td>{}{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td>",
            escape(&c.class),
            swatch(colour),
            escape(&c.class),
            c.surfels,
            c.fitted,
            c.lobes
        );
        for (name, _) in SHOWN {
            match c.parameter(name) {
                Some(d) => {
                    let _ = write!(
                        s,
                        "<td class=\"dist\" data-parameter=\"{name}\" data-median=\"{med}\">\
                         {ms} <span class=\"muted\">({q1}–{q3})</span><br>{svg}</td>",
                        med = d.median,
                        ms = format_sig(d.median),
                        q1 = format_sig(d.q1),
                        q3 = format_sig(d.q3),
                        svg = histogram_svg(
                            &d.histogram.counts,
                            &hex(colour),
                            &format!(
                                "{} of {}: {} values from {} to {}",
                                name,
                                c.class,
                                d.count,
                                format_sig(d.min),
                                format_sig(d.max)
                            )
                        )
                    );
                }
                None => s += "<td class=\"num\">–</td>",
            }
        }
        s += "</tr>";
    }
    s + "</tbody></table></section>"
}

fn pictures_section(data: &ReportData) -> String {
    if data.pictures.is_empty() {
        return String::new();
    }
    let mut s = String::from("<section id=\"pictures\"><h2>Main views</h2>");
    s += &legend(data);
    s += "<div class=\"pictures\">";
    for p in &data.pictures {
        let _ = write!(
            s,
            "<figure><img alt=\"{t}\" src=\"data:image/png;base64,{b}\"><figcaption>{t}</figcaption></figure>",
            t = escape(&p.title),
            b = encode::base64(&p.png)
        );
    }
    s + "</div></section>"
}

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("({})", parts.join(", "))
}

fn region_row(data: &ReportData, rank: usize, r: &UncertainRegion) -> String {
    let ext: Vec<f64> = (0..3).map(|k| r.bbox_max_m[k] - r.bbox_min_m[k]).collect();
    format!(
        "<tr class=\"clickable\" data-region=\"{i}\"><td class=\"num\">{rank}</td>{a}\
         <td class=\"num\">{n}</td><td class=\"mono\">{c}</td><td class=\"mono\">{e}</td>\
         <td>{sw}{cls}</td><td class=\"num\">{conf}</td></tr>",
        i = rank - 1,
        a = num_cell("area_m2", r.area_m2, &format_sig(r.area_m2)),
        n = r.surfel_count,
        c = fmt_vec(&r.centroid_m),
        e = fmt_vec(&ext),
        sw = swatch(
            data.classes
                .get(r.dominant_class as usize)
                .map(|c| c.colour)
                .unwrap_or([136; 3])
        ),
        cls = escape(&class_name(data, r.dominant_class)),
        conf = format_percent(r.mean_confidence),
    )
}

fn next_section(data: &ReportData) -> String {
    let mut s = String::from("<section id=\"next\"><h2>Where to look next</h2>");
    let uncertain_area: f64 = data.regions.iter().map(|r| r.area_m2).sum();
    if data.regions.is_empty() {
        s +=
            "<p>No uncertain surfels: every surfel's largest posterior is above the threshold.</p>";
    } else {
        let _ = write!(
            s,
            "<h3>Uncertain regions, largest first</h3><p class=\"muted\">{} connected regions, {} m² in all; \
             the table lists the {} largest. Click a row to look at it in the 3D view.</p>\
             <table id=\"regions-table\"><thead><tr><th class=\"num\">#</th><th class=\"num\">area (m²)</th>\
             <th class=\"num\">surfels</th><th>centre (m)</th><th>extent (m)</th><th>mostly</th>\
             <th class=\"num\">mean confidence</th></tr></thead><tbody>",
            data.regions.len(),
            format_sig(uncertain_area),
            data.regions.len().min(MAX_REGIONS_LISTED)
        );
        for (i, r) in data.regions.iter().take(MAX_REGIONS_LISTED).enumerate() {
            s += &region_row(data, i + 1, r);
        }
        s += "</tbody></table>";
    }
    if !data.planned_views.is_empty() {
        s += "<h3>Planned next views</h3><table id=\"views-table\"><thead><tr><th class=\"num\">#</th>\
              <th class=\"num\">expected gain (bits)</th><th class=\"num\">visible surfels</th>\
              <th>camera position (m)</th><th>orientation (x, y, z, w)</th><th>joint positions</th></tr></thead><tbody>";
        for (i, v) in data.planned_views.iter().enumerate() {
            let joints: Vec<String> = v
                .joint_positions
                .iter()
                .map(|(k, x)| format!("{}={x:.3}", escape(k)))
                .collect();
            let _ = write!(
                s,
                "<tr class=\"clickable\" data-view=\"{i}\"><td class=\"num\">{}</td>{}<td class=\"num\">{}</td>\
                 <td class=\"mono\">{}</td><td class=\"mono\">{}</td><td class=\"mono\">{}</td></tr>",
                i + 1,
                num_cell("expected_gain", v.expected_gain, &format_sig(v.expected_gain)),
                v.visible_surfels,
                fmt_vec(&v.camera_position_m),
                fmt_vec(&v.camera_quaternion_xyzw),
                joints.join(" ")
            );
        }
        s += "</tbody></table><p class=\"muted\">The planned cameras are drawn in the 3D view as white frusta.</p>";
    }
    s + "</section>"
}

fn provenance_section(data: &ReportData) -> String {
    let p = &data.provenance;
    let mut s = String::from("<section id=\"provenance\"><h2>Provenance</h2><table><tbody>");
    let mut row = |k: &str, v: String| {
        let _ = write!(s, "<tr><th>{}</th><td>{}</td></tr>", escape(k), v);
    };
    row("surfmap version", escape(&p.surfmap_version));
    match &p.model {
        Some(m) => {
            row("model feature", escape(&m.feature_kind));
            row("model classes", escape(&m.classes.join(", ")));
            row(
                "training accuracy",
                m.training_accuracy
                    .map(format_percent)
                    .unwrap_or_else(|| "not recorded".into()),
            );
        }
        None => row("model", "not recorded in the map".into()),
    }
    match &p.light {
        Some(l) => {
            let mut v = format!(
                "position in the camera optical frame {} m",
                fmt_vec(&l.position_m)
            );
            if let Some(n) = &l.note {
                v += &format!(" · {}", escape(n));
            }
            row("light calibration", v);
        }
        None => row("light calibration", "not recorded in the map".into()),
    }
    for (k, v) in &p.extra {
        row(k, escape(v));
    }
    s += "</tbody></table>";
    if !p.command_lines.is_empty() {
        s += "<h3>Command lines</h3>";
        for c in &p.command_lines {
            let _ = write!(s, "<pre class=\"cmd\">{}</pre>", escape(c));
        }
    }
    s + "</section>"
}

/// The metadata the viewer script reads (JSON), and the point columns as base64 script blocks.
fn data_blocks(data: &ReportData) -> String {
    let pts = &data.points;
    let meta = json!({
        "classes": data.classes.iter().map(|c| json!({"name": c.name, "colour": c.colour})).collect::<Vec<_>>(),
        "count": pts.len(),
        "total": data.summary.surfel_count,
        "class_count": pts.class_count,
        "reflectance_names": pts.reflectance_names,
        "uncertain_threshold": data.summary.uncertain_threshold,
        "cell_size": data.summary.cell_size_m,
        "regions": data.regions.iter().take(MAX_REGIONS_LISTED).map(|r| json!({
            "centroid": r.centroid_m, "min": r.bbox_min_m, "max": r.bbox_max_m,
        })).collect::<Vec<_>>(),
        "views": data.planned_views.iter().map(|v| json!({
            "position": v.camera_position_m, "quaternion_xyzw": v.camera_quaternion_xyzw,
        })).collect::<Vec<_>>(),
    });
    let columns: [(&str, Vec<u8>); 7] = [
        (
            "pts-position",
            encode::f32_bytes(pts.positions_m.iter().flatten().copied()),
        ),
        (
            "pts-normal",
            encode::unit_i8_bytes(pts.normals.iter().flatten().copied()),
        ),
        ("pts-class", pts.class.clone()),
        (
            "pts-confidence",
            encode::unit_u16_bytes(pts.confidence.iter().copied()),
        ),
        (
            "pts-posteriors",
            encode::unit_u16_bytes(pts.posteriors.iter().copied()),
        ),
        (
            "pts-observations",
            encode::u32_bytes(pts.observations.iter().copied()),
        ),
        (
            "pts-reflectance",
            encode::f32_bytes(pts.reflectance.iter().copied()),
        ),
    ];
    let mut s = format!(
        "<script type=\"application/json\" id=\"report-meta\">{}</script>",
        script_json(&meta)
    );
    for (id, bytes) in columns {
        let _ = write!(
            s,
            "<script type=\"application/octet-stream\" id=\"{id}\">{}</script>",
            encode::base64(&bytes)
        );
    }
    s
}

/// The whole report page.
pub fn render_html(data: &ReportData) -> String {
    let title = format!("Surface-type report — {}", data.summary.structure);
    let mut s = String::with_capacity(4096 + data.points.len() * 40);
    let _ = write!(
        s,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <meta name=\"generator\" content=\"surfmap {ver}\"><title>{t}</title>\
         <script>{ERROR_CAPTURE_JS}</script><style>{STYLE}</style></head><body>\
         <header><h1>Surface-type inspection report</h1><p class=\"sub\">{st} · {n} surfels · surfmap {ver}</p></header><main>",
        ver = escape(&data.provenance.surfmap_version),
        t = escape(&title),
        st = escape(&data.summary.structure),
        n = data.summary.surfel_count,
    );
    s += &summary_section(data);
    s += &area_section(data);
    s += &viewer_section(data);
    s += &pictures_section(data);
    s += &reflectance_section(data);
    s += &brdf_section(data);
    s += &next_section(data);
    s += &provenance_section(data);
    s +=
        "</main><footer>Written by surfmap. Self-contained: opens without network access.</footer>\
          <pre id=\"selfcheck\" hidden></pre>";
    s += &data_blocks(data);
    let _ = writeln!(s, "<script>{VIEWER_JS}</script></body></html>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_colours() {
        assert_eq!(hex([31, 94, 222]), "#1f5ede");
    }

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn script_json_cannot_close_the_script() {
        let v = json!({"name": "</script><!--"});
        let t = script_json(&v);
        assert!(!t.contains("</") && !t.contains("<!"));
        let back: serde_json::Value = serde_json::from_str(&t).unwrap();
        assert_eq!(back, v);
    }

    #[test]
    fn exact_values_round_trip_through_data_value() {
        let x = 0.1 + 0.2; // 0.30000000000000004
        let cell = num_cell("area_m2", x, "0.3");
        let v: f64 = cell
            .split("data-value=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(v.to_bits(), x.to_bits());
    }
}
