//! The run report (`report.html`): built from a synthetic recording in the format the
//! recorder writes, it is self-contained (no network, no script), shows every metrics value
//! (units, `null` as "—", unknown fields too), has one SVG per figure with its caption and
//! the failure labels, stays small for a full-length run, and refuses a recording that lacks
//! a column it needs, naming the column.

use std::path::{Path, PathBuf};

use rcdpr::report::{FIGURE_TITLES, render_report, write_report};

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml");

/// The `timeseries.csv` columns in the recorder's order: the recorder's own table, so the
/// report is tested against what is really written.
use rcdpr::columns::{Column, header};

const METRICS: &str = r#"{
  "scenario": "paper",
  "seed": 7,
  "clock": "lockstep",
  "noise_scale": 1.0,
  "sim_time_s": 149.75,
  "wall_time_s": 12.5,
  "realtime_factor": 11.98,
  "failures": [
    { "cable": "A", "at_s": 40.0, "mode": 2, "detected_at_s": 40.125, "detection_delay_s": 0.125,
      "recovery_time_s": 3.25, "rejoin_offset_m": 0.0042, "post_failure_max_cross_track_m": 0.0021 },
    { "cable": "C", "at_s": 80.0, "mode": 6, "detected_at_s": null, "detection_delay_s": null,
      "recovery_time_s": null, "rejoin_offset_m": null, "post_failure_max_cross_track_m": 0.0033 }
  ],
  "wrong_mode_fraction": 0.0012,
  "cross_track_rms_m": 0.00042,
  "cross_track_max_m": 0.00187,
  "cross_track_smoothed_max_m": 0.00111,
  "speed_rms_error_mps": 0.000321,
  "min_tension_healthy_n": 0.612,
  "estimation_rms_m": 0.00081,
  "path_completed": true,
  "completion_time_s": 113.5,
  "stretches": [
    { "from_s": 2.0, "to_s": 39.999, "true_mode": 1, "cross_track_rms_m": 0.00031, "cross_track_max_m": 0.00143,
      "cross_track_smoothed_max_m": 0.00077, "speed_rms_error_mps": 0.000277, "min_tension_healthy_n": 0.655 },
    { "from_s": 43.25, "to_s": 79.999, "true_mode": 2, "cross_track_rms_m": 0.00052, "cross_track_max_m": 0.00187,
      "cross_track_smoothed_max_m": 0.00111, "speed_rms_error_mps": 0.000366, "min_tension_healthy_n": 0.612 }
  ],
  "solver_iterations_mean": 17.25,
  "timing": { "controller": { "mean_us": 41.5, "max_us": 310.0 }, "estimator": { "mean_us": 12.25, "max_us": 88.0 } }
}"#;

/// A plausible recording: the robot moves along the paper path at 5 mm/s, is pushed off it
/// by each failure and comes back; the weights follow the true mode; failed cables go slack.
fn synthetic_csv(rows: usize, dt: f64) -> String {
    let sc = rcdpr::scenario::load(Path::new(PAPER), &[]).unwrap();
    let path = rcdpr_controller::Path::from_polyline(&sc.file.path.points, sc.file.path.spacing_m).unwrap();
    let pts = &sc.file.path.points;
    let along = |s: f64| {
        let mut rest = s.min(path.length());
        for w in pts.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if rest <= d {
                let u = rest / d;
                return [w[0][0] + u * (w[1][0] - w[0][0]), w[0][1] + u * (w[1][1] - w[0][1])];
            }
            rest -= d;
        }
        pts[pts.len() - 1]
    };
    let mut out = header() + "\n";
    for k in 0..rows {
        let t = k as f64 * dt;
        let s = 0.005 * t;
        let bump = |at: f64| if t >= at { 0.002 * (-(t - at) / 1.5).exp() } else { 0.0 };
        let off = bump(40.0) + bump(80.0);
        let p = along(s);
        let (x, y) = (p[0], p[1] + off);
        let mode = if t < 40.0 {
            1
        } else if t < 80.0 {
            2
        } else {
            6
        };
        let failed = [t >= 40.0, false, t >= 80.0, false];
        let mut v: Vec<f64> = vec![t, x, y, 0.001 * t.sin(), 0.005, 0.0, x + 0.0005, y, 0.0012 * t.sin(), x, y, 0.0];
        v.extend((1..=7).map(|m| if m == mode { 0.97 } else { 0.005 }));
        v.extend([mode as f64, mode as f64]);
        for q in 0..4 {
            let ls = 0.2 + 0.01 * q as f64 + 0.02 * (0.05 * t).sin();
            let lc = 0.4 + 0.01 * q as f64 + 0.03 * (0.04 * t).cos();
            v.extend([ls, lc]);
        }
        // cmd_ls, cmd_lc, ls, lc, meas_ls, meas_lc in blocks of four.
        let block = v.split_off(v.len() - 8);
        let ls: Vec<f64> = block.iter().step_by(2).copied().collect();
        let lc: Vec<f64> = block.iter().skip(1).step_by(2).copied().collect();
        v.extend(ls.iter().map(|l| l + 0.001));
        v.extend(lc.iter().map(|l| l + 0.001));
        v.extend(&ls);
        v.extend(&lc);
        v.extend(ls.iter().map(|l| l - 0.0001));
        v.extend(lc.iter().map(|l| l - 0.0001));
        v.extend((0..4).map(|i| if failed[i] { 0.0 } else { 2.0 + (0.1 * t + i as f64).sin() }));
        v.extend((0..4).map(|i| if failed[i] { 0.0 } else { 1.0 }));
        v.extend([if k == 0 { f64::NAN } else { 0.6 + 0.1 * (0.02 * t).sin() }, 0.4]);
        v.extend([off, s.min(path.length()), x + 0.01, y, 0.005, 0.0, if t > 113.5 { 1.0 } else { 0.0 }]);
        assert_eq!(v.len(), Column::ALL.len());
        let line: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        out += &line.join(",");
        out.push('\n');
    }
    out
}

