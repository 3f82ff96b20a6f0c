//! The run report: `report.html` rebuilt from a run directory's `timeseries.csv`,
//! `metrics.json` and `scenario.toml` (issue 5, "Outputs").
//!
//! One self-contained page — inline CSS and inline SVG drawn by the small plotting code
//! below, no script, no fonts, no network — with the metrics table on top and nine figures
//! in the spirit of the paper's §6 (Figs. 10–19): path, mode weights, estimation error,
//! speed, cross-track error, sliders, winches, tensions, κ and λ.
//!
//! The CSV is read by column *name*, so columns added later do not break the report; a
//! missing column the report needs is an error naming it. `metrics.json` is rendered
//! generically: known fields get labels and units, unknown ones (e.g. `timing`) their own
//! rows or sub-tables. Every series is thinned to at most [`MAX_POINTS`] points before
//! drawing (min/max per bucket for time series, every n-th point for trajectories), which
//! keeps a 150 s run at 100 rows/s near 1 MB.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rcdpr_plant::{Cable, Mode};
use serde_json::Value;

use crate::metrics::{Polyline, moving_average};
use crate::scenario::Scenario;

/// Most points drawn per series.
pub const MAX_POINTS: usize = 2000;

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

/// The columns of `timeseries.csv` the report reads.
const REQUIRED: &[&str] = &[
    "t_s",
    "x_m",
    "y_m",
    "phi_rad",
    "vx_mps",
    "vy_mps",
    "est_x_m",
    "est_y_m",
    "est_phi_rad",
    "w1",
    "w2",
    "w3",
    "w4",
    "w5",
    "w6",
    "w7",
    "cmd_ls_A_m",
    "cmd_ls_B_m",
    "cmd_ls_C_m",
    "cmd_ls_D_m",
    "cmd_lc_A_m",
    "cmd_lc_B_m",
    "cmd_lc_C_m",
    "cmd_lc_D_m",
    "ls_A_m",
    "ls_B_m",
    "ls_C_m",
    "ls_D_m",
    "lc_A_m",
    "lc_B_m",
    "lc_C_m",
    "lc_D_m",
    "meas_ls_A_m",
    "meas_ls_B_m",
    "meas_ls_C_m",
    "meas_ls_D_m",
    "tension_A_N",
    "tension_B_N",
    "tension_C_N",
    "tension_D_N",
    "kappa",
    "lambda",
    "cross_track_m",
    "path_s_m",
    "vdes_x_mps",
    "vdes_y_mps",
];

