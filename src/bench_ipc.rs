//! `rcdpr bench ipc`: what the wire costs. Latencies of the project's iceoryx2 transport
//! (`rcdpr_bridge`: [`Publisher`], [`Subscriber`], [`Waiter`]) with the wire's real payload
//! types, against a plain iceoryx2 ping-pong of the same payload sizes measured in the same
//! run as the reference.
//!
//! Each party is a thread with a node of its own (one process: the same shared memory and
//! event sockets as separate processes use, without process start-up in the numbers). Every
//! sample goes out only after the previous one came back, so no sample queues behind
//! another: each figure is one hand-over.
//!
//! - **one-way** plant → estimator: the plant sends a [`Measurement`], the estimator
//!   answers with an [`Estimate`] (a two-party ping-pong, the reference's shape); latency =
//!   receive time − the header's send stamp (`t_wall_send_ns`, one clock on one machine).
//! - **round trip** plant → estimator → controller → plant: [`Measurement`], [`Estimate`],
//!   [`Command`], three threads; latency = the plant's send to its receipt of the command.
//! - **plain**: raw iceoryx2 publish-subscribe (and, event-driven, its event service),
//!   ping the size of a [`Measurement`], pong the size of an [`Estimate`], stamped the same
//!   way.
//!
//! The parties are pinned ([`placement`]): event-driven all on one CPU, busy-polling the
//! sender and the answerer on two, ours and the reference alike (`ipc.json` says which).
//!
//! Each in two modes: **event-driven** (the sender notifies, the receiver sleeps: the
//! project's [`Waiter`] on epoll, the plain one in iceoryx2's `Listener::timed_wait`) and
//! **busy-polling** (no notification, the receiver spins on `receive`, yielding its CPU
//! every few hundred turns, never sleeping). Busy-polling wants a CPU per spinning thread:
//! the three-party round trip spins three threads, so on a machine with fewer free CPUs
//! its figures are largely the scheduler's (`ipc.json` says how many CPUs there were).
//!
//! Output: `ipc.json` (per series: p50, p90, p99, p99.9, max and mean in µs, and a
//! histogram on log-spaced bins) and `ipc.svg` (the histograms).
//!
//! Errors carry their exit code ([`ExitError`]): a bridge error's where it arises (a failed
//! iceoryx2 call of ours is exit 5), a failed bench otherwise (a party that waited too
//! long, the plain reference's iceoryx2, the outputs).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use iceoryx2::prelude::{NodeBuilder, ServiceName, ipc};
use rcdpr_bridge::services::{COMMAND, ESTIMATE, MEASUREMENT};
use rcdpr_bridge::{
    Command, Delivery, Estimate, Measurement, Message, Node, Publisher, Role, RunId, Signals, Subscriber, Waiter,
    wall_now_ns,
};
use serde_json::{Value, json};

use crate::exit::{ExitCode, ExitError};

/// What the bench's functions return: the exit code is decided where an error is made.
type Result<T, E = ExitError> = core::result::Result<T, E>;

/// The bench failed (exit 1): `msg` says how.
fn failure(msg: String) -> ExitError {
    ExitError::msg(ExitCode::Failed, msg)
}

/// Samples per series when `--samples` is not given.
pub const DEFAULT_SAMPLES: usize = 20_000;
/// Round trips before the measured ones of each round (page faults, connections, caches).
pub const WARMUP: usize = 200;
/// Each series is measured in this many rounds, the series taking turns.
pub const ROUNDS: usize = 4;
/// How long a party waits for its peer before the bench fails (a hung thread).
const PEER_TIMEOUT: Duration = Duration::from_secs(10);
/// Histogram bins per decade; bins from [`HIST_MIN_US`] to [`HIST_MAX_US`] (values outside
/// land in the first or last bin).
const BINS_PER_DECADE: usize = 10;
const HIST_MIN_US: f64 = 0.1;
const HIST_MAX_US: f64 = 100_000.0;

/// The two ways a receiver learns of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The sender notifies; the receiver sleeps until woken.
    Event,
    /// No notification; the receiver spins on its subscriber.
    Polling,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Event => "event",
            Mode::Polling => "polling",
        }
    }
}

