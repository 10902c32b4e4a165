//! Figures as SVG: line charts ([`chart`]) for the fit's figures after thesis figures 3.8
//! (PSD), 3.9 (mean period with its spread), 3.10 (series against the mean), 3.11 (series
//! against the recording) and 3.12 (foot path in the base frame), the optimiser's history, the
//! press and the biped's walk; bar charts ([`bars`]) for the optimiser's parameter change and
//! importance; timelines ([`timeline`]) for a gait diagram's stance phases.
//!
//! Drawn by hand rather than with `plotters`: plotters lays out every label with a font
//! backend (FreeType and fontconfig, system libraries, or a font file shipped for
//! `ab_glyph`), while these figures need none, since an SVG viewer sets the text. Every text
//! (titles, axis labels, legend entries, which come from CSV headers and file names) is
//! escaped as XML character data; no crate in the dependency tree escapes XML, and five
//! characters do not call for one.

use std::borrow::Cow;
use std::fmt::Write as _;

/// `text` as XML character data: `&`, `<`, `>`, `"` and `'` as entities.
fn escape(text: &str) -> Cow<'_, str> {
    if !text.contains(['&', '<', '>', '"', '\'']) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 16);
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    Cow::Owned(out)
}

/// One line of a chart.
pub struct Line<'a> {
    /// Legend text.
    pub name: &'a str,
    /// The points (x, y).
    pub points: &'a [(f64, f64)],
    /// CSS colour.
    pub colour: &'a str,
    /// Dashed stroke.
    pub dashed: bool,
}

/// A band (lower and upper edge on the same x) shaded under the lines.
pub struct Band<'a> {
    /// (x, low, high).
    pub points: &'a [(f64, f64, f64)],
    /// CSS colour.
    pub colour: &'a str,
}

const W: f64 = 720.0;
const H: f64 = 420.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 50.0;

/// A figure's SVG up to its title (already escaped): the canvas, white, the title centred.
fn open(title: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12"><rect width="{W}" height="{H}" fill="white"/><text x="{}" y="24" text-anchor="middle" font-size="15">{title}</text>"#,
        W / 2.0
    );
    s
}

fn bounds(lines: &[Line], band: Option<&Band>) -> (f64, f64, f64, f64) {
    let mut b = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut take = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
        }
    };
    for l in lines {
        l.points.iter().for_each(|&(x, y)| take(x, y));
    }
    if let Some(band) = band {
        band.points.iter().for_each(|&(x, lo, hi)| {
            take(x, lo);
            take(x, hi);
        });
    }
    if b.0 >= b.1 {
        b.1 = b.0 + 1.0;
    }
    if b.2 >= b.3 {
        b.3 = b.2 + 1.0;
    }
    let pad = 0.05 * (b.3 - b.2);
    (b.0, b.1, b.2 - pad, b.3 + pad)
}

