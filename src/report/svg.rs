//! The SVG drawing primitives of the report: panels of line and dot series with legends,
//! shaded x-intervals, reference rules and labelled markers, laid out in one SVG per
//! figure; axis ranges, "nice" ticks, and the thinning that keeps a long run small.

use std::fmt::Write as _;

use super::text::esc;

/// Most points drawn per series.
pub const MAX_POINTS: usize = 2000;

#[derive(Clone, Copy, PartialEq)]
pub(super) enum Style {
    Line { width: f64, dash: bool },
    Dots { r: f64 },
}

pub(super) struct Series {
    name: String,
    color: &'static str,
    x: Vec<f64>,
    y: Vec<f64>,
    style: Style,
    /// Thin by every n-th point (trajectories) instead of min/max per bucket.
    stride: bool,
    /// Take the y range from the 0.5–99.5 % quantiles only (noisy series).
    robust: bool,
    /// Leave out of the y range altogether (drawn clipped).
    no_range: bool,
}

impl Series {
    pub(super) fn line(name: &str, color: &'static str, x: Vec<f64>, y: Vec<f64>) -> Self {
        let style = Style::Line { width: 1.6, dash: false };
        Self { name: name.into(), color, x, y, style, stride: false, robust: false, no_range: false }
    }
    pub(super) fn width(mut self, w: f64) -> Self {
        if let Style::Line { dash, .. } = self.style {
            self.style = Style::Line { width: w, dash };
        }
        self
    }
    pub(super) fn dash(mut self) -> Self {
        if let Style::Line { width, .. } = self.style {
            self.style = Style::Line { width, dash: true };
        }
        self
    }
    pub(super) fn dots(mut self, r: f64) -> Self {
        self.style = Style::Dots { r };
        self
    }
    pub(super) fn stride(mut self) -> Self {
        self.stride = true;
        self
    }
    pub(super) fn robust(mut self) -> Self {
        self.robust = true;
        self
    }
    pub(super) fn no_range(mut self) -> Self {
        self.no_range = true;
        self
    }
}

/// A shaded x-interval.
pub(super) struct Band {
    pub(super) x0: f64,
    pub(super) x1: f64,
    pub(super) color: &'static str,
    pub(super) label: String,
}

/// A vertical (x = at) or horizontal (y = at) reference line with a label.
pub(super) struct Rule {
    pub(super) vertical: bool,
    pub(super) at: f64,
    pub(super) color: &'static str,
    pub(super) label: String,
}

/// A labelled point (filled or hollow).
pub(super) struct Marker {
    pub(super) x: f64,
    pub(super) y: f64,
    pub(super) label: String,
    pub(super) hollow: bool,
}

pub(super) struct Panel {
    pub(super) title: String,
    pub(super) xlabel: String,
    pub(super) ylabel: String,
    pub(super) series: Vec<Series>,
    pub(super) bands: Vec<Band>,
    pub(super) rules: Vec<Rule>,
    pub(super) markers: Vec<Marker>,
    pub(super) equal_aspect: bool,
    pub(super) xlim: Option<(f64, f64)>,
    pub(super) ylim: Option<(f64, f64)>,
    /// Categorical x axis: a tick with this label at x = 0, 1, … (instead of numbers).
    pub(super) xcats: Vec<String>,
}

impl Panel {
    pub(super) fn new(title: &str, xlabel: &str, ylabel: &str) -> Self {
        Self {
            title: title.into(),
            xlabel: xlabel.into(),
            ylabel: ylabel.into(),
            series: Vec::new(),
            bands: Vec::new(),
            rules: Vec::new(),
            markers: Vec::new(),
            equal_aspect: false,
            xlim: None,
            ylim: None,
            xcats: Vec::new(),
        }
    }
}

/// One SVG holding the panels at their `[x, y, w, h]` places.
pub(super) fn figure(id: &str, width: f64, height: f64, panels: &[(Panel, [f64; 4])]) -> String {
    let mut s = format!("<svg viewBox=\"0 0 {width} {height}\" font-family=\"system-ui,sans-serif\" font-size=\"11\">");
    let _ = write!(s, "<rect width=\"{width}\" height=\"{height}\" fill=\"#fff\"/>");
    for (k, (p, at)) in panels.iter().enumerate() {
        draw_panel(&mut s, p, *at, &format!("{id}p{k}"));
    }
    s.push_str("</svg>");
    s
}

pub(super) fn finite_range<'a>(it: impl Iterator<Item = &'a f64>) -> Option<(f64, f64)> {
    it.filter(|v| v.is_finite()).fold(None, |acc, &v| match acc {
        None => Some((v, v)),
        Some((a, b)) => Some((a.min(v), b.max(v))),
    })
}

