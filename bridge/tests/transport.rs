//! In-process transport tests: two nodes of one run exchange samples through iceoryx2;
//! stamps, sequence numbers, `latest_at_or_before`, lockstep waiting, timeouts, run
//! isolation, lossless delivery, the hello handshake and its version check, status watching, and
//! the waiter's persistent epoll registrations (stale and reused listeners).

use core::time::Duration;

use rcdpr_bridge::samples::{HELLO_MAGIC, error_code};
use rcdpr_bridge::services;
use rcdpr_bridge::{
    BridgeError, Command, Delivery, Handshake, Hello, Measurement, Node, PROTOCOL_VERSION, PeerMonitor, PeerState,
    Role, RunId, RunState, StatusReporter, WakeReason,
};

fn run(tag: &str) -> RunId {
    RunId::new(&format!("{}-{tag}", RunId::fresh())).unwrap()
}

const MS: u64 = 1_000_000;

fn measurement(x: f64) -> Measurement {
    Measurement { pose: [x, 0.0, 0.0], ..Measurement::default() }
}

#[test]
fn publish_subscribe_round_trip_and_latest_at_or_before() {
    let run = run("rt");
    let plant = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let estimator = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut sub = estimator.subscriber(services::MEASUREMENT, 256).unwrap();
    let mut publ = plant.publisher(services::MEASUREMENT).unwrap();

    for k in 0..10u64 {
        let h = publ.send(k * MS, measurement(k as f64)).unwrap();
        assert_eq!((h.seq, h.t_sim_ns, h.protocol, h.source), (k, k * MS, PROTOCOL_VERSION, Role::Plant.code()));
    }
    assert_eq!(sub.poll().unwrap(), 10);
    assert_eq!(sub.stats().received, 10);
    assert_eq!(sub.stats().seq_gaps, 0);
    assert_eq!(sub.latest().unwrap().pose[0], 9.0);
    // Stamped ≤ 4.5 ms → tick 4; before the first → none.
    assert_eq!(sub.latest_at_or_before(4 * MS + MS / 2).unwrap().pose[0], 4.0);
    assert_eq!(sub.latest_at_or_before(3 * MS).unwrap().header.t_sim_ns, 3 * MS);
    let mut none = sub.latest_at_or_before(0).copied();
    assert_eq!(none.take().unwrap().pose[0], 0.0);
    // Consume up to tick 6: returns tick 6, leaves 7..9.
    assert_eq!(sub.take_at_or_before(6 * MS).unwrap().pose[0], 6.0);
    assert_eq!(sub.len(), 3);
    assert!(sub.latest_at_or_before(6 * MS).is_none());
    let rest: Vec<f64> = sub.drain().map(|m| m.pose[0]).collect();
    assert_eq!(rest, [7.0, 8.0, 9.0]);
    assert!(sub.is_empty());
    // The wall stamp is a plausible epoch time in ns.
    publ.send(10 * MS, measurement(10.0)).unwrap();
    sub.poll().unwrap();
    assert!(sub.latest().unwrap().header.t_wall_send_ns > 1_600_000_000 * 1_000_000_000);
}