/// Latency figures of one series, µs.
#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    /// Samples.
    pub n: usize,
    /// Percentiles and extremes, µs.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Histogram counts on [`bin_edges_us`].
    pub counts: Vec<u64>,
}

/// The histogram's bin edges, µs (log-spaced; one more than the bins).
pub fn bin_edges_us() -> Vec<f64> {
    let decades = (HIST_MAX_US / HIST_MIN_US).log10().round() as usize;
    (0..=decades * BINS_PER_DECADE).map(|i| HIST_MIN_US * 10f64.powf(i as f64 / BINS_PER_DECADE as f64)).collect()
}

impl Stats {
    /// The figures of `ns` (latencies in ns; not empty).
    pub fn of(ns: &[u64]) -> Stats {
        let mut v: Vec<u64> = ns.to_vec();
        v.sort_unstable();
        let n = v.len();
        let q = |p: f64| v[((p * n as f64).ceil() as usize).clamp(1, n) - 1] as f64 / 1e3;
        let edges = bin_edges_us();
        let mut counts = vec![0u64; edges.len() - 1];
        for &x in &v {
            let us = x as f64 / 1e3;
            let i = edges.partition_point(|e| *e <= us).saturating_sub(1).min(counts.len() - 1);
            counts[i] += 1;
        }
        Stats {
            n,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: v[n - 1] as f64 / 1e3,
            mean_us: v.iter().map(|&x| x as f64).sum::<f64>() / n as f64 / 1e3,
            counts,
        }
    }

    fn to_json(&self) -> Value {
        json!({
            "n": self.n, "p50_us": self.p50_us, "p90_us": self.p90_us, "p99_us": self.p99_us,
            "p999_us": self.p999_us, "max_us": self.max_us, "mean_us": self.mean_us, "histogram": self.counts,
        })
    }
}

/// Waits for a sample on `sub` stamped `t_ns` exactly (the benches send one at a time).
fn receive<T: Message>(sub: &mut Subscriber<T>, waiter: &Waiter, mode: Mode, t_ns: u64) -> Result<T> {
    let start = Instant::now();
    let mut spins = 0;
    loop {
        sub.poll()?;
        if let Some(s) = sub.take_at_or_before(t_ns) {
            if s.header().t_sim_ns != t_ns {
                return Err(failure(format!(
                    "{}: sample stamped {} ns, expected {t_ns}",
                    sub.service_name(),
                    s.header().t_sim_ns
                )));
            }
            return Ok(s);
        }
        if start.elapsed() > PEER_TIMEOUT {
            return Err(failure(format!(
                "{}: no sample stamped {t_ns} ns within {PEER_TIMEOUT:?}",
                sub.service_name()
            )));
        }
        match mode {
            Mode::Event => {
                if let rcdpr_bridge::WakeReason::Terminated = waiter.wait(&[&*sub], Duration::from_millis(100))? {
                    return Err(failure("terminated".into()));
                }
            }
            Mode::Polling => spin(&mut spins),
        }
    }
}

