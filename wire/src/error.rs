//! The one error type of the wire contract: what validating a run id, building a clock and
//! writing a recording can fail with. Transport errors are the bridge's (`rcdpr_bridge::BridgeError`,
//! which wraps this type unchanged).
//!
//! A failed system or library call carries the underlying error as its
//! [`std::error::Error::source`], so `anyhow`'s `{:#}` prints the chain.

/// The underlying error of a failed operation.
pub type Source = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Everything that can go wrong in the wire crate.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// A run id with characters outside `[A-Za-z0-9_-]`, empty, or longer than 64.
    #[error("invalid run id {0:?}: use 1 to 64 characters from A-Z a-z 0-9 - _")]
    InvalidRunId(String),
    /// A bad clock or statistics parameter.
    #[error("invalid clock parameter: {0}")]
    InvalidClock(String),
    /// Writing the MCAP recording failed (feature `mcap`).
    #[error("recording: {what}")]
    Record {
        /// What failed (e.g. `create /tmp/out/run.mcap`, `write message`).
        what: String,
        /// The I/O or MCAP error.
        #[source]
        source: Source,
    },
}
