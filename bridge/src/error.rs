//! The one error type of the bridge: the transport's errors, and the wire contract's
//! ([`WireError`]) passed through unchanged.
//!
//! A variant that names a peer carries its [`Role`] (never only a message naming it), and a
//! failed iceoryx2 (or system) call carries the underlying error as its
//! [`std::error::Error::source`], so `anyhow`'s `{:#}` prints the chain.

use core::time::Duration;

use rcdpr_wire::{Role, WireError};

/// The underlying error of a failed operation.
pub type Source = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Everything that can go wrong in the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// An error of the wire contract (an invalid run id, a bad clock parameter, a failed
    /// recording): its message and source unchanged.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// A peer speaks another protocol version.
    #[error(
        "protocol version mismatch: the {} (pid {pid}) speaks protocol version {theirs}, this process speaks version {ours}; rebuild both from the same rcdpr version",
        peer_name(*role, *role_code)
    )]
    ProtocolMismatch {
        /// Our [`crate::PROTOCOL_VERSION`].
        ours: u32,
        /// The peer's version.
        theirs: u32,
        /// The peer's role (`None` for a role code this version does not know).
        role: Option<Role>,
        /// The peer's role code as sent (`Hello::role`).
        role_code: u32,
        /// The peer's process id.
        pid: u32,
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
    /// An iceoryx2 operation (or a system call of the transport) failed.
    #[error("iceoryx2: {op} on {service:?} failed")]
    Ipc {
        /// What we tried (e.g. `open publish-subscribe service`).
        op: &'static str,
        /// The service or node name (or the component, e.g. `waiter`).
        service: String,
        /// The iceoryx2 (or system) error.
        #[source]
        source: Source,
    },
    /// Waited too long for something (a sample, a peer's hello or status).
    #[error("timed out after {waited:?} waiting for {what}")]
    Timeout {
        /// What we waited for.
        what: String,
        /// How long.
        waited: Duration,
        /// The role waited on, when it is known: the publisher of the sample waited for,
        /// the (first) role whose hello or status is missing.
        peer: Option<Role>,
    },
    /// A peer reported `Failed`.
    #[error("the {role} reported failure (error code {code})")]
    PeerFailed {
        /// The peer.
        role: Role,
        /// Its `Status::error`.
        code: u32,
    },
    /// A peer's status stopped arriving.
    #[error("the {role} has been silent for {silent_for:?} (no status heartbeat)")]
    PeerSilent {
        /// The peer.
        role: Role,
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
    /// SIGINT or SIGTERM was received, or [`crate::termination::request_termination`]
    /// called.
    #[error("termination requested (SIGINT/SIGTERM)")]
    Terminated,
}

/// `plant`, or `process with role code 9` for an unknown code.
fn peer_name(role: Option<Role>, code: u32) -> String {
    match role {
        Some(r) => r.to_string(),
        None => format!("process with role code {code}"),
    }
}

impl BridgeError {
    pub(crate) fn ipc(op: &'static str, service: &str, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        BridgeError::Ipc { op, service: service.to_string(), source: Box::new(source) }
    }

    /// The peer this error is about, if any: the role of [`BridgeError::PeerFailed`],
    /// [`BridgeError::PeerSilent`], [`BridgeError::ProtocolMismatch`] (a known role), and
    /// the `peer` of [`BridgeError::Timeout`].
    pub fn peer(&self) -> Option<Role> {
        match self {
            BridgeError::PeerFailed { role, .. } | BridgeError::PeerSilent { role, .. } => Some(*role),
            BridgeError::ProtocolMismatch { role, .. } => *role,
            BridgeError::Timeout { peer, .. } => *peer,
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wire_error_passes_through_unchanged() {
        let wire = || WireError::Record { what: "write run.mcap".into(), source: "disk full".into() };
        let bridge = BridgeError::from(wire());
        assert_eq!(bridge.to_string(), wire().to_string());
        let source = std::error::Error::source(&bridge).map(ToString::to_string);
        assert_eq!(source.as_deref(), Some("disk full"));
        assert_eq!(bridge.peer(), None);
    }
}
