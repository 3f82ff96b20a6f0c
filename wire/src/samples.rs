//! The wire contract: every sample that crosses a process boundary, defined once.
//!
//! Every type is `#[repr(C)]`, built from `u64`, `u32` and `f64` (and fixed-size arrays of
//! them) only, and laid out **without implicit padding** (explicit `_pad` fields where the
//! alignment needs them, always zero), so its in-memory bytes on a little-endian machine are
//! exactly its documented byte layout (`bridge/README.md`, pinned by `tests/layout.rs`).
//!
//! Every sample starts with a [`Header`]. Times are integer nanoseconds:
//! - `t_sim_ns`: the simulated time the sample is valid for, since the start of the run
//!   (t = 0). Integer so lockstep comparisons ("stamped ≤ t") are exact: the 1 kHz tick k is
//!   `k · 1_000_000` ns, the 50 Hz tick n is `n · 20_000_000` ns.
//! - `t_wall_send_ns`: wall-clock time of sending, ns since the UNIX epoch (`CLOCK_REALTIME`,
//!   shared by all processes of the machine); used for latency statistics only, never for
//!   control decisions (realtime pacing runs on `CLOCK_MONOTONIC`, see [`Status::t0_mono_ns`]).
//!
//! Vectors follow the plant crate's conventions: end-effector state `[x, y, φ, ẋ, ẏ, φ̇]`
//! (m, rad, m/s, rad/s), joints `q = [l_s(A,B,C,D), l_c(A,B,C,D)]` (m), cables in the order
//! A, B, C, D, modes 1..=7 at indices 0..=6. Conversions to the math crates' types live in
//! the run-time core (`rcdpr-core`).
//!
//! The type names (`#[type_name]`) carry the protocol version, so a process built for
//! another version cannot even open a data service ([`crate::PROTOCOL_VERSION`]); only
//! [`Header`] and [`Hello`] are frozen across versions, so that the hello service can always
//! be opened and a mismatch reported by name.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use crate::field::{Field, SCALAR, f64s, finite, finite_or_absent, u32s, u64s};
pub use crate::header::Header;
use crate::wire::Message;

/// Number of cables (A, B, C, D).
pub const N_CABLES: usize = 4;
/// Dimension of the end-effector state `[x, y, φ, ẋ, ẏ, φ̇]`.
pub const N_STATES: usize = 6;
/// Number of working modes (1 = no failure … 7 = B+D failed).
pub const N_MODES: usize = 7;
/// Number of joints `q = [l_s, l_c]`.
pub const N_JOINTS: usize = 8;

/// The roles of a run, with their wire codes (`Header::source`, `Hello::role`, `Status::role`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// The simulated robot: publishes `Measurement`, `Truth`; consumes `Command`. Code 1.
    Plant,
    /// The IMM estimator: publishes `Estimate`; consumes `Measurement`. Code 2.
    Estimator,
    /// LQR + feedforward controller: publishes `Command`, `Plan`; consumes `Estimate`. Code 3.
    Controller,
    /// Writes every sample to MCAP; consumes everything, publishes only `Status`. Code 4.
    Recorder,
    /// Starts, watches and tears down the others; publishes only `Hello`/`Status`. Code 5.
    Launcher,
}

impl Role {
    /// All roles, in code order.
    pub const ALL: [Role; 5] = [Role::Plant, Role::Estimator, Role::Controller, Role::Recorder, Role::Launcher];

    /// The wire code (1..=5).
    pub fn code(self) -> u32 {
        match self {
            Role::Plant => 1,
            Role::Estimator => 2,
            Role::Controller => 3,
            Role::Recorder => 4,
            Role::Launcher => 5,
        }
    }
    /// The role with wire code `code`.
    pub fn from_code(code: u32) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.code() == code)
    }
    /// Lower-case name, as used in service names and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Estimator => "estimator",
            Role::Controller => "controller",
            Role::Recorder => "recorder",
            Role::Launcher => "launcher",
        }
    }
    /// The role named `name` (as in [`Role::name`]).
    pub fn from_name(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == name)
    }
}