pub(super) fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, b) => a.or(b),
    }
}

fn quantile_range(y: &[f64], q: f64) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some((at(q), at(1.0 - q)))
}

fn widen(r: Option<(f64, f64)>, pad: f64) -> (f64, f64) {
    let (a, b) = r.unwrap_or((0.0, 1.0));
    if b > a {
        let p = pad * (b - a);
        (a - p, b + p)
    } else {
        let h = if a == 0.0 { 0.5 } else { 0.1 * a.abs() };
        (a - h, a + h)
    }
}

/// "Nice" ticks (1, 2, 5 × 10^k) in `[lo, hi]` and the decimals to print them with.
fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, usize) {
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let step = mag
        * if norm < 1.5 {
            1.0
        } else if norm < 3.0 {
            2.0
        } else if norm < 7.0 {
            5.0
        } else {
            10.0
        };
    let decimals = (-(step.log10() + 1e-9).floor()).max(0.0) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    ((first..=last).map(|k| k as f64 * step).collect(), decimals)
}

/// Thin a series to at most `max` points: min and max of each bucket in time order, or
/// every n-th point (`stride`). NaN points are kept as gaps.
fn thin(x: &[f64], y: &[f64], max: usize, stride: bool) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= max {
        return (0..n).map(|i| (x[i], y[i])).collect();
    }
    if stride {
        let k = n.div_ceil(max);
        let mut out: Vec<(f64, f64)> = (0..n).step_by(k).map(|i| (x[i], y[i])).collect();
        if !(n - 1).is_multiple_of(k) {
            out.push((x[n - 1], y[n - 1]));
        }
        return out;
    }
    let buckets = (max / 2).max(1);
    let size = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for start in (0..n).step_by(size) {
        let end = (start + size).min(n);
        let (mut imin, mut imax) = (None::<usize>, None::<usize>);
        for i in start..end {
            if y[i].is_finite() && x[i].is_finite() {
                if imin.is_none_or(|j| y[i] < y[j]) {
                    imin = Some(i);
                }
                if imax.is_none_or(|j| y[i] > y[j]) {
                    imax = Some(i);
                }
            }
        }
        match (imin, imax) {
            (Some(a), Some(b)) => {
                let (p, q) = (a.min(b), a.max(b));
                out.push((x[p], y[p]));
                if q != p {
                    out.push((x[q], y[q]));
                }
            }
            _ => out.push((x[start], f64::NAN)),
        }
    }
    out
}

