//! How a command ends: one exit-code type for every process of a run, and the error that
//! carries it up to `main`. A leaf: it knows the scenario's, the bridge's and the run-time
//! core's errors, and nothing of the commands that use it. What a bridge error is to the
//! core ([`rcdpr_bridge::ports::bridge_failure`]: a [`RuntimeError::Transport`] of some [`TransportFailure`]) is
//! decided here too, next to the exit code it means.
//!
//! The code is decided where an error is still typed: [`ExitError`] is made from a
//! [`ScenarioError`], a [`BridgeError`] or a [`RuntimeError`] by matching on it (`From`), a
//! command's own refusals name their code ([`ExitError::msg`]), and an error of no type
//! that means anything here is [`ExitError::failed`]. A context added on the way up keeps
//! the code ([`ExitError::context`]). `anyhow` only carries the message; nothing looks
//! inside it for a type.

use rcdpr_bridge::BridgeError;
use rcdpr_bridge::samples::error_code;
use rcdpr_core::{RuntimeError, TransportFailure};

use crate::scenario::ScenarioError;

/// The exit code of an `rcdpr` process (launcher and roles alike).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ExitCode {
    /// The run (or command) completed.
    Done = 0,
    /// The run failed: a stage error, a failed or dead peer, an output that cannot be written.
    Failed = 1,
    /// Bad input: a malformed scenario, an out-of-range parameter or flag.
    BadInput = 2,
    /// A peer speaks another protocol version.
    Protocol = 3,
    /// A peer did not deliver in time (lockstep wait, start-up, an external role).
    PeerTimeout = 4,
    /// The transport (iceoryx2) failed.
    Transport = 5,
    /// Stopped by SIGINT/SIGTERM.
    Terminated = 130,
}

impl ExitCode {
    /// The process exit status.
    pub fn code(self) -> u8 {
        self as u8
    }
    /// The status error code (`Status::error`) a role reports with `Failed` for this exit.
    pub fn status_error(self) -> u32 {
        match self {
            ExitCode::Done => error_code::NONE,
            ExitCode::Protocol => error_code::PROTOCOL_MISMATCH,
            ExitCode::PeerTimeout => error_code::PEER_TIMEOUT,
            ExitCode::Transport => error_code::TRANSPORT,
            ExitCode::Terminated => error_code::TERMINATED,
            ExitCode::Failed | ExitCode::BadInput => error_code::STAGE,
        }
    }
    /// What a bridge error means for the exit status.
    pub fn of_bridge(e: &BridgeError) -> ExitCode {
        match e {
            BridgeError::ProtocolMismatch { .. } | BridgeError::BadHello { .. } => ExitCode::Protocol,
            BridgeError::Timeout { .. } | BridgeError::PeerSilent { .. } | BridgeError::PeerFailed { .. } => {
                ExitCode::PeerTimeout
            }
            BridgeError::Terminated => ExitCode::Terminated,
            BridgeError::Ipc { .. } => ExitCode::Transport,
            _ => ExitCode::Failed,
        }
    }
    /// What a transport failure of the core's ports means for the exit status (the same as
    /// the bridge error it was made from, [`rcdpr_bridge::ports::bridge_failure`]).
    pub fn of_transport(kind: &TransportFailure) -> ExitCode {
        match kind {
            TransportFailure::Protocol => ExitCode::Protocol,
            TransportFailure::Timeout { .. } | TransportFailure::PeerGone { .. } => ExitCode::PeerTimeout,
            TransportFailure::Terminated => ExitCode::Terminated,
            TransportFailure::Ipc => ExitCode::Transport,
            _ => ExitCode::Failed,
        }
    }
    /// What a run-time core error means for the exit status: a transport failure's code
    /// ([`ExitCode::of_transport`]), [`ExitCode::Failed`] for any other. (The core's other
    /// errors hold a stage's, a model's, a sink's or a configuration's error, never one of
    /// a transport: those are [`RuntimeError::Transport`] wherever they arise.)
    pub fn of_runtime(e: &RuntimeError) -> ExitCode {
        e.transport().map_or(ExitCode::Failed, |t| ExitCode::of_transport(&t.kind))
    }
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(c: ExitCode) -> Self {
        std::process::ExitCode::from(c.code())
    }
}

/// An error with the exit code it ends the process with.
#[derive(Debug)]
pub struct ExitError {
    /// The exit code.
    pub code: ExitCode,
    /// What went wrong.
    pub error: anyhow::Error,
}