impl core::fmt::Display for Role {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Plant → estimator, every plant tick (1 kHz): what the sensors report (§3.3).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::plant::Measurement::v3")]
pub struct Measurement {
    /// Header; `t_sim_ns` = the plant tick the measurement is taken at.
    pub header: Header,
    /// Measured pose `ỹ = [x, y, φ] + v` (m, m, rad).
    pub pose: [f64; 3],
    /// Measured joints `q̃' = [l_s(A..D), l_c(A..D)]` (m).
    pub joints: [f64; N_JOINTS],
}

/// Plant → recorder, every plant tick (1 kHz): ground truth, never seen by the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::plant::Truth::v3")]
pub struct Truth {
    /// Header; `t_sim_ns` = the plant tick.
    pub header: Header,
    /// True end-effector state `[x, y, φ, ẋ, ẏ, φ̇]`.
    pub state: [f64; N_STATES],
    /// Realized joints `q' = [l'_s(A..D), l'_c(A..D)]` (m).
    pub joints: [f64; N_JOINTS],
    /// Slider velocities `l̇'_s` (m/s).
    pub slider_vel: [f64; N_CABLES],
    /// Cable tensions (N).
    pub tension: [f64; N_CABLES],
    /// Cable stiffness `k_i` (N/m).
    pub stiffness: [f64; N_CABLES],
    /// Failure factor per cable (1 intact, 0 failed, in between while a failure ramps).
    pub health: [f64; N_CABLES],
}

/// Estimator → controller, every estimator tick (1 kHz): the IMM output.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::estimator::Estimate::v3")]
pub struct Estimate {
    /// Header; `t_sim_ns` = the tick of the measurement this estimate has incorporated.
    pub header: Header,
    /// Combined state estimate `x̂` `[x, y, φ, ẋ, ẏ, φ̇]`.
    pub x: [f64; N_STATES],
    /// Combined covariance `P`, 6×6 row-major (`P[i][j]` at index `6 i + j`).
    pub p: [f64; N_STATES * N_STATES],
    /// Mode probabilities `μ_j`, modes 1..=7 at indices 0..=6; sum to 1.
    pub weights: [f64; N_MODES],
    /// Per-mode state estimates `x̂_j`, `mode_x[j]` for mode `j + 1`.
    pub mode_x: [[f64; N_STATES]; N_MODES],
    /// The most probable mode, as the mode number 1..=7.
    pub most_probable: u32,
    /// Padding to 8-byte alignment; always 0.
    pub _pad: u32,
}

impl Default for Estimate {
    fn default() -> Self {
        Self {
            header: Header::default(),
            x: [0.0; N_STATES],
            p: [0.0; N_STATES * N_STATES],
            weights: [0.0; N_MODES],
            mode_x: [[0.0; N_STATES]; N_MODES],
            most_probable: 0,
            _pad: 0,
        }
    }
}

/// Controller → plant, every LQR tick (50 Hz): the joint command and its diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::controller::Command::v3")]
pub struct Command {
    /// Header; `t_sim_ns` = the LQR tick the command was computed for (from the estimate
    /// stamped at that tick); valid from that tick until the next command.
    pub header: Header,
    /// The mixed joint command `q = [l_s(A..D), l_c(A..D)]` (m), held by the plant.
    pub q: [f64; N_JOINTS],
    /// Desired end-effector velocity `[ẋ, ẏ]` (m/s).
    pub v_des: [f64; 2],
    /// The carrot (look-ahead) target `[x, y]` on the path (m); `[0, 0]` when there is
    /// none (see [`Command::flags`]): every field of every sample is finite.
    pub carrot: [f64; 2],
    /// 1 once the last waypoint is reached, else 0.
    pub path_done: u32,
    /// Bit flags ([`command_flags`]); the other bits 0. (Protocol 2: `_pad`, always 0, and
    /// a NaN carrot for "no carrot".)
    pub flags: u32,
}

/// The bits of [`Command::flags`].
pub mod command_flags {
    /// `carrot` holds a target (else there is none and `carrot` is `[0, 0]`).
    pub const CARROT: u32 = 1;
    /// A safe hold: the controller has had no fresh estimate for too long (realtime) and
    /// holds the last commanded joints, sliders stopped, `v_des` zero.
    pub const HOLD: u32 = 2;
}

impl Command {
    /// The carrot, if the command has one.
    pub fn carrot(&self) -> Option<[f64; 2]> {
        (self.flags & command_flags::CARROT != 0).then_some(self.carrot)
    }
}

/// Controller → recorder, every feedforward tick (2 Hz): the per-mode operating points.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::controller::Plan::v3")]
pub struct Plan {
    /// Header; `t_sim_ns` = the feedforward tick.
    pub header: Header,
    /// Per-mode operating state `x0_n`, `x0[j]` for mode `j + 1`.
    pub x0: [[f64; N_STATES]; N_MODES],
    /// Per-mode feedforward joints `q0_n = [l_s, l_c]` (m).
    pub q0: [[f64; N_JOINTS]; N_MODES],
    /// Per-mode wrench quality κ (eq. 18) at the operating point.
    pub kappa: [f64; N_MODES],
    /// Per-mode manipulability λ = σ_min/σ_max of the translational part (eq. 17).
    pub lambda: [f64; N_MODES],
    /// Per-mode validity: 1 if the mode's feedforward solved, 0 if not.
    pub valid: [u32; N_MODES],
    /// Padding to 8-byte alignment; always 0.
    pub _pad: u32,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            header: Header::default(),
            x0: [[0.0; N_STATES]; N_MODES],
            q0: [[0.0; N_JOINTS]; N_MODES],
            kappa: [0.0; N_MODES],
            lambda: [0.0; N_MODES],
            valid: [0; N_MODES],
            _pad: 0,
        }
    }
}