/// One turn of a busy-poll: a spin-loop hint, and every [`SPINS_PER_YIELD`] turns a
/// `sched_yield`, so that a spinning thread sharing its CPU with the one it waits for lets
/// that one run (never a sleep: the poll stays busy).
fn spin(spins: &mut u32) {
    *spins += 1;
    if (*spins).is_multiple_of(SPINS_PER_YIELD) {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// See [`spin`].
const SPINS_PER_YIELD: u32 = 256;

fn send<T: Message>(p: &mut Publisher<T>, mode: Mode, t_ns: u64, sample: T) -> Result<()> {
    match mode {
        Mode::Event => p.send(t_ns, sample)?,
        Mode::Polling => p.send_quiet(t_ns, sample)?,
    };
    Ok(())
}

fn node(run: &RunId, role: Role) -> Result<Node> {
    // The bench's threads share the process: the launcher's SIGINT handling is not wanted.
    Ok(Node::with_signals(run, role, Delivery::Lossless, Signals::Default)?)
}

/// Stamps of sim time: tick `i` at `i` ms (only an identity here).
fn stamp(i: usize) -> u64 {
    i as u64 * 1_000_000
}

/// The CPUs the parties of `mode` run on (ours and the plain reference alike), as (the
/// sending side: plant, controller, ping; the answering side: estimator, pong); `None`
/// with a single allowed CPU. Where two threads run decides a hand-over's cost more than
/// anything else (measured here: an event one-way took ≈ 5 µs on one CPU and ≈ 15 µs
/// across two, for ours and plain iceoryx2 alike; a poll ≈ 1.3 µs across two CPUs and
/// ≈ 50 µs, a yield's turn, on one), so an unpinned run compared whichever placement each
/// series happened to get. Event-driven: both on one CPU (as `rcdpr launch` places the
/// lockstep stages); busy-polling: on two (a spinning receiver needs a CPU of its own).
pub fn placement(mode: Mode) -> Option<(usize, usize)> {
    let set = rustix::thread::sched_getaffinity(None).ok()?;
    let cpus: Vec<usize> = (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| set.is_set(c)).collect();
    match (mode, cpus.as_slice()) {
        (_, [] | [_]) => None,
        (Mode::Event, [.., last]) => Some((*last, *last)),
        (Mode::Polling, [.., a, b]) => Some((*a, *b)),
    }
}

/// A party's thread, pinned as [`placement`] says, its error carried back.
fn party<R: Send + 'static>(
    name: &str,
    mode: Mode,
    failed: &Arc<AtomicBool>,
    f: impl FnOnce() -> Result<R> + Send + 'static,
) -> Result<std::thread::JoinHandle<Result<R>>> {
    let failed = failed.clone();
    let cpu = placement(mode).map(|(send, answer)| if matches!(name, "estimator" | "pong") { answer } else { send });
    let what = name.to_string();
    std::thread::Builder::new()
        .name(name.into())
        .spawn(move || {
            if let Some(c) = cpu {
                let mut set = rustix::thread::CpuSet::new();
                set.set(c);
                if let Err(e) = rustix::thread::sched_setaffinity(None, &set) {
                    failed.store(true, Ordering::Relaxed);
                    return Err(failure(format!("pin the {what} thread to CPU {c}: {e}")));
                }
            }
            let r = f();
            if r.is_err() {
                failed.store(true, Ordering::Relaxed);
            }
            r
        })
        .map_err(|e| ExitError::failed(e).context(format!("start the {name} thread")))
}

fn joined<R>(h: std::thread::JoinHandle<Result<R>>, what: &str) -> Result<R> {
    h.join()
        .map_err(|_| failure(format!("the {what} thread panicked")))?
        .map_err(|e| e.context(format!("the {what} thread")))
}

/// Waits until every subscriber of the benches' services is connected: a publisher sends
/// to the subscribers it knows, so the first samples must not go out before the peers
/// exist. Each party raises its flag once its ports exist.
fn ready_barrier(n: usize) -> Arc<std::sync::Barrier> {
    Arc::new(std::sync::Barrier::new(n))
}

/// One-way plant → estimator in a two-party ping-pong (Measurement there, Estimate back):
/// the one-way latencies the estimator saw, ns.
fn project_one_way(run: &RunId, mode: Mode, samples: usize) -> Result<Vec<u64>> {
    let total = WARMUP + samples;
    let failed = Arc::new(AtomicBool::new(false));
    let barrier = ready_barrier(2);
    let (b, r) = (barrier.clone(), run.clone());
    let est = party("estimator", mode, &failed, move || {
        let node = node(&r, Role::Estimator)?;
        let waiter = node.waiter()?;
        let mut sub = node.subscriber(MEASUREMENT, 16)?;
        let mut out = node.publisher(ESTIMATE)?;
        b.wait();
        let mut lat = Vec::with_capacity(total);
        for i in 0..total {
            let m = receive(&mut sub, &waiter, mode, stamp(i))?;
            lat.push(wall_now_ns().saturating_sub(m.header.t_wall_send_ns));
            send(&mut out, mode, stamp(i), Estimate::default())?;
        }
        Ok(lat)
    })?;
    let r = run.clone();
    let plant = party("plant", mode, &failed, move || {
        let node = node(&r, Role::Plant)?;
        let waiter = node.waiter()?;
        let mut out = node.publisher(MEASUREMENT)?;
        let mut sub = node.subscriber(ESTIMATE, 16)?;
        barrier.wait();
        for i in 0..total {
            send(&mut out, mode, stamp(i), Measurement::default())?;
            receive(&mut sub, &waiter, mode, stamp(i))?;
        }
        Ok(())
    })?;
    joined(plant, "plant")?;
    let lat = joined(est, "estimator")?;
    Ok(lat[WARMUP..].to_vec())
}

/// Round trip plant → estimator → controller → plant, ns.
fn project_round_trip(run: &RunId, mode: Mode, samples: usize) -> Result<Vec<u64>> {
    let total = WARMUP + samples;
    let failed = Arc::new(AtomicBool::new(false));
    let barrier = ready_barrier(3);
    let (b, r) = (barrier.clone(), run.clone());
    let est = party("estimator", mode, &failed, move || {
        let node = node(&r, Role::Estimator)?;
        let waiter = node.waiter()?;
        let mut sub = node.subscriber(MEASUREMENT, 16)?;
        let mut out = node.publisher(ESTIMATE)?;
        b.wait();
        for i in 0..total {
            receive(&mut sub, &waiter, mode, stamp(i))?;
            send(&mut out, mode, stamp(i), Estimate::default())?;
        }
        Ok(())
    })?;
    let (b, r) = (barrier.clone(), run.clone());
    let ctrl = party("controller", mode, &failed, move || {
        let node = node(&r, Role::Controller)?;
        let waiter = node.waiter()?;
        let mut sub = node.subscriber(ESTIMATE, 16)?;
        let mut out = node.publisher(COMMAND)?;
        b.wait();
        for i in 0..total {
            receive(&mut sub, &waiter, mode, stamp(i))?;
            send(&mut out, mode, stamp(i), Command::default())?;
        }
        Ok(())
    })?;
    let r = run.clone();
    let plant = party("plant", mode, &failed, move || {
        let node = node(&r, Role::Plant)?;
        let waiter = node.waiter()?;
        let mut out = node.publisher(MEASUREMENT)?;
        let mut sub = node.subscriber(COMMAND, 16)?;
        barrier.wait();
        let mut rtt = Vec::with_capacity(total);
        for i in 0..total {
            let t0 = Instant::now();
            send(&mut out, mode, stamp(i), Measurement::default())?;
            receive(&mut sub, &waiter, mode, stamp(i))?;
            rtt.push(t0.elapsed().as_nanos() as u64);
        }
        Ok(rtt)
    })?;
    let rtt = joined(plant, "plant")?;
    joined(est, "estimator")?;
    joined(ctrl, "controller")?;
    Ok(rtt[WARMUP..].to_vec())
}

/// The plain reference's payloads: as many bytes as a [`Measurement`] (ping) and an
/// [`Estimate`] (pong); word 0 is the send stamp, word 1 the sequence number.
type Ping = [u64; size_of::<Measurement>() / 8];
type Pong = [u64; size_of::<Estimate>() / 8];
const _: () = assert!(size_of::<Measurement>().is_multiple_of(8) && size_of::<Estimate>().is_multiple_of(8));

/// A plain iceoryx2 endpoint: a publisher of `S` with its notifier, a subscriber of `R`
/// with its listener; nothing of ours in between.
trait PlainPayload: Copy + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static {}
impl<T: Copy + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> PlainPayload for T {}

struct Plain<S: PlainPayload, R: PlainPayload> {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, S, ()>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, R, ()>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    _node: iceoryx2::node::Node<ipc::Service>,
}

impl<S: PlainPayload, R: PlainPayload> Plain<S, R> {
    fn new(prefix: &str, send_to: &str, receive_from: &str) -> anyhow::Result<Self> {
        let node = NodeBuilder::new()
            .config(&iceoryx2::config::Config::default())
            .signal_handling_mode(iceoryx2::prelude::SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .context("plain iceoryx2: create node")?;
        let name = |s: &str| ServiceName::new(&format!("{prefix}/{s}")).context("plain iceoryx2: service name");
        let out = node
            .service_builder(&name(send_to)?)
            .publish_subscribe::<S>()
            .enable_safe_overflow(false)
            .open_or_create()
            .context("plain iceoryx2: open the send service")?;
        let inp = node
            .service_builder(&name(receive_from)?)
            .publish_subscribe::<R>()
            .enable_safe_overflow(false)
            .open_or_create()
            .context("plain iceoryx2: open the receive service")?;
        let out_ev = node.service_builder(&name(send_to)?).event().open_or_create().context("plain iceoryx2: event")?;
        let in_ev =
            node.service_builder(&name(receive_from)?).event().open_or_create().context("plain iceoryx2: event")?;
        Ok(Plain {
            publisher: out
                .publisher_builder()
                .backpressure_strategy(iceoryx2::prelude::BackpressureStrategy::RetryUntilDelivered)
                .create()
                .context("plain iceoryx2: publisher")?,
            notifier: out_ev.notifier_builder().create().context("plain iceoryx2: notifier")?,
            subscriber: inp.subscriber_builder().create().context("plain iceoryx2: subscriber")?,
            listener: in_ev.listener_builder().create().context("plain iceoryx2: listener")?,
            _node: node,
        })
    }

    fn send(&self, mode: Mode, payload: S) -> anyhow::Result<()> {
        let s = self.publisher.loan_uninit().map_err(|e| anyhow!("plain iceoryx2: loan: {e:?}"))?;
        s.write_payload(payload).send().map_err(|e| anyhow!("plain iceoryx2: send: {e:?}"))?;
        if mode == Mode::Event {
            self.notifier.notify().map_err(|e| anyhow!("plain iceoryx2: notify: {e:?}"))?;
        }
        Ok(())
    }

    fn receive(&self, mode: Mode) -> anyhow::Result<R> {
        let start = Instant::now();
        let mut spins = 0;
        loop {
            if let Some(s) = self.subscriber.receive().map_err(|e| anyhow!("plain iceoryx2: receive: {e:?}"))? {
                return Ok(*s);
            }
            if start.elapsed() > PEER_TIMEOUT {
                bail!("plain iceoryx2: no sample within {PEER_TIMEOUT:?}");
            }
            match mode {
                Mode::Event => {
                    self.listener
                        .timed_wait(|_| {}, Duration::from_millis(100))
                        .map_err(|e| anyhow!("plain iceoryx2: wait: {e:?}"))?;
                }
                Mode::Polling => spin(&mut spins),
            }
        }
    }
}

/// The plain ping-pong: the one-way latencies the pong side saw, and the round trips, ns.
fn plain_ping_pong(run: &RunId, mode: Mode, samples: usize) -> Result<(Vec<u64>, Vec<u64>)> {
    let total = WARMUP + samples;
    let prefix = format!("rcdpr-bench/{run}/plain-{}", mode.name());
    let failed = Arc::new(AtomicBool::new(false));
    let barrier = ready_barrier(2);
    let (b, p) = (barrier.clone(), prefix.clone());
    let pong = party("pong", mode, &failed, move || {
        let ends = Plain::<Pong, Ping>::new(&p, "pong", "ping").map_err(ExitError::failed)?;
        b.wait();
        let mut lat = Vec::with_capacity(total);
        for i in 0..total {
            let ping = ends.receive(mode).map_err(ExitError::failed)?;
            lat.push(wall_now_ns().saturating_sub(ping[0]));
            if ping[1] != i as u64 {
                return Err(failure(format!("plain iceoryx2: ping {} where {i} was expected", ping[1])));
            }
            let mut reply: Pong = [0; size_of::<Estimate>() / 8];
            reply[1] = i as u64;
            ends.send(mode, reply).map_err(ExitError::failed)?;
        }
        Ok(lat)
    })?;
    let ping = party("ping", mode, &failed, move || {
        let ends = Plain::<Ping, Pong>::new(&prefix, "ping", "pong").map_err(ExitError::failed)?;
        barrier.wait();
        let mut rtt = Vec::with_capacity(total);
        for i in 0..total {
            let t0 = Instant::now();
            let mut payload: Ping = [0; size_of::<Measurement>() / 8];
            payload[0] = wall_now_ns();
            payload[1] = i as u64;
            ends.send(mode, payload).map_err(ExitError::failed)?;
            let back = ends.receive(mode).map_err(ExitError::failed)?;
            if back[1] != i as u64 {
                return Err(failure(format!("plain iceoryx2: pong {} where {i} was expected", back[1])));
            }
            rtt.push(t0.elapsed().as_nanos() as u64);
        }
        Ok(rtt)
    })?;
    let rtt = joined(ping, "ping")?;
    let lat = joined(pong, "pong")?;
    Ok((lat[WARMUP..].to_vec(), rtt[WARMUP..].to_vec()))
}

/// The figures of one bench run.
#[derive(Debug, Clone)]
pub struct IpcBench {
    /// Per mode: (series name, figures).
    pub series: Vec<(Mode, Vec<(&'static str, Stats)>)>,
    /// Samples per series.
    pub samples: usize,
}

impl IpcBench {
    /// A series' figures.
    pub fn get(&self, mode: Mode, name: &str) -> Option<&Stats> {
        self.series.iter().find(|(m, _)| *m == mode)?.1.iter().find(|(n, _)| *n == name).map(|(_, s)| s)
    }

    /// `ipc.json`'s content.
    pub fn to_json(&self) -> Value {
        let mut modes = serde_json::Map::new();
        for (mode, series) in &self.series {
            let mut m = serde_json::Map::new();
            for (name, s) in series {
                m.insert(name.to_string(), s.to_json());
            }
            let ratio = |a: &str, b: &str, q: fn(&Stats) -> f64| -> Value {
                match (self.get(*mode, a), self.get(*mode, b)) {
                    (Some(a), Some(b)) if q(b) > 0.0 => json!(q(a) / q(b)),
                    _ => Value::Null,
                }
            };
            let p50: fn(&Stats) -> f64 = |s| s.p50_us;
            let p99: fn(&Stats) -> f64 = |s| s.p99_us;
            m.insert("one_way_p50_over_plain".into(), ratio("one_way", "plain_one_way", p50));
            m.insert("one_way_p99_over_plain".into(), ratio("one_way", "plain_one_way", p99));
            m.insert("round_trip_p50_over_plain".into(), ratio("round_trip", "plain_round_trip", p50));
            m.insert("round_trip_p99_over_plain".into(), ratio("round_trip", "plain_round_trip", p99));
            modes.insert(mode.name().into(), Value::Object(m));
        }
        json!({
            "samples": self.samples,
            "warmup_per_round": WARMUP,
            "rounds": ROUNDS,
            "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
            "placement": {
                "event": placement(Mode::Event).map(|(a, b)| json!({ "sender": a, "answerer": b })),
                "polling": placement(Mode::Polling).map(|(a, b)| json!({ "sender": a, "answerer": b })),
            },
            "payload_bytes": {
                "measurement": size_of::<Measurement>(),
                "estimate": size_of::<Estimate>(),
                "command": size_of::<Command>(),
                "plain_ping": size_of::<Ping>(),
                "plain_pong": size_of::<Pong>(),
            },
            "series": {
                "one_way": "plant -> estimator (Measurement; Estimate back), receive time - send stamp",
                "round_trip": "plant -> estimator -> controller -> plant (Measurement, Estimate, Command)",
                "plain_one_way": "plain iceoryx2, ping of the Measurement's size (pong of the Estimate's)",
                "plain_round_trip": "plain iceoryx2 ping -> pong -> ping",
            },
            "histogram_edges_us": bin_edges_us(),
            "modes": Value::Object(modes),
        })
    }
}

/// Runs every series with `samples` measured round trips each.
pub fn run(samples: usize) -> Result<IpcBench> {
    if samples == 0 {
        return Err(failure("--samples must be at least 1".into()));
    }
    let run = RunId::new(&format!("bench-{}", RunId::fresh())).map_err(ExitError::failed)?;
    let mut series = Vec::new();
    for mode in [Mode::Event, Mode::Polling] {
        let (mut plain_lat, mut plain_rtt, mut one_way, mut round_trip) = (vec![], vec![], vec![], vec![]);
        // The series take turns, ROUNDS times, so that a change in the machine's load
        // during the run falls on the reference and on ours alike.
        for round in 0..ROUNDS {
            let n = samples / ROUNDS + usize::from(round < samples % ROUNDS);
            if n == 0 {
                continue;
            }
            // Each part gets a run id of its own: fresh services, nothing left from the last.
            let id = |what: &str| {
                RunId::new(&format!("{run}-{}{round}{what}", &mode.name()[..1])).map_err(ExitError::failed)
            };
            let (l, r) = plain_ping_pong(&id("p")?, mode, n)?;
            plain_lat.extend(l);
            plain_rtt.extend(r);
            one_way.extend(project_one_way(&id("o")?, mode, n)?);
            round_trip.extend(project_round_trip(&id("r")?, mode, n)?);
        }
        series.push((
            mode,
            vec![
                ("one_way", Stats::of(&one_way)),
                ("round_trip", Stats::of(&round_trip)),
                ("plain_one_way", Stats::of(&plain_lat)),
                ("plain_round_trip", Stats::of(&plain_rtt)),
            ],
        ));
    }
    Ok(IpcBench { series, samples })
}

/// `rcdpr bench ipc --out <dir>`: runs the bench, writes `ipc.json` and `ipc.svg`, prints a
/// table; returns the path of `ipc.json`.
pub fn bench_ipc(out: &Path, samples: usize) -> Result<PathBuf> {
    let b = run(samples)?;
    std::fs::create_dir_all(out).with_context(|| format!("create {}", out.display())).map_err(ExitError::failed)?;
    let json_path = out.join("ipc.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&b.to_json()).map_err(ExitError::failed)? + "\n")
        .with_context(|| format!("write {}", json_path.display()))
        .map_err(ExitError::failed)?;
    let edges = bin_edges_us();
    let panels: Vec<crate::report::HistogramPanel> = b
        .series
        .iter()
        .map(|(mode, series)| {
            (
                format!("{} ({} samples each)", mode.name(), b.samples),
                series.iter().map(|(n, s)| (n.to_string(), s.counts.clone())).collect(),
            )
        })
        .collect();
    std::fs::write(out.join("ipc.svg"), crate::report::histogram_svg(&panels, &edges))
        .with_context(|| format!("write {}", out.join("ipc.svg").display()))
        .map_err(ExitError::failed)?;
    println!("{:<8} {:<17} {:>9} {:>9} {:>9} {:>9} {:>9}", "mode", "series", "p50 µs", "p90", "p99", "p99.9", "max");
    for (mode, series) in &b.series {
        for (name, s) in series {
            println!(
                "{:<8} {:<17} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.1}",
                mode.name(),
                name,
                s.p50_us,
                s.p90_us,
                s.p99_us,
                s.p999_us,
                s.max_us
            );
        }
        let ratio = |a: &str, c: &str, q: fn(&Stats) -> f64| {
            b.get(*mode, a).zip(b.get(*mode, c)).map_or(f64::NAN, |(a, c)| q(a) / q(c))
        };
        println!(
            "{:<8} one-way / plain one-way: p50 {:.2}, p99 {:.2}",
            mode.name(),
            ratio("one_way", "plain_one_way", |s| s.p50_us),
            ratio("one_way", "plain_one_way", |s| s.p99_us)
        );
    }
    Ok(json_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_histogram_of_known_values() {
        // 1000 samples of 1..=1000 µs.
        let ns: Vec<u64> = (1..=1000u64).rev().map(|u| u * 1000).collect();
        let s = Stats::of(&ns);
        assert_eq!((s.p50_us, s.p90_us, s.p99_us, s.p999_us, s.max_us), (500.0, 900.0, 990.0, 999.0, 1000.0));
        assert!((s.mean_us - 500.5).abs() < 1e-9);
        assert_eq!(s.counts.iter().sum::<u64>(), 1000);
        let edges = bin_edges_us();
        assert_eq!(s.counts.len(), edges.len() - 1);
        // 1 µs is the smallest value, 1000 µs the largest: the first and last bins used.
        let first = s.counts.iter().position(|&c| c > 0).unwrap();
        let last = s.counts.iter().rposition(|&c| c > 0).unwrap();
        assert!(edges[first] <= 1.0 && 1.0 < edges[first + 1], "{:?}", &edges[first..first + 2]);
        assert!(edges[last] <= 1000.0 && 1000.0 < edges[last + 1], "{:?}", &edges[last..last + 2]);
        // Out of range values land in the end bins.
        let s = Stats::of(&[1, u64::MAX / 2]);
        assert_eq!((s.counts[0], s.counts[s.counts.len() - 1]), (1, 1));
    }
}
