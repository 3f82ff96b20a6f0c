//! The process-wide termination latch. A binary of its own: the latch is never cleared, so
//! it would end the waits of every test sharing the process.

use core::time::Duration;
use std::time::Instant;

use rcdpr_bridge::{Delivery, Node, Role, RunId, Signals, WakeReason, services, termination};

#[test]
fn a_request_is_sticky_and_wakes_a_sleeping_waiter_in_another_thread() {
    let run = RunId::new(&format!("{}-term", RunId::fresh())).unwrap();
    // Signals::Default: the latch alone, no signal handler (the test harness keeps its own).
    let node = Node::with_signals(&run, Role::Plant, Delivery::LatestWins, Signals::Default).unwrap();
    let sub = node.subscriber(services::COMMAND, 4).unwrap();
    let waiter = node.waiter().unwrap();
    assert!(!termination::termination_requested());
    assert!(!node.termination_requested());
    assert_eq!(waiter.wait(&[&sub], Duration::from_millis(5)).unwrap(), WakeReason::Timeout);

    let requester = std::thread::spawn(|| {
        std::thread::sleep(Duration::from_millis(50));
        termination::request_termination();
    });
    let t = Instant::now();
    assert_eq!(waiter.wait(&[&sub], Duration::from_secs(10)).unwrap(), WakeReason::Terminated);
    assert!(t.elapsed() < Duration::from_secs(5), "woken by the request, not the timeout: {:?}", t.elapsed());
    requester.join().unwrap();

    // Sticky, for every check, and for waiters created afterwards (with no sources too).
    for _ in 0..3 {
        assert!(termination::termination_requested());
        assert!(node.termination_requested());
        assert_eq!(waiter.wait(&[&sub], Duration::from_secs(10)).unwrap(), WakeReason::Terminated);
    }
    let later = node.waiter().unwrap();
    assert_eq!(later.wait(&[], Duration::from_secs(10)).unwrap(), WakeReason::Terminated);
    let mut sub = sub;
    let err = sub.wait_for(&later, 0, Duration::from_secs(10)).unwrap_err();
    assert!(matches!(err, rcdpr_bridge::BridgeError::Terminated), "{err:?}");
}

const CHILD_ENV: &str = "RCDPR_BRIDGE_TERM_CHILD";

/// The child of [`a_signal_is_reported_to_every_check`]: a node that handles signals sends
/// itself SIGTERM; iceoryx2 alone would report it to the first check only.
#[test]
fn signal_child() {
    if std::env::var(CHILD_ENV).is_err() {
        return;
    }
    let run = RunId::new(&std::env::var(CHILD_ENV).unwrap()).unwrap();
    let node = Node::new(&run, Role::Estimator, Delivery::LatestWins).unwrap();
    let waiter = node.waiter().unwrap();
    assert!(!node.termination_requested());
    rustix::process::kill_process(rustix::process::getpid(), rustix::process::Signal::TERM).unwrap();
    let t = Instant::now();
    while !termination::termination_requested() {
        assert!(t.elapsed() < Duration::from_secs(5), "the signal was never reported");
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(node.termination_requested(), "latched: the second check sees it too");
    assert!(termination::termination_requested());
    assert_eq!(waiter.wait(&[], Duration::from_secs(10)).unwrap(), WakeReason::Terminated);
    println!("child saw the signal at every check");
}

#[test]
fn a_signal_is_reported_to_every_check() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let run = format!("{}-sig", RunId::fresh());
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "signal_child", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, &run)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "child failed: {:?}\n{stdout}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("child saw the signal at every check"), "{stdout}");
}