fn draw_panel(s: &mut String, p: &Panel, [ox, oy, w, h]: [f64; 4], clip: &str) {
    // Legend entries: named series, then distinct band labels.
    let mut legend: Vec<(String, &str, Option<Style>)> =
        p.series.iter().filter(|x| !x.name.is_empty()).map(|x| (x.name.clone(), x.color, Some(x.style))).collect();
    for b in &p.bands {
        if !legend.iter().any(|(l, _, _)| *l == b.label) {
            legend.push((b.label.clone(), b.color, None));
        }
    }
    let (left, right, bottom) = (62.0, 16.0, 38.0);
    let avail = w - left - right;
    let mut rows = vec![Vec::new()];
    let mut used = 0.0;
    for (i, (label, _, _)) in legend.iter().enumerate() {
        let iw = 36.0 + 7.0 * label.chars().count() as f64;
        if used + iw > avail && used > 0.0 {
            rows.push(Vec::new());
            used = 0.0;
        }
        if let Some(r) = rows.last_mut() {
            r.push((i, used));
        }
        used += iw;
    }
    let top = 26.0 + 15.0 * rows.len() as f64;
    let (px, py, pw, ph) = (ox + left, oy + top, w - left - right, h - top - bottom);

    // Ranges.
    let data_x = p.series.iter().fold(None, |a, x| union(a, finite_range(x.x.iter())));
    let data_y = p.series.iter().filter(|x| !x.no_range).fold(None, |a, x| {
        let r = if x.robust { quantile_range(&x.y, 0.005) } else { finite_range(x.y.iter()) };
        union(a, r)
    });
    let data_x = union(data_x, finite_range(p.markers.iter().map(|m| &m.x)));
    let mut data_y = union(data_y, finite_range(p.markers.iter().map(|m| &m.y)));
    data_y = union(data_y, finite_range(p.rules.iter().filter(|r| !r.vertical).map(|r| &r.at)));
    let mut xr = p.xlim.unwrap_or_else(|| widen(data_x, if p.equal_aspect { 0.04 } else { 0.0 }));
    let mut yr = p.ylim.unwrap_or_else(|| widen(data_y, 0.05));
    if xr.1 <= xr.0 {
        xr = widen(Some((xr.0, xr.0)), 0.0);
    }
    if yr.1 <= yr.0 {
        yr = widen(Some((yr.0, yr.0)), 0.0);
    }
    if p.equal_aspect {
        let (sx, sy) = ((xr.1 - xr.0) / pw, (yr.1 - yr.0) / ph);
        let k = sx.max(sy);
        let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
        xr = (cx - 0.5 * k * pw, cx + 0.5 * k * pw);
        yr = (cy - 0.5 * k * ph, cy + 0.5 * k * ph);
    }
    let mx = |v: f64| (px + (v - xr.0) / (xr.1 - xr.0) * pw).clamp(-1e4, 1e4);
    let my = |v: f64| (py + ph - (v - yr.0) / (yr.1 - yr.0) * ph).clamp(-1e4, 1e4);

    let _ = write!(
        s,
        "<defs><clipPath id=\"{clip}\"><rect x=\"{px:.1}\" y=\"{py:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\"/></clipPath></defs>"
    );
    let _ = write!(
        s,
        "<rect x=\"{px:.1}\" y=\"{py:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\" fill=\"#fcfcfc\" stroke=\"#bbb\"/>"
    );

    // Ticks and grid.
    let (xt, xd) = if p.xcats.is_empty() {
        ticks(xr.0, xr.1, ((pw / 85.0) as usize).max(3))
    } else {
        ((0..p.xcats.len()).map(|i| i as f64).collect(), 0)
    };
    let (yt, yd) = ticks(yr.0, yr.1, ((ph / 45.0) as usize).max(3));
    for v in &xt {
        let xx = mx(*v);
        let _ = write!(
            s,
            "<line x1=\"{xx:.1}\" y1=\"{py:.1}\" x2=\"{xx:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/><text x=\"{xx:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">{}</text>",
            py + ph,
            py + ph + 14.0,
            match p.xcats.get(*v as usize) {
                Some(c) if !p.xcats.is_empty() => esc(c),
                _ => tick_label(*v, xd),
            }
        );
    }
    for v in &yt {
        let yy = my(*v);
        let _ = write!(
            s,
            "<line x1=\"{px:.1}\" y1=\"{yy:.1}\" x2=\"{:.1}\" y2=\"{yy:.1}\" stroke=\"#eee\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#444\">{}</text>",
            px + pw,
            px - 5.0,
            yy + 4.0,
            tick_label(*v, yd)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#222\">{}</text>",
        px + 0.5 * pw,
        py + ph + 30.0,
        esc(&p.xlabel)
    );
    let _ = write!(
        s,
        "<text transform=\"translate({:.1},{:.1}) rotate(-90)\" text-anchor=\"middle\" fill=\"#222\">{}</text>",
        ox + 14.0,
        py + 0.5 * ph,
        esc(&p.ylabel)
    );
    let _ = write!(
        s,
        "<text x=\"{px:.1}\" y=\"{:.1}\" font-size=\"13\" font-weight=\"600\" fill=\"#111\">{}</text>",
        oy + 16.0,
        esc(&p.title)
    );

    // Data, clipped to the plot area.
    let _ = write!(s, "<g clip-path=\"url(#{clip})\">");
    for b in &p.bands {
        let (a, c) = (mx(b.x0.max(xr.0)), mx(b.x1.min(xr.1)));
        if c > a {
            let _ = write!(
                s,
                "<rect x=\"{a:.1}\" y=\"{py:.1}\" width=\"{:.1}\" height=\"{ph:.1}\" fill=\"{}\" fill-opacity=\"0.13\"/>",
                c - a,
                b.color
            );
        }
    }
    for x in &p.series {
        let pts = thin(&x.x, &x.y, MAX_POINTS, x.stride);
        match x.style {
            Style::Line { width, dash } => {
                let mut d = String::new();
                let mut pen = false;
                let mut last = (f64::NAN, f64::NAN);
                for (a, b) in pts {
                    if !(a.is_finite() && b.is_finite()) {
                        pen = false;
                        continue;
                    }
                    let q = ((mx(a) * 10.0).round() / 10.0, (my(b) * 10.0).round() / 10.0);
                    if pen && q == last {
                        continue;
                    }
                    let _ = write!(d, "{}{:.1} {:.1}", if pen { 'L' } else { 'M' }, q.0, q.1);
                    pen = true;
                    last = q;
                }
                let dash = if dash { " stroke-dasharray=\"6 4\"" } else { "" };
                let _ = write!(
                    s,
                    "<path d=\"{d}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\" stroke-linejoin=\"round\"{dash}/>",
                    x.color
                );
            }
            Style::Dots { r } => {
                let _ = write!(s, "<g fill=\"{}\">", x.color);
                for (a, b) in pts.into_iter().filter(|(a, b)| a.is_finite() && b.is_finite()) {
                    let _ = write!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r}\"/>", mx(a), my(b));
                }
                s.push_str("</g>");
            }
        }
    }
    for r in &p.rules {
        let (x1, y1, x2, y2, tx, ty, anchor) = if r.vertical {
            let xx = mx(r.at);
            (xx, py, xx, py + ph, xx + 3.0, py + 11.0, "start")
        } else {
            let yy = my(r.at);
            // Label above the line, or below it near the top edge.
            let ty = if yy - py < 14.0 { yy + 11.0 } else { yy - 3.0 };
            (px, yy, px + pw, yy, px + pw - 4.0, ty, "end")
        };
        let _ = write!(
            s,
            "<line x1=\"{x1:.1}\" y1=\"{y1:.1}\" x2=\"{x2:.1}\" y2=\"{y2:.1}\" stroke=\"{c}\" stroke-dasharray=\"3 3\"/>\
             <text x=\"{tx:.1}\" y=\"{ty:.1}\" text-anchor=\"{anchor}\" fill=\"{c}\" font-size=\"10\">{}</text>",
            esc(&r.label),
            c = r.color
        );
    }
    for m in &p.markers {
        let (xx, yy) = (mx(m.x), my(m.y));
        let _ = write!(
            s,
            "<circle cx=\"{xx:.1}\" cy=\"{yy:.1}\" r=\"4.5\" fill=\"{}\" stroke=\"{}\" stroke-width=\"1.5\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"13\" font-weight=\"700\" fill=\"#000\" stroke=\"#fff\" stroke-width=\"3\" paint-order=\"stroke\">{}</text>",
            if m.hollow { "#fff" } else { "#000" },
            if m.hollow { "#000" } else { "#fff" },
            xx + 7.0,
            yy - 6.0,
            esc(&m.label)
        );
    }
    s.push_str("</g>");

    // Legend.
    for (row, entries) in rows.iter().enumerate() {
        let ly = oy + 32.0 + 15.0 * row as f64;
        for (i, dx) in entries {
            let (label, color, style) = &legend[*i];
            let lx = px + dx;
            match style {
                Some(Style::Line { width, dash }) => {
                    let dash = if *dash { " stroke-dasharray=\"6 4\"" } else { "" };
                    let _ = write!(
                        s,
                        "<line x1=\"{lx:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"{}\"{dash}/>",
                        ly - 4.0,
                        lx + 22.0,
                        ly - 4.0,
                        width.max(2.0)
                    );
                }
                Some(Style::Dots { .. }) => {
                    let _ =
                        write!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{color}\"/>", lx + 11.0, ly - 4.0);
                }
                None => {
                    let _ = write!(
                        s,
                        "<rect x=\"{lx:.1}\" y=\"{:.1}\" width=\"22\" height=\"10\" fill=\"{color}\" fill-opacity=\"0.25\"/>",
                        ly - 9.0
                    );
                }
            }
            let _ = write!(s, "<text x=\"{:.1}\" y=\"{ly:.1}\" fill=\"#333\">{}</text>", lx + 26.0, esc(label));
        }
    }
}

fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{:.decimals$}", v + 0.0);
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') { s[1..].to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_extremes_and_bounds_size() {
        let x: Vec<f64> = (0..100_000).map(|i| i as f64).collect();
        let mut y = vec![0.0; x.len()];
        y[12_345] = 7.0;
        y[54_321] = -3.0;
        let pts = thin(&x, &y, 2000, false);
        assert!(pts.len() <= 2000);
        assert!(pts.iter().any(|p| p.1 == 7.0) && pts.iter().any(|p| p.1 == -3.0));
        assert!(thin(&x, &y, 2000, true).len() <= 2001);
    }

    #[test]
    fn nice_ticks() {
        let (t, d) = ticks(0.0, 150.0, 10);
        assert_eq!(t, (0..8).map(|k| 20.0 * k as f64).collect::<Vec<_>>());
        assert_eq!(d, 0);
        let (t, d) = ticks(0.301, 0.329, 5);
        assert_eq!(d, 3);
        assert!(t.iter().all(|v| (0.301..=0.329).contains(v)));
        assert_eq!(tick_label(-0.0000001, 2), "0.00");
    }
}
