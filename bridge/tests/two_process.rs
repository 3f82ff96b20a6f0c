//! Two real processes exchange samples and events over iceoryx2: this test binary spawns
//! itself as the child (`RCDPR_BRIDGE_CHILD=estimator`), which echoes every `Measurement`
//! as an `Estimate` of the same tick. The parent plays the plant in lockstep style: it sends
//! bursts of ticks, then blocks (event-driven) for the estimate of the last tick. Checks:
//! hello handshake across processes, `Ready`/`Done` status, lossless delivery of every tick
//! in order, and that the child's node is gone once it has been reaped. A watchdog kills the
//! child if the test hangs. The measured one-way latency is printed, never asserted.

use core::time::Duration;
use std::process::{Child, Command as Process};
use std::time::Instant;

use rcdpr_bridge::clock::wall_now_ns;
use rcdpr_bridge::services;
use rcdpr_bridge::{
    Delivery, Estimate, Handshake, LoopStats, Measurement, Node, PeerMonitor, PeerState, Role, RunId, RunState,
    StatusReporter,
};

const CHILD_ENV: &str = "RCDPR_BRIDGE_CHILD";
const RUN_ENV: &str = "RCDPR_BRIDGE_RUN";
const TICKS: u64 = 2000;
const BURST: u64 = 20; // one LQR period of plant ticks
const MS: u64 = 1_000_000;
const TIMEOUT: Duration = Duration::from_secs(20);

/// The child's entry point: does nothing unless the environment selects it.
#[test]
fn child_entry() {
    let Ok(role) = std::env::var(CHILD_ENV) else { return };
    assert_eq!(role, "estimator");
    let run = RunId::new(&std::env::var(RUN_ENV).unwrap()).unwrap();
    let node = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut status = StatusReporter::new(&node, Duration::from_millis(100)).unwrap();
    let mut hs = Handshake::new(&node).unwrap();
    let mut meas = node.subscriber(services::MEASUREMENT, 256).unwrap();
    let mut est = node.publisher(services::ESTIMATE).unwrap();
    let waiter = node.waiter().unwrap();
    hs.wait_for(&waiter, &[Role::Plant], TIMEOUT).unwrap();
    status.set(RunState::Ready, 0).unwrap();
    for k in 0..TICKS {
        let t = k * MS;
        meas.wait_for(&waiter, t, TIMEOUT).unwrap();
        let m = meas.take_at_or_before(t).unwrap();
        assert_eq!(m.header.t_sim_ns, t, "the estimator sees every tick, in order");
        let mut e = Estimate::default();
        e.x[0] = 2.0 * m.pose[0];
        e.x[1] = m.header.t_wall_send_ns as f64; // echo the plant's send stamp
        est.send(t, e).unwrap();
        status.tick(t).unwrap();
    }
    status.set(RunState::Done, 0).unwrap();
}

struct Watchdog(Child);

impl Drop for Watchdog {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn plant_and_estimator_in_two_processes() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let run = RunId::new(&format!("{}-2p", RunId::fresh())).unwrap();
    let node = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let mut hs = Handshake::new(&node).unwrap();
    let mut monitor = PeerMonitor::new(&node, &[Role::Estimator]).unwrap();
    let mut meas = node.publisher(services::MEASUREMENT).unwrap();
    let mut est = node.subscriber(services::ESTIMATE, 256).unwrap();
    let waiter = node.waiter().unwrap();

    let child = Process::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_entry", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, "estimator")
        .env(RUN_ENV, run.as_str())
        .spawn()
        .unwrap();
    let mut child = Watchdog(child);
    let started = Instant::now();
    let watchdog = |what: &str| assert!(started.elapsed() < Duration::from_secs(120), "watchdog: hung at {what}");

    // Start-up: hellos both ways (the child may subscribe after our first hello: poll
    // re-announces), then the child's Ready.
    let deadline = Instant::now() + TIMEOUT;
    while hs.seen(Role::Estimator).is_none() {
        assert!(Instant::now() < deadline, "no hello from the estimator");
        hs.poll().unwrap();
        let _ = waiter.wait(&[&hs], Duration::from_millis(50)).unwrap();
    }
    let child_pid = hs.seen(Role::Estimator).unwrap().pid;
    assert_eq!(child_pid, child.0.id());
    // Keep polling our handshake while waiting so the child's hello wait is answered.
    let deadline = Instant::now() + TIMEOUT;
    loop {
        hs.poll().unwrap();
        monitor.poll().unwrap();
        if monitor.all_in(RunState::Ready) {
            break;
        }
        assert!(Instant::now() < deadline, "estimator never became ready");
        let _ = waiter.wait(&monitor.sources(), Duration::from_millis(50)).unwrap();
    }
    assert_eq!(node.peer(Role::Estimator).unwrap(), PeerState::Alive { pid: child_pid });

    // Lockstep-style exchange: a burst of ticks, then block for the last tick's estimate.
    let mut latency = LoopStats::new(MS);
    let mut next_expected = 0u64;
    let mut k = 0u64;
    while k < TICKS {
        watchdog("exchange");
        let burst_end = (k + BURST).min(TICKS);
        for j in k..burst_end {
            let m = Measurement { pose: [j as f64, 0.0, 0.0], ..Measurement::default() };
            meas.send(j * MS, m).unwrap();
        }
        k = burst_end;
        let last = (k - 1) * MS;
        est.wait_for(&waiter, last, TIMEOUT).unwrap();
        let now = wall_now_ns();
        for e in est.drain() {
            assert_eq!(e.header.t_sim_ns, next_expected * MS, "estimates arrive for every tick, in order");
            assert_eq!(e.x[0], 2.0 * next_expected as f64);
            assert_eq!(e.header.source, Role::Estimator.code());
            latency.record_latency(now.saturating_sub(e.x[1] as u64));
            next_expected += 1;
        }
    }
    assert_eq!(next_expected, TICKS);
    assert_eq!(est.stats().seq_gaps, 0);

    // Shut-down: Done, then the process exits and, once reaped, its node is gone.
    monitor.wait_all(&waiter, RunState::Done, TIMEOUT).unwrap();
    let exit = child.0.wait().unwrap();
    assert!(exit.success(), "child failed: {exit:?}");
    assert_ne!(node.peer(Role::Estimator).unwrap(), PeerState::Alive { pid: child_pid });
    let s = latency.summary();
    println!(
        "plant -> estimator -> plant, bursts of {BURST}: round trip p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        s.latency_p50_s * 1e6,
        s.latency_p99_s * 1e6,
        s.latency_max_s * 1e6
    );
}
