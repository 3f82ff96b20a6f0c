//! How a command ends: one exit-code type for every process of a run, and the error that
//! carries it up to `main`. A leaf: it knows the scenario's and the bridge's errors, and
//! nothing of the commands that use it.

use rcdpr_bridge::BridgeError;
use rcdpr_bridge::samples::error_code;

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
    /// The exit status an error maps to: by the first bridge or scenario error in its chain,
    /// [`ExitCode::Failed`] otherwise.
    pub fn of(e: &anyhow::Error) -> ExitCode {
        for cause in e.chain() {
            if let Some(b) = cause.downcast_ref::<BridgeError>() {
                return ExitCode::of_bridge(b);
            }
            if cause.downcast_ref::<ScenarioError>().is_some() {
                return ExitCode::BadInput;
            }
        }
        ExitCode::Failed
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
    /// `error`, its code read from its chain ([`ExitCode::of`]).
    pub fn classify(error: anyhow::Error) -> Self {
        ExitError { code: ExitCode::of(&error), error }
    }
}

impl From<ScenarioError> for ExitError {
    fn from(e: ScenarioError) -> Self {
        ExitError::new(ExitCode::BadInput, e)
    }
}

impl From<anyhow::Error> for ExitError {
    fn from(error: anyhow::Error) -> Self {
        ExitError::classify(error)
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

    #[test]
    fn bridge_errors_map_to_their_codes_through_context() {
        let e = anyhow::Error::new(BridgeError::Terminated).context("plant");
        assert_eq!(ExitCode::of(&e), ExitCode::Terminated);
        assert_eq!(ExitCode::of(&anyhow::anyhow!("numerical failure")), ExitCode::Failed);
        assert_eq!(ExitCode::Terminated.code(), 130);
        assert_eq!(ExitCode::Protocol.status_error(), error_code::PROTOCOL_MISMATCH);
    }
}