/// A line chart with axes, ticks, labels and a legend; `equal` keeps x and y to one scale
/// (for paths in space).
pub fn chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[Line],
    band: Option<&Band>,
    equal: bool,
) -> String {
    let (title, x_label, y_label) = (escape(title), escape(x_label), escape(y_label));
    let (mut x0, mut x1, mut y0, mut y1) = bounds(lines, band);
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    if equal {
        let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1) = (cx - scale * pw / 2.0, cx + scale * pw / 2.0);
        (y0, y1) = (cy - scale * ph / 2.0, cy + scale * ph / 2.0);
    }
    let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let sy = |y: f64| TOP + (1.0 - (y - y0) / (y1 - y0)) * ph;
    let mut s = open(&title);
    if let Some(band) = band {
        let mut d = String::new();
        for (i, &(x, _, hi)) in band.points.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.2},{:.2} ",
                if i == 0 { "M" } else { "L" },
                sx(x),
                sy(hi)
            );
        }
        for &(x, lo, _) in band.points.iter().rev() {
            let _ = write!(d, "L{:.2},{:.2} ", sx(x), sy(lo));
        }
        let _ = write!(
            s,
            r#"<path d="{d}Z" fill="{}" opacity="0.3"/>"#,
            band.colour
        );
    }
    for k in 0..=5 {
        let (xv, yv) = (
            x0 + (x1 - x0) * k as f64 / 5.0,
            y0 + (y1 - y0) * k as f64 / 5.0,
        );
        let _ = write!(
            s,
            r##"<line x1="{0:.1}" y1="{1}" x2="{0:.1}" y2="{2}" stroke="#ddd"/><text x="{0:.1}" y="{3}" text-anchor="middle">{4:.3}</text><line x1="{5}" y1="{6:.1}" x2="{7}" y2="{6:.1}" stroke="#ddd"/><text x="{8}" y="{9:.1}" text-anchor="end">{10:.3}</text>"##,
            sx(xv),
            TOP,
            TOP + ph,
            TOP + ph + 16.0,
            xv,
            LEFT,
            sy(yv),
            LEFT + pw,
            LEFT - 6.0,
            sy(yv) + 4.0,
            yv
        );
    }
    let _ = write!(
        s,
        r#"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="black"/><text x="{}" y="{}" text-anchor="middle">{x_label}</text><text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{y_label}</text>"#,
        LEFT + pw / 2.0,
        H - 10.0,
        TOP + ph / 2.0,
        TOP + ph / 2.0
    );
    let mut legend = 0;
    for line in lines {
        let mut d = String::new();
        for (k, &(x, y)) in line
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .enumerate()
        {
            let _ = write!(
                d,
                "{}{:.2},{:.2} ",
                if k == 0 { "M" } else { "L" },
                sx(x),
                sy(y)
            );
        }
        let dash = if line.dashed {
            r#" stroke-dasharray="6 4""#
        } else {
            ""
        };
        let _ = write!(
            s,
            r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"#,
            line.colour
        );
        // A line without a name (one of many alike) has no legend entry.
        if !line.name.is_empty() {
            let y = TOP + 14.0 + 16.0 * legend as f64;
            let _ = write!(
                s,
                r#"<line x1="{}" y1="{y}" x2="{}" y2="{y}" stroke="{}" stroke-width="2"{dash}/><text x="{}" y="{}">{}</text>"#,
                LEFT + 10.0,
                LEFT + 34.0,
                line.colour,
                LEFT + 40.0,
                y + 4.0,
                escape(line.name)
            );
            legend += 1;
        }
    }
    s.push_str("</svg>\n");
    s
}

/// A bar chart of labelled values (negative bars go down from zero).
pub fn bars(title: &str, y_label: &str, values: &[(&str, f64)]) -> String {
    let (title, y_label) = (escape(title), escape(y_label));
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    let finite = values.iter().map(|(_, v)| *v).filter(|v| v.is_finite());
    let (mut y0, mut y1) = finite.fold((0.0_f64, 0.0_f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if y1 - y0 <= 0.0 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    (y0, y1) = (y0 - if y0 < 0.0 { pad } else { 0.0 }, y1 + pad);
    let sy = |y: f64| TOP + (1.0 - (y - y0) / (y1 - y0)) * ph;
    let mut s = open(&title);
    for k in 0..=5 {
        let yv = y0 + (y1 - y0) * k as f64 / 5.0;
        let _ = write!(
            s,
            r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1}" y2="{0:.1}" stroke="#ddd"/><text x="{2}" y="{3:.1}" text-anchor="end">{4:.3}</text>"##,
            sy(yv),
            LEFT + pw,
            LEFT - 6.0,
            sy(yv) + 4.0,
            yv
        );
    }
    let slot = pw / values.len().max(1) as f64;
    for (i, (label, v)) in values.iter().enumerate() {
        let (label, v) = (escape(label), if v.is_finite() { *v } else { 0.0 });
        let (top, bottom) = (sy(v.max(0.0)), sy(v.min(0.0)));
        let x = LEFT + slot * (i as f64 + 0.2);
        let _ = write!(
            s,
            r##"<rect x="{x:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="#2a62c9"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{label}</text><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="10">{v:.3}</text>"##,
            slot * 0.6,
            (bottom - top).max(0.5),
            x + slot * 0.3,
            TOP + ph + 16.0,
            x + slot * 0.3,
            top - 4.0,
        );
    }
    let _ = write!(
        s,
        r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1}" y2="{0:.1}" stroke="#333"/><text x="16" y="{2}" transform="rotate(-90 16 {2})" text-anchor="middle">{y_label}</text></svg>"##,
        sy(0.0),
        LEFT + pw,
        TOP + ph / 2.0
    );
    s
}

