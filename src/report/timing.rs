//! The timing table of the report: `timing` in `metrics.json` (written by `rcdpr launch`)
//! as one table, a column per process (plant, estimator, controller, recorder, then any
//! other) and a row per figure, grouped — the loop's period jitter and lateness (p50, p99,
//! max), deadline misses, stale ticks, the inputs' age, the samples rejected by reason, the
//! scheduling asked for and got — with the launcher's figures and the run id in a line
//! above. Every figure is a number with its unit in the row's head; a figure a process does
//! not have (a lockstep role has no jitter, the recorder no deadline) is "—"; a reason for
//! rejecting samples gets a row only when some process rejected a sample for it. Figures this
//! code does not know get rows of their own under "Other", named by their dotted key, so
//! nothing is hidden and no raw JSON is shown.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde_json::{Map, Value};

use super::text::{esc, fmt_num};

/// How a row shows its figure.
#[derive(Clone, Copy, PartialEq)]
enum Unit {
    /// Seconds shown as milliseconds.
    Ms,
    /// Seconds.
    S,
    /// Microseconds.
    Us,
    /// A real-time factor.
    Factor,
    /// A count, or text.
    Plain,
}

impl Unit {
    fn head(self) -> &'static str {
        match self {
            Unit::Ms => "ms",
            Unit::S => "s",
            Unit::Us => "µs",
            Unit::Factor => "×",
            Unit::Plain => "",
        }
    }
    fn scale(self) -> f64 {
        if self == Unit::Ms { 1e3 } else { 1.0 }
    }
    /// The unit of a key this table does not know, from its suffix.
    fn of_key(key: &str) -> Self {
        if key.ends_with("_us") {
            Unit::Us
        } else if key.ends_with("_s") {
            Unit::S
        } else if key.ends_with("_factor") || key == "speed" {
            Unit::Factor
        } else {
            Unit::Plain
        }
    }
}

