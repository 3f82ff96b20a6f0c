//! The run report: `report.html` rebuilt from a run directory's `timeseries.csv`,
//! `metrics.json` and `scenario.toml` (issue 5, "Outputs").
//!
//! One self-contained page — inline CSS and inline SVG drawn by the small plotting code
//! of `svg`, no script, no fonts, no network — with the metrics table on top and nine
//! figures in the spirit of the paper's §6 (Figs. 10–19): path, mode weights, estimation
//! error, speed, cross-track error, sliders, winches, tensions, κ and λ.
//!
//! The CSV is read by column *name*, so columns added later do not break the report; a
//! missing column the report needs is an error naming it. `metrics.json` is read as the
//! typed [`Metrics`] the recorder writes (the figures use its fields) and rendered
//! generically: known fields get labels and units, unknown ones their own rows or
//! sub-tables; `timing` (launched runs) gets a table of its own, a column per process.
//! Tables wider than the page scroll inside their own box, so the page is never wider
//! than the window (`.ci/oracles/pages_chromium.sh` checks it in Chromium). Every series
//! is thinned to at most [`MAX_POINTS`] points before drawing (min/max per bucket for time
//! series, every n-th point for trajectories), which keeps a 150 s run at 100 rows/s near
//! 1 MB.
//!
//! This module holds the entry points and the page around the parts: `data` reads the
//! run's files, `tables` renders the metrics and the scenario, `timing` the timing table,
//! `figures` builds the nine figures from the primitives of `svg`, and `text` is the
//! escaping and number format they share. `sweep` draws the pages of `rcdpr sweep` and
//! `rcdpr stress` with the same primitives.

mod data;
mod figures;
mod svg;
mod sweep;
mod tables;
mod text;
mod timing;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::scenario::Scenario;
use data::{Columns, MetricsFile, RunData};
use rcdpr_core::metrics::Metrics;
use tables::{metrics_tables, scenario_table};
use text::{esc, fmt_num};

pub use svg::MAX_POINTS;
pub use sweep::{stress_html, sweep_html};

/// The figure titles, in page order (each caption starts with `Figure n. <title>.`).
pub const FIGURE_TITLES: [&str; 9] = [
    "Path and trajectories",
    "Mode weights",
    "Estimation error",
    "Desired and actual speed",
    "Cross-track error",
    "Slider positions",
    "Winch positions",
    "Cable tensions",
    "Wrench quality κ and manipulability λ",
];

/// Read `<dir>/timeseries.csv`, `<dir>/metrics.json` and `<dir>/scenario.toml`, write
/// `<dir>/report.html` and return its path.
pub fn write_report(dir: &Path) -> anyhow::Result<PathBuf> {
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name)).with_context(|| format!("read {}", dir.join(name).display()))
    };
    let csv = read("timeseries.csv")?;
    let metrics = read("metrics.json")?;
    let scenario = crate::scenario::load(&dir.join("scenario.toml"), &[])?;
    let html = render_report(&csv, &metrics, &scenario)?;
    let out = dir.join("report.html");
    std::fs::write(&out, html).with_context(|| format!("write {}", out.display()))?;
    Ok(out)
}

/// The report page for a recorded run (pure: text in, HTML out).
pub fn render_report(csv: &str, metrics_json: &str, scenario: &Scenario) -> anyhow::Result<String> {
    let ts = Columns::read(csv)?;
    let m = MetricsFile::read(metrics_json)?;
    let path = rcdpr_controller::Path::from_polyline(&scenario.file.path.points, scenario.file.path.spacing_m)
        .context("scenario path")?;
    let run = RunData::new(&ts, &m.metrics, scenario, path);
    let mut html = String::with_capacity(1 << 20);
    page_head(&mut html, &m.metrics, scenario);
    metrics_tables(&mut html, &m.fields);
    scenario_table(&mut html, scenario, &run);
    html.push_str("<h2>Figures</h2>\n");
    for (i, (svg, caption)) in figures::all(&run).iter().enumerate() {
        let _ = writeln!(
            html,
            "<figure id=\"fig{n}\">{svg}<figcaption><b>Figure {n}. {}.</b> {caption}</figcaption></figure>",
            FIGURE_TITLES[i],
            n = i + 1
        );
    }
    html.push_str("<footer>Written by <code>rcdpr report</code> from timeseries.csv, metrics.json and scenario.toml.</footer>\n</body>\n</html>\n");
    Ok(html)
}