/// `Hello::magic`: ASCII "RCDPRHEL" read as a little-endian u64.
pub const HELLO_MAGIC: u64 = u64::from_le_bytes(*b"RCDPRHEL");

/// Any process → `control/hello`, once at start-up: who it is and which protocol it speaks.
/// **Frozen** like [`Header`] (type name without a version), so processes of different
/// versions can always exchange it and refuse each other with a clear message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::control::Hello")]
pub struct Hello {
    /// Header; `protocol` is the sender's protocol version, `source` its role code,
    /// `t_sim_ns` = 0.
    pub header: Header,
    /// [`HELLO_MAGIC`].
    pub magic: u64,
    /// The sender's role code ([`Role::code`]).
    pub role: u32,
    /// The sender's process id.
    pub pid: u32,
}

/// The life-cycle states of a process, with their wire codes (`Status::state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunState {
    /// Creating its ports, not yet ready. Code 1.
    Starting,
    /// All its publishers and subscribers exist; waiting for `Running`. Code 2.
    Ready,
    /// Stepping. Code 3.
    Running,
    /// Finished normally (reached the end of the scenario). Code 4.
    Done,
    /// Stopped on an error; `Status::error` says which. Code 5.
    Failed,
}

impl RunState {
    /// The wire code (1..=5).
    pub fn code(self) -> u32 {
        match self {
            RunState::Starting => 1,
            RunState::Ready => 2,
            RunState::Running => 3,
            RunState::Done => 4,
            RunState::Failed => 5,
        }
    }
    /// The state with wire code `code`.
    pub fn from_code(code: u32) -> Option<RunState> {
        [RunState::Starting, RunState::Ready, RunState::Running, RunState::Done, RunState::Failed]
            .into_iter()
            .find(|s| s.code() == code)
    }
}

/// Error codes in `Status::error` (0 = none). Roles may define more from 100 up.
pub mod error_code {
    /// No error.
    pub const NONE: u32 = 0;
    /// A peer announced a different protocol version.
    pub const PROTOCOL_MISMATCH: u32 = 1;
    /// A peer stopped sending (timeout waiting for its samples).
    pub const PEER_TIMEOUT: u32 = 2;
    /// The transport failed (iceoryx2 error).
    pub const TRANSPORT: u32 = 3;
    /// The stage itself failed (numerical failure, bad configuration …).
    pub const STAGE: u32 = 4;
    /// Stopped by SIGINT/SIGTERM.
    pub const TERMINATED: u32 = 5;
    /// Kept receiving bad samples (rejected by the consumer's checks) from the role
    /// `error − BAD_SAMPLES_FROM` (11 plant, 12 estimator, 13 controller). Protocol 3.
    pub const BAD_SAMPLES_FROM: u32 = 10;
    /// The publisher named by a [`BAD_SAMPLES_FROM`] code.
    pub fn bad_samples_from(code: u32) -> Option<super::Role> {
        code.checked_sub(BAD_SAMPLES_FROM).filter(|c| (1..=5).contains(c)).and_then(super::Role::from_code)
    }
}