/// A row: its group, its label, the dotted key of the figure, its unit, and whether it is
/// shown when no process has the figure (the figures issue 29 asks for always are).
struct RowSpec(&'static str, &'static str, &'static str, Unit, bool);

const ROWS: &[RowSpec] = &[
    RowSpec("Loop", "Clock", "clock", Unit::Plain, false),
    RowSpec("Loop", "Speed (real-time factor)", "speed", Unit::Factor, false),
    RowSpec("Loop", "Period", "period_s", Unit::Ms, false),
    RowSpec("Loop", "Ticks", "ticks", Unit::Plain, false),
    RowSpec("Loop", "Wall-clock time", "wall_s", Unit::S, false),
    RowSpec("Period jitter", "p50", "jitter_p50_s", Unit::Ms, true),
    RowSpec("Period jitter", "p99", "jitter_p99_s", Unit::Ms, true),
    RowSpec("Period jitter", "max", "jitter_max_s", Unit::Ms, true),
    RowSpec("Lateness (tick start past its deadline)", "p50", "lateness_p50_s", Unit::Ms, true),
    RowSpec("Lateness (tick start past its deadline)", "p99", "lateness_p99_s", Unit::Ms, true),
    RowSpec("Lateness (tick start past its deadline)", "max", "lateness_max_s", Unit::Ms, true),
    RowSpec("Lateness (tick start past its deadline)", "max at (sim time)", "lateness_max_at_s", Unit::S, false),
    RowSpec("Ticks missed or held", "Deadline misses", "deadline_misses", Unit::Plain, true),
    RowSpec("Ticks missed or held", "Stale ticks (input not there)", "stale_ticks", Unit::Plain, true),
    RowSpec("Ticks missed or held", "Hold ticks", "hold_ticks", Unit::Plain, false),
    RowSpec("Ticks missed or held", "Busy-wait overslept ticks", "busy_wait_overslept_ticks", Unit::Plain, false),
    RowSpec("Lockstep loop", "Blocked on a peer", "blocked_s", Unit::S, false),
    RowSpec("Lockstep loop", "Busy", "busy_s", Unit::S, false),
    RowSpec("Lockstep loop", "In the step", "step_s", Unit::S, false),
    RowSpec("Inputs", "Samples used", "samples_used", Unit::Plain, false),
    RowSpec("Inputs", "Sample age (sim), p50", "sample_age_sim_p50_s", Unit::Ms, false),
    RowSpec("Inputs", "Sample age (sim), p99", "sample_age_sim_p99_s", Unit::Ms, false),
    RowSpec("Inputs", "Sample age (sim), max", "sample_age_sim_max_s", Unit::Ms, false),
    RowSpec("Inputs", "Send to use (wall), p50", "send_to_use_p50_s", Unit::Ms, false),
    RowSpec("Inputs", "Send to use (wall), p99", "send_to_use_p99_s", Unit::Ms, false),
    RowSpec("Inputs", "Send to use (wall), max", "send_to_use_max_s", Unit::Ms, false),
    RowSpec("Recorder", "Samples recorded", "samples", Unit::Plain, false),
    RowSpec("Recorder", "Sequence gaps", "seq_gaps", Unit::Plain, false),
    RowSpec("Recorder", "Ticks filled: truth", "filled_truth_ticks", Unit::Plain, false),
    RowSpec("Recorder", "Ticks filled: measurement", "filled_measurement_ticks", Unit::Plain, false),
    RowSpec("Recorder", "Ticks filled: estimate", "filled_estimate_ticks", Unit::Plain, false),
    RowSpec("Rejected samples", "Input checked", "rejected.topic", Unit::Plain, false),
    RowSpec("Rejected samples", "Published by", "rejected.publisher", Unit::Plain, false),
    RowSpec("Rejected samples", "Total (by reason below, if any)", "rejected.total", Unit::Plain, true),
    RowSpec("Rejected samples", "non-finite value", "rejected.non_finite", Unit::Plain, false),
    RowSpec("Rejected samples", "sequence backwards", "rejected.seq_backwards", Unit::Plain, false),
    RowSpec("Rejected samples", "sequence repeated", "rejected.seq_repeated", Unit::Plain, false),
    RowSpec("Rejected samples", "stamp ahead", "rejected.stamp_ahead", Unit::Plain, false),
    RowSpec("Rejected samples", "stamp backwards", "rejected.stamp_backwards", Unit::Plain, false),
    RowSpec("Rejected samples", "wrong protocol", "rejected.wrong_protocol", Unit::Plain, false),
    RowSpec("Rejected samples", "wrong source", "rejected.wrong_source", Unit::Plain, false),
    RowSpec("Busy wait", "Window", "busy_wait_us", Unit::Us, false),
    RowSpec("Busy wait", "Time spun", "busy_wait_spun_s", Unit::S, false),
    RowSpec("Scheduling", "Applied", "realtime.applied", Unit::Plain, false),
    RowSpec("Scheduling", "Scheduler (asked)", "realtime.requested.scheduler", Unit::Plain, false),
    RowSpec("Scheduling", "Scheduler (got)", "realtime.scheduler", Unit::Plain, false),
    RowSpec("Scheduling", "Priority (asked)", "realtime.requested.priority", Unit::Plain, false),
    RowSpec("Scheduling", "Priority (got)", "realtime.priority", Unit::Plain, false),
    RowSpec("Scheduling", "CPUs", "realtime.cpus", Unit::Plain, false),
    RowSpec("Scheduling", "Affinity (asked)", "realtime.requested.affinity", Unit::Plain, false),
    RowSpec("Scheduling", "Memory locked (asked)", "realtime.requested.lock_memory", Unit::Plain, false),
    RowSpec("Scheduling", "Memory locked (got)", "realtime.memory_locked", Unit::Plain, false),
    RowSpec("Scheduling", "Busy-wait window (asked)", "realtime.requested.busy_wait_us", Unit::Us, false),
    RowSpec("Scheduling", "Busy-wait window (got)", "realtime.busy_wait_us", Unit::Us, false),
    RowSpec("Scheduling", "Required", "realtime.requested.require", Unit::Plain, false),
    RowSpec("Scheduling", "Warnings", "realtime.warnings", Unit::Plain, false),
];

/// The processes in column order: these first, then any other in the file's order.
const ORDER: [&str; 4] = ["plant", "estimator", "controller", "recorder"];

/// An object's leaves by dotted key (`rejected.total`); arrays stay whole (shown as lists).
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
    match v {
        Value::Object(o) => {
            for (k, x) in o {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, x, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.clone());
        }
    }
}