fn page_head(html: &mut String, m: &Metrics, sc: &Scenario) {
    let (name, seed, clock, noise) = (&m.scenario, m.seed.to_string(), &m.clock, m.noise_scale);
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>rcdpr run report: {n} (seed {seed})</title>\n<style>{CSS}</style>\n</head>\n<body>\n\
         <h1>rcdpr run report: <span class=\"name\">{n}</span></h1>\n\
         <p class=\"sub\">seed <b>{seed}</b> · clock <b>{c}</b> · noise scale <b>{ns}</b> (× Table 1) · \
         {d} s simulated</p>\n",
        n = esc(name),
        seed = esc(&seed),
        c = esc(clock),
        ns = fmt_num(noise),
        d = fmt_num(sc.file.run.duration_s),
    );
}

const CSS: &str = "body{font:14px/1.45 system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;color:#222;\
max-width:1140px;margin:1.5em auto;padding:0 1em}h1{font-size:1.6em;margin:.2em 0}h2{font-size:1.2em;\
border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.4em}.sub{color:#555;margin:.2em 0 1em}\
.name{font-family:ui-monospace,monospace}.tables{display:flex;flex-wrap:wrap;gap:1.5em;align-items:flex-start}\
table{border-collapse:collapse;margin:.6em 0;font-size:13px}caption{text-align:left;font-weight:600;\
padding:.2em 0}th,td{padding:.18em .6em;border-bottom:1px solid #eee}table.kv th{text-align:left;\
font-weight:normal;color:#333}td.v{text-align:right;font-variant-numeric:tabular-nums;font-weight:600}\
td.k{color:#999;font-family:ui-monospace,monospace;font-size:11px}table.grid th{background:#f6f6f6;\
font-weight:600;text-align:center;font-size:12px}table.grid td{text-align:right}.u{font-weight:normal;\
color:#777}.scn{color:#444;font-size:13px}figure{margin:1.2em 0 2em}figure svg{width:100%;height:auto;\
display:block}figcaption{font-size:13px;color:#333;margin-top:.3em}footer{color:#999;font-size:12px;\
margin:2em 0}.wide{overflow-x:auto;max-width:100%}.tables>.wide{min-width:0}pre{overflow-x:auto}\
body{overflow-wrap:break-word}.raw{font-family:ui-monospace,monospace;font-size:11px}\
table.timing tr:not(:first-child) th{text-align:left;background:none;font-weight:normal;white-space:nowrap}\
table.timing tr.grp th{font-weight:600;padding-top:.7em;border-bottom:1px solid #ccc}\
table.timing td{min-width:5.5em}";

/// A panel of [`histogram_svg`]: its title and its series, each a name and the counts per bin.
pub type HistogramPanel = (String, Vec<(String, Vec<u64>)>);

/// A standalone SVG of latency histograms (`rcdpr bench ipc`'s `ipc.svg`): one panel per
/// `(title, series)`, each series a step line of the share of its samples per bin over
/// `log10` of the bin edges `edges_us` (µs; one more edge than counts).
pub fn histogram_svg(panels: &[HistogramPanel], edges_us: &[f64]) -> String {
    const COLORS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"];
    let (w, h) = (900.0, 300.0);
    let placed: Vec<(svg::Panel, [f64; 4])> = panels
        .iter()
        .enumerate()
        .map(|(k, (title, series))| {
            let mut p = svg::Panel::new(title, "latency, log10 µs", "share of samples");
            for (i, (name, counts)) in series.iter().enumerate() {
                let n = counts.iter().sum::<u64>().max(1) as f64;
                let (mut x, mut y) = (Vec::new(), Vec::new());
                for (j, &c) in counts.iter().enumerate() {
                    for e in [edges_us[j], edges_us[j + 1]] {
                        x.push(e.log10());
                        y.push(c as f64 / n);
                    }
                }
                p.series.push(svg::Series::line(name, COLORS[i % COLORS.len()], x, y).stride());
            }
            (p, [0.0, k as f64 * h, w, h])
        })
        .collect();
    svg::figure("ipc", w, h * panels.len() as f64, &placed)
}
