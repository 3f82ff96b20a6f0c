//! The one error type of the run-time core, [`RuntimeError`]: which role, which tick and
//! what the source was, typed, so a caller decides what a failure means (an exit code, the
//! publisher named in a status) by matching on it instead of downcasting.
//!
//! Every variant displays exactly the text the run has always printed, and its
//! [`std::error::Error::source`] chain holds what lies beneath (a math crate's error, a
//! transport's, a sink's): `anyhow`'s `{:#}` of an error built from a [`RuntimeError`]
//! prints the same chain as before. A transport or a sink outside this crate (the
//! iceoryx2 ports of `rcdpr-bridge`, the recorder of the `rcdpr` package) converts its own errors into
//! [`RuntimeError::Transport`] and [`RuntimeError::Sink`], boxed: the core depends on no
//! transport.

use core::fmt;

use rcdpr_wire::Role;

use crate::check::BadSamples;
use crate::schedule::ScheduleError;

/// An error of any type beneath a [`RuntimeError`] (its source).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What went wrong in a run (module docs).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RuntimeError {
    /// A stage's own failure at a tick: what was wrong with its input, or (the source) the
    /// math crate's error, `what` saying where.
    #[error("{what}")]
    Stage {
        /// The stage's role.
        role: Role,
        /// The tick it failed at.
        tick: u64,
        /// What happened (the whole message when there is no source).
        what: String,
        /// The math crate's error.
        #[source]
        source: Option<BoxError>,
    },
    /// A plant model's failure (an FMU's), as the model words it.
    #[error(transparent)]
    Model(BoxError),
    /// A plant model's failure reading its outputs at sim time `t_s` (s).
    #[error("at t = {t_s} s")]
    ModelAt {
        /// The sim time, s.
        t_s: f64,
        /// The model's error.
        #[source]
        source: BoxError,
    },
    /// A stage's inbox kept receiving bad samples: the run fails naming their publisher.
    #[error(transparent)]
    BadSamples(#[from] BadSamples),
    /// The recorder's join kept receiving bad samples on one stream.
    #[error("the recorder")]
    RecorderBadSamples(#[source] BadSamples),
    /// The transport of a port failed (a timeout, a dead peer, termination, the IPC).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// In memory, a lockstep consumer ran before its producer had published what it needs.
    #[error("schedule violation: {awaited} was not published before it was needed")]
    NotPublished {
        /// What was awaited ("the plant's measurement of tick 3 (t = 0.003 s)").
        awaited: String,
    },
    /// A lockstep tick found no input of the tick the schedule says it must have.
    #[error(
        "lockstep violated: at tick {tick} the {role} needs {awaited}, the newest stamped ≤ tick {upto} is {}",
        newest.map_or("none".to_string(), |g| format!("of tick {g}"))
    )]
    Lockstep {
        /// The stage's role.
        role: Role,
        /// Its tick.
        tick: u64,
        /// What it needs ("the controller's command of tick 5").
        awaited: String,
        /// The tick its input is taken up to.
        upto: u64,
        /// The tick of the newest input it has.
        newest: Option<u64>,
    },
    /// The join of the recorder cannot place or complete what it was given.
    #[error("{0}")]
    Join(String),
    /// The sink of the join (the recorder's outputs) could not take a sample or a row: its
    /// error, with the path or context it gives.
    #[error(transparent)]
    Sink(BoxError),
    /// The run's schedule cannot be built from its rates and duration.
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    /// The run cannot be built from its configuration (its initial state, a stage, the
    /// plant model): `what` says which part, the source why.
    #[error("{what}")]
    Config {
        /// The part (the whole message when there is no source).
        what: String,
        /// Why.
        #[source]
        source: Option<BoxError>,
    },
}

