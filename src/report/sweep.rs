//! `sweep.html` and `stress.html`: self-contained pages (inline CSS and SVG, no script) of
//! a sweep's rows — each requirement against each grid axis, pass/fail per run — and, for
//! a stress test, the figures against the impairment with one line per design. The verdict
//! table heads its columns with the grid values stacked by axis, not `key=value` labels,
//! and scrolls in its own box when wider than the page.

use std::fmt::Write as _;

use super::svg::{Panel, Rule, Series, figure};
use super::text::{esc, fmt_num};
use crate::requirements::Relation;
use crate::sweep::stress;
use crate::sweep::table::{RunStatus, Table};

const MET: &str = "#2a9d3f";
const UNMET: &str = "#d62728";
const LINES: [&str; 6] = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f"];

fn head(html: &mut String, title: &str, sub: &str) {
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n\
         <style>{css}td.ok{{background:#e8f5e9}}td.no{{background:#fdecea}}pre{{font-size:12px}}\
         table.verdict td{{text-align:center;white-space:nowrap}}table.verdict th.ax{{text-align:right;\
         font-weight:normal;font-family:ui-monospace,monospace;font-size:11px;background:none;white-space:nowrap}}\
         table.verdict th.pv{{max-width:12em;overflow-wrap:anywhere}}table.verdict tr:first-child th.pv{{\
         border-left:1px solid #ddd}}</style>\n\
         </head>\n<body>\n<h1>{t}</h1>\n<p class=\"sub\">{sub}</p>\n",
        t = esc(title),
        css = super::CSS,
    );
}

/// An axis of the page: its name and each row's position on it (numeric when every value
/// is a number, else categories at 0, 1, …).
struct XAxis {
    name: String,
    x: Vec<f64>,
    cats: Vec<String>,
}

fn x_axes(t: &Table) -> Vec<XAxis> {
    let mut out = Vec::new();
    for (i, a) in t.axes.iter().enumerate() {
        let nums: Option<Vec<f64>> = a.values.iter().map(|v| v.label.parse::<f64>().ok()).collect();
        let (x, cats) = match nums {
            Some(n) => (t.rows.iter().map(|r| n[r.point[i]]).collect(), Vec::new()),
            None => {
                (t.rows.iter().map(|r| r.point[i] as f64).collect(), a.values.iter().map(|v| v.label.clone()).collect())
            }
        };
        out.push(XAxis { name: a.column.clone(), x, cats });
    }
    out.push(XAxis { name: "seed".into(), x: t.rows.iter().map(|r| r.seed as f64).collect(), cats: Vec::new() });
    out
}

/// The verdict as a table: requirements against grid points, met in how many seeds.
///
/// A grid point is a column; its head is a stack of rows, one per axis that has more than
/// one value (the axis named in the first column, its value in the point's column, equal
/// values of the outer axes merged across their points), so the heads stay as narrow as
/// the values. The axes with one value are said once in the caption. The table scrolls in
/// its own box when the points do not fit across the page.
fn verdict_table(html: &mut String, t: &Table) {
    let pts = t.points();
    let varied: Vec<usize> = (0..t.axes.len()).filter(|&i| pts.iter().any(|p| p[i] != pts[0][i])).collect();
    let fixed: Vec<String> = (0..t.axes.len())
        .filter(|i| !varied.contains(i))
        .filter_map(|i| Some(format!("{} = {}", t.axes[i].column, t.axes[i].values[*pts.first()?.get(i)?].label)))
        .collect();
    let every = if fixed.is_empty() { String::new() } else { format!("; every run: {}", fixed.join(", ")) };
    let _ = writeln!(
        html,
        "<div class=\"wide\"><table class=\"grid verdict\"><caption>Requirements met per grid point (runs meeting \
         it / runs judged by it; —: not judged there{})</caption>",
        esc(&every)
    );
    if varied.is_empty() {
        let _ = write!(html, "<tr><th class=\"ax\">requirement</th>");
        for p in &pts {
            let _ = write!(
                html,
                "<th class=\"pv\">{}</th>",
                if t.axes.is_empty() { "all runs".into() } else { esc(&t.point_label(p)) }
            );
        }
        html.push_str("</tr>\n");
    }
    for (depth, &a) in varied.iter().enumerate() {
        let _ = write!(html, "<tr><th class=\"ax\">{}</th>", esc(&t.axes[a].column));
        let mut j = 0;
        while j < pts.len() {
            // Merge the next points with the same value here and on every outer axis.
            let same = |q: &Vec<usize>| varied[..=depth].iter().all(|&b| q[b] == pts[j][b]);
            let span = pts[j..].iter().take_while(|q| same(q)).count();
            let inner = depth + 1 == varied.len();
            let title = if inner { format!(" title=\"{}\"", esc(&t.point_label(&pts[j]))) } else { String::new() };
            let colspan = if span > 1 { format!(" colspan=\"{span}\"") } else { String::new() };
            let _ = write!(html, "<th class=\"pv\"{colspan}{title}>{}</th>", esc(&t.axes[a].values[pts[j][a]].label));
            j += span;
        }
        html.push_str("</tr>\n");
    }
    for what in t.requirement_labels() {
        let _ = write!(html, "<tr><th style=\"text-align:left\">{}</th>", esc(&what));
        for p in &pts {
            match t.rate_at(p, &what) {
                Some(r) => {
                    // Green: met in every run; red: below the pass rate (the design does not
                    // hold there); neither: holds with some runs not met.
                    let class = if r.met == r.n {
                        "ok"
                    } else if r.holds {
                        ""
                    } else {
                        "no"
                    };
                    let (lo, hi) = r.interval;
                    let _ = write!(
                        html,
                        "<td class=\"{class}\" title=\"pass rate {:.1} %, 95 % Wilson interval {:.1}–{:.1} %\">{}/{}<br><small>{:.0}–{:.0} %</small></td>",
                        100.0 * r.rate,
                        100.0 * lo,
                        100.0 * hi,
                        r.met,
                        r.n,
                        100.0 * lo,
                        100.0 * hi
                    );
                }
                None => html.push_str("<td>—</td>"),
            }
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table></div>\n");
    let pass_rate = t.rows.first().map_or(crate::requirements::DEFAULT_PASS_RATE, |r| r.pass_rate);
    let _ = write!(
        html,
        "<p>Each cell: runs meeting the requirement / runs judged by it, and the 95 % Wilson interval of the pass \
         rate. A design holds at a point when every check's pass rate is at least {:.0} % \
         (<code>[requirements] pass_rate</code>).</p><ul>",
        100.0 * pass_rate
    );
    for (i, p) in pts.iter().enumerate() {
        let below = t.not_holding_at(p);
        let verdict =
            if below.is_empty() { "holds".to_string() } else { format!("does not hold: {}", below.join("; ")) };
        let _ = write!(html, "<li>{} ({}): {}</li>", i + 1, esc(&t.point_label(p)), esc(&verdict));
    }
    html.push_str("</ul>\n");
    let failed: Vec<_> = t.rows.iter().filter(|r| r.status != RunStatus::Ok).collect();
    if !failed.is_empty() {
        html.push_str("<p>Runs that failed (counted as not meeting any requirement):</p><ul>");
        for r in failed {
            if let RunStatus::Failed(e) = &r.status {
                let _ = write!(html, "<li><code>{}</code>: {}</li>", esc(&r.name), esc(e));
            }
        }
        html.push_str("</ul>\n");
    }
}

/// Each requirement against each axis: one figure per axis, a panel per requirement, a
/// dot per run (green met, red not met), the bound as a rule.
fn requirement_figures(html: &mut String, t: &Table) {
    let reqs = t.requirement_labels();
    if reqs.is_empty() {
        return;
    }
    for ax in x_axes(t) {
        let _ = writeln!(html, "<h2>Requirements against {}</h2>", esc(&ax.name));
        let (cols, w, h) = (3usize, 375.0, 230.0);
        let mut panels = Vec::new();
        for (k, what) in reqs.iter().enumerate() {
            let (mut xm, mut ym, mut xu, mut yu) = (vec![], vec![], vec![], vec![]);
            let (mut never, mut bound, mut unit, mut rel) = (0, f64::NAN, ("", 1.0), Relation::AtMost);
            for (r, &x) in t.rows.iter().zip(&ax.x) {
                let Some(c) = r.checks.iter().find(|c| c.what == *what) else { continue };
                (bound, unit, rel) = (c.bound, c.unit, c.relation);
                match c.value {
                    Some(v) if v.is_finite() => {
                        let (xs, ys) = if c.ok { (&mut xm, &mut ym) } else { (&mut xu, &mut yu) };
                        xs.push(x);
                        ys.push(v * c.unit.1);
                    }
                    _ => never += 1,
                }
            }
            let title = if never > 0 { format!("{what} ({never} never)") } else { what.clone() };
            let ylabel = if unit.0.is_empty() { "value".to_string() } else { unit.0.to_string() };
            let mut p = Panel::new(&title, &ax.name, &ylabel);
            p.series.push(Series::line("met", MET, xm, ym).dots(3.5));
            p.series.push(Series::line("not met", UNMET, xu, yu).dots(3.5));
            if matches!(rel, Relation::AtMost | Relation::AtLeast) && bound.is_finite() {
                let label = format!("{} {}", rel.symbol(), fmt_num(bound * unit.1));
                p.rules.push(Rule { vertical: false, at: bound * unit.1, color: "#555", label });
            }
            if !ax.cats.is_empty() {
                p.xcats = ax.cats.clone();
                p.xlim = Some((-0.5, ax.cats.len() as f64 - 0.5));
            }
            let at = [(k % cols) as f64 * w, (k / cols) as f64 * h, w, h];
            panels.push((p, at));
        }
        let rows = reqs.len().div_ceil(cols);
        let id = format!("ax{}", ax.name.replace(|c: char| !c.is_ascii_alphanumeric(), ""));
        let _ = writeln!(
            html,
            "<figure>{}<figcaption>Each requirement against <code>{}</code>, one dot per run (green: met, red: not met; \
             dashed: the bound; \"never\": no value, e.g. no recovery).</figcaption></figure>",
            figure(&id, cols as f64 * w, rows as f64 * h, &panels),
            esc(&ax.name)
        );
    }
}

/// `sweep.html` of a sweep's rows.
pub fn sweep_html(t: &Table, name: &str) -> String {
    let mut html = String::with_capacity(1 << 16);
    let all = t.rows.iter().filter(|r| r.all_met()).count();
    let sub = format!("{} runs, {all} meeting every requirement", t.rows.len());
    head(&mut html, &format!("rcdpr sweep: {name}"), &sub);
    verdict_table(&mut html, t);
    requirement_figures(&mut html, t);
    html.push_str(
        "<footer>Written by <code>rcdpr sweep</code>; the numbers are in sweep.csv.</footer>\n</body>\n</html>\n",
    );
    html
}

/// `stress.html` of a stress test's rows: the verdict, then detection delay, worst
/// cross-track error, recovery time and the share of recovered failures against the
/// primary impairment, one line per design and channel (worst over seeds), then the
/// requirements against each axis (the channel's among them).
pub fn stress_html(t: &Table, name: &str) -> String {
    let mut html = String::with_capacity(1 << 16);
    let p = stress::primary(t);
    let axis = &t.axes[p];
    head(
        &mut html,
        &format!("rcdpr stress: {name}"),
        &format!("{} runs; the impairment axis: {}", t.rows.len(), axis.column),
    );
    let _ = writeln!(html, "<h2>Verdict</h2>\n<pre>{}</pre>", esc(&stress::verdict(t)));
    let xs: Vec<f64> = axis.values.iter().map(|v| v.label.parse().unwrap_or(f64::NAN)).collect();
    let titles = [
        ("Detection delay (worst)", "s"),
        ("Worst cross-track error", "mm"),
        ("Recovery time (worst recovered)", "s"),
        ("Recovered failures", "%"),
    ];
    let mut panels: Vec<(Panel, [f64; 4])> = titles
        .iter()
        .enumerate()
        .map(|(k, (title, unit))| {
            (Panel::new(title, &axis.column, unit), [(k % 2) as f64 * 560.0, (k / 2) as f64 * 270.0, 560.0, 270.0])
        })
        .collect();
    let lines = stress::lines(t);
    // One channel: a colour per line. More: a colour per channel, the second design dashed.
    let channels = t.axes.get(1).map_or(1, |a| a.values.len());
    for (li, l) in lines.iter().enumerate() {
        let label = stress::line_name(t, l);
        let (color, dash) = if channels > 1 {
            (LINES[l.rest[1] % LINES.len()], l.design % 2 == 1)
        } else {
            (LINES[li % LINES.len()], false)
        };
        let mut ys = [vec![], vec![], vec![], vec![]];
        let mut x = vec![];
        for &(v, _, _, _) in &l.points {
            let rows = t.rows.iter().filter(|r| stress::on_line(t, l, r, v));
            let (mut det, mut ct, mut rec, mut got, mut total) = (f64::NAN, f64::NAN, f64::NAN, 0, 0);
            for r in rows {
                if let Some((d, c, re, g, n)) = stress::run_figures(r) {
                    (det, ct, rec) = (det.max(d), ct.max(c), rec.max(re));
                    (got, total) = (got + g, total + n);
                }
            }
            x.push(xs[v]);
            ys[0].push(det);
            ys[1].push(ct * 1e3);
            ys[2].push(rec);
            ys[3].push(if total > 0 { 100.0 * got as f64 / total as f64 } else { f64::NAN });
        }
        for (k, y) in ys.into_iter().enumerate() {
            let line = Series::line(&label, color, x.clone(), y.clone());
            panels[k].0.series.push(if dash { line.dash() } else { line });
            panels[k].0.series.push(Series::line("", color, x.clone(), y).dots(3.0));
        }
    }
    let _ = writeln!(
        html,
        "<h2>Against the impairment</h2>\n<figure>{}<figcaption>One line per design on each channel (more than one \
         channel: a colour per channel, the second design dashed; <code>all</code>: the impairment split over the three links). \
         Worst over the seeds (and failures) at each {}: \
         detection delay (a failure never detected counts infinite), largest cross-track error outside the recovery \
         windows, the longest recovery of the failures that recovered, and the share of failures that recovered.\
         </figcaption></figure>",
        figure("stress", 1120.0, 540.0, &panels),
        esc(&axis.column)
    );
    verdict_table(&mut html, t);
    requirement_figures(&mut html, t);
    html.push_str(
        "<footer>Written by <code>rcdpr stress</code>; the numbers are in stress.csv.</footer>\n</body>\n</html>\n",
    );
    html
}
