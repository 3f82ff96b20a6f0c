//! How a run is judged (issue 5, docs/MODEL.md "What a run is judged by"): pure functions from a
//! recorded series at the plant rate to the numbers in `metrics.json`.
//!
//! Definitions (sim time; "smoothed" = centred 1 s moving average, truncated at the ends):
//! - *detected_at*: first time ≥ onset after which the most probable mode is the true mode
//!   for ≥ 0.5 s without interruption (`None` if never);
//! - *wrong_mode_fraction*: share of ticks whose most probable mode is not the true one,
//!   leaving out the first second after each onset;
//! - *cross-track error*: distance of the true position from the path polyline (the
//!   controller's [`Path`], projected on by [`Path::nearest_arc_from`]);
//! - *recovery window*: from an onset until the smoothed cross-track error has stayed below
//!   the threshold for 1 s (the window ends when that second is complete);
//! - *rejoin offset*: path arc length between the points nearest the end-effector at onset
//!   and at the end of its recovery window;
//! - *speed*: rate of change of the arc-length coordinate `s` of the nearest path point,
//!   smoothed — the 1 s centred average of `ds/dt`, i.e. `(s(t+½) − s(t−½)) / 1 s`;
//! - cross-track, speed and healthy-cable tension statistics are taken outside recovery
//!   windows, after a 2 s start-up and before path completion. The smoothed error and the
//!   speed are computed within each such judged stretch from its own samples (the average
//!   and the centred difference truncated at the stretch's ends): the stretch before an
//!   onset is judged without the failure's transient leaking back half a second into it.
//!   Each stretch's own figures are in `stretches` too (ours): where in the run, and with
//!   how many cables, an error comes from.

use rcdpr_controller::Path;
use serde::{Deserialize, Deserializer, Serialize};

/// What the metrics sample of one plant tick: the recorder's joined truth, estimate and
/// command at that tick (not a clock tick, `rcdpr_wire::Tick`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickSample {
    /// Sim time, s.
    pub t: f64,
    /// True position, m.
    pub pos: [f64; 2],
    /// Estimated position, m.
    pub est: [f64; 2],
    /// Most probable mode (1..=7).
    pub most_probable: u8,
    /// True mode (1..=7).
    pub true_mode: u8,
    /// True tensions, N.
    pub tension: [f64; 4],
    /// Whether each cable has failed (onset passed).
    pub failed: [bool; 4],
    /// Whether the controller has reached the last waypoint.
    pub path_done: bool,
}

/// A failure as judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureMetrics {
    /// Cable letter.
    pub cable: String,
    /// Onset: the time the failure happened, s (a failure placed by path position: the
    /// tick its position was reached; NaN — `null` — if the run never reached it).
    #[serde(deserialize_with = "f64_or_nan")]
    pub at_s: f64,
    /// The progress along the path at onset (`path_s` of that tick), m: where the failure
    /// happened (`None`: it never did, or a file from before this field).
    #[serde(default)]
    pub at_path_m: Option<f64>,
    /// The working mode after this failure.
    pub mode: u8,
    /// See the module docs.
    pub detected_at_s: Option<f64>,
    /// `detected_at_s − at_s`.
    pub detection_delay_s: Option<f64>,
    /// Length of the recovery window, s.
    pub recovery_time_s: Option<f64>,
    /// See the module docs, m.
    pub rejoin_offset_m: Option<f64>,
    /// Largest raw cross-track error in the 5 s after onset, m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub post_failure_max_cross_track_m: f64,
}