impl RuntimeError {
    /// A stage's failure at tick `k` with nothing beneath it.
    pub fn stage(role: Role, tick: u64, what: impl Into<String>) -> RuntimeError {
        RuntimeError::Stage { role, tick, what: what.into(), source: None }
    }
    /// A configuration error with nothing beneath it.
    pub fn config(what: impl Into<String>) -> RuntimeError {
        RuntimeError::Config { what: what.into(), source: None }
    }
    /// A configuration error of part `what`, caused by `source`.
    pub fn config_of(what: impl Into<String>, source: impl Into<BoxError>) -> RuntimeError {
        RuntimeError::Config { what: what.into(), source: Some(source.into()) }
    }
    /// A plant model's own error (a message, or an error of any type).
    pub fn model(source: impl Into<BoxError>) -> RuntimeError {
        RuntimeError::Model(source.into())
    }
    /// A sink's error (a message, or an error of any type).
    pub fn sink(source: impl Into<BoxError>) -> RuntimeError {
        RuntimeError::Sink(source.into())
    }
    /// The bad samples a consumer (a stage's inbox or the recorder) refused, if that is what
    /// this is: their publisher is named in the consumer's status.
    pub fn bad_samples(&self) -> Option<&BadSamples> {
        match self {
            RuntimeError::BadSamples(b) | RuntimeError::RecorderBadSamples(b) => Some(b),
            _ => None,
        }
    }
    /// The transport failure, if that is what this is.
    pub fn transport(&self) -> Option<&TransportError> {
        match self {
            RuntimeError::Transport(t) => Some(t),
            _ => None,
        }
    }
}

/// What kind of transport failure a [`TransportError`] is: what a caller needs to decide
/// what it means (an exit code) without knowing the transport's error type.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum TransportFailure {
    /// A peer speaks another protocol (or sent a malformed hello).
    Protocol,
    /// Waited too long for a sample; `peer`: its publisher, when known.
    Timeout {
        /// The role waited on.
        peer: Option<Role>,
    },
    /// A peer reported failure or went silent.
    PeerGone {
        /// The peer.
        peer: Role,
    },
    /// Termination was requested (SIGINT/SIGTERM).
    Terminated,
    /// The inter-process transport itself (or a system call of it) failed.
    Ipc,
    /// Anything else (a port used for a topic it has no channel of, a full queue, …).
    Other,
}

/// A port's transport failure: its [`TransportFailure`] kind and the transport's own error,
/// which it displays as it is (its source chain unchanged).
#[derive(Debug)]
pub struct TransportError {
    /// What kind of failure.
    pub kind: TransportFailure,
    /// The transport's error (e.g. the `rcdpr-bridge` crate's `BridgeError`).
    pub source: BoxError,
}

impl TransportError {
    /// A failure of `kind`, the transport's error `source`.
    pub fn new(kind: TransportFailure, source: impl Into<BoxError>) -> TransportError {
        TransportError { kind, source: source.into() }
    }
}

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.source, f)
    }
}

/// Transparent: the transport's error's own source is next in the chain.
impl std::error::Error for TransportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.source()
    }
}

/// An error with its sources, as `anyhow`'s `{:#}` prints it (what the message tests and
/// the conformance suite compare).
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut c = e.source();
    while let Some(e) = c {
        s += &format!(": {e}");
        c = e.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transparent_variants_show_their_source_unchanged() {
        let inner = RuntimeError::Config { what: "plant FMU x".into(), source: Some("not found".into()) };
        let t = RuntimeError::Transport(TransportError::new(TransportFailure::Other, inner));
        assert_eq!(chain(&t), "plant FMU x: not found");
        let s = RuntimeError::sink("write out/timeseries.csv");
        assert_eq!(chain(&s), "write out/timeseries.csv");
        let l = RuntimeError::Lockstep { role: Role::Controller, tick: 5, awaited: "x".into(), upto: 4, newest: None };
        assert_eq!(
            l.to_string(),
            "lockstep violated: at tick 5 the controller needs x, the newest stamped ≤ tick 4 is none"
        );
    }
}
