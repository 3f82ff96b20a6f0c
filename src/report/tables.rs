//! The tables of the report: `metrics.json` rendered generically (known fields with labels
//! and units, unknown ones in their own rows or sub-tables, lists of objects as grids;
//! `timing` in its own table, see `timing`) and the scenario summary. Every table sits in
//! a `div.wide`, which scrolls sideways when the table is wider than the page: the page
//! itself never gets wider than the window.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use serde_json::{Map, Value};

use super::data::RunData;
use super::text::{esc, fmt_num};
use crate::scenario::Scenario;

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
        "at_path_m" => "Onset, along the path",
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
        Value::Array(a) if a.is_empty() => "none".into(),
        Value::Array(a) if a.iter().all(|x| !x.is_object() && !x.is_array()) => {
            esc(&a.iter().map(plain).collect::<Vec<_>>().join(", "))
        }
        other => format!("<span class=\"raw\">{}</span>", esc(&plain(other))),
    };
    (shown, raw)
}

/// A value as text: strings without quotes, objects as `key: value` pairs (spaced, so they
/// wrap), anything else as JSON.
fn plain(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Object(o) => o.iter().map(|(k, x)| format!("{k}: {}", plain(x))).collect::<Vec<_>>().join("; "),
        Value::Array(a) => format!("[{}]", a.iter().map(plain).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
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

/// The metrics tables, from every field of `metrics.json` (see [`super::data::MetricsFile`]).
pub(super) fn metrics_tables(html: &mut String, obj: &Map<String, Value>) {
    html.push_str("<h2>Metrics</h2>\n<div class=\"tables\">\n");
    for (title, keys) in [("Run", &RUN_KEYS[..]), ("Tracking and estimation", &JUDGED_KEYS[..])] {
        let _ = writeln!(html, "<div class=\"wide\"><table class=\"kv\"><caption>{title}</caption>");
        for k in keys.iter().filter(|k| **k != "failures") {
            kv_row(html, k, obj.get(*k).unwrap_or(&Value::Null));
        }
        html.push_str("</table></div>\n");
    }
    // Scalars nobody told us about.
    let extra: Vec<(&String, &Value)> = obj
        .iter()
        .filter(|(k, v)| {
            !RUN_KEYS.contains(&k.as_str()) && !JUDGED_KEYS.contains(&k.as_str()) && !v.is_object() && !v.is_array()
        })
        .collect();
    if !extra.is_empty() {
        html.push_str("<div class=\"wide\"><table class=\"kv\"><caption>Other fields</caption>\n");
        for (k, v) in extra {
            kv_row(html, k, v);
        }
        html.push_str("</table></div>\n");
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
            "at_path_m",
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
    // Other objects (e.g. `impairments`, `fault`): a matrix if their values are objects,
    // else key/value with nested objects as dotted keys. `timing` has a section of its own.
    for (k, v) in obj.iter().filter(|(k, v)| v.is_object() && *k != "timing") {
        let inner = v.as_object().map(|o| o.iter().collect::<Vec<_>>()).unwrap_or_default();
        if inner.iter().all(|(_, x)| x.is_object()) && !inner.is_empty() {
            let _ = writeln!(html, "<div class=\"wide\"><table class=\"grid\"><caption>{}</caption>", esc(k));
            let cols = column_keys(&[], inner.iter().map(|(_, x)| *x));
            matrix(html, &cols, inner.iter().map(|(name, x)| (Some(name.as_str()), *x)));
        } else {
            let _ = writeln!(html, "<div class=\"wide\"><table class=\"kv\"><caption>{}</caption>", esc(k));
            for (ik, iv) in inner {
                nested_kv_rows(html, ik, iv);
            }
        }
        html.push_str("</table></div>\n");
    }
    if let Some(t) = obj.get("timing").filter(|t| !t.is_null()) {
        super::timing::timing_section(html, t);
    }
}

/// Key/value rows of `v`, an object's members as rows of their own (`key.member`).
fn nested_kv_rows(html: &mut String, key: &str, v: &Value) {
    match v.as_object() {
        Some(o) if !o.is_empty() => {
            for (k, x) in o {
                nested_kv_rows(html, &format!("{key}.{k}"), x);
            }
        }
        _ => kv_row(html, key, v),
    }
}

/// A list of objects as a table, a row each: the `preferred` columns first.
fn list_table(html: &mut String, caption: &str, preferred: &[&str], rows: &[Value]) {
    let _ = writeln!(html, "<div class=\"wide\"><table class=\"grid\"><caption>{}</caption>", esc(caption));
    let cols = column_keys(preferred, rows.iter());
    matrix(html, &cols, rows.iter().map(|r| (None, r)));
    html.push_str("</table></div>\n");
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

/// The scenario summary line under the tables.
pub(super) fn scenario_table(html: &mut String, sc: &Scenario, r: &RunData) {
    let f = &sc.file;
    let len = r.path.length();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formatting() {
        assert_eq!(fmt_value("cross_track_rms_m", &serde_json::json!(0.00042)).0, "0.420\u{a0}mm");
        assert_eq!(fmt_value("wrong_mode_fraction", &serde_json::json!(0.0012)).0, "0.120%");
        assert_eq!(fmt_value("recovery_time_s", &Value::Null).0, "—");
        assert_eq!(fmt_value("seed", &serde_json::json!(7)).0, "7");
        assert_eq!(fmt_value("at_s", &serde_json::json!(40.0)).0, "40.0\u{a0}s");
    }
}
