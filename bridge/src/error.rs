//! The one error type of the bridge.

use core::time::Duration;

/// Everything that can go wrong in the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A run id with characters outside `[A-Za-z0-9_-]`, empty, or longer than 64.
    #[error("invalid run id {0:?}: use 1 to 64 characters from A-Z a-z 0-9 - _")]
    InvalidRunId(String),
    /// A peer speaks another protocol version.
    #[error(
        "protocol version mismatch: the {role} speaks protocol version {theirs}, this process speaks version {ours}; rebuild both from the same rcdpr version"
    )]
    ProtocolMismatch {
        /// Our [`crate::PROTOCOL_VERSION`].
        ours: u32,
        /// The peer's version.
        theirs: u32,
        /// The peer, e.g. `plant (pid 4242)`.
        role: String,
    },
    /// A sample on the hello service that is not a hello (wrong magic).
    #[error("malformed hello from pid {pid}: magic {magic:#018x}, expected {expected:#018x}")]
    BadHello {
        /// Sender pid.
        pid: u32,
        /// The magic found.
        magic: u64,
        /// [`crate::samples::HELLO_MAGIC`].
        expected: u64,
    },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: {op} on {service:?} failed: {detail}")]
    Ipc {
        /// What we tried (e.g. `open publish-subscribe service`).
        op: &'static str,
        /// The service or node name.
        service: String,
        /// The iceoryx2 error.
        detail: String,
    },
    /// Waited too long for something (a sample, a peer's hello or status).
    #[error("timed out after {waited:?} waiting for {what}")]
    Timeout {
        /// What we waited for.
        what: String,
        /// How long.
        waited: Duration,
    },
    /// A peer reported `Failed`.
    #[error("the {role} reported failure (error code {code})")]
    PeerFailed {
        /// The peer.
        role: String,
        /// Its `Status::error`.
        code: u32,
    },
    /// A peer's status stopped arriving.
    #[error("the {role} has been silent for {silent_for:?} (no status heartbeat)")]
    PeerSilent {
        /// The peer.
        role: String,
        /// Time since its last status.
        silent_for: Duration,
    },
    /// A subscriber's local queue is full and the sample waited for cannot arrive until the
    /// caller consumes (lossless delivery never drops).
    #[error(
        "the queue of {service:?} is full ({capacity} samples, newest t = {newest_ns} ns) while waiting for t >= {wanted_ns} ns; consume samples first"
    )]
    QueueFull {
        /// Service name.
        service: String,
        /// Queue capacity.
        capacity: usize,
        /// Stamp of the newest queued sample.
        newest_ns: u64,
        /// The stamp waited for.
        wanted_ns: u64,
    },
    /// SIGINT or SIGTERM was received.
    #[error("termination requested (SIGINT/SIGTERM)")]
    Terminated,
    /// A bad clock or statistics parameter.
    #[error("invalid clock parameter: {0}")]
    InvalidClock(String),
    /// Writing the MCAP recording failed.
    #[error("recording: {0}")]
    Record(String),
}

impl BridgeError {
    pub(crate) fn ipc(op: &'static str, service: &str, detail: impl core::fmt::Debug) -> Self {
        BridgeError::Ipc { op, service: service.to_string(), detail: format!("{detail:?}") }
    }
}
