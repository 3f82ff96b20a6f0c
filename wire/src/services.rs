//! Service names and quality of service: every service lives under `rcdpr/<run>/…`, so two
//! runs on one machine never see each other.
//!
//! Each publish-subscribe service has a paired **event** service of the same name (iceoryx2
//! tells services apart by name *and* messaging pattern); the publisher notifies it after
//! every sample, so consumers sleep on its listener (an iceoryx2 `WaitSet`, or epoll on the
//! listener's descriptor as `rcdpr_bridge::Waiter` does) instead of polling.
//!
//! Plain data only: names, topics and QoS are described here; `rcdpr-bridge` opens the
//! iceoryx2 services they describe.

use core::marker::PhantomData;

use crate::error::WireError;
use crate::samples::{Command, Estimate, Hello, Measurement, Plan, Role, Status, Truth};
use crate::wire::Message;

/// Longest accepted run id (the service names stay far below iceoryx2's 255-byte limit).
pub const MAX_RUN_ID_LEN: usize = 64;

/// A validated run id: 1..=64 characters from `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Validates `id`.
    pub fn new(id: &str) -> Result<RunId, WireError> {
        let ok_char = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
        if id.is_empty() || id.len() > MAX_RUN_ID_LEN || !id.chars().all(ok_char) {
            return Err(WireError::InvalidRunId(id.to_string()));
        }
        Ok(RunId(id.to_string()))
    }
    /// A fresh id, unique on this machine: `r<pid>-<ns since epoch, hex>`.
    pub fn fresh() -> RunId {
        RunId(format!("r{}-{:x}", std::process::id(), crate::clock::wall_now_ns()))
    }
    /// The id as a string.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl core::fmt::Display for RunId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The service names of a run, as functions of the run id.
pub mod names {
    use super::RunId;
    use crate::samples::Role;

    /// `rcdpr/<run>/plant/measurement`
    pub fn measurement(run: &RunId) -> String {
        format!("rcdpr/{run}/plant/measurement")
    }
    /// `rcdpr/<run>/plant/truth`
    pub fn truth(run: &RunId) -> String {
        format!("rcdpr/{run}/plant/truth")
    }
    /// `rcdpr/<run>/estimator/estimate`
    pub fn estimate(run: &RunId) -> String {
        format!("rcdpr/{run}/estimator/estimate")
    }
    /// `rcdpr/<run>/controller/command`
    pub fn command(run: &RunId) -> String {
        format!("rcdpr/{run}/controller/command")
    }
    /// `rcdpr/<run>/controller/plan`
    pub fn plan(run: &RunId) -> String {
        format!("rcdpr/{run}/controller/plan")
    }
    /// `rcdpr/<run>/control/hello`
    pub fn hello(run: &RunId) -> String {
        format!("rcdpr/{run}/control/hello")
    }
    /// `rcdpr/<run>/<role>/status`
    pub fn status(run: &RunId, role: Role) -> String {
        format!("rcdpr/{run}/{}/status", role.name())
    }
    /// The iceoryx2 node name of `role` in the run: `rcdpr/<run>/<role>`.
    pub fn node(run: &RunId, role: Role) -> String {
        format!("rcdpr/{run}/{}", role.name())
    }
}

/// How a data service treats a subscriber whose buffer is full. Part of the service's QoS:
/// every process of a run must use the same (opening with the other fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// No sample is ever lost: the publisher waits (iceoryx2 adaptive wait) until the slowest
    /// subscriber has room. For lockstep, where a lost sample would break determinism.
    Lossless,
    /// The oldest unread sample is overwritten (iceoryx2 safe overflow); a publisher never
    /// waits. For realtime, where a slow consumer must not stall the producer.
    LatestWins,
}

/// The quality of service of one service (publish-subscribe and its paired event).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples each subscriber can hold before the [`Delivery`] rule applies.
    pub buffer: usize,
    /// Samples a late subscriber receives on connecting (per publisher).
    pub history: usize,
    /// Publishers at the same time (≥ 2 where a replacement process may appear).
    pub max_publishers: usize,
    /// Subscribers at the same time (the consumer, the recorder, spares for monitors).
    pub max_subscribers: usize,
    /// Whether the data service overflows (`false` only for [`Delivery::Lossless`] data).
    pub safe_overflow: bool,
}

/// Which service a [`Topic`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TopicKind {
    /// `plant/measurement`, [`Measurement`], 1 kHz.
    Measurement,
    /// `plant/truth`, [`Truth`], 1 kHz.
    Truth,
    /// `estimator/estimate`, [`Estimate`], 1 kHz.
    Estimate,
    /// `controller/command`, [`Command`], 50 Hz.
    Command,
    /// `controller/plan`, [`Plan`], 2 Hz.
    Plan,
    /// `control/hello`, [`Hello`], once per process.
    Hello,
    /// `<role>/status`, [`Status`], on change and as heartbeat.
    Status(Role),
}