impl ExitError {
    /// `error` ending the process with `code`.
    pub fn new(code: ExitCode, error: impl Into<anyhow::Error>) -> Self {
        ExitError { code, error: error.into() }
    }
    /// A message ending the process with `code`.
    pub fn msg(code: ExitCode, msg: impl core::fmt::Display) -> Self {
        ExitError { code, error: anyhow::anyhow!("{msg}") }
    }
    /// `error`, which has no exit code of its own (an I/O error, a message): the run or
    /// command failed, [`ExitCode::Failed`].
    pub fn failed(error: impl Into<anyhow::Error>) -> Self {
        ExitError::new(ExitCode::Failed, error)
    }
    /// The same error and code, with `context` around the message (as `anyhow`'s `context`).
    pub fn context(self, context: impl core::fmt::Display + Send + Sync + 'static) -> Self {
        ExitError { code: self.code, error: self.error.context(context) }
    }
}

impl From<ScenarioError> for ExitError {
    fn from(e: ScenarioError) -> Self {
        ExitError::new(ExitCode::BadInput, e)
    }
}

impl From<RuntimeError> for ExitError {
    fn from(e: RuntimeError) -> Self {
        ExitError { code: ExitCode::of_runtime(&e), error: e.into() }
    }
}

impl From<BridgeError> for ExitError {
    fn from(e: BridgeError) -> Self {
        ExitError { code: ExitCode::of_bridge(&e), error: e.into() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcdpr_bridge::Role;
    use rcdpr_bridge::ports::bridge_failure;

    #[test]
    fn a_context_keeps_the_code_taken_from_the_type() {
        let e = ExitError::from(BridgeError::Terminated).context("plant");
        assert_eq!(e.code, ExitCode::Terminated);
        assert_eq!(format!("{:#}", e.error), "plant: termination requested (SIGINT/SIGTERM)");
        assert_eq!(ExitError::failed(anyhow::anyhow!("numerical failure")).code, ExitCode::Failed);
        assert_eq!(ExitCode::Terminated.code(), 130);
        assert_eq!(ExitCode::Protocol.status_error(), error_code::PROTOCOL_MISMATCH);
    }

    #[test]
    fn a_scenario_error_is_bad_input() {
        let load = || crate::scenario::load(std::path::Path::new("Cargo.toml/none.toml"), &[]).unwrap_err();
        let text = format!("{:#}", anyhow::Error::new(load()));
        let e = ExitError::from(load());
        assert_eq!(e.code, ExitCode::BadInput);
        assert_eq!(format!("{:#}", e.error), text);
    }

    #[test]
    fn a_bridge_error_as_a_core_transport_failure_maps_to_the_same_code_and_text() {
        use core::time::Duration;
        let all = || {
            [
                BridgeError::ProtocolMismatch { ours: 3, theirs: 2, role: Some(Role::Plant), role_code: 1, pid: 7 },
                BridgeError::BadHello { pid: 7, magic: 1, expected: 2 },
                BridgeError::Ipc { op: "open", service: "x".into(), source: "boom".into() },
                BridgeError::Timeout { what: "w".into(), waited: Duration::from_millis(5), peer: Some(Role::Plant) },
                BridgeError::PeerFailed { role: Role::Estimator, code: 1 },
                BridgeError::PeerSilent { role: Role::Controller, silent_for: Duration::from_secs(1) },
                BridgeError::QueueFull { service: "s".into(), capacity: 1, newest_ns: 0, wanted_ns: 1 },
                BridgeError::Terminated,
            ]
        };
        let codes = [
            ExitCode::Protocol,
            ExitCode::Protocol,
            ExitCode::Transport,
            ExitCode::PeerTimeout,
            ExitCode::PeerTimeout,
            ExitCode::PeerTimeout,
            ExitCode::Failed,
            ExitCode::Terminated,
        ];
        for ((b, b2), code) in all().into_iter().zip(all()).zip(codes) {
            assert_eq!(ExitCode::of_bridge(&b), code, "{b}");
            let direct = ExitError::from(b).context("plant");
            let text = format!("{:#}", direct.error);
            let r = bridge_failure(b2);
            assert_eq!(ExitCode::of_runtime(&r), code, "{text}");
            let via_core = ExitError::from(r).context("plant");
            assert_eq!((via_core.code, direct.code), (code, code), "{text}");
            assert_eq!(format!("{:#}", via_core.error), text);
        }
    }

    #[test]
    fn a_core_error_that_is_no_transport_failure_is_a_failed_run() {
        let e = ExitError::from(RuntimeError::stage(Role::Estimator, 3, "singular covariance"));
        assert_eq!(e.code, ExitCode::Failed);
        assert_eq!(format!("{:#}", e.error), "singular covariance");
    }
}
