//! The rCDPR iceoryx2 transport, handshake, termination and real-time settings, over the
//! wire contract of `rcdpr-wire`.
//!
//! - [`transport`]: [`Node`], [`Publisher`], [`Subscriber`], [`Waiter`], [`ChildWatch`];
//! - [`ports`]: the run-time core's `Inbox`/`Outbox` over iceoryx2 (what a role of `rcdpr
//!   launch` drives its stage through), its failures as the core's typed error;
//! - [`control`]: hello handshake with version check, status reporting, peer watching;
//! - [`rt`]: real-time thread settings (`SCHED_FIFO` when permitted, locked memory) and
//!   what a thread actually runs with;
//! - [`termination`]: the process-wide, sticky SIGINT/SIGTERM (or self-requested) stop flag;
//! - [`BridgeError`]: what the transport can fail with (a [`WireError`] passes through it
//!   unchanged).
//!
//! The contract itself — [`samples`], [`wire`], [`services`], [`clock`], [`mcap`] and
//! [`PROTOCOL_VERSION`] — is `rcdpr-wire`'s, re-exported here under the paths it had when it
//! lived in this crate, so `rcdpr_bridge::samples::…`, `rcdpr_bridge::Measurement` and the
//! like keep naming the same items.
//!
//! This crate knows nothing of the plant, estimator or controller: the core converts
//! between these samples and the math crates' types.

pub mod control;
mod error;
pub mod ports;
pub mod rt;
pub mod termination;
pub mod transport;

pub use control::{Handshake, PeerMonitor, StatusReporter, check_hello};
pub use error::BridgeError;
pub use rcdpr_wire::{
    ChunkCompression, Clock, Command, Delivery, Estimate, Header, Hello, LoopStats, McapWriter, Measurement, Message,
    PROTOCOL_VERSION, Plan, RealtimeClock, RecordOptions, Role, RunId, RunState, Status, Tick, TimingSummary, Topic,
    TopicKind, Truth, Wait, WireError, mono_now_ns, wall_now_ns,
};
pub use rcdpr_wire::{clock, mcap, samples, services, wire};
pub use termination::{request_termination, termination_requested};
pub use transport::{
    ChildWatch, Node, PeerState, Publisher, Signals, Subscriber, Waiter, WakeHandle, WakeReason, WakeSource,
};