/// The judged numbers of a run (`metrics.json`, without the run identification).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Judgement {
    /// Per failure.
    pub failures: Vec<FailureMetrics>,
    /// See the module docs.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wrong_mode_fraction: f64,
    /// RMS raw cross-track error (outside recovery windows), m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_rms_m: f64,
    /// Max raw cross-track error (outside recovery windows), m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_max_m: f64,
    /// Max smoothed cross-track error (outside recovery windows), m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_smoothed_max_m: f64,
    /// RMS of (speed − v_ref) (outside recovery windows), m/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_rms_error_mps: f64,
    /// Least tension of a cable not failed (outside recovery windows), N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub min_tension_healthy_n: f64,
    /// RMS of |estimated − true position| over the run, m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub estimation_rms_m: f64,
    /// Last waypoint reached before the end.
    pub path_completed: bool,
    /// When the last waypoint was reached, s.
    pub completion_time_s: Option<f64>,
    /// The same figures per judged stretch, in time order (ours).
    #[serde(default)]
    pub stretches: Vec<StretchMetrics>,
}

/// One judged stretch: a contiguous run of judged ticks (outside recovery windows, after
/// the start-up, before completion), over which the true working mode does not change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StretchMetrics {
    /// First tick, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub from_s: f64,
    /// Last tick, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub to_s: f64,
    /// The true working mode (1..=7).
    pub true_mode: u8,
    /// RMS raw cross-track error, m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_rms_m: f64,
    /// Max raw cross-track error, m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_max_m: f64,
    /// Max smoothed cross-track error, m.
    #[serde(deserialize_with = "f64_or_nan")]
    pub cross_track_smoothed_max_m: f64,
    /// RMS of (speed − v_ref), m/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_rms_error_mps: f64,
    /// Least tension of a cable not failed, N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub min_tension_healthy_n: f64,
}

/// Sums over judged ticks: one stretch's, or the whole run's.
#[derive(Clone, Copy)]
struct Sums {
    sum2: f64,
    max: f64,
    smax: f64,
    count: usize,
    speed_sum2: f64,
    speed_count: usize,
    min_tension: f64,
    /// A judged tick had no tension (a plant that does not provide it): the least tension
    /// is unknown, not the least of the others.
    tension_missing: bool,
}

impl Sums {
    const EMPTY: Self = Self {
        sum2: 0.0,
        max: 0.0,
        smax: 0.0,
        count: 0,
        speed_sum2: 0.0,
        speed_count: 0,
        min_tension: f64::INFINITY,
        tension_missing: false,
    };

    fn add(&mut self, o: &Self) {
        self.sum2 += o.sum2;
        self.max = self.max.max(o.max);
        self.smax = self.smax.max(o.smax);
        self.count += o.count;
        self.speed_sum2 += o.speed_sum2;
        self.speed_count += o.speed_count;
        self.min_tension = self.min_tension.min(o.min_tension);
        self.tension_missing |= o.tension_missing;
    }

    fn cross_track_rms(&self) -> f64 {
        if self.count > 0 { (self.sum2 / self.count as f64).sqrt() } else { 0.0 }
    }

    fn speed_rms_error(&self) -> f64 {
        if self.speed_count > 0 { (self.speed_sum2 / self.speed_count as f64).sqrt() } else { 0.0 }
    }

    fn min_tension(&self) -> f64 {
        if self.tension_missing {
            f64::NAN
        } else if self.min_tension.is_finite() {
            self.min_tension
        } else {
            0.0
        }
    }
}

/// A failure onset to judge: `(cable letter, onset, resulting mode)`.
#[derive(Clone, Debug)]
pub struct Onset {
    /// Cable letter.
    pub cable: char,
    /// Onset time, s.
    pub at_s: f64,
    /// Working mode after it.
    pub mode: u8,
}