/// Any process → `<role>/status`, on every state change and as a heartbeat (period chosen by
/// the launcher, e.g. 100 ms wall): the handshake and hung-peer detection.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rcdpr::control::Status::v3")]
pub struct Status {
    /// Header; `t_sim_ns` = the last tick the process completed.
    pub header: Header,
    /// Number of ticks completed so far.
    pub ticks: u64,
    /// The sender's role code ([`Role::code`]).
    pub role: u32,
    /// The sender's process id.
    pub pid: u32,
    /// [`RunState::code`].
    pub state: u32,
    /// An [`error_code`], 0 unless `state` is `Failed`.
    pub error: u32,
    /// The shared start of a realtime run: sim time 0 is due at this `CLOCK_MONOTONIC`
    /// time, ns (Linux shares that clock across processes). Set by the launcher from its
    /// `Running` status on; 0 in lockstep runs, before `Running`, and in every other role's
    /// status. Added in protocol version 2.
    pub t0_mono_ns: u64,
}

impl Status {
    /// The decoded [`RunState`] (`None` for an unknown code).
    pub fn run_state(&self) -> Option<RunState> {
        RunState::from_code(self.state)
    }
    /// The decoded sender role (`None` for an unknown code).
    pub fn sender(&self) -> Option<Role> {
        Role::from_code(self.role)
    }
}

impl Message for Measurement {
    const TYPE_NAME: &'static str = "rcdpr::plant::Measurement::v3";
    const DOC: &'static str = "Plant to estimator, 1 kHz: measured pose and joints.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    #[inline]
    fn all_finite(&self) -> bool {
        finite(&self.pose) & finite(&self.joints)
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&f64s("pose", &[3], "m, m, rad", &self.pose));
        f(&f64s("joints", &[N_JOINTS], "m: ls A..D, lc A..D", &self.joints));
    }
}

impl Message for Truth {
    const TYPE_NAME: &'static str = "rcdpr::plant::Truth::v3";
    const DOC: &'static str = "Plant to recorder, 1 kHz: ground truth.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    #[inline]
    fn all_finite(&self) -> bool {
        // A plant that does not provide a group (an FMU without tension outputs) sends it
        // all NaN: absent, not bad. The pose is always required.
        finite(&self.state[..3])
            & finite_or_absent(&self.state[3..])
            & finite_or_absent(&self.joints)
            & finite_or_absent(&self.slider_vel)
            & finite_or_absent(&self.tension)
            & finite_or_absent(&self.stiffness)
            & finite_or_absent(&self.health)
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&f64s("state", &[N_STATES], "m, m, rad, m/s, m/s, rad/s", &self.state));
        f(&f64s("joints", &[N_JOINTS], "m: ls A..D, lc A..D", &self.joints));
        f(&f64s("slider_vel", &[N_CABLES], "m/s", &self.slider_vel));
        f(&f64s("tension", &[N_CABLES], "N", &self.tension));
        f(&f64s("stiffness", &[N_CABLES], "N/m", &self.stiffness));
        f(&f64s("health", &[N_CABLES], "1 intact, 0 failed", &self.health));
    }
}