/// The recorder checks each topic: its `rejected` is `{topic: {reason: n}, total}`. As a
/// column beside the roles: the count per reason summed over the topics, the topics named.
fn recorder_rejected(leaves: &mut BTreeMap<String, Value>) {
    let topics: BTreeMap<String, Value> = leaves
        .iter()
        .filter_map(|(k, v)| {
            let rest = k.strip_prefix("rejected.")?;
            let (topic, reason) = rest.rsplit_once('.')?;
            (reason != "topic" && reason != "publisher" && v.is_u64())
                .then(|| (format!("{topic}\u{0}{reason}"), v.clone()))
        })
        .collect();
    if topics.is_empty() {
        return;
    }
    let mut sums: BTreeMap<String, u64> = BTreeMap::new();
    let mut names: Vec<String> = Vec::new();
    for (k, v) in &topics {
        let (topic, reason) = k.split_once('\u{0}').unwrap_or_default();
        if !names.iter().any(|n| n == topic) {
            names.push(topic.to_string());
        }
        if reason != "total" {
            *sums.entry(reason.to_string()).or_default() += v.as_u64().unwrap_or(0);
        }
    }
    leaves.retain(|k, _| {
        !k.strip_prefix("rejected.").is_some_and(|rest| names.iter().any(|n| rest.starts_with(&format!("{n}."))))
    });
    for (reason, n) in sums {
        leaves.insert(format!("rejected.{reason}"), Value::from(n));
    }
    leaves.insert("rejected.topic".into(), Value::from(format!("{} topics", names.len())));
}

/// A figure as shown in a cell (the unit is in the row's head).
fn cell(v: Option<&Value>, unit: Unit) -> (String, String) {
    let Some(v) = v else { return ("—".into(), String::new()) };
    let shown = match v {
        Value::Null => "—".into(),
        Value::Bool(b) => (if *b { "yes" } else { "no" }).into(),
        Value::Number(n) if (n.is_u64() || n.is_i64()) && unit.scale() == 1.0 => n.to_string(),
        Value::Number(n) => fmt_num(n.as_f64().unwrap_or(f64::NAN) * unit.scale()),
        Value::String(s) => esc(s),
        Value::Array(a) if a.is_empty() => "none".into(),
        Value::Array(a) => esc(&a.iter().map(scalar_text).collect::<Vec<_>>().join(", ")),
        Value::Object(_) => esc(&scalar_text(v)),
    };
    (shown, v.to_string())
}

/// A value as plain text: strings without quotes, anything else as JSON.
fn scalar_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Labels of the launcher's figures.
fn launcher_label(key: &str) -> String {
    match key {
        "startup_s" => "startup".into(),
        "run_wall_s" => "run (wall clock)".into(),
        "affinity" => "CPU placement".into(),
        "affinity.stages" => "stage roles on CPUs".into(),
        "affinity.recorder" => "recorder on CPUs".into(),
        k => k.replace('_', " "),
    }
}

