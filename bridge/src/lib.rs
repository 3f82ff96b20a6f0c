//! The rCDPR wire contract, its iceoryx2 transport, clocks and recording.
//!
//! - [`samples`]: every sample type that crosses a process boundary (`#[repr(C)]`,
//!   `ZeroCopySend`, versioned type names) and [`PROTOCOL_VERSION`];
//! - [`wire`]: one field list per type, and from it the byte encoding, the ROS 2 message
//!   definitions and CDR messages of the recording, and the layout tables of
//!   `bridge/README.md`;
//! - [`services`]: run ids, service names `rcdpr/<run>/…`, quality of service;
//! - [`transport`]: [`Node`], [`Publisher`], [`Subscriber`], [`Waiter`], [`ChildWatch`];
//! - [`control`]: hello handshake with version check, status reporting, peer watching;
//! - [`clock`]: lockstep and realtime pacing (optionally busy-waiting the last µs), loop
//!   statistics;
//! - [`rt`]: real-time thread settings (`SCHED_FIFO` when permitted, locked memory) and
//!   what a thread actually runs with;
//! - [`termination`]: the process-wide, sticky SIGINT/SIGTERM (or self-requested) stop flag;
//! - [`mcap`]: MCAP writer (CDR messages with ROS 2 message definitions), every service of
//!   the contract including hello and the status of every role.
//!
//! This crate knows nothing of the plant, estimator or controller: the root package
//! converts between these samples and the math crates' types.

pub mod clock;
pub mod control;
mod error;
pub mod mcap;
pub mod rt;
pub mod samples;
pub mod services;
pub mod termination;
pub mod transport;
pub mod wire;

pub use crate::mcap::{ChunkCompression, McapWriter, RecordOptions};
pub use clock::{Clock, LoopStats, RealtimeClock, Tick, TimingSummary, Wait, mono_now_ns, wall_now_ns};
pub use control::{Handshake, PeerMonitor, StatusReporter, check_hello};
pub use error::BridgeError;
pub use samples::{Command, Estimate, Header, Hello, Measurement, Plan, Role, RunState, Status, Truth};
pub use services::{Delivery, RunId, Topic, TopicKind};
pub use termination::{request_termination, termination_requested};
pub use transport::{
    ChildWatch, Node, PeerState, Publisher, Signals, Subscriber, Waiter, WakeHandle, WakeReason, WakeSource,
};
pub use wire::Message;

/// The protocol version of this contract. Bump it on any change to a sample layout, a
/// service name or QoS, or the handshake; the non-frozen type names end in `::v<version>`
/// (a test checks), so processes of different versions cannot exchange data samples, and
/// the hello check refuses them by name.
///
/// Version 2: `Status` gained `t0_mono_ns` (the realtime start on `CLOCK_MONOTONIC`,
/// 56 → 64 bytes); realtime pacing moved from `CLOCK_REALTIME` to `CLOCK_MONOTONIC`.
/// Version 3: every field of every data sample is finite (consumers reject NaN/∞); the
/// command's "no carrot" moved from a NaN carrot to a bit of `Command::flags` (was `_pad`),
/// which also marks a safe hold; status error codes `10 + role` name the publisher of bad
/// samples.
pub const PROTOCOL_VERSION: u32 = 3;
