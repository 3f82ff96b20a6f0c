//! `rcdpr launch --live ADDR`: the run served to Foxglove (or Lichtblick) as it runs, over
//! the Foxglove WebSocket protocol, by the official SDK's server (`foxglove` crate, its
//! `websocket` feature only: no TLS, no remote access).
//!
//! The five data channels are `run.mcap`'s ([`rcdpr_bridge::McapWriter`]): the same topics
//! (`/plant/truth`, …), `cdr` encoding, `ros2msg` schemas and message bytes (the CDR
//! header and the `#[repr(C)]` sample; the wall stamp zeroed in lockstep, as the recording
//! does), so a layout made on a recording works live (`examples/foxglove/rcdpr.json`). The
//! recorder feeds them ([`LiveFeed`], from [`crate::record::Recorder`]): every sample the
//! recording gets, fills included, decimated per channel (`[live] every`). Log time = sim
//! time (ns since the start, as in the recording); the server advertises the `time`
//! capability and broadcasts the sim time every [`TIME_PERIOD_NS`] of it, so the app's clock
//! follows the run. A sixth channel, [`STATUS_TOPIC`] (JSON), carries the launcher's view:
//! each role's state and pid, and the fault once there is one.
//!
//! Never in the way of the run: a channel no client subscribes to costs a counter and an
//! atomic load per sample (nothing is encoded); a subscribed one is encoded into a reused
//! buffer and queued, the SDK's tasks (its own tokio runtime) send it. A slow or stalled
//! client's queue (1024 messages) drops its oldest; logging never waits for a client. The
//! address is bound before any role starts: one in use is refused (bad input, naming it).

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::websocket::Capability;
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use rcdpr_bridge::{Command, Estimate, Measurement, Message, PROTOCOL_VERSION, Plan, RunId, TopicKind, Truth};
use serde_json::Value;

use crate::exit::{ExitCode, ExitError};
use crate::scenario::{ClockKind, RECORD_CHANNELS, Scenario, check_address};

/// The topic of the launcher's status (JSON).
pub const STATUS_TOPIC: &str = "/rcdpr/status";

/// Sim time between two broadcasts of the server time, ns (20 Hz: the app's clock moves
/// smoothly; a stalled client's control queue, 1024 messages, holds 51 s of them).
pub const TIME_PERIOD_NS: u64 = 50_000_000;

/// The data channels in the order of [`RECORD_CHANNELS`] (the order of the `every` array).
const TOPICS: [TopicKind; 5] =
    [TopicKind::Measurement, TopicKind::Truth, TopicKind::Estimate, TopicKind::Command, TopicKind::Plan];

/// The JSON schema of [`STATUS_TOPIC`].
const STATUS_SCHEMA: &str = r#"{
  "title": "rcdpr launcher status",
  "type": "object",
  "properties": {
    "run_id": { "type": "string" },
    "phase": { "type": "string", "enum": ["starting", "running", "done", "failed"] },
    "t_s": { "type": "number", "description": "sim time of the newest truth sample, s" },
    "roles": {
      "type": "object",
      "additionalProperties": {
        "type": "object",
        "properties": {
          "state": { "type": "string", "enum": ["unknown", "starting", "ready", "running", "done", "failed"] },
          "pid": { "type": "integer" },
          "error": { "type": "integer" }
        }
      }
    },
    "fault": { "type": ["object", "null"], "description": "metrics.json's fault, once there is one" }
  }
}"#;

/// What `--live` and `[live]` resolve to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveOptions {
    /// `host:port` to bind.
    pub address: String,
    /// Where the address was given (`--live` or `live.address`), for the messages.
    pub given_by: &'static str,
    /// Every how many samples one is served, per channel in the order of [`RECORD_CHANNELS`].
    pub every: [u64; 5],
}

