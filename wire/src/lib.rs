//! The rCDPR wire contract, without a transport: what the processes of a run exchange and
//! how it is named, paced and recorded.
//!
//! - [`samples`]: every sample type that crosses a process boundary (`#[repr(C)]`,
//!   `ZeroCopySend`, versioned type names), with the [`Header`] each starts with and
//!   [`PROTOCOL_VERSION`];
//! - [`wire`]: the [`Message`] trait, one field list per type, and from it the byte
//!   encoding, the ROS 2 message definitions and CDR messages of the recording, and the
//!   layout tables of `bridge/README.md`;
//! - [`services`]: run ids, service names `rcdpr/<run>/…`, topics, quality of service
//!   ([`Delivery`]), as plain data;
//! - [`clock`]: lockstep and realtime pacing (optionally busy-waiting the last µs), loop
//!   statistics;
//! - [`mcap`] (feature `mcap`, on by default): MCAP writer (CDR messages with ROS 2 message
//!   definitions), every service of the contract including hello and the status of every
//!   role;
//! - [`WireError`]: what the above can fail with.
//!
//! What it does not own: the iceoryx2 transport (nodes, publishers, subscribers, waiters,
//! the handshake, termination) and the real-time thread settings are `rcdpr-bridge`'s, which
//! re-exports this crate's paths. This crate depends on iceoryx2 only for the
//! `ZeroCopySend` marker trait and its derive (`iceoryx2-bb-elementary-traits`,
//! `iceoryx2-bb-derive-macros`), not on its runtime. It knows nothing of the plant,
//! estimator or controller either: the run-time core (`rcdpr-core`, its `stage` module)
//! converts between these samples and the math crates' types.

pub mod clock;
mod error;
mod field;
mod header;
#[cfg(feature = "mcap")]
pub mod mcap;
pub mod samples;
pub mod services;
pub mod wire;

pub use clock::{Clock, LoopStats, RealtimeClock, Tick, TimingSummary, Wait, mono_now_ns, wall_now_ns};
pub use error::WireError;
pub use header::PROTOCOL_VERSION;
#[cfg(feature = "mcap")]
pub use mcap::{ChunkCompression, McapWriter, RecordOptions};
pub use samples::{Command, Estimate, Header, Hello, Measurement, Plan, Role, RunState, Status, Truth};
pub use services::{Delivery, RunId, Topic, TopicKind};
pub use wire::Message;