/// Cable colours A..D (also used for their failed intervals).
const CABLE_COLOR: [&str; 4] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"];
/// Mode colours 1..7.
const MODE_COLOR: [&str; 7] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"];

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
    let ts = Columns::parse(csv)?;
    let missing: Vec<&str> = REQUIRED.iter().copied().filter(|c| ts.index(c).is_none()).collect();
    if !missing.is_empty() {
        bail!("timeseries.csv: missing column{} {}", if missing.len() > 1 { "s" } else { "" }, missing.join(", "));
    }
    if ts.rows < 2 {
        bail!("timeseries.csv: {} data row(s), the report needs at least 2", ts.rows);
    }
    let metrics: Value = serde_json::from_str(metrics_json).context("metrics.json is not valid JSON")?;
    if !metrics.is_object() {
        bail!("metrics.json: expected a JSON object");
    }
    let run = RunData::new(&ts, &metrics, scenario);
    let mut html = String::with_capacity(1 << 20);
    page_head(&mut html, &metrics, scenario);
    metrics_tables(&mut html, &metrics);
    scenario_table(&mut html, scenario, &run);
    html.push_str("<h2>Figures</h2>\n");
    let figures = [
        fig_path(&run),
        fig_weights(&run),
        fig_estimation(&run),
        fig_speed(&run),
        fig_cross_track(&run),
        fig_joints(&run, "ls", true),
        fig_joints(&run, "lc", false),
        fig_tension(&run),
        fig_indices(&run),
    ];
    for (i, (svg, caption)) in figures.iter().enumerate() {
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

// ----------------------------------------------------------------------------------------
// Inputs

/// `timeseries.csv` by column, values as f64 (`NaN` for NaN, 1/0 for true/false).
struct Columns {
    names: Vec<String>,
    data: Vec<Vec<f64>>,
    rows: usize,
}

impl Columns {
    fn parse(csv: &str) -> anyhow::Result<Self> {
        let mut lines = csv.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else { bail!("timeseries.csv is empty (no header line)") };
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut data = vec![Vec::new(); names.len()];
        let mut rows = 0;
        for (ln, line) in lines {
            let mut n = 0;
            for (i, field) in line.split(',').enumerate() {
                let Some(col) = data.get_mut(i) else {
                    bail!("timeseries.csv line {}: more fields than the {} columns of the header", ln + 1, names.len())
                };
                col.push(parse_value(field).with_context(|| {
                    format!(
                        "timeseries.csv line {}, column `{}`: cannot read `{}` as a number",
                        ln + 1,
                        names[i],
                        field.trim()
                    )
                })?);
                n += 1;
            }
            if n != names.len() {
                bail!("timeseries.csv line {}: {n} fields, the header has {}", ln + 1, names.len());
            }
            rows += 1;
        }
        Ok(Self { names, data, rows })
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// A column checked present by `render_report` (an empty one otherwise).
    fn col(&self, name: &str) -> &[f64] {
        self.index(name).map_or(&[], |i| &self.data[i])
    }
}

fn parse_value(s: &str) -> anyhow::Result<f64> {
    let s = s.trim();
    Ok(match s {
        "" | "NaN" | "nan" => f64::NAN,
        "true" => 1.0,
        "false" => 0.0,
        _ => s.parse::<f64>()?,
    })
}

/// What the figures share.
struct RunData<'a> {
    ts: &'a Columns,
    scenario: &'a Scenario,
    t: &'a [f64],
    t_range: (f64, f64),
    /// Failures from the scenario: (cable, onset).
    failures: Vec<(Cable, f64)>,
    /// Recovery windows from metrics.json: (cable letter, start, end).
    recovery: Vec<(String, f64, f64)>,
    /// Ends of the recovery windows that end: (cable letter, time).
    rejoin: Vec<(String, f64)>,
    /// metrics.json failures by onset: post-failure max cross-track, m.
    post_max: Vec<Option<f64>>,
    completion: Option<f64>,
    estimation_rms: Option<f64>,
    min_tension: Option<f64>,
}

impl<'a> RunData<'a> {
    fn new(ts: &'a Columns, metrics: &Value, scenario: &'a Scenario) -> Self {
        let t = ts.col("t_s");
        let t_range = (t[0], t[t.len() - 1]);
        let failures: Vec<(Cable, f64)> = scenario.failures.iter().map(|f| (f.cable, f.at_s)).collect();
        let mf = metrics.get("failures").and_then(Value::as_array).cloned().unwrap_or_default();
        let recovery = mf
            .iter()
            .filter_map(|f| {
                let at = f.get("at_s")?.as_f64()?;
                let end = f.get("recovery_time_s").and_then(Value::as_f64).map_or(t_range.1, |r| at + r);
                let cable = f.get("cable").and_then(Value::as_str).unwrap_or("?").to_string();
                Some((cable, at, end))
            })
            .collect();
        let rejoin = mf
            .iter()
            .filter_map(|f| {
                let at = f.get("at_s")?.as_f64()? + f.get("recovery_time_s")?.as_f64()?;
                Some((f.get("cable").and_then(Value::as_str).unwrap_or("?").to_string(), at))
            })
            .collect();
        let post_max = failures
            .iter()
            .map(|(c, at)| {
                mf.iter()
                    .find(|f| {
                        f.get("cable").and_then(Value::as_str) == Some(&c.letter().to_string())
                            && f.get("at_s").and_then(Value::as_f64).is_some_and(|a| (a - at).abs() < 1e-6)
                    })
                    .and_then(|f| f.get("post_failure_max_cross_track_m")?.as_f64())
            })
            .collect();
        let num = |k: &str| metrics.get(k).and_then(Value::as_f64);
        Self {
            ts,
            scenario,
            t,
            t_range,
            failures,
            recovery,
            rejoin,
            post_max,
            completion: num("completion_time_s"),
            estimation_rms: num("estimation_rms_m"),
            min_tension: num("min_tension_healthy_n"),
        }
    }

    fn col(&self, name: &str) -> &[f64] {
        self.ts.col(name)
    }

    /// Linear interpolation of a column at time `t`.
    fn at(&self, name: &str, t: f64) -> f64 {
        let y = self.col(name);
        let i = self.t.partition_point(|&ti| ti < t);
        if i == 0 {
            return y[0];
        }
        if i >= self.t.len() {
            return y[y.len() - 1];
        }
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        y[i - 1] + u * (y[i] - y[i - 1])
    }

    /// A time panel with the run's time range and a rule at each failure onset.
    fn time_panel(&self, title: &str, ylabel: &str) -> Panel {
        let mut p = Panel::new(title, "time (s)", ylabel);
        p.xlim = Some(self.t_range);
        for (c, at) in &self.failures {
            p.rules.push(Rule { vertical: true, at: *at, color: "#333", label: format!("{} fails", c.letter()) });
        }
        p
    }

    fn failed_bands(&self, p: &mut Panel, only: Option<Cable>) {
        for (c, at) in &self.failures {
            if only.is_none_or(|o| o == *c) {
                let label = format!("cable {} failed", c.letter());
                p.bands.push(Band { x0: *at, x1: self.t_range.1, color: CABLE_COLOR[c.index()], label });
            }
        }
    }

    fn recovery_bands(&self, p: &mut Panel) {
        for (_, a, b) in &self.recovery {
            p.bands.push(Band { x0: *a, x1: *b, color: "#888", label: "recovery window".into() });
        }
    }

    fn completion_rule(&self, p: &mut Panel) {
        if let Some(tc) = self.completion {
            p.rules.push(Rule { vertical: true, at: tc, color: "#2ca02c", label: "path done".into() });
        }
    }
}

/// Waypoints of a polyline at constant arc-length `spacing` (eq. 16), the controller's
/// rule: `s = k·spacing` while short of the end by more than 1 nm, then the end point.
fn waypoints(points: &[[f64; 2]], spacing: f64) -> Vec<[f64; 2]> {
    let poly = Polyline::new(points);
    let total = poly.length();
    let mut out = Vec::new();
    if spacing > 0.0 && points.len() >= 2 {
        let mut k = 0usize;
        while (k as f64) * spacing < total - 1e-9 {
            out.push(point_at(points, k as f64 * spacing));
            k += 1;
        }
    }
    out.extend(points.last().copied());
    out
}

/// The point at arc length `s` along a polyline (clamped to its ends).
fn point_at(points: &[[f64; 2]], s: f64) -> [f64; 2] {
    let mut rest = s.max(0.0);
    for w in points.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if rest <= d && d > 0.0 {
            let u = rest / d;
            return [w[0][0] + u * (w[1][0] - w[0][0]), w[0][1] + u * (w[1][1] - w[0][1])];
        }
        rest -= d;
    }
    points.last().copied().unwrap_or([0.0, 0.0])
}