/// Read an `f64` that `serde_json` wrote as `null` (as it writes NaN and ±∞) back as NaN:
/// the inverse of what serialising does, so that the `metrics.json` of a run whose
/// position went non-finite reads back (`#[serde(deserialize_with = "f64_or_nan")]`).
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Centred moving average over `window` seconds of a uniformly sampled series.
pub fn moving_average(x: &[f64], dt: f64, window: f64) -> Vec<f64> {
    let half = (0.5 * window / dt).round() as usize;
    let mut prefix = Vec::with_capacity(x.len() + 1);
    prefix.push(0.0);
    for v in x {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(x.len());
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Judge a run. `ticks` are uniformly spaced at `dt`.
pub fn judge(ticks: &[TickSample], dt: f64, path: &Path, onsets: &[Onset], v_ref: f64, threshold: f64) -> Judgement {
    let n = ticks.len();
    let mut hint = 0;
    let proj: Vec<(f64, f64)> = ticks
        .iter()
        .map(|k| {
            let (s, d, seg) = path.nearest_arc_from(k.pos, hint);
            hint = seg;
            (s, d)
        })
        .collect();
    let ct: Vec<f64> = proj.iter().map(|p| p.1).collect();
    let s: Vec<f64> = proj.iter().map(|p| p.0).collect();
    let ct_smooth = moving_average(&ct, dt, 1.0);
    let idx = |t: f64| -> usize { (((t - ticks.first().map_or(0.0, |k| k.t)) / dt).round().max(0.0) as usize).min(n) };
    let one_s = (1.0 / dt).round() as usize;

    let mut in_recovery = vec![false; n];
    let mut failures = Vec::new();
    for o in onsets {
        if !o.at_s.is_finite() {
            failures.push(FailureMetrics {
                cable: o.cable.to_string(),
                at_s: f64::NAN,
                at_path_m: None,
                mode: o.mode,
                detected_at_s: None,
                detection_delay_s: None,
                recovery_time_s: None,
                rejoin_offset_m: None,
                post_failure_max_cross_track_m: f64::NAN,
            });
            continue;
        }
        let i0 = idx(o.at_s);
        // Detection: the first tick ≥ onset starting an uninterrupted ≥ 0.5 s run of the true mode.
        let need = (0.5 / dt).round() as usize;
        let mut detected = None;
        let mut run_start = None;
        for (i, k) in ticks.iter().enumerate().skip(i0) {
            if k.most_probable == o.mode {
                let st = *run_start.get_or_insert(i);
                if i + 1 - st >= need {
                    detected = Some(ticks[st].t);
                    break;
                }
            } else {
                run_start = None;
            }
        }
        // Recovery: the smoothed error below threshold for 1 s.
        let mut end = None;
        let mut below = None;
        for i in i0..n {
            if ct_smooth[i] < threshold {
                let st = *below.get_or_insert(i);
                if i - st >= one_s {
                    end = Some(i);
                    break;
                }
            } else {
                below = None;
            }
        }
        let stop = end.unwrap_or(n);
        for r in in_recovery.iter_mut().take(stop).skip(i0) {
            *r = true;
        }
        let post_end = (i0 + 5 * one_s).min(n);
        let post_max = ct[i0.min(n)..post_end].iter().cloned().fold(0.0, f64::max);
        failures.push(FailureMetrics {
            cable: o.cable.to_string(),
            at_s: o.at_s,
            at_path_m: (n > 0).then(|| s[i0.min(n - 1)]),
            mode: o.mode,
            detected_at_s: detected,
            detection_delay_s: detected.map(|d| d - o.at_s),
            recovery_time_s: end.map(|e| ticks[e].t - o.at_s),
            rejoin_offset_m: end.map(|e| (s[e] - s[i0.min(n - 1)]).abs()),
            post_failure_max_cross_track_m: post_max,
        });
    }

    // Wrong-mode share, leaving out the first second after each onset.
    let mut counted = 0usize;
    let mut wrong = 0usize;
    for k in ticks {
        if onsets.iter().any(|o| k.t >= o.at_s && k.t < o.at_s + 1.0) {
            continue;
        }
        counted += 1;
        if k.most_probable != k.true_mode {
            wrong += 1;
        }
    }

    let completion = ticks.iter().find(|k| k.path_done).map(|k| k.t);
    let t0 = ticks.first().map_or(0.0, |k| k.t);
    let judged: Vec<bool> = (0..n)
        .map(|i| !in_recovery[i] && ticks[i].t >= t0 + 2.0 && completion.is_none_or(|c| ticks[i].t < c))
        .collect();
    let half = one_s / 2;
    let mut total = Sums::EMPTY;
    let mut stretches = Vec::new();
    // Each contiguous judged stretch on its own: its moving average and speed difference
    // use only its own samples, truncated at its ends, so a failure's transient does not
    // leak into the half second before its onset.
    let mut i = 0;
    while i < n {
        if !judged[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && judged[i] {
            i += 1;
        }
        let end = i; // exclusive
        let smooth = moving_average(&ct[start..end], dt, 1.0);
        let mut st = Sums::EMPTY;
        for j in start..end {
            let k = &ticks[j];
            st.sum2 += ct[j] * ct[j];
            st.max = st.max.max(ct[j]);
            st.smax = st.smax.max(smooth[j - start]);
            st.count += 1;
            let (lo, hi) = (j.saturating_sub(half).max(start), (j + half).min(end - 1));
            if hi > lo {
                let speed = (s[hi] - s[lo]) / (ticks[hi].t - ticks[lo].t);
                st.speed_sum2 += (speed - v_ref).powi(2);
                st.speed_count += 1;
            }
            for c in 0..4 {
                if !k.failed[c] {
                    st.min_tension = st.min_tension.min(k.tension[c]);
                    st.tension_missing |= k.tension[c].is_nan();
                }
            }
        }
        total.add(&st);
        stretches.push(StretchMetrics {
            from_s: ticks[start].t,
            to_s: ticks[end - 1].t,
            true_mode: ticks[start].true_mode,
            cross_track_rms_m: st.cross_track_rms(),
            cross_track_max_m: st.max,
            cross_track_smoothed_max_m: st.smax,
            speed_rms_error_mps: st.speed_rms_error(),
            min_tension_healthy_n: st.min_tension(),
        });
    }
    let est2: f64 = ticks.iter().map(|k| (k.est[0] - k.pos[0]).powi(2) + (k.est[1] - k.pos[1]).powi(2)).sum();

    Judgement {
        failures,
        wrong_mode_fraction: if counted > 0 { wrong as f64 / counted as f64 } else { 0.0 },
        cross_track_rms_m: total.cross_track_rms(),
        cross_track_max_m: total.max,
        cross_track_smoothed_max_m: total.smax,
        speed_rms_error_mps: total.speed_rms_error(),
        min_tension_healthy_n: total.min_tension(),
        estimation_rms_m: if n > 0 { (est2 / n as f64).sqrt() } else { 0.0 },
        path_completed: completion.is_some(),
        completion_time_s: completion,
        stretches,
    }
}

/// `metrics.json` (what `crate::record::Recorder::finish` writes, and the report reads back).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// "lockstep" | "realtime".
    pub clock: String,
    /// Noise scale.
    #[serde(deserialize_with = "f64_or_nan")]
    pub noise_scale: f64,
    /// Simulated time, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub sim_time_s: f64,
    /// Wall time of the run, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    #[serde(deserialize_with = "f64_or_nan")]
    pub realtime_factor: f64,
    /// The judged numbers.
    #[serde(flatten)]
    pub judgement: Judgement,
    /// Loop statistics per process (realtime runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<serde_json::Value>,
    /// What the channel impairments did, per impaired channel
    /// ([`crate::Impairments::counts`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impairments: Option<serde_json::Value>,
    /// Metrics that are `null` because the plant does not provide what they need (e.g. an
    /// FMU without tension outputs): metric name → the reason.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub unavailable: std::collections::BTreeMap<String, String>,
    /// What ended the run early, when something did: which process, how, at what tick
    /// (`rcdpr launch` writes it after any fault; the rest of the file covers the run up
    /// to the fault). Absent after a complete run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<serde_json::Value>,
}

#[cfg(test)]
mod tests;
