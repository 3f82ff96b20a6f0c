//! A run's files as the report reads them: `timeseries.csv` by column name, looked up by
//! [`Column`] (with the check that every column the figures need is there), `metrics.json`
//! as the typed [`Metrics`] (and the fields it does not know, for the tables), and what
//! the figures share about the run — time axis, failures, recovery windows.

use anyhow::{Context, bail};
use rcdpr_controller::Path;
use rcdpr_plant::Cable;
use serde_json::{Map, Value};

use crate::columns::{Column, Joint};
use crate::scenario::Scenario;
use rcdpr_core::metrics::Metrics;

/// Whether the report reads column `c`: a recording without one of these is refused,
/// naming it; the others may be missing.
fn read_by_report(c: Column) -> bool {
    !matches!(
        c,
        Column::MeasPose(_)
            | Column::ModeEst
            | Column::ModeTrue
            | Column::MeasJoint(Joint::Winch, _)
            | Column::Health(_)
            | Column::Carrot(_)
            | Column::PathDone
    )
}

/// `timeseries.csv` by column, values as f64 (`NaN` for NaN, 1/0 for true/false).
pub(super) struct Columns {
    names: Vec<String>,
    data: Vec<Vec<f64>>,
    rows: usize,
}

impl Columns {
    /// Parse `timeseries.csv` and check it has every column the report reads and at least
    /// two rows.
    pub(super) fn read(csv: &str) -> anyhow::Result<Self> {
        let ts = Self::parse(csv)?;
        let missing: Vec<String> = Column::ALL
            .into_iter()
            .filter(|c| read_by_report(*c) && ts.index(*c).is_none())
            .map(Column::name)
            .collect();
        if !missing.is_empty() {
            bail!("timeseries.csv: missing column{} {}", if missing.len() > 1 { "s" } else { "" }, missing.join(", "));
        }
        if ts.rows < 2 {
            bail!("timeseries.csv: {} data row(s), the report needs at least 2", ts.rows);
        }
        Ok(ts)
    }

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

    fn index(&self, c: Column) -> Option<usize> {
        let name = c.name();
        self.names.iter().position(|n| *n == name)
    }

    /// A column checked present by [`Columns::read`] (an empty one otherwise).
    fn col(&self, c: Column) -> &[f64] {
        debug_assert!(read_by_report(c), "the report reads column {c} without checking it is there");
        self.index(c).map_or(&[], |i| &self.data[i])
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

/// A metric if it is a number: `metrics.json` has `null` for NaN (read back as NaN), which
/// the figures leave out.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// `metrics.json`: the typed [`Metrics`] and the fields it does not know (written by
/// another version, or added by hand), which the tables show as they are.
pub(super) struct MetricsFile {
    /// The metrics.
    pub(super) metrics: Metrics,
    /// Every field: those of `metrics` as it serialises, and the unknown ones.
    pub(super) fields: Map<String, Value>,
}

impl MetricsFile {
    /// Parse `metrics.json`.
    pub(super) fn read(json: &str) -> anyhow::Result<Self> {
        let raw: Value = serde_json::from_str(json).context("metrics.json is not valid JSON")?;
        let Value::Object(raw) = raw else { bail!("metrics.json: expected a JSON object") };
        let metrics: Metrics = serde_json::from_value(Value::Object(raw.clone())).context("metrics.json")?;
        let Value::Object(mut fields) = serde_json::to_value(&metrics)? else {
            bail!("metrics serialise to an object")
        };
        for (k, v) in raw {
            fields.entry(k).or_insert(v);
        }
        Ok(Self { metrics, fields })
    }
}

/// What the figures share.
pub(super) struct RunData<'a> {
    pub(super) ts: &'a Columns,
    pub(super) scenario: &'a Scenario,
    pub(super) t: &'a [f64],
    pub(super) t_range: (f64, f64),
    /// The failures as they happened (`metrics.json`): (cable, onset).
    pub(super) failures: Vec<(Cable, f64)>,
    /// Recovery windows from metrics.json: (cable letter, start, end).
    pub(super) recovery: Vec<(String, f64, f64)>,
    /// Ends of the recovery windows that end: (cable letter, time).
    pub(super) rejoin: Vec<(String, f64)>,
    /// metrics.json failures by onset: post-failure max cross-track, m.
    pub(super) post_max: Vec<Option<f64>>,
    /// The scenario's path, as the controller and the metrics see it.
    pub(super) path: Path,
    pub(super) completion: Option<f64>,
    pub(super) estimation_rms: Option<f64>,
    pub(super) min_tension: Option<f64>,
}

impl<'a> RunData<'a> {
    pub(super) fn new(ts: &'a Columns, metrics: &Metrics, scenario: &'a Scenario, path: Path) -> Self {
        let t = ts.col(Column::Time);
        let t_range = (t[0], t[t.len() - 1]);
        let j = &metrics.judgement;
        // When each failure happened (one placed by path position: where the run reached it).
        let failures: Vec<(Cable, f64)> = j
            .failures
            .iter()
            .filter(|f| f.at_s.is_finite())
            .filter_map(|f| Some((Cable::parse(&f.cable)?, f.at_s)))
            .collect();
        let recovery = j
            .failures
            .iter()
            .filter(|f| f.at_s.is_finite())
            .map(|f| (f.cable.clone(), f.at_s, f.recovery_time_s.map_or(t_range.1, |r| f.at_s + r)))
            .collect();
        let rejoin = j.failures.iter().filter_map(|f| Some((f.cable.clone(), f.at_s + f.recovery_time_s?))).collect();
        let post_max = failures
            .iter()
            .map(|(c, at)| {
                j.failures
                    .iter()
                    .find(|f| f.cable == c.letter().to_string() && (f.at_s - at).abs() < 1e-6)
                    .and_then(|f| finite(f.post_failure_max_cross_track_m))
            })
            .collect();
        Self {
            ts,
            scenario,
            t,
            t_range,
            failures,
            recovery,
            rejoin,
            post_max,
            path,
            completion: j.completion_time_s,
            estimation_rms: finite(j.estimation_rms_m),
            min_tension: finite(j.min_tension_healthy_n),
        }
    }

    /// A column of the recording.
    pub(super) fn col(&self, c: Column) -> &[f64] {
        self.ts.col(c)
    }

    /// Linear interpolation of a column at time `t`.
    pub(super) fn at(&self, c: Column, t: f64) -> f64 {
        let y = self.col(c);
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
}