#[test]
fn wait_for_wakes_on_the_event_and_times_out_without_one() {
    let run = run("wait");
    let ctrl = Node::new(&run, Role::Controller, Delivery::Lossless).unwrap();
    let plant = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let mut cmd_pub = ctrl.publisher(services::COMMAND).unwrap();
    let mut cmd_sub = plant.subscriber(services::COMMAND, 16).unwrap();
    let waiter = plant.waiter().unwrap();

    // Nothing sent: the wait ends with a timeout error naming the service.
    match cmd_sub.wait_for(&waiter, 20 * MS, Duration::from_millis(50)) {
        Err(BridgeError::Timeout { what, peer, .. }) => {
            assert!(what.contains("controller/command"), "{what}");
            assert_eq!(peer, Some(Role::Controller), "the command's publisher");
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    // A command stamped earlier than wanted does not end the wait; one stamped at the tick does.
    cmd_pub.send(0, Command::default()).unwrap();
    assert!(matches!(cmd_sub.wait_for(&waiter, 20 * MS, Duration::from_millis(50)), Err(BridgeError::Timeout { .. })));
    // Ports are not `Send` (iceoryx2 ipc::Service): the sending thread has its own node.
    let run2 = run.clone();
    let sender = std::thread::spawn(move || {
        let node = Node::new(&run2, Role::Controller, Delivery::Lossless).unwrap();
        let mut cmd_pub = node.publisher(services::COMMAND).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let mut c = Command::default();
        c.q[0] = 0.5;
        cmd_pub.send(20 * MS, c).unwrap();
        // Stay alive until the sample was read (a publisher's samples go with it).
        std::thread::sleep(Duration::from_millis(500));
    });
    let got = *cmd_sub.wait_for(&waiter, 20 * MS, Duration::from_secs(10)).unwrap();
    assert_eq!((got.header.t_sim_ns, got.q[0]), (20 * MS, 0.5));
    let _ = sender.join();
    // The plant uses "the latest command stamped ≤ t_k".
    assert_eq!(cmd_sub.latest_at_or_before(39 * MS).unwrap().header.t_sim_ns, 20 * MS);
    assert_eq!(cmd_sub.latest_at_or_before(19 * MS).unwrap().header.t_sim_ns, 0);
}

#[test]
fn waiter_reports_which_source_fired() {
    let run = run("which");
    let a = Node::new(&run, Role::Plant, Delivery::LatestWins).unwrap();
    let b = Node::new(&run, Role::Recorder, Delivery::LatestWins).unwrap();
    let mut m_pub = a.publisher(services::MEASUREMENT).unwrap();
    let m_sub = b.subscriber(services::MEASUREMENT, 8).unwrap();
    let t_sub = b.subscriber(services::TRUTH, 8).unwrap();
    let waiter = b.waiter().unwrap();
    assert_eq!(waiter.wait(&[&t_sub, &m_sub], Duration::from_millis(20)).unwrap(), WakeReason::Timeout);
    m_pub.send(0, measurement(1.0)).unwrap();
    assert_eq!(waiter.wait(&[&t_sub, &m_sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b10));
    // The notification was drained: no spurious wake-up.
    assert_eq!(waiter.wait(&[&t_sub, &m_sub], Duration::from_millis(20)).unwrap(), WakeReason::Timeout);
}

/// CPU time of the calling thread.
fn thread_cpu() -> Duration {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

/// Sends one measurement on `run` from a thread of its own after `delay`, so that it lands
/// while the caller is blocked in a wait (one sent before the wait is taken by the waiter's
/// drain before it blocks, which would not exercise the blocking path).
fn send_later(run: &RunId, delay: Duration, x: f64) -> std::thread::JoinHandle<()> {
    let run = run.clone();
    std::thread::spawn(move || {
        let node = Node::new(&run, Role::Controller, Delivery::LatestWins).unwrap();
        let mut p = node.publisher(services::MEASUREMENT).unwrap();
        p.update_connections().unwrap();
        std::thread::sleep(delay);
        p.send(0, measurement(x)).unwrap();
        // Keep the publisher until the sample has been taken (dropping it early is fine for
        // iceoryx2, but the test should not depend on that).
        std::thread::sleep(Duration::from_millis(50));
    })
}

#[test]
fn a_listener_registered_earlier_but_not_waited_on_does_not_end_a_wait() {
    let run = run("stale");
    let a = Node::new(&run, Role::Plant, Delivery::LatestWins).unwrap();
    let b = Node::new(&run, Role::Recorder, Delivery::LatestWins).unwrap();
    let mut m_pub = a.publisher(services::MEASUREMENT).unwrap();
    let mut t_pub = a.publisher(services::TRUTH).unwrap();
    let m_sub = b.subscriber(services::MEASUREMENT, 8).unwrap();
    let t_sub = b.subscriber(services::TRUTH, 8).unwrap();
    let waiter = b.waiter().unwrap();
    // Both listeners registered with the waiter's epoll instance.
    assert_eq!(waiter.wait(&[&t_sub, &m_sub], Duration::from_millis(5)).unwrap(), WakeReason::Timeout);
    // Notifications on the measurement listener, which this wait does not ask for and does
    // not drain: the wait on truth must neither return for them nor spin on them (a
    // level-triggered registration would report them again and again: the thread would
    // burn the whole 100 ms; asleep it uses next to nothing).
    for i in 0..3 {
        m_pub.send(i * MS, measurement(i as f64)).unwrap();
    }
    let cpu = thread_cpu();
    assert_eq!(waiter.wait(&[&t_sub], Duration::from_millis(100)).unwrap(), WakeReason::Timeout);
    let used = thread_cpu() - cpu;
    assert!(used < Duration::from_millis(30), "the wait spun: {used:?} of CPU in a 100 ms wait");
    t_pub.send(0, rcdpr_bridge::Truth::default()).unwrap();
    assert_eq!(waiter.wait(&[&t_sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b1));
    // The measurement notifications are still there for whoever waits on them.
    assert_eq!(waiter.wait(&[&m_sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b1));
}

#[test]
fn a_new_listener_on_a_reused_descriptor_is_waited_on() {
    let run = run("reuse");
    let b = Node::new(&run, Role::Recorder, Delivery::LatestWins).unwrap();
    let waiter = b.waiter().unwrap();
    // Subscribe, wait (registering the listener), close; again and again, so that later
    // listeners get the descriptor numbers of closed ones (closing one also removed it from
    // epoll). Each must still wake a blocked wait.
    for i in 0..6u64 {
        let m_sub = b.subscriber(services::MEASUREMENT, 8).unwrap();
        assert_eq!(waiter.wait(&[&m_sub], Duration::from_millis(2)).unwrap(), WakeReason::Timeout, "round {i}");
        let sender = send_later(&run, Duration::from_millis(20), i as f64);
        assert_eq!(waiter.wait(&[&m_sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b1), "round {i}");
        sender.join().unwrap();
    }
}

#[test]
fn runs_do_not_see_each_other() {
    let (r1, r2) = (run("iso1"), run("iso2"));
    let p1 = Node::new(&r1, Role::Plant, Delivery::Lossless).unwrap();
    let e2 = Node::new(&r2, Role::Estimator, Delivery::Lossless).unwrap();
    let mut publ = p1.publisher(services::MEASUREMENT).unwrap();
    let mut sub = e2.subscriber(services::MEASUREMENT, 8).unwrap();
    publ.send(0, measurement(1.0)).unwrap();
    assert_eq!(sub.poll().unwrap(), 0);
}

#[test]
fn lossless_delivery_never_drops_and_latest_wins_counts_gaps() {
    // Lossless: the local queue (4) is smaller than what is sent (12); poll stops when it is
    // full and the rest waits in iceoryx2 (buffer 16), nothing is lost.
    let run_l = run("lossless");
    let p = Node::new(&run_l, Role::Controller, Delivery::Lossless).unwrap();
    let s = Node::new(&run_l, Role::Plant, Delivery::Lossless).unwrap();
    let mut sub = s.subscriber(services::COMMAND, 4).unwrap();
    let mut publ = p.publisher(services::COMMAND).unwrap();
    for k in 0..12 {
        publ.send(k * 20 * MS, Command::default()).unwrap();
    }
    let mut seen = Vec::new();
    while sub.poll().unwrap() > 0 || !sub.is_empty() {
        seen.extend(sub.drain().map(|c| c.header.seq));
    }
    assert_eq!(seen, (0..12).collect::<Vec<u64>>());
    assert_eq!((sub.stats().dropped, sub.stats().seq_gaps), (0, 0));

    // Latest-wins: iceoryx2 overwrites the oldest of its 16-sample buffer; the gap is counted.
    let run_w = run("latest");
    let p = Node::new(&run_w, Role::Controller, Delivery::LatestWins).unwrap();
    let s = Node::new(&run_w, Role::Plant, Delivery::LatestWins).unwrap();
    let mut sub = s.subscriber(services::COMMAND, 64).unwrap();
    let mut publ = p.publisher(services::COMMAND).unwrap();
    for k in 0..10 {
        publ.send(k * 20 * MS, Command::default()).unwrap();
    }
    sub.poll().unwrap();
    for k in 10..40 {
        publ.send(k * 20 * MS, Command::default()).unwrap();
    }
    sub.poll().unwrap();
    // 0..9 read, 10..23 overwritten, 24..39 (16) read.
    assert_eq!(sub.latest().unwrap().header.seq, 39);
    assert_eq!((sub.stats().received, sub.stats().seq_gaps), (26, 14));
}

#[test]
fn mixed_delivery_modes_cannot_share_a_run() {
    let run = run("mixed");
    let p = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let e = Node::new(&run, Role::Estimator, Delivery::LatestWins).unwrap();
    let _publ = p.publisher(services::MEASUREMENT).unwrap();
    let err = e.subscriber(services::MEASUREMENT, 8).unwrap_err();
    assert!(matches!(err, BridgeError::Ipc { .. }), "{err:?}");
    // The iceoryx2 error is the source, not a string.
    let source = std::error::Error::source(&err).expect("the iceoryx2 error as source");
    assert!(!source.to_string().is_empty());
}

#[test]
fn handshake_sees_every_role_and_late_joiners_get_the_history() {
    let run = run("hello");
    let launcher = Node::new(&run, Role::Launcher, Delivery::Lossless).unwrap();
    let plant = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    // The plant announces before the launcher listens; in its start-up loop it polls, sees
    // the launcher's hello and announces again.
    let mut plant_hs = Handshake::new(&plant).unwrap();
    let mut hs = Handshake::new(&launcher).unwrap();
    plant_hs.poll().unwrap();
    assert!(plant_hs.seen(Role::Launcher).is_some());
    let waiter = launcher.waiter().unwrap();
    hs.wait_for(&waiter, &[Role::Plant, Role::Launcher], Duration::from_secs(10)).unwrap();
    assert_eq!(hs.seen(Role::Plant).unwrap().pid, std::process::id());
    match hs.wait_for(&waiter, &[Role::Plant, Role::Estimator], Duration::from_millis(50)) {
        Err(BridgeError::Timeout { what, peer, .. }) => {
            assert!(what.contains("estimator"), "{what}");
            assert_eq!(peer, Some(Role::Estimator));
        }
        other => panic!("expected a timeout naming the estimator, got {other:?}"),
    }
    assert_eq!(plant.peer(Role::Plant).unwrap(), PeerState::Alive { pid: std::process::id() });
    assert_eq!(plant.peer(Role::Controller).unwrap(), PeerState::Absent);
}

#[test]
fn protocol_mismatch_is_refused_naming_both_versions() {
    let run = run("mismatch");
    let launcher = Node::new(&run, Role::Launcher, Delivery::Lossless).unwrap();
    let impostor = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut hs = Handshake::new(&launcher).unwrap();
    // An estimator built for protocol 999 announces itself (the hello layout is frozen).
    let mut publ = impostor.publisher(services::HELLO).unwrap();
    let mut hello = Hello { magic: HELLO_MAGIC, role: Role::Estimator.code(), pid: 4242, ..Hello::default() };
    hello.header.protocol = 999;
    publ.send_raw(hello).unwrap();
    let waiter = launcher.waiter().unwrap();
    let err = hs.wait_for(&waiter, &[Role::Estimator], Duration::from_secs(10)).unwrap_err();
    match &err {
        BridgeError::ProtocolMismatch { ours, theirs, role, role_code, pid } => {
            assert_eq!((*ours, *theirs), (PROTOCOL_VERSION, 999));
            assert_eq!((*role, *role_code, *pid), (Some(Role::Estimator), Role::Estimator.code(), 4242));
        }
        other => panic!("expected a protocol mismatch, got {other:?}"),
    }
    assert_eq!(err.peer(), Some(Role::Estimator));
    let msg = err.to_string();
    assert!(msg.contains("version 999") && msg.contains(&format!("version {PROTOCOL_VERSION}")), "{msg}");
    assert!(msg.contains("the estimator (pid 4242)"), "{msg}");
    assert!(hs.seen(Role::Estimator).is_none());
}

#[test]
fn status_reporting_and_peer_monitoring() {
    let run = run("status");
    let launcher = Node::new(&run, Role::Launcher, Delivery::Lossless).unwrap();
    let est = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut monitor = PeerMonitor::new(&launcher, &[Role::Estimator]).unwrap();
    let waiter = launcher.waiter().unwrap();
    let mut reporter = StatusReporter::new(&est, Duration::from_secs(3600)).unwrap();
    reporter.set(RunState::Ready, 0).unwrap();
    monitor.wait_all(&waiter, RunState::Ready, Duration::from_secs(10)).unwrap();
    reporter.set(RunState::Running, 0).unwrap();
    for k in 1..=5 {
        reporter.tick(k * MS).unwrap(); // no heartbeat due (period 1 h)
    }
    monitor.poll().unwrap();
    assert_eq!(monitor.status(Role::Estimator).unwrap().run_state(), Some(RunState::Running));
    assert_eq!(monitor.status(Role::Estimator).unwrap().ticks, 0);
    // Silence is detected relative to the last status received.
    std::thread::sleep(Duration::from_millis(30));
    match monitor.check(Duration::from_millis(10)) {
        Err(BridgeError::PeerSilent { role, silent_for }) => {
            assert_eq!(role, Role::Estimator);
            assert!(silent_for >= Duration::from_millis(30), "{silent_for:?}");
        }
        other => panic!("expected PeerSilent, got {other:?}"),
    }
    reporter.set(RunState::Failed, error_code::STAGE).unwrap();
    let err = monitor.wait_all(&waiter, RunState::Done, Duration::from_secs(10)).unwrap_err();
    match err {
        BridgeError::PeerFailed { role, code } => assert_eq!((role, code), (Role::Estimator, error_code::STAGE)),
        other => panic!("expected PeerFailed, got {other:?}"),
    }
    assert_eq!(monitor.status(Role::Estimator).unwrap().ticks, 5);
    assert_eq!(monitor.status(Role::Estimator).unwrap().header.t_sim_ns, 5 * MS);
}

#[test]
fn a_quiet_send_delivers_without_waking_and_the_next_notified_one_wakes() {
    let run = run("quiet");
    let plant = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let estimator = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut sub = estimator.subscriber(services::MEASUREMENT, 256).unwrap();
    let mut publ = plant.publisher(services::MEASUREMENT).unwrap();
    let waiter = estimator.waiter().unwrap();
    for k in 0..3u64 {
        let h = publ.send_quiet(k * MS, measurement(k as f64)).unwrap();
        assert_eq!((h.seq, h.t_sim_ns), (k, k * MS), "stamped like send");
    }
    assert_eq!(waiter.wait(&[&sub], Duration::from_millis(50)).unwrap(), WakeReason::Timeout, "no notification");
    assert_eq!(sub.poll().unwrap(), 3, "but delivered");
    publ.send(3 * MS, measurement(3.0)).unwrap();
    assert_eq!(waiter.wait(&[&sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(1));
    assert_eq!(sub.poll().unwrap(), 1);
    assert_eq!(sub.stats().seq_gaps, 0, "one sequence across quiet and notified sends");
}

/// The lockstep pattern of plant and estimator, many times over: one thread publishes bursts
/// of 20 measurements (notifying each) and then waits for a command; the other waits for
/// every measurement in turn, works a few microseconds on each, and answers the 20th. A
/// lost wake-up shows here as a timeout naming the burst. The race `Waiter::wait` guards
/// against (a notification landing while the listener drains its socket, leaving iceoryx2's
/// event state "notified" with nothing to wake the WaitSet) has a window of about a
/// microsecond: it hung the paper scenario in 2 of 9 launches under `perf record -a -g`, 0
/// of 12 after the fix, and does not show in this test without such perturbation — the
/// test keeps the pattern honest, it does not prove the race gone.
#[test]
fn no_wake_up_is_lost_in_bursts() {
    const BURSTS: u64 = 1500;
    const BURST: u64 = 20;
    let run = run("burst");
    let timeout = Duration::from_secs(5);
    let run2 = run.clone();
    let (ready_tx, ready) = std::sync::mpsc::channel();
    let answer = std::thread::spawn(move || -> Result<(), BridgeError> {
        let node = Node::new(&run2, Role::Estimator, Delivery::Lossless)?;
        let mut meas = node.subscriber(services::MEASUREMENT, 256)?;
        let mut cmd = node.publisher(services::COMMAND)?;
        let waiter = node.waiter()?;
        let _ = ready_tx.send(());
        for k in 0..BURSTS * BURST {
            meas.wait_for(&waiter, k * MS, timeout)?;
            let m = meas.take_at_or_before(k * MS).map(|m| m.header.t_sim_ns);
            assert_eq!(m, Some(k * MS));
            let t = std::time::Instant::now();
            while t.elapsed() < Duration::from_micros(3) {
                std::hint::spin_loop();
            }
            if k % BURST == BURST - 1 {
                cmd.send(k * MS, Command::default())?;
            }
        }
        Ok(())
    });
    let node = Node::new(&run, Role::Plant, Delivery::Lossless).unwrap();
    let mut meas = node.publisher(services::MEASUREMENT).unwrap();
    let mut cmd = node.subscriber(services::COMMAND, 16).unwrap();
    let waiter = node.waiter().unwrap();
    // The subscriber exists before the first sample (a lossless stream loses nothing then).
    ready.recv_timeout(timeout).expect("the answering thread started");
    for b in 0..BURSTS {
        for i in 0..BURST {
            let k = b * BURST + i;
            meas.send(k * MS, measurement(k as f64)).unwrap();
        }
        let last = (b * BURST + BURST - 1) * MS;
        if let Err(e) = cmd.wait_for(&waiter, last, timeout) {
            panic!("burst {b}: {e} (the other side: {:?})", answer.is_finished());
        }
        cmd.take_at_or_before(last);
    }
    answer.join().unwrap().unwrap();
}

/// A child process that exits wakes a wait on its [`ChildWatch`] at once; one still running
/// does not end the wait, nor does a listener's notification report the child.
#[test]
fn a_child_exit_wakes_the_wait_at_once_and_a_running_child_does_not() {
    use rcdpr_bridge::ChildWatch;
    use std::process::Command as Process;
    use std::time::Instant;

    let run = run("child");
    let a = Node::new(&run, Role::Plant, Delivery::LatestWins).unwrap();
    let b = Node::new(&run, Role::Launcher, Delivery::LatestWins).unwrap();
    let mut m_pub = a.publisher(services::MEASUREMENT).unwrap();
    let m_sub = b.subscriber(services::MEASUREMENT, 8).unwrap();
    let waiter = b.waiter().unwrap();

    // Still running: the wait times out; a sample reports the listener only.
    let mut long = Process::new("sleep").arg("30").spawn().unwrap();
    let long_watch = ChildWatch::new(&long).unwrap();
    assert_eq!(long_watch.pid(), long.id());
    assert!(!long_watch.has_exited().unwrap());
    assert_eq!(waiter.wait(&[&m_sub, &long_watch], Duration::from_millis(100)).unwrap(), WakeReason::Timeout);
    m_pub.send(0, measurement(1.0)).unwrap();
    assert_eq!(waiter.wait(&[&m_sub, &long_watch], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b01));

    // A child that exits while we wait: woken at once, long before the timeout.
    let mut short = Process::new("sleep").arg("0.2").spawn().unwrap();
    let short_watch = ChildWatch::new(&short).unwrap();
    let t = Instant::now();
    let r = waiter.wait(&[&m_sub, &long_watch, &short_watch], Duration::from_secs(20)).unwrap();
    let woke = t.elapsed();
    assert_eq!(r, WakeReason::Notified(0b100));
    assert!(woke < Duration::from_secs(5), "woken by the exit, not the timeout: {woke:?}");
    assert!(short_watch.has_exited().unwrap());
    // Exiting is a state: until reaped and dropped, every wait on the watch returns at once.
    assert_eq!(waiter.wait(&[&short_watch], Duration::from_secs(20)).unwrap(), WakeReason::Notified(0b1));
    assert!(short.try_wait().unwrap().is_some_and(|s| s.success()), "reaped without blocking");
    drop(short_watch);

    // Killed while nobody waits on its watch: the next wait on it still sees the exit.
    long.kill().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(waiter.wait(&[&m_sub], Duration::from_millis(20)).unwrap(), WakeReason::Timeout);
    assert_eq!(waiter.wait(&[&m_sub, &long_watch], Duration::from_secs(20)).unwrap(), WakeReason::Notified(0b10));
    long.wait().unwrap();
}

/// Watches and listeners alternate on freed descriptor numbers: each new source is
/// registered afresh and wakes the wait.
#[test]
fn child_watches_and_listeners_on_reused_descriptors() {
    use rcdpr_bridge::ChildWatch;
    use std::process::Command as Process;

    let run = run("reusechild");
    let b = Node::new(&run, Role::Launcher, Delivery::LatestWins).unwrap();
    let waiter = b.waiter().unwrap();
    for i in 0..4u64 {
        let mut child = Process::new("sleep").arg("0.05").spawn().unwrap();
        let watch = ChildWatch::new(&child).unwrap();
        assert_eq!(waiter.wait(&[&watch], Duration::from_secs(20)).unwrap(), WakeReason::Notified(0b1), "round {i}");
        child.wait().unwrap();
        drop(watch);
        let m_sub = b.subscriber(services::MEASUREMENT, 8).unwrap();
        assert_eq!(waiter.wait(&[&m_sub], Duration::from_millis(2)).unwrap(), WakeReason::Timeout, "round {i}");
        let sender = send_later(&run, Duration::from_millis(20), i as f64);
        assert_eq!(waiter.wait(&[&m_sub], Duration::from_secs(5)).unwrap(), WakeReason::Notified(0b1), "round {i}");
        sender.join().unwrap();
    }
}

#[test]
fn the_launchers_running_status_carries_the_monotonic_start() {
    let run = run("t0");
    let launcher = Node::new(&run, Role::Launcher, Delivery::LatestWins).unwrap();
    let plant = Node::new(&run, Role::Plant, Delivery::LatestWins).unwrap();
    let mut monitor = PeerMonitor::new(&plant, &[Role::Launcher]).unwrap();
    let waiter = plant.waiter().unwrap();
    let mut reporter = StatusReporter::new(&launcher, Duration::from_secs(3600)).unwrap();
    monitor.wait_all(&waiter, RunState::Starting, Duration::from_secs(10)).unwrap();
    assert_eq!(monitor.status(Role::Launcher).unwrap().t0_mono_ns, 0, "0 before Running");
    let t0 = rcdpr_bridge::mono_now_ns() + 200_000_000;
    reporter.set_running(t0).unwrap();
    monitor.wait_all(&waiter, RunState::Running, Duration::from_secs(10)).unwrap();
    let s = *monitor.status(Role::Launcher).unwrap();
    assert_eq!((s.t0_mono_ns, s.header.protocol), (t0, PROTOCOL_VERSION));
    reporter.set(RunState::Done, 0).unwrap();
    monitor.wait_all(&waiter, RunState::Done, Duration::from_secs(10)).unwrap();
    assert_eq!(monitor.status(Role::Launcher).unwrap().t0_mono_ns, t0, "kept in later statuses");
}

#[test]
fn a_heartbeat_goes_out_while_waiting_without_counting_a_tick() {
    let run = run("beat");
    let launcher = Node::new(&run, Role::Launcher, Delivery::Lossless).unwrap();
    let est = Node::new(&run, Role::Estimator, Delivery::Lossless).unwrap();
    let mut sub = launcher.subscriber(services::status(Role::Estimator), 16).unwrap();
    let mut reporter = StatusReporter::new(&est, Duration::from_millis(40)).unwrap();
    assert_eq!(reporter.heartbeat(), Duration::from_millis(40));
    reporter.set(RunState::Ready, 0).unwrap();
    reporter.tick(MS).unwrap(); // not due: nothing sent
    assert!(!reporter.beat().unwrap(), "not due right after a send");
    assert!(reporter.until_beat() > Duration::ZERO && reporter.until_beat() <= Duration::from_millis(40));
    sub.poll().unwrap();
    let before: Vec<u64> = sub.drain().map(|s| s.header.seq).collect();
    std::thread::sleep(reporter.until_beat() + Duration::from_millis(5));
    assert_eq!(reporter.until_beat(), Duration::ZERO);
    assert!(reporter.beat().unwrap(), "due after a heartbeat period");
    assert!(!reporter.beat().unwrap(), "and not again at once");
    sub.poll().unwrap();
    let beats: Vec<_> = sub.drain().collect();
    assert_eq!(beats.len(), 1, "one heartbeat (before it: {before:?})");
    let b = beats[0];
    assert_eq!((b.run_state(), b.ticks, b.header.t_sim_ns), (Some(RunState::Ready), 1, MS), "no tick counted");
    assert_eq!(b.header.seq, before.last().unwrap() + 1);
}

#[test]
fn a_wait_on_no_sources_sleeps_for_the_timeout() {
    let run = run("nosrc");
    let node = Node::new(&run, Role::Recorder, Delivery::LatestWins).unwrap();
    let waiter = node.waiter().unwrap();
    let t = std::time::Instant::now();
    assert_eq!(waiter.wait(&[], Duration::from_millis(30)).unwrap(), WakeReason::Timeout);
    assert!(t.elapsed() >= Duration::from_millis(30), "{:?}", t.elapsed());
}