/// The `timing` object of `metrics.json` as a section of the page.
pub(super) fn timing_section(html: &mut String, timing: &Value) {
    html.push_str("<h2 id=\"timing\">Timing</h2>\n");
    let Some(obj) = timing.as_object() else {
        let _ = writeln!(html, "<p class=\"scn\">timing: {}</p>", esc(&scalar_text(timing)));
        return;
    };
    launcher_line(html, obj);
    let mut names: Vec<&String> = ORDER.iter().filter_map(|n| obj.get_key_value(*n).map(|(k, _)| k)).collect();
    names.extend(
        obj.iter()
            .filter(|(k, v)| !ORDER.contains(&k.as_str()) && *k != "launcher" && (v.is_object() || v.is_null()))
            .map(|(k, _)| k),
    );
    if names.is_empty() {
        return;
    }
    let cols: Vec<BTreeMap<String, Value>> = names
        .iter()
        .map(|n| {
            let mut leaves = BTreeMap::new();
            flatten("", &obj[n.as_str()], &mut leaves);
            leaves.remove("");
            if n.as_str() == "recorder" {
                recorder_rejected(&mut leaves);
            }
            leaves
        })
        .collect();
    let _ = writeln!(
        html,
        "<div class=\"wide\"><table class=\"grid timing\"><caption>Timing per process (<code>timing</code> in \
         metrics.json; —: not measured by that process)</caption>"
    );
    html.push_str("<tr><th></th>");
    for (n, c) in names.iter().zip(&cols) {
        let note = if c.is_empty() { " title=\"no figures (e.g. an external process)\"" } else { "" };
        let _ = write!(html, "<th{note}>{}</th>", esc(n));
    }
    html.push_str("</tr>\n");
    let mut group = String::new();
    let mut row = |html: &mut String, grp: &str, label: &str, key: &str, unit: Unit| {
        if grp != group {
            let _ = writeln!(html, "<tr class=\"grp\"><th colspan=\"{}\">{}</th></tr>", names.len() + 1, esc(grp));
            group = grp.to_string();
        }
        let u = unit.head();
        let u = if u.is_empty() { String::new() } else { format!(" <span class=\"u\">{u}</span>") };
        let _ = write!(html, "<tr><th title=\"{}\">{}{u}</th>", esc(key), esc(label));
        for c in &cols {
            let (shown, raw) = cell(c.get(key), unit);
            let _ = write!(html, "<td class=\"v\" title=\"{}\">{shown}</td>", esc(&raw));
        }
        html.push_str("</tr>\n");
    };
    for RowSpec(grp, label, key, unit, always) in ROWS {
        // A reason for rejecting samples only when some process rejected one for it.
        let reason = key.strip_prefix("rejected.").is_some_and(|r| !["topic", "publisher", "total"].contains(&r));
        let shown = if reason {
            cols.iter().any(|c| c.get(*key).and_then(Value::as_f64).is_some_and(|n| n != 0.0))
        } else {
            *always || cols.iter().any(|c| c.contains_key(*key))
        };
        if shown {
            row(html, grp, label, key, *unit);
        }
    }
    let mut other: Vec<&String> = Vec::new();
    for c in &cols {
        for k in c.keys() {
            let zero_reason = k.starts_with("rejected.") && c.get(k).and_then(Value::as_f64) == Some(0.0);
            if !ROWS.iter().any(|r| r.2 == k) && !other.contains(&k) && !zero_reason {
                other.push(k);
            }
        }
    }
    for k in other {
        row(html, "Other", k, k, Unit::of_key(k));
    }
    html.push_str("</table></div>\n");
}

