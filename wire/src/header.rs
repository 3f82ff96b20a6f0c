//! The header every sample starts with, and the protocol version it carries.
//!
//! [`Header`] is **frozen**: its layout never changes between protocol versions, so any peer
//! can read `protocol` at byte offset 24 of any sample and a mismatch can be reported by
//! name ([`PROTOCOL_VERSION`]).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::field::{Field, SCALAR, u32s, u64s};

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

/// The header every sample starts with (32 bytes). **Frozen**: its layout never changes
/// between protocol versions, so any peer can read `protocol` at byte offset 24.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::Header")]
pub struct Header {
    /// Sequence number per publisher, starting at 0 and incremented by one per sample sent.
    pub seq: u64,
    /// Simulated time the sample is valid for, ns since the start of the run.
    pub t_sim_ns: u64,
    /// Wall-clock send time, ns since the UNIX epoch (`CLOCK_REALTIME`).
    pub t_wall_send_ns: u64,
    /// The sender's [`crate::PROTOCOL_VERSION`].
    pub protocol: u32,
    /// The sender's role code ([`Role::code`](crate::samples::Role::code)).
    pub source: u32,
}

impl Header {
    /// Calls `f` on the header's five fields, in declaration order (every
    /// [`Message::visit`](crate::wire::Message::visit) starts with them).
    pub(crate) fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        f(&u64s("seq", SCALAR, "", core::slice::from_ref(&self.seq)));
        f(&u64s("t_sim_ns", SCALAR, "ns", core::slice::from_ref(&self.t_sim_ns)));
        f(&u64s("t_wall_send_ns", SCALAR, "ns since UNIX epoch", core::slice::from_ref(&self.t_wall_send_ns)));
        f(&u32s("protocol", SCALAR, "", core::slice::from_ref(&self.protocol)));
        f(&u32s("source", SCALAR, "role code", core::slice::from_ref(&self.source)));
    }
}