/// Centred difference `(s(t+h) − s(t−h)) / (2h)` on a sampled series, truncated at the ends.
fn centred_rate(t: &[f64], s: &[f64], h: f64) -> Vec<f64> {
    let n = t.len();
    let (mut lo, mut hi) = (0usize, 0usize);
    (0..n)
        .map(|i| {
            while lo < i && t[lo] < t[i] - h - 1e-9 {
                lo += 1;
            }
            hi = hi.max(i);
            while hi + 1 < n && t[hi + 1] <= t[i] + h + 1e-9 {
                hi += 1;
            }
            let dt = t[hi] - t[lo];
            if dt > 0.0 { (s[hi] - s[lo]) / dt } else { f64::NAN }
        })
        .collect()
}

fn scaled(x: &[f64], k: f64) -> Vec<f64> {
    x.iter().map(|v| v * k).collect()
}

// ----------------------------------------------------------------------------------------
// Figures: each returns (svg, caption html).

fn fig_path(r: &RunData) -> (String, String) {
    let pathsec = &r.scenario.file.path;
    let wps = waypoints(&pathsec.points, pathsec.spacing_m);
    let (x, y, ex, ey) = (r.col("x_m"), r.col("y_m"), r.col("est_x_m"), r.col("est_y_m"));
    let poly_x: Vec<f64> = pathsec.points.iter().map(|p| p[0]).collect();
    let poly_y: Vec<f64> = pathsec.points.iter().map(|p| p[1]).collect();
    let wp_x: Vec<f64> = wps.iter().map(|p| p[0]).collect();
    let wp_y: Vec<f64> = wps.iter().map(|p| p[1]).collect();
    let fail_pts: Vec<(Cable, [f64; 2])> =
        r.failures.iter().map(|(c, at)| (*c, [r.at("x_m", *at), r.at("y_m", *at)])).collect();

    // `window`: the failed cable, the centre and half-width of a zoom.
    let build = |title: &str, window: Option<(Cable, [f64; 2], f64)>| {
        let mut p = Panel::new(title, "x (m)", "y (m)");
        p.equal_aspect = true;
        let keep = |xs: &[f64], ys: &[f64]| -> (Vec<f64>, Vec<f64>) {
            match window {
                None => (xs.to_vec(), ys.to_vec()),
                Some((_, c, h)) => clip_xy(xs, ys, c, 3.0 * h),
            }
        };
        let (px, py) = keep(&poly_x, &poly_y);
        p.series.push(Series::line("path", "#2ca02c", px, py).width(2.0));
        let (wx, wy) = keep(&wp_x, &wp_y);
        p.series.push(
            Series::line(&format!("waypoints ({} mm)", fmt_num(pathsec.spacing_m * 1e3)), "#1f77b4", wx, wy).dots(2.5),
        );
        let (tx, ty) = keep(x, y);
        p.series.push(Series::line("true", "#d62728", tx, ty).stride());
        let (sx, sy) = keep(ex, ey);
        p.series.push(Series::line("estimated", "#9467bd", sx, sy).stride().width(1.0).dash());
        for (c, q) in &fail_pts {
            p.markers.push(Marker { x: q[0], y: q[1], label: c.letter().to_string(), hollow: false });
        }
        if let Some((cable, c, h)) = window {
            for (_, t) in r.rejoin.iter().filter(|(l, _)| l.starts_with(cable.letter())) {
                let cable = cable.letter();
                let label = format!("{cable} rejoined");
                p.markers.push(Marker { x: r.at("x_m", *t), y: r.at("y_m", *t), label, hollow: true });
            }
            p.xlim = Some((c[0] - h, c[0] + h));
            p.ylim = Some((c[1] - h, c[1] + h));
        } else {
            p.markers.push(Marker { x: x[0], y: y[0], label: "start".into(), hollow: true });
        }
        p
    };
    // Main panel as tall as equal scales want, within limits.
    let xr = union(finite_range(poly_x.iter()), finite_range(x.iter()));
    let yr = union(finite_range(poly_y.iter()), finite_range(y.iter()));
    let aspect = match (xr, yr) {
        (Some(a), Some(b)) if a.1 > a.0 => (b.1 - b.0) / (a.1 - a.0),
        _ => 0.5,
    };
    let main_h = (1022.0 * aspect * 1.1 + 80.0).clamp(360.0, 720.0);
    let mut placed = vec![(build("whole path", None), [0.0, 0.0, 1100.0, main_h])];
    let n = fail_pts.len().min(4);
    for (k, (c, q)) in fail_pts.iter().take(n).enumerate() {
        let mut h = r.post_max[k].map_or(0.006, |m| (2.5 * m).clamp(0.004, 0.05));
        // Wide enough to show where this failure's recovery ended.
        for (_, t) in r.rejoin.iter().filter(|(l, _)| l.starts_with(c.letter())) {
            let d = (r.at("x_m", *t) - q[0]).abs().max((r.at("y_m", *t) - q[1]).abs());
            h = h.max((1.4 * d).min(0.05));
        }
        let at = r.failures[k].1;
        let title = format!("near the failure of cable {} (t = {} s)", c.letter(), fmt_num(at));
        let w = 1100.0 / n as f64;
        placed.push((build(&title, Some((*c, *q, h))), [k as f64 * w, main_h, w, 360.0]));
    }
    let height = if n > 0 { main_h + 360.0 } else { main_h };
    let caption = format!(
        "The scenario polyline (green), its waypoints every {} mm of arc length (blue dots), the true \
         trajectory of the end-effector centre (red) and the estimated one (purple, dashed). Black dots mark \
         the true position at each failure onset, labelled with the failed cable; the lower panels zoom on \
         them, with a hollow dot where the recovery window ended. Equal scales on both axes. Cf. paper Fig. 10.",
        fmt_num(pathsec.spacing_m * 1e3)
    );
    (figure("f1", 1100.0, height, &placed), caption)
}