/// The launcher's figures and the other scalars of `timing` (the run id) as a line.
fn launcher_line(html: &mut String, obj: &Map<String, Value>) {
    let mut parts: Vec<String> = Vec::new();
    if let Some(l) = obj.get("launcher") {
        let mut leaves = BTreeMap::new();
        flatten("", l, &mut leaves);
        for (k, v) in &leaves {
            let unit = Unit::of_key(k);
            let (shown, _) = cell(Some(v), unit);
            let shown = if v.is_null() && k == "affinity" { "none".into() } else { shown };
            let u = unit.head();
            let u = if u.is_empty() || shown == "—" { String::new() } else { format!("\u{a0}{u}") };
            parts.push(format!("{} <b>{shown}{u}</b>", esc(&launcher_label(k))));
        }
    }
    for (k, v) in obj.iter().filter(|(_, v)| !v.is_object() && !v.is_null()) {
        parts.push(format!("{} <b>{}</b>", esc(&k.replace('_', " ")), cell(Some(v), Unit::of_key(k)).0));
    }
    if !parts.is_empty() {
        let _ = writeln!(html, "<p class=\"scn\"><b>Launcher.</b> {}.</p>", parts.join(" · "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page(timing: Value) -> String {
        let mut html = String::new();
        timing_section(&mut html, &timing);
        html
    }

    #[test]
    fn figures_by_role_with_units_and_dashes() {
        let html = page(serde_json::json!({
            "run_id": "r1-abc",
            "launcher": { "startup_s": 0.5, "run_wall_s": 1.25, "affinity": null },
            "plant": { "clock": "realtime", "period_s": 0.001, "jitter_p50_s": 4.6e-5, "jitter_p99_s": 0.00028,
                       "jitter_max_s": 0.0149, "deadline_misses": 12, "stale_ticks": 3,
                       "rejected": { "topic": "controller/command", "total": 2, "stamp_ahead": 2, "non_finite": 0 },
                       "realtime": { "cpus": [0, 1], "warnings": [] }, "new_figure_s": 2.5 },
            "controller": { "clock": "lockstep", "blocked_s": 0.52, "stale_ticks": 0 },
            "recorder": { "samples": 100, "rejected": { "total": 3,
                "plant/truth": { "topic": "plant/truth", "total": 1, "seq_repeated": 1 },
                "plant/measurement": { "topic": "plant/measurement", "total": 2, "seq_repeated": 2 } } },
            "estimator": null
        }));
        assert!(!html.contains("{\""), "raw JSON in the timing table:\n{html}");
        // Columns in process order.
        let heads: Vec<usize> = ["plant", "estimator", "controller", "recorder"]
            .iter()
            .map(|n| html.find(&format!(">{n}</th>")).unwrap_or_else(|| panic!("no column {n}")))
            .collect();
        assert!(heads.windows(2).all(|w| w[0] < w[1]), "columns out of order");
        for cell in [">0.0460<", ">0.280<", ">14.9<", ">12<", ">3<", ">0, 1<", ">none<", ">2.50<", ">1.00<"] {
            assert!(html.contains(cell), "timing table lacks `{cell}`:\n{html}");
        }
        // Reasons with rejections get a row, the others not.
        assert!(html.contains("stamp ahead</th>") && !html.contains("non-finite value</th>"));
        // The recorder's rejections summed per reason over its topics.
        assert!(html.contains(">2 topics<"));
        let repeated = html.split("sequence repeated</th>").nth(1).unwrap().split("</tr>").next().unwrap().to_string();
        assert!(repeated.ends_with(">3</td>"), "recorder's seq_repeated not summed: {repeated}");
        // Lockstep has no jitter, an external role no figures: dashes.
        let jitter = html.split("p99 <span class=\"u\">ms</span></th>").nth(1).unwrap().split("</tr>").next().unwrap();
        assert_eq!(jitter.matches(">—<").count(), 3, "{jitter}");
        assert!(html.contains("Blocked on a peer"));
        assert!(html.contains("new_figure_s <span class=\"u\">s</span>"), "an unknown figure is not shown");
        assert!(html.contains("startup <b>0.500\u{a0}s</b>") && html.contains("run id <b>r1-abc</b>"));
        assert!(html.contains("CPU placement <b>none</b>"));
    }
}