impl LiveOptions {
    /// The live view of a launch of `s`: `flag` (`--live`) or else `[live] address`; `None`
    /// when neither is given. A malformed flag is bad input.
    pub fn of(s: &Scenario, flag: Option<&str>) -> Result<Option<LiveOptions>, ExitError> {
        if let Some(a) = flag {
            check_address(a)
                .map_err(|why| ExitError::msg(ExitCode::BadInput, format!("--live {a:?}: expected {why}")))?;
        }
        let (address, given_by) = match (flag, &s.file.live.address) {
            (Some(a), _) => (a.to_owned(), "--live"),
            (None, Some(a)) => (a.clone(), "live.address"),
            (None, None) => return Ok(None),
        };
        let every = RECORD_CHANNELS.map(|c| s.file.live.every_of(c, s.file.rates.plant_hz));
        Ok(Some(LiveOptions { address, given_by, every }))
    }
}

/// The running server and its channels (shared by the recorder thread, which logs the data,
/// and the launcher, which logs its status).
pub struct LiveServer {
    /// `Some` until dropped (stopping it takes it).
    server: Option<WebSocketServerHandle>,
    addr: SocketAddr,
    run: RunId,
    data: [Arc<RawChannel>; 5],
    status: Arc<RawChannel>,
    every: [u64; 5],
    deterministic: bool,
    /// Keeps the channels' context alive with the server.
    _ctx: Arc<Context>,
}

impl core::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LiveServer").field("addr", &self.addr).field("every", &self.every).finish()
    }
}

/// A data channel of `T` on `topic`, as `run.mcap` has it.
fn channel<T: Message>(ctx: &Arc<Context>, topic: TopicKind, run: &RunId) -> Result<Arc<RawChannel>, ExitError> {
    ctx.channel_builder(format!("/{}", topic.short_name()))
        .message_encoding("cdr")
        .schema(Schema::new(T::ros2_name(), "ros2msg", T::schema_ros2msg().into_bytes()))
        .add_metadata("service", &topic.service_name(run))
        .add_metadata("type_name", T::TYPE_NAME)
        .add_metadata("protocol", &PROTOCOL_VERSION.to_string())
        .build_raw()
        .map_err(|e| ExitError::msg(ExitCode::Failed, format!("live view: cannot create /{}: {e}", topic.short_name())))
}

impl LiveServer {
    /// Binds `opts.address` and starts serving run `run` of `s` (nothing is logged until the
    /// recorder feeds it). An address that cannot be bound (in use, not this machine's) is
    /// bad input naming it.
    pub fn start(opts: &LiveOptions, s: &Scenario, run: &RunId) -> Result<Arc<LiveServer>, ExitError> {
        let ctx = Context::new();
        let data = [
            channel::<Measurement>(&ctx, TOPICS[0], run)?,
            channel::<Truth>(&ctx, TOPICS[1], run)?,
            channel::<Estimate>(&ctx, TOPICS[2], run)?,
            channel::<Command>(&ctx, TOPICS[3], run)?,
            channel::<Plan>(&ctx, TOPICS[4], run)?,
        ];
        let status = ctx
            .channel_builder(STATUS_TOPIC)
            .message_encoding("json")
            .schema(Schema::new("rcdpr.LauncherStatus", "jsonschema", STATUS_SCHEMA.as_bytes()))
            .build_raw()
            .map_err(|e| ExitError::msg(ExitCode::Failed, format!("live view: cannot create {STATUS_TOPIC}: {e}")))?;
        let (host, port) =
            opts.address.rsplit_once(':').and_then(|(h, p)| Some((h, p.parse::<u16>().ok()?))).ok_or_else(|| {
                ExitError::msg(ExitCode::BadInput, format!("{} {:?}: expected host:port", opts.given_by, opts.address))
            })?;
        let info = [
            ("run_id".to_string(), run.to_string()),
            ("scenario".to_string(), s.name.clone()),
            ("protocol".to_string(), PROTOCOL_VERSION.to_string()),
            ("clock".to_string(), s.file.run.clock.to_string()),
        ];
        let server = WebSocketServer::new()
            .name(format!("rcdpr {}", s.name))
            .context(&ctx)
            .bind(host, port)
            .capabilities([Capability::Time])
            .server_info(info.into_iter().collect())
            .start_blocking()
            .map_err(|e| {
                let why = match &e {
                    foxglove::FoxgloveError::Bind(io) => io.to_string(),
                    other => other.to_string(),
                };
                ExitError::msg(
                    ExitCode::BadInput,
                    format!("{} {}: cannot serve there: {why}", opts.given_by, opts.address),
                )
            })?;
        let ip = host.trim_start_matches('[').trim_end_matches(']').parse().unwrap_or([127, 0, 0, 1].into());
        let addr = SocketAddr::new(ip, server.port());
        Ok(Arc::new(LiveServer {
            server: Some(server),
            addr,
            run: run.clone(),
            data,
            status,
            every: opts.every,
            deterministic: s.file.run.clock == ClockKind::Lockstep,
            _ctx: ctx,
        }))
    }

