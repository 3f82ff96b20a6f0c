//! iceoryx2 transport: a [`Node`] per process, typed [`Publisher`]s that send zero-copy and
//! notify, [`Subscriber`]s that drain into a fixed-capacity queue, and a [`Waiter`] on an
//! epoll instance over the iceoryx2 event listeners for event-driven wake-ups with a timeout
//! (what iceoryx2's `WaitSet` does, with the listeners kept registered between waits). A
//! [`ChildWatch`] (a pidfd) lets the same wait end when a child process exits.
//!
//! Signals: a [`Node`] created with [`Signals::Handle`] (the default) installs iceoryx2's
//! SIGINT/SIGTERM handler at once, so those signals no longer kill the process: they set a
//! flag that [`Node::termination_requested`] and [`Waiter::wait`] report, and the role shuts
//! down cleanly (status `Failed`/`TERMINATED`, recorder finishes its file). The request is
//! latched process-wide in [`crate::termination`], so it is reported to every later check,
//! not just the first.
//!
//! One concept a module, each using only those listed before it: `child` ([`ChildWatch`]),
//! `waiter` ([`Waiter`], [`WakeSource`], [`WakeHandle`], [`WakeReason`]), `pubsub`
//! ([`Publisher`], [`Subscriber`], [`SubscriberStats`]), `node` ([`Node`], [`PeerState`],
//! [`Signals`]). Everything is re-exported here, under the paths it had before the split.

mod child;
mod node;
mod pubsub;
mod waiter;

pub use child::ChildWatch;
pub use node::{Node, PeerState, Signals, quiet_iceoryx2_logs};
pub use pubsub::{Publisher, Subscriber, SubscriberStats};
pub use waiter::{Waiter, WakeHandle, WakeReason, WakeSource};