/// A typed service of the contract: the payload type is fixed by the topic, so a publisher
/// or subscriber of the wrong type cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic<T: Message> {
    kind: TopicKind,
    _payload: PhantomData<T>,
}

const fn topic<T: Message>(kind: TopicKind) -> Topic<T> {
    Topic { kind, _payload: PhantomData }
}

/// `plant/measurement`.
pub const MEASUREMENT: Topic<Measurement> = topic(TopicKind::Measurement);
/// `plant/truth`.
pub const TRUTH: Topic<Truth> = topic(TopicKind::Truth);
/// `estimator/estimate`.
pub const ESTIMATE: Topic<Estimate> = topic(TopicKind::Estimate);
/// `controller/command`.
pub const COMMAND: Topic<Command> = topic(TopicKind::Command);
/// `controller/plan`.
pub const PLAN: Topic<Plan> = topic(TopicKind::Plan);
/// `control/hello`.
pub const HELLO: Topic<Hello> = topic(TopicKind::Hello);
/// `<role>/status`.
pub const fn status(role: Role) -> Topic<Status> {
    topic(TopicKind::Status(role))
}

impl<T: Message> Topic<T> {
    /// Which service.
    pub fn kind(&self) -> TopicKind {
        self.kind
    }
    /// The service name in run `run`.
    pub fn service_name(&self, run: &RunId) -> String {
        self.kind.service_name(run)
    }
    /// The QoS this contract prescribes under `delivery`.
    pub fn qos(&self, delivery: Delivery) -> Qos {
        self.kind.qos(delivery)
    }
}

impl TopicKind {
    /// The service name in run `run`.
    pub fn service_name(&self, run: &RunId) -> String {
        match self {
            TopicKind::Measurement => names::measurement(run),
            TopicKind::Truth => names::truth(run),
            TopicKind::Estimate => names::estimate(run),
            TopicKind::Command => names::command(run),
            TopicKind::Plan => names::plan(run),
            TopicKind::Hello => names::hello(run),
            TopicKind::Status(role) => names::status(run, *role),
        }
    }
    /// The contract type name of the service's payload ([`Message::TYPE_NAME`]).
    pub fn type_name(&self) -> &'static str {
        match self {
            TopicKind::Measurement => Measurement::TYPE_NAME,
            TopicKind::Truth => Truth::TYPE_NAME,
            TopicKind::Estimate => Estimate::TYPE_NAME,
            TopicKind::Command => Command::TYPE_NAME,
            TopicKind::Plan => Plan::TYPE_NAME,
            TopicKind::Hello => Hello::TYPE_NAME,
            TopicKind::Status(_) => Status::TYPE_NAME,
        }
    }
    /// The role that publishes on this service (`None` for hello: every role does).
    pub fn publisher(&self) -> Option<Role> {
        match self {
            TopicKind::Measurement | TopicKind::Truth => Some(Role::Plant),
            TopicKind::Estimate => Some(Role::Estimator),
            TopicKind::Command | TopicKind::Plan => Some(Role::Controller),
            TopicKind::Hello => None,
            TopicKind::Status(role) => Some(*role),
        }
    }
    /// The last two segments of the service name (`plant/measurement`), used as MCAP topic.
    pub fn short_name(&self) -> String {
        match self {
            TopicKind::Measurement => "plant/measurement".into(),
            TopicKind::Truth => "plant/truth".into(),
            TopicKind::Estimate => "estimator/estimate".into(),
            TopicKind::Command => "controller/command".into(),
            TopicKind::Plan => "controller/plan".into(),
            TopicKind::Hello => "control/hello".into(),
            TopicKind::Status(role) => format!("{}/status", role.name()),
        }
    }
    /// The QoS this contract prescribes under `delivery`.
    ///
    /// Buffers: a 1 kHz stream holds 256 samples (a consumer may lag 256 ms of sim time;
    /// in lockstep the plant runs at most one LQR period = 20 samples ahead of the
    /// estimator, the rest is slack for the recorder); commands and plans 16. Control
    /// services (hello, status) always overwrite, keep a history of 1 per publisher so a
    /// late subscriber sees the last hello/status, and allow 8 publishers (hello: every
    /// process publishes). The hello QoS is frozen like its type.
    pub fn qos(&self, delivery: Delivery) -> Qos {
        let lossless = delivery == Delivery::Lossless;
        let data = |buffer| Qos { buffer, history: 0, max_publishers: 2, max_subscribers: 8, safe_overflow: !lossless };
        match self {
            TopicKind::Measurement | TopicKind::Truth | TopicKind::Estimate => data(256),
            TopicKind::Command | TopicKind::Plan => data(16),
            TopicKind::Hello => {
                Qos { buffer: 16, history: 1, max_publishers: 8, max_subscribers: 8, safe_overflow: true }
            }
            TopicKind::Status(_) => {
                Qos { buffer: 16, history: 1, max_publishers: 2, max_subscribers: 8, safe_overflow: true }
            }
        }
    }
}