impl Message for Estimate {
    const TYPE_NAME: &'static str = "rcdpr::estimator::Estimate::v3";
    const DOC: &'static str = "Estimator to controller, 1 kHz: IMM state, covariance and mode probabilities.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    #[inline]
    fn all_finite(&self) -> bool {
        finite(&self.x) & finite(&self.p) & finite(&self.weights) & finite(self.mode_x.as_flattened())
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&f64s("x", &[N_STATES], "m, m, rad, m/s, m/s, rad/s", &self.x));
        f(&f64s("p", &[N_STATES, N_STATES], "row-major 6x6", &self.p));
        f(&f64s("weights", &[N_MODES], "probability, modes 1..7", &self.weights));
        f(&f64s("mode_x", &[N_MODES, N_STATES], "per mode 1..7", self.mode_x.as_flattened()));
        f(&u32s("most_probable", SCALAR, "mode number 1..7", core::slice::from_ref(&self.most_probable)));
        f(&u32s("_pad", SCALAR, "always 0", core::slice::from_ref(&self._pad)));
    }
}

impl Message for Command {
    const TYPE_NAME: &'static str = "rcdpr::controller::Command::v3";
    const DOC: &'static str = "Controller to plant, 50 Hz: mixed joint command and diagnostics.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    #[inline]
    fn all_finite(&self) -> bool {
        finite(&self.q) & finite(&self.v_des) & finite(&self.carrot)
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&f64s("q", &[N_JOINTS], "m: ls A..D, lc A..D", &self.q));
        f(&f64s("v_des", &[2], "m/s", &self.v_des));
        f(&f64s("carrot", &[2], "m", &self.carrot));
        f(&u32s("path_done", SCALAR, "0 or 1", core::slice::from_ref(&self.path_done)));
        f(&u32s("flags", SCALAR, "bit 0: carrot valid, bit 1: safe hold", core::slice::from_ref(&self.flags)));
    }
}

impl Message for Plan {
    const TYPE_NAME: &'static str = "rcdpr::controller::Plan::v3";
    const DOC: &'static str = "Controller to recorder, 2 Hz: per-mode feedforward operating points.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    #[inline]
    fn all_finite(&self) -> bool {
        finite(self.x0.as_flattened()) & finite(self.q0.as_flattened()) & finite(&self.kappa) & finite(&self.lambda)
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&f64s("x0", &[N_MODES, N_STATES], "per mode 1..7", self.x0.as_flattened()));
        f(&f64s("q0", &[N_MODES, N_JOINTS], "m, per mode 1..7", self.q0.as_flattened()));
        f(&f64s("kappa", &[N_MODES], "", &self.kappa));
        f(&f64s("lambda", &[N_MODES], "", &self.lambda));
        f(&u32s("valid", &[N_MODES], "0 or 1", &self.valid));
        f(&u32s("_pad", SCALAR, "always 0", core::slice::from_ref(&self._pad)));
    }
}

impl Message for Hello {
    const TYPE_NAME: &'static str = "rcdpr::control::Hello";
    const DOC: &'static str = "Any process, once at start-up: role, protocol version, pid (frozen layout).";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&u64s("magic", SCALAR, "\"RCDPRHEL\" little-endian", core::slice::from_ref(&self.magic)));
        f(&u32s("role", SCALAR, "role code", core::slice::from_ref(&self.role)));
        f(&u32s("pid", SCALAR, "", core::slice::from_ref(&self.pid)));
    }
}

impl Message for Status {
    const TYPE_NAME: &'static str = "rcdpr::control::Status::v3";
    const DOC: &'static str = "Any process, on state change and as heartbeat: life-cycle state.";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn visit(&self, f: &mut dyn FnMut(&Field<'_>)) {
        self.header.visit(f);
        f(&u64s("ticks", SCALAR, "", core::slice::from_ref(&self.ticks)));
        f(&u32s("role", SCALAR, "role code", core::slice::from_ref(&self.role)));
        f(&u32s("pid", SCALAR, "", core::slice::from_ref(&self.pid)));
        f(&u32s("state", SCALAR, "1 starting 2 ready 3 running 4 done 5 failed", core::slice::from_ref(&self.state)));
        f(&u32s("error", SCALAR, "error code", core::slice::from_ref(&self.error)));
        f(&u64s(
            "t0_mono_ns",
            SCALAR,
            "ns, CLOCK_MONOTONIC: realtime start (launcher, from Running), else 0",
            core::slice::from_ref(&self.t0_mono_ns),
        ));
    }
}