/// A fresh run directory under the system temp dir.
fn run_dir(name: &str, csv: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rcdpr-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("timeseries.csv"), csv).unwrap();
    std::fs::write(dir.join("metrics.json"), METRICS).unwrap();
    std::fs::copy(PAPER, dir.join("scenario.toml")).unwrap();
    dir
}

#[test]
fn report_is_self_contained_and_complete() {
    let dir = run_dir("complete", &synthetic_csv(600, 0.25));
    let out = write_report(&dir).unwrap();
    assert_eq!(out, dir.join("report.html"));
    let html = std::fs::read_to_string(&out).unwrap();

    // Self-contained: nothing fetched, nothing run.
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for bad in ["http://", "https://", "<script", "<link", "@import", "src=", "<img", "<iframe"] {
        assert!(!html.contains(bad), "report contains `{bad}`");
    }
    assert!(
        html.match_indices("url(").all(|(i, _)| html[i + 4..].starts_with('#')),
        "url() to something not in the page"
    );

    // Title: scenario, seed, clock, noise scale.
    assert!(html.contains("rcdpr run report: <span class=\"name\">paper</span>"));
    assert!(
        html.contains("seed <b>7</b>")
            && html.contains("clock <b>lockstep</b>")
            && html.contains("noise scale <b>1.00</b>")
    );

    // Every metrics value, formatted with its unit; null as "—"; unknown fields rendered.
    let nb = "\u{a0}";
    for shown in [
        format!("0.420{nb}mm"),   // cross_track_rms_m
        format!("1.87{nb}mm"),    // cross_track_max_m
        format!("1.11{nb}mm"),    // cross_track_smoothed_max_m
        format!("0.321{nb}mm/s"), // speed_rms_error_mps
        format!("0.612{nb}N"),    // min_tension_healthy_n
        format!("0.810{nb}mm"),   // estimation_rms_m
        format!("114{nb}s"),      // completion_time_s (3 significant digits)
        format!("150{nb}s"),      // sim_time_s
        format!("12.5{nb}s"),     // wall_time_s
        "12.0×".to_string(),      // realtime_factor
        "0.120%".to_string(),     // wrong_mode_fraction
        ">yes<".to_string(),      // path_completed
        ">17.2<".to_string(),     // solver_iterations_mean (unknown scalar)
    ] {
        assert!(html.contains(&shown), "metrics table lacks `{shown}`");
    }
    // Failure rows (units in the header): A's numbers, C's nulls.
    assert!(html.contains("<caption>Failures</caption>"));
    for cell in [">40.1<", ">0.125<", ">3.25<", ">4.20<", ">2.10<", ">3.30<", ">80.0<"] {
        assert!(html.contains(cell), "failures table lacks `{cell}`");
    }
    assert!(html.matches(">—<").count() >= 4, "C's null fields are not shown as —");
    // The judged stretches, a row each (units in the header), not among the scalars.
    assert!(html.contains("<caption>Judged stretches (between recovery windows)</caption>"));
    for cell in [">43.2<", ">0.310<", ">1.43<", ">0.277<", ">0.366<", ">0.655<"] {
        assert!(html.contains(cell), "stretches table lacks `{cell}`");
    }
    assert!(!html.contains("<code>[{"), "the stretches list is shown raw");
    // The timing object as a table of its own: a column per process, no raw JSON.
    assert!(html.contains("<h2 id=\"timing\">Timing</h2>"));
    assert!(html.contains("<caption>Timing per process"));
    assert!(!html.contains("{&quot;") && !html.contains("<code>{"), "a JSON object shown raw");
    for cell in [">controller<", ">estimator<", ">41.5<", ">310<", ">12.2<", ">88.0<"] {
        assert!(html.contains(cell), "timing table lacks `{cell}`");
    }

    // Nine figures, one SVG each, with their captions.
    assert_eq!(html.matches("<svg").count(), 9);
    assert_eq!(html.matches("<figure").count(), 9);
    for (i, t) in FIGURE_TITLES.iter().enumerate() {
        assert!(html.contains(&format!("<b>Figure {}. {t}.</b>", i + 1)), "caption of figure {} missing", i + 1);
    }
    for paper_fig in
        ["Fig. 10", "Fig. 11", "Fig. 12", "Fig. 13", "Fig. 14", "Figs. 15 and 16", "Fig. 17", "Fig. 18", "Fig. 19"]
    {
        assert!(html.contains(paper_fig), "no reference to paper {paper_fig}");
    }
    // Failure labels: the cable letters at the failure points, the onsets on the time axes.
    assert!(html.contains(">A</text>") && html.contains(">C</text>"));
    assert!(html.contains(">A fails</text>") && html.contains(">C fails</text>"));
    assert!(!html.contains(">B fails</text>"));
    // Shaded intervals: cables failed, recovery windows.
    assert!(html.contains(">cable A failed</text>") && html.contains(">cable C failed</text>"));
    assert!(html.contains(">recovery window</text>"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_is_deterministic_and_reads_columns_by_name() {
    let csv = synthetic_csv(300, 0.5);
    let sc = rcdpr::scenario::load(Path::new(PAPER), &[]).unwrap();
    let a = render_report(&csv, METRICS, &sc).unwrap();
    assert_eq!(a, render_report(&csv, METRICS, &sc).unwrap());
    // Columns in another order plus an unknown one: same page.
    let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let n = lines[0].len();
    let order: Vec<usize> = (0..n).rev().collect();
    let shuffled: String = lines
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let mut f: Vec<&str> = order.iter().map(|&i| l[i]).collect();
            f.push(if k == 0 { "future_column" } else { "1.5" });
            f.join(",") + "\n"
        })
        .collect();
    assert_eq!(render_report(&shuffled, METRICS, &sc).unwrap(), a);
}

#[test]
fn missing_column_is_named() {
    let csv = synthetic_csv(50, 0.5);
    let drop = |name: &str| -> String {
        let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
        let i = lines[0].iter().position(|c| *c == name).unwrap();
        lines
            .iter()
            .map(|l| {
                l.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, v)| *v).collect::<Vec<_>>().join(",") + "\n"
            })
            .collect()
    };
    let sc = rcdpr::scenario::load(Path::new(PAPER), &[]).unwrap();
    for name in ["kappa", "path_s_m", "meas_ls_C_m"] {
        let err = render_report(&drop(name), METRICS, &sc).unwrap_err().to_string();
        assert!(err.contains("missing column") && err.contains(name), "{name}: {err}");
    }
    // A bad number names its line and column; missing files name the file.
    let bad = csv.replacen("\n0,", "\nzero,", 1);
    let err = format!("{:#}", render_report(&bad, METRICS, &sc).unwrap_err());
    assert!(err.contains("line 2") && err.contains("t_s"), "{err}");
    let empty = std::env::temp_dir().join(format!("rcdpr-report-{}-empty", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let err = format!("{:#}", write_report(&empty).unwrap_err());
    assert!(err.contains("timeseries.csv"), "{err}");
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn full_length_run_stays_small() {
    // 150 s at 100 rows/s, the recorder's rate.
    let csv = synthetic_csv(15_000, 0.01);
    let sc = rcdpr::scenario::load(Path::new(PAPER), &[]).unwrap();
    let html = render_report(&csv, METRICS, &sc).unwrap();
    assert!(html.len() < 3_000_000, "report is {} bytes", html.len());
}