/// A timeline: one row per label, a bar over each of its intervals (start, end) on a common
/// x axis, the rows top to bottom in order (a gait diagram's stance bars per leg).
pub fn timeline(title: &str, x_label: &str, rows: &[(&str, &[(f64, f64)])]) -> String {
    let (title, x_label) = (escape(title), escape(x_label));
    let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
    let ends = rows
        .iter()
        .flat_map(|(_, bars)| bars.iter().flat_map(|&(a, b)| [a, b]));
    let (mut x0, mut x1) = ends
        .filter(|x| x.is_finite())
        .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    if x0 >= x1 {
        (x0, x1) = (0.0, 1.0);
    }
    let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let row_h = ph / rows.len().max(1) as f64;
    let mut s = open(&title);
    for k in 0..=5 {
        let xv = x0 + (x1 - x0) * k as f64 / 5.0;
        let _ = write!(
            s,
            r##"<line x1="{0:.1}" y1="{TOP}" x2="{0:.1}" y2="{1}" stroke="#ddd"/><text x="{0:.1}" y="{2}" text-anchor="middle">{3:.3}</text>"##,
            sx(xv),
            TOP + ph,
            TOP + ph + 16.0,
            xv
        );
    }
    for (i, (label, bars)) in rows.iter().enumerate() {
        let y = TOP + row_h * i as f64;
        let _ = write!(
            s,
            r#"<text x="{}" y="{:.1}" text-anchor="end">{}</text>"#,
            LEFT - 6.0,
            y + row_h / 2.0 + 4.0,
            escape(label)
        );
        for &(a, b) in bars.iter().filter(|(a, b)| a.is_finite() && b.is_finite()) {
            let _ = write!(
                s,
                r##"<rect x="{:.2}" y="{:.1}" width="{:.2}" height="{:.1}" fill="#333"/>"##,
                sx(a),
                y + 0.2 * row_h,
                (sx(b) - sx(a)).max(0.5),
                0.6 * row_h
            );
        }
    }
    let _ = write!(
        s,
        r#"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="black"/><text x="{}" y="{}" text-anchor="middle">{x_label}</text></svg>"#,
        LEFT + pw / 2.0,
        H - 10.0
    );
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: text from a CSV header went into the SVG as it was, so `a<b` or `R&D`
    /// made a file no SVG viewer opens.
    #[test]
    fn every_text_is_escaped() {
        let points = [(0.0, 0.0), (1.0, 1.0)];
        let line = Line {
            name: "q<1> & 'q2'",
            points: &points,
            colour: "#000",
            dashed: false,
        };
        let svg = chart("T<itle>", "x & y", "\"z\"", &[line], None, false);
        for text in [
            "T&lt;itle&gt;",
            "x &amp; y",
            "&quot;z&quot;",
            "q&lt;1&gt; &amp; &apos;q2&apos;",
        ] {
            assert!(svg.contains(text), "no {text} in {svg}");
        }
        assert!(!svg.contains("q<1>") && !svg.contains("T<itle>"));
        let svg = bars("a<b", "c&d", &[("e>f", 1.0)]);
        for text in ["a&lt;b", "c&amp;d", "e&gt;f"] {
            assert!(svg.contains(text), "no {text} in {svg}");
        }
    }
}