    /// The address served (the actual port when asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// A feed for the recorder (its own counters and buffer).
    pub fn feed(self: &Arc<Self>) -> LiveFeed {
        LiveFeed { server: self.clone(), count: [0; 5], buf: Vec::with_capacity(2048), next_time_ns: 0 }
    }

    /// Whether a client listens to the launcher's status.
    pub fn watched(&self) -> bool {
        self.status.has_sinks()
    }

    /// Logs the launcher's status `status` (an object: its `run_id` is added) at sim time
    /// `t_sim_ns`, when a client listens.
    pub fn status(&self, t_sim_ns: u64, mut status: Value) {
        if !self.status.has_sinks() {
            return;
        }
        if let Some(o) = status.as_object_mut() {
            o.insert("run_id".into(), Value::String(self.run.to_string()));
            o.insert("t_s".into(), serde_json::json!(t_sim_ns as f64 * 1e-9));
        }
        if let Ok(text) = serde_json::to_vec(&status) {
            self.status.log_with_meta(&text, PartialMetadata { log_time: Some(t_sim_ns) });
        }
    }
}

impl Drop for LiveServer {
    /// Closes the clients' connections (they see the run end) and stops the server's tasks.
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().detach_all();
        }
    }
}

/// The recorder's side of the live view: each sample the recording gets, decimated, to the
/// channel's subscribers (module docs).
pub struct LiveFeed {
    server: Arc<LiveServer>,
    /// Samples seen per channel (decimation counts them, fills included).
    count: [u64; 5],
    buf: Vec<u8>,
    /// The sim time of the next server-time broadcast.
    next_time_ns: u64,
}

impl LiveFeed {
    /// One sample of `topic` (a data topic), as the recording gets it.
    pub fn sample<T: Message>(&mut self, topic: TopicKind, sample: &T) {
        let Some(i) = TOPICS.iter().position(|&t| t == topic) else { return };
        let n = self.count[i];
        self.count[i] += 1;
        let t = sample.header().t_sim_ns;
        let server = &self.server;
        if topic == TopicKind::Truth && t >= self.next_time_ns {
            if let Some(s) = &server.server
                && s.client_count() > 0
            {
                s.broadcast_time(t);
            }
            self.next_time_ns = t + TIME_PERIOD_NS;
        }
        let ch = &server.data[i];
        if !n.is_multiple_of(server.every[i]) || !ch.has_sinks() {
            return;
        }
        let mut s = *sample;
        if server.deterministic {
            // As run.mcap has it (`RecordOptions::deterministic`).
            s.header_mut().t_wall_send_ns = 0;
        }
        s.encode_cdr(&mut self.buf);
        ch.log_with_meta(&self.buf, PartialMetadata { log_time: Some(t) });
    }
}