/// Keep the points of a trajectory inside the square `c ± h`, NaN where it leaves (a gap).
fn clip_xy(xs: &[f64], ys: &[f64], c: [f64; 2], h: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut ox, mut oy) = (Vec::new(), Vec::new());
    for (x, y) in xs.iter().zip(ys) {
        if (x - c[0]).abs() <= h && (y - c[1]).abs() <= h {
            ox.push(*x);
            oy.push(*y);
        } else if ox.last().is_some_and(|v: &f64| v.is_finite()) {
            ox.push(f64::NAN);
            oy.push(f64::NAN);
        }
    }
    (ox, oy)
}

fn fig_weights(r: &RunData) -> (String, String) {
    let mut p = r.time_panel("IMM mode probabilities", "weight");
    p.ylim = Some((0.0, 1.0));
    for (i, mode) in Mode::ALL.iter().enumerate() {
        let failed: Vec<String> = mode.failed().iter().map(|c| c.letter().to_string()).collect();
        let what = if failed.is_empty() { "none failed".to_string() } else { format!("{} failed", failed.join("+")) };
        let name = format!("w{} ({what})", mode.number());
        p.series.push(Series::line(&name, MODE_COLOR[i], r.t.to_vec(), r.col(&format!("w{}", i + 1)).to_vec()));
    }
    let caption = "The IMM weight of each working mode (w1 = all four cables; w2..w5 = cable A..D failed; \
                   w6 = A+C, w7 = B+D failed). Vertical lines mark the failure onsets: the weight of the true \
                   mode should take over within a fraction of a second. Cf. paper Fig. 11.";
    (figure("f2", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

fn fig_estimation(r: &RunData) -> (String, String) {
    let (x, y, ex, ey) = (r.col("x_m"), r.col("y_m"), r.col("est_x_m"), r.col("est_y_m"));
    let pos: Vec<f64> = (0..r.t.len()).map(|i| 1e3 * (ex[i] - x[i]).hypot(ey[i] - y[i])).collect();
    let (phi, ephi) = (r.col("phi_rad"), r.col("est_phi_rad"));
    let ang: Vec<f64> =
        (0..r.t.len()).map(|i| 1e3 * (ephi[i] - phi[i]).sin().atan2((ephi[i] - phi[i]).cos()).abs()).collect();
    let mut a = r.time_panel("position", "|est − true| (mm)");
    a.series.push(Series::line("position error", "#d62728", r.t.to_vec(), pos));
    if let Some(rms) = r.estimation_rms {
        a.rules.push(Rule {
            vertical: false,
            at: rms * 1e3,
            color: "#000",
            label: format!("RMS {} mm", fmt_num(rms * 1e3)),
        });
    }
    let mut b = r.time_panel("orientation", "|φ_est − φ| (mrad)");
    b.series.push(Series::line("orientation error", "#1f77b4", r.t.to_vec(), ang));
    let caption = "Distance between the estimated (IMM-mixed) and the true end-effector position (top; the \
                   horizontal line is estimation_rms_m), and the absolute orientation error (bottom). \
                   Cf. paper Fig. 12.";
    (figure("f3", 1100.0, 520.0, &[(a, [0.0, 0.0, 1100.0, 260.0]), (b, [0.0, 260.0, 1100.0, 260.0])]), caption.into())
}

fn fig_speed(r: &RunData) -> (String, String) {
    let progress = scaled(&centred_rate(r.t, r.col("path_s_m"), 0.5), 1e3);
    let (vx, vy) = (r.col("vx_mps"), r.col("vy_mps"));
    let vabs: Vec<f64> = vx.iter().zip(vy).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let dt = (r.t_range.1 - r.t_range.0) / (r.t.len() - 1) as f64;
    let (mx, my) = (moving_average(vx, dt, 1.0), moving_average(vy, dt, 1.0));
    let vmean: Vec<f64> = mx.iter().zip(&my).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let (dx, dy) = (r.col("vdes_x_mps"), r.col("vdes_y_mps"));
    let vdes: Vec<f64> = dx.iter().zip(dy).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let mut p = r.time_panel("speed", "speed (mm/s)");
    r.recovery_bands(&mut p);
    r.completion_rule(&mut p);
    p.series.push(Series::line("|true velocity|", "#d9d9d9", r.t.to_vec(), vabs).width(1.0).no_range());
    p.series.push(Series::line("|1 s mean of true velocity|", "#777777", r.t.to_vec(), vmean).width(1.2).robust());
    p.series.push(Series::line("progress speed ds/dt (1 s centred)", "#1f77b4", r.t.to_vec(), progress).robust());
    p.series.push(Series::line("|v_des|", "#ff7f0e", r.t.to_vec(), vdes).dash());
    let vref = r.scenario.file.path.speed_mps * 1e3;
    p.rules.push(Rule { vertical: false, at: vref, color: "#000", label: format!("v_ref {} mm/s", fmt_num(vref)) });
    let caption = "The commanded speed |v_des| (orange, dashed), the progress speed along the path — \
                   (s(t+0.5 s) − s(t−0.5 s)) / 1 s of the arc length s of the nearest path point (blue) — and \
                   the magnitude of the true end-effector velocity, raw (light grey, clipped to the axes: with \
                   Table 1 noise it is dominated by vibration) and of its centred 1 s mean (grey). Shaded: \
                   recovery windows. Cf. paper Fig. 13.";
    (figure("f4", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

fn fig_cross_track(r: &RunData) -> (String, String) {
    let ct = r.col("cross_track_m");
    let n = r.t.len();
    let dt = (r.t_range.1 - r.t_range.0) / (n - 1) as f64;
    let smooth = moving_average(ct, dt, 1.0);
    let mut p = r.time_panel("cross-track error", "error (mm)");
    r.recovery_bands(&mut p);
    r.completion_rule(&mut p);
    p.series.push(Series::line("raw", "#f4a6a6", r.t.to_vec(), scaled(ct, 1e3)).width(1.0));
    p.series.push(Series::line("1 s centred mean", "#b22222", r.t.to_vec(), scaled(&smooth, 1e3)));
    let th = r.scenario.file.metrics.recovery_threshold_m * 1e3;
    p.rules.push(Rule {
        vertical: false,
        at: th,
        color: "#000",
        label: format!("recovery threshold {} mm", fmt_num(th)),
    });
    let caption = "Distance of the true end-effector position from the path polyline, raw (light) and \
                   smoothed by a centred 1 s mean (dark). Shaded: the recovery windows of metrics.json, from \
                   each onset until the smoothed error has stayed below the threshold for 1 s (to the end of \
                   the run if it never does). Cf. paper Fig. 14.";
    (figure("f5", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

/// Sliders (`ls`, with measurements) or winches (`lc`): one panel per cable.
fn fig_joints(r: &RunData, q: &str, measured: bool) -> (String, String) {
    let mut placed = Vec::new();
    for c in Cable::ALL {
        let l = c.letter();
        let what = if q == "ls" { "slider" } else { "winch payout" };
        let mut p = r.time_panel(&format!("{what} {l}"), &format!("{q},{l} (m)"));
        p.rules.retain(|x| x.label.starts_with(l));
        r.failed_bands(&mut p, Some(c));
        if measured {
            p.series.push(
                Series::line("measured", "#f5b971", r.t.to_vec(), r.col(&format!("meas_{q}_{l}_m")).to_vec())
                    .width(1.0),
            );
        }
        p.series.push(Series::line(
            "true",
            CABLE_COLOR[c.index()],
            r.t.to_vec(),
            r.col(&format!("{q}_{l}_m")).to_vec(),
        ));
        p.series.push(
            Series::line("commanded", "#000", r.t.to_vec(), r.col(&format!("cmd_{q}_{l}_m")).to_vec())
                .width(1.0)
                .dash(),
        );
        let i = c.index();
        placed.push((p, [(i % 2) as f64 * 550.0, (i / 2) as f64 * 270.0, 550.0, 270.0]));
    }
    let caption = if q == "ls" {
        "Slider positions l_s (m along each rail): commanded (the mixed LQR input, black dashed), true \
         (colour) and measured (light orange, 0.1 mm noise). Shaded: the cable has failed — its slider keeps \
         moving with the mixed input but no longer acts on the end-effector. Cf. paper Figs. 15 and 16."
    } else {
        "Winch positions (cable payouts l_c, m): commanded (black dashed) and true (colour). Shaded: the cable \
         has failed. Cf. paper Fig. 17."
    };
    (figure(if q == "ls" { "f6" } else { "f7" }, 1100.0, 540.0, &placed), caption.into())
}

fn fig_tension(r: &RunData) -> (String, String) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in Cable::ALL {
        for v in r.col(&format!("tension_{}_N", c.letter())).iter().filter(|v| v.is_finite()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    let mut placed = Vec::new();
    for c in Cable::ALL {
        let l = c.letter();
        let mut p = r.time_panel(&format!("cable {l}"), "tension (N)");
        p.rules.retain(|x| x.label.starts_with(l));
        if lo.is_finite() {
            let pad = 0.05 * (hi - lo).max(1e-6);
            p.ylim = Some((lo.min(0.0) - pad, hi + pad));
        }
        r.failed_bands(&mut p, Some(c));
        if let Some(m) = r.min_tension {
            p.rules.push(Rule {
                vertical: false,
                at: m,
                color: "#555",
                label: format!("least healthy {} N", fmt_num(m)),
            });
        }
        p.series.push(Series::line(
            "true tension",
            CABLE_COLOR[c.index()],
            r.t.to_vec(),
            r.col(&format!("tension_{l}_N")).to_vec(),
        ));
        let i = c.index();
        placed.push((p, [(i % 2) as f64 * 550.0, (i / 2) as f64 * 270.0, 550.0, 270.0]));
    }
    let caption = "True cable tensions, one panel per cable on a common scale. Shaded: the cable's failed \
                   interval (from its onset to the end). The horizontal line is min_tension_healthy_n, the \
                   least tension of a healthy cable outside recovery windows. Cf. paper Fig. 18.";
    (figure("f8", 1100.0, 540.0, &placed), caption.into())
}

fn fig_indices(r: &RunData) -> (String, String) {
    let mut a = r.time_panel("wrench quality κ (eq. 18)", "κ");
    a.series.push(Series::line("κ", "#1f77b4", r.t.to_vec(), r.col("kappa").to_vec()));
    let mut b = r.time_panel("manipulability λ = σ_min/σ_max (eq. 17)", "λ");
    b.series.push(Series::line("λ", "#ff7f0e", r.t.to_vec(), r.col("lambda").to_vec()));
    let caption = "Wrench quality κ and manipulability λ of the most probable mode's planned configuration \
                   (the slider redundancy resolution maximises both, eq. 20). Cf. paper Fig. 19.";
    (figure("f9", 1100.0, 520.0, &[(a, [0.0, 0.0, 1100.0, 260.0]), (b, [0.0, 260.0, 1100.0, 260.0])]), caption.into())
}

// ----------------------------------------------------------------------------------------
// Tables

const RUN_KEYS: [&str; 7] =
    ["scenario", "seed", "clock", "noise_scale", "sim_time_s", "wall_time_s", "realtime_factor"];
const JUDGED_KEYS: [&str; 10] = [
    "wrong_mode_fraction",
    "cross_track_rms_m",
    "cross_track_max_m",
    "cross_track_smoothed_max_m",
    "speed_rms_error_mps",
    "min_tension_healthy_n",
    "estimation_rms_m",
    "path_completed",
    "completion_time_s",
    "failures",
];

fn label_of(key: &str) -> &str {
    match key {
        "scenario" => "Scenario",
        "seed" => "Seed",
        "clock" => "Clock",
        "noise_scale" => "Noise scale (× Table 1)",
        "sim_time_s" => "Simulated time",
        "wall_time_s" => "Wall-clock time",
        "realtime_factor" => "Real-time factor",
        "wrong_mode_fraction" => "Wrong-mode fraction",
        "cross_track_rms_m" => "Cross-track error, RMS",
        "cross_track_max_m" => "Cross-track error, max",
        "cross_track_smoothed_max_m" => "Cross-track error, max of 1 s mean",
        "speed_rms_error_mps" => "Speed error, RMS",
        "min_tension_healthy_n" => "Least healthy-cable tension",
        "estimation_rms_m" => "Estimation error, RMS",
        "path_completed" => "Path completed",
        "completion_time_s" => "Completion time",
        "cable" => "Cable",
        "at_s" => "Onset",
        "mode" => "Mode after",
        "detected_at_s" => "Detected at",
        "detection_delay_s" => "Detection delay",
        "recovery_time_s" => "Recovery time",
        "rejoin_offset_m" => "Rejoin offset",
        "post_failure_max_cross_track_m" => "Max cross-track, 5 s after onset",
        "from_s" => "From",
        "to_s" => "To",
        "true_mode" => "Mode",
        _ => key,
    }
}

/// Display scale and unit from a key's suffix.
fn unit_of(key: &str) -> (f64, &'static str) {
    let k = key.to_ascii_lowercase();
    if k.ends_with("_mps") {
        (1e3, "mm/s")
    } else if k.ends_with("_m") {
        (1e3, "mm")
    } else if k.ends_with("_us") {
        (1.0, "µs")
    } else if k.ends_with("_ms") {
        (1.0, "ms")
    } else if k.ends_with("_ns") {
        (1.0, "ns")
    } else if k.ends_with("_s") {
        (1.0, "s")
    } else if k.ends_with("_n") {
        (1.0, "N")
    } else if k.ends_with("_hz") {
        (1.0, "Hz")
    } else if k.ends_with("fraction") {
        (100.0, "%")
    } else if k.ends_with("_factor") {
        (1.0, "×")
    } else {
        (1.0, "")
    }
}

/// Three significant digits (more for large numbers), no exponent for usual magnitudes.
fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor();
    if !(-6.0..15.0).contains(&mag) {
        return format!("{v:.3e}");
    }
    let d = (2.0 - mag).clamp(0.0, 9.0) as usize;
    format!("{v:.d$}")
}

/// A metrics value as (display html, raw JSON for the tooltip).
fn fmt_value(key: &str, v: &Value) -> (String, String) {
    let raw = v.to_string();
    let shown = match v {
        Value::Null => "—".into(),
        Value::Bool(b) => (if *b { "yes" } else { "no" }).into(),
        Value::String(s) => esc(s),
        Value::Number(n) if n.is_i64() || n.is_u64() => {
            let (k, unit) = unit_of(key);
            if k == 1.0 {
                format!("{n}{}", unit_suffix(unit))
            } else {
                fmt_unit(n.as_f64().unwrap_or(f64::NAN) * k, unit)
            }
        }
        Value::Number(n) => {
            let (k, unit) = unit_of(key);
            fmt_unit(n.as_f64().unwrap_or(f64::NAN) * k, unit)
        }
        other => format!("<code>{}</code>", esc(&other.to_string())),
    };
    (shown, raw)
}

fn unit_suffix(unit: &str) -> String {
    match unit {
        "" => String::new(),
        "%" | "×" => unit.into(),
        u => format!("\u{a0}{u}"),
    }
}

fn fmt_unit(v: f64, unit: &str) -> String {
    format!("{}{}", fmt_num(v), unit_suffix(unit))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn kv_row(html: &mut String, key: &str, v: &Value) {
    let (shown, raw) = fmt_value(key, v);
    let _ = writeln!(
        html,
        "<tr><th>{}</th><td class=\"v\" title=\"{}\">{shown}</td><td class=\"k\">{}</td></tr>",
        esc(label_of(key)),
        esc(&raw),
        esc(key)
    );
}

fn page_head(html: &mut String, m: &Value, sc: &Scenario) {
    let name = m.get("scenario").and_then(Value::as_str).unwrap_or(&sc.name).to_string();
    let seed = m.get("seed").map_or_else(|| sc.file.run.seed.to_string(), |v| v.to_string());
    let clock = m.get("clock").and_then(Value::as_str).map_or_else(|| sc.file.run.clock.to_string(), str::to_string);
    let noise = m.get("noise_scale").and_then(Value::as_f64).unwrap_or(sc.file.model.noise_scale);
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>rcdpr run report: {n} (seed {seed})</title>\n<style>{CSS}</style>\n</head>\n<body>\n\
         <h1>rcdpr run report: <span class=\"name\">{n}</span></h1>\n\
         <p class=\"sub\">seed <b>{seed}</b> · clock <b>{c}</b> · noise scale <b>{ns}</b> (× Table 1) · \
         {d} s simulated</p>\n",
        n = esc(&name),
        seed = esc(&seed),
        c = esc(&clock),
        ns = fmt_num(noise),
        d = fmt_num(sc.file.run.duration_s),
    );
}

fn metrics_tables(html: &mut String, m: &Value) {
    let Some(obj) = m.as_object() else { return };
    html.push_str("<h2>Metrics</h2>\n<div class=\"tables\">\n");
    for (title, keys) in [("Run", &RUN_KEYS[..]), ("Tracking and estimation", &JUDGED_KEYS[..])] {
        let _ = writeln!(html, "<table class=\"kv\"><caption>{title}</caption>");
        for k in keys.iter().filter(|k| **k != "failures") {
            kv_row(html, k, obj.get(*k).unwrap_or(&Value::Null));
        }
        html.push_str("</table>\n");
    }
    // Scalars nobody told us about.
    let extra: Vec<(&String, &Value)> = obj
        .iter()
        .filter(|(k, v)| {
            !RUN_KEYS.contains(&k.as_str()) && !JUDGED_KEYS.contains(&k.as_str()) && !v.is_object() && !v.is_array()
        })
        .collect();
    if !extra.is_empty() {
        html.push_str("<table class=\"kv\"><caption>Other fields</caption>\n");
        for (k, v) in extra {
            kv_row(html, k, v);
        }
        html.push_str("</table>\n");
    }
    html.push_str("</div>\n");
    let list = |key: &str| obj.get(key).and_then(Value::as_array).cloned().unwrap_or_default();
    let failures = list("failures");
    if failures.is_empty() {
        html.push_str(
            "<table class=\"grid\"><caption>Failures</caption>\n<tr><td>no failures in this run</td></tr>\n</table>\n",
        );
    } else {
        let cols = [
            "cable",
            "at_s",
            "mode",
            "detected_at_s",
            "detection_delay_s",
            "recovery_time_s",
            "rejoin_offset_m",
            "post_failure_max_cross_track_m",
        ];
        list_table(html, "Failures", &cols, &failures);
    }
    let stretches = list("stretches");
    if !stretches.is_empty() {
        let cols = [
            "from_s",
            "to_s",
            "true_mode",
            "cross_track_rms_m",
            "cross_track_max_m",
            "cross_track_smoothed_max_m",
            "speed_rms_error_mps",
            "min_tension_healthy_n",
        ];
        list_table(html, "Judged stretches (between recovery windows)", &cols, &stretches);
    }
    // Objects (e.g. `timing`): a matrix if their values are objects, else key/value.
    for (k, v) in obj.iter().filter(|(_, v)| v.is_object()) {
        let inner = v.as_object().map(|o| o.iter().collect::<Vec<_>>()).unwrap_or_default();
        if inner.iter().all(|(_, x)| x.is_object()) && !inner.is_empty() {
            let _ = writeln!(html, "<table class=\"grid\"><caption>{}</caption>", esc(k));
            let cols = column_keys(&[], inner.iter().map(|(_, x)| *x));
            matrix(html, &cols, inner.iter().map(|(name, x)| (Some(name.as_str()), *x)));
        } else {
            let _ = writeln!(html, "<table class=\"kv\"><caption>{}</caption>", esc(k));
            for (ik, iv) in inner {
                kv_row(html, ik, iv);
            }
        }
        html.push_str("</table>\n");
    }
}

/// A list of objects as a table, a row each: the `preferred` columns first.
fn list_table(html: &mut String, caption: &str, preferred: &[&str], rows: &[Value]) {
    let _ = writeln!(html, "<table class=\"grid\"><caption>{}</caption>", esc(caption));
    let cols = column_keys(preferred, rows.iter());
    matrix(html, &cols, rows.iter().map(|r| (None, r)));
    html.push_str("</table>\n");
}

/// Column keys of a list of objects: the preferred ones first, then any others in order seen.
fn column_keys<'v>(preferred: &[&str], rows: impl Iterator<Item = &'v Value>) -> Vec<String> {
    let mut cols: Vec<String> = preferred.iter().map(|s| s.to_string()).collect();
    let mut seen: BTreeSet<String> = cols.iter().cloned().collect();
    for r in rows {
        for k in r.as_object().into_iter().flat_map(|o| o.keys()) {
            if seen.insert(k.clone()) {
                cols.push(k.clone());
            }
        }
    }
    cols
}

fn matrix<'v>(html: &mut String, cols: &[String], rows: impl Iterator<Item = (Option<&'v str>, &'v Value)>) {
    let mut rows = rows.peekable();
    let named = rows.peek().is_some_and(|(n, _)| n.is_some());
    html.push_str("<tr>");
    if named {
        html.push_str("<th></th>");
    }
    for c in cols {
        let (_, unit) = unit_of(c);
        let u = if unit.is_empty() { String::new() } else { format!("<br><span class=\"u\">{unit}</span>") };
        let _ = write!(html, "<th title=\"{}\">{}{u}</th>", esc(c), esc(label_of(c)));
    }
    html.push_str("</tr>\n");
    for (name, row) in rows {
        html.push_str("<tr>");
        if let Some(n) = name {
            let _ = write!(html, "<th>{}</th>", esc(n));
        }
        for c in cols {
            let v = row.get(c).unwrap_or(&Value::Null);
            let (shown, raw) = fmt_value(c, v);
            // The unit is in the header.
            let (_, unit) = unit_of(c);
            let shown = shown.strip_suffix(&unit_suffix(unit)).map_or(shown.clone(), str::to_string);
            let _ = write!(html, "<td class=\"v\" title=\"{}\">{shown}</td>", esc(&raw));
        }
        html.push_str("</tr>\n");
    }
}

fn scenario_table(html: &mut String, sc: &Scenario, r: &RunData) {
    let f = &sc.file;
    let len = Polyline::new(&f.path.points).length();
    let fails: Vec<String> = sc
        .failures
        .iter()
        .map(|x| format!("cable {} at {} s (ramp {} s)", x.cable.letter(), fmt_num(x.at_s), fmt_num(x.ramp_s)))
        .collect();
    let _ = writeln!(
        html,
        "<p class=\"scn\"><b>Scenario.</b> Path of {} vertices, {} mm long, waypoints every {} mm, v_ref = {} mm/s; \
         failures: {}; rates: plant {} Hz, estimator {} Hz, LQR {} Hz, feedforward {} Hz; recovery threshold {} mm; \
         {} recorded rows from t = {} s to {} s.</p>",
        f.path.points.len(),
        fmt_num(len * 1e3),
        fmt_num(f.path.spacing_m * 1e3),
        fmt_num(f.path.speed_mps * 1e3),
        if fails.is_empty() { "none".into() } else { fails.join(", ") },
        fmt_num(f.rates.plant_hz),
        fmt_num(f.rates.estimator_hz),
        fmt_num(f.rates.lqr_hz),
        fmt_num(f.rates.ff_hz),
        fmt_num(f.metrics.recovery_threshold_m * 1e3),
        r.t.len(),
        fmt_num(r.t_range.0),
        fmt_num(r.t_range.1),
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
margin:2em 0}";

// ----------------------------------------------------------------------------------------
// Plotting: panels of line/dot series with legends, shaded x-intervals, rules and labelled
// markers, laid out in one SVG per figure.

#[derive(Clone, Copy, PartialEq)]
enum Style {
    Line { width: f64, dash: bool },
    Dots { r: f64 },
}

struct Series {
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
    fn line(name: &str, color: &'static str, x: Vec<f64>, y: Vec<f64>) -> Self {
        let style = Style::Line { width: 1.6, dash: false };
        Self { name: name.into(), color, x, y, style, stride: false, robust: false, no_range: false }
    }
    fn width(mut self, w: f64) -> Self {
        if let Style::Line { dash, .. } = self.style {
            self.style = Style::Line { width: w, dash };
        }
        self
    }
    fn dash(mut self) -> Self {
        if let Style::Line { width, .. } = self.style {
            self.style = Style::Line { width, dash: true };
        }
        self
    }
    fn dots(mut self, r: f64) -> Self {
        self.style = Style::Dots { r };
        self
    }
    fn stride(mut self) -> Self {
        self.stride = true;
        self
    }
    fn robust(mut self) -> Self {
        self.robust = true;
        self
    }
    fn no_range(mut self) -> Self {
        self.no_range = true;
        self
    }
}

/// A shaded x-interval.
struct Band {
    x0: f64,
    x1: f64,
    color: &'static str,
    label: String,
}

/// A vertical (x = at) or horizontal (y = at) reference line with a label.
struct Rule {
    vertical: bool,
    at: f64,
    color: &'static str,
    label: String,
}

/// A labelled point (filled or hollow).
struct Marker {
    x: f64,
    y: f64,
    label: String,
    hollow: bool,
}

struct Panel {
    title: String,
    xlabel: String,
    ylabel: String,
    series: Vec<Series>,
    bands: Vec<Band>,
    rules: Vec<Rule>,
    markers: Vec<Marker>,
    equal_aspect: bool,
    xlim: Option<(f64, f64)>,
    ylim: Option<(f64, f64)>,
}

impl Panel {
    fn new(title: &str, xlabel: &str, ylabel: &str) -> Self {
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
        }
    }
}

/// One SVG holding the panels at their `[x, y, w, h]` places.
fn figure(id: &str, width: f64, height: f64, panels: &[(Panel, [f64; 4])]) -> String {
    let mut s = format!("<svg viewBox=\"0 0 {width} {height}\" font-family=\"system-ui,sans-serif\" font-size=\"11\">");
    let _ = write!(s, "<rect width=\"{width}\" height=\"{height}\" fill=\"#fff\"/>");
    for (k, (p, at)) in panels.iter().enumerate() {
        draw_panel(&mut s, p, *at, &format!("{id}p{k}"));
    }
    s.push_str("</svg>");
    s
}

fn finite_range<'a>(it: impl Iterator<Item = &'a f64>) -> Option<(f64, f64)> {
    it.filter(|v| v.is_finite()).fold(None, |acc, &v| match acc {
        None => Some((v, v)),
        Some((a, b)) => Some((a.min(v), b.max(v))),
    })
}

fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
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
    // Legend entries: series, then distinct band labels.
    let mut legend: Vec<(String, &str, Option<Style>)> =
        p.series.iter().map(|x| (x.name.clone(), x.color, Some(x.style))).collect();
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
    let (xt, xd) = ticks(xr.0, xr.1, ((pw / 85.0) as usize).max(3));
    let (yt, yd) = ticks(yr.0, yr.1, ((ph / 45.0) as usize).max(3));
    for v in &xt {
        let xx = mx(*v);
        let _ = write!(
            s,
            "<line x1=\"{xx:.1}\" y1=\"{py:.1}\" x2=\"{xx:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/><text x=\"{xx:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">{}</text>",
            py + ph,
            py + ph + 14.0,
            tick_label(*v, xd)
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
    fn waypoints_follow_the_controller_rule() {
        // An L of length 0.25 m at 0.1 m spacing: s = 0, 0.1, 0.2 and the end.
        let w = waypoints(&[[0.0, 0.0], [0.15, 0.0], [0.15, 0.1]], 0.1);
        assert_eq!(w.len(), 4);
        assert!((w[1][0] - 0.1).abs() < 1e-12 && w[1][1] == 0.0);
        assert!((w[2][0] - 0.15).abs() < 1e-12 && (w[2][1] - 0.05).abs() < 1e-12);
        assert_eq!(w[3], [0.15, 0.1]);
        // An exact multiple does not duplicate the end.
        assert_eq!(waypoints(&[[0.0, 0.0], [0.3, 0.0]], 0.1).len(), 4);
    }

    #[test]
    fn progress_speed_of_a_uniform_motion() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let s: Vec<f64> = t.iter().map(|t| 0.005 * t).collect();
        for v in centred_rate(&t, &s, 0.5) {
            assert!((v - 0.005).abs() < 1e-12, "{v}");
        }
    }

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

    #[test]
    fn formatting() {
        assert_eq!(fmt_value("cross_track_rms_m", &serde_json::json!(0.00042)).0, "0.420\u{a0}mm");
        assert_eq!(fmt_value("wrong_mode_fraction", &serde_json::json!(0.0012)).0, "0.120%");
        assert_eq!(fmt_value("recovery_time_s", &Value::Null).0, "—");
        assert_eq!(fmt_value("seed", &serde_json::json!(7)).0, "7");
        assert_eq!(fmt_value("at_s", &serde_json::json!(40.0)).0, "40.0\u{a0}s");
    }
}
