//! Every timeout and grace period of a launched run, in one validated place. The command
//! line sets the ones a user may need to change (`--peer-timeout-s`, `--startup-timeout-s`,
//! `--external-timeout-s`, `--max-silence-s`); [`seconds`] turns a flag's value into a
//! `Duration` or an error naming the flag (NaN, infinity, negative and absurd values are
//! refused before anything runs).

use core::time::Duration;

/// The longest accepted timeout: a day.
pub const MAX_SECONDS: f64 = 86_400.0;

/// A timeout flag's value that is not a duration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{flag} = {value}: expected a number of seconds from 0 to {MAX_SECONDS} (one day)")]
pub struct TimeoutError {
    /// The flag or key.
    pub flag: String,
    /// The value given.
    pub value: String,
}

/// `value` seconds as a `Duration`, or an error naming `flag`.
pub fn seconds(flag: &str, value: f64) -> Result<Duration, TimeoutError> {
    if value.is_finite() && (0.0..=MAX_SECONDS).contains(&value) {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(TimeoutError { flag: flag.to_string(), value: value.to_string() })
    }
}

/// A clap value parser for a timeout in seconds: a number, validated by [`seconds`].
pub fn parse_seconds(v: &str) -> Result<f64, String> {
    let x: f64 = v.trim().parse().map_err(|_| format!("{v:?} is not a number of seconds"))?;
    seconds("the value", x).map(|_| x).map_err(|_| {
        format!("{v} is not a number of seconds from 0 to {MAX_SECONDS} (one day; NaN and infinity are refused)")
    })
}

/// The timeouts and grace periods of a run (wall time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeouts {
    /// Longest wait of a lockstep stage for a peer's sample, and of a role for the
    /// launcher's `Running` (`--peer-timeout-s`, default 20 s).
    pub peer: Duration,
    /// How long the launcher's own children may take to get ready (`--startup-timeout-s`,
    /// default 60 s).
    pub startup: Duration,
    /// How long the launcher waits for an `--external` role to announce itself
    /// (`--external-timeout-s`, default 120 s).
    pub external: Duration,
    /// Lockstep: a running role whose status has been silent this long counts as hung
    /// (`--max-silence-s`, default 3 s). Every role re-publishes its status at least every
    /// heartbeat, waits for a peer included, so only a stopped or stuck process is silent;
    /// well below [`Timeouts::peer`], so the silent process is named before its peers time
    /// out waiting for it.
    pub max_silence: Duration,
    /// Realtime: a running role whose status has been silent this long counts as hung
    /// (50 ms; [`Timeouts::silence_for`] raises it at low speeds).
    pub silence_realtime: Duration,
    /// Status heartbeat period of a lockstep run: every process re-publishes its status at
    /// least this often (100 ms).
    pub heartbeat: Duration,
    /// Status heartbeat period of a realtime run (10 ms): short enough for the 50 ms
    /// silence threshold, so a hung peer is seen within 100 ms of wall time.
    pub heartbeat_realtime: Duration,
    /// How long a role stays after its `Done`, waiting for the launcher's (30 s).
    pub linger: Duration,
    /// After a role reports `Failed`, how long the launcher waits for it to exit so it can
    /// say how (2 s).
    pub failed_exit: Duration,
    /// How long a role stays after its `Failed`, until the launcher reports `Done` or
    /// `Failed` (100 ms): a subscriber that has not yet received from the role would lose
    /// the `Failed` with the role's ports.
    pub failed_linger: Duration,
    /// After SIGTERM to the children, how long until SIGKILL (3 s).
    pub terminate_grace: Duration,
    /// After a run completes, how long the children have to exit before they are killed
    /// (10 s).
    pub exit_grace: Duration,
    /// Realtime runs start this long after the launcher's `Running` (200 ms), so every
    /// process has seen it before tick 0 is due.
    pub start_lead: Duration,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            peer: Duration::from_secs(20),
            startup: Duration::from_secs(60),
            external: Duration::from_secs(120),
            max_silence: Duration::from_secs(3),
            silence_realtime: Duration::from_millis(50),
            heartbeat: Duration::from_millis(100),
            heartbeat_realtime: Duration::from_millis(10),
            linger: Duration::from_secs(30),
            failed_exit: Duration::from_secs(2),
            failed_linger: Duration::from_millis(100),
            terminate_grace: Duration::from_secs(3),
            exit_grace: Duration::from_secs(10),
            start_lead: Duration::from_millis(200),
        }
    }
}

impl Timeouts {
    /// The heartbeat period of a run (`realtime` or lockstep).
    pub fn heartbeat_for(&self, realtime: bool) -> Duration {
        if realtime { self.heartbeat_realtime } else { self.heartbeat }
    }
    /// The silence after which a running role counts as hung. Lockstep: [`Timeouts::max_silence`].
    /// Realtime: [`Timeouts::silence_realtime`], or, if more, two of the longest tick
    /// period of any role in wall time (`longest_period_wall`: the LQR period / speed; a
    /// role beats once per tick) plus a heartbeat.
    pub fn silence_for(&self, realtime: bool, longest_period_wall: Duration) -> Duration {
        if realtime {
            self.silence_realtime.max(2 * longest_period_wall + self.heartbeat_realtime)
        } else {
            self.max_silence
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_infinity_and_negative_timeouts_are_refused_by_name() {
        assert_eq!(seconds("--peer-timeout-s", 1.5), Ok(Duration::from_millis(1500)));
        for bad in [f64::NAN, f64::INFINITY, -1.0, 1e9] {
            let e = seconds("--peer-timeout-s", bad).unwrap_err().to_string();
            assert!(e.starts_with("--peer-timeout-s = "), "{e}");
        }
        assert!(parse_seconds("inf").is_err() && parse_seconds("NaN").is_err() && parse_seconds("x").is_err());
        assert_eq!(parse_seconds("2"), Ok(2.0));
    }
}
