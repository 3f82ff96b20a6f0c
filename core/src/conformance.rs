//! The port contract as a test suite: what every [`Inbox`] implementation must do, written
//! once and run against each (the in-memory port and the impairment wrapper in this
//! crate's tests, the iceoryx2 port in `bridge/tests/ports.rs`; a new
//! transport runs it against its own). Each case takes a fresh [`Harness`] — a producer's
//! end and a consumer's inbox of the estimate channel — and panics with the case's name and
//! what differed.
//!
//! The contract (module [`crate::ports`]): samples are delivered in order, checked at the
//! consumer edge ([`crate::check`]), and
//! - [`Inbox::wait_for`]`(t)` returns once the producer has delivered a sample stamped ≥ `t`
//!   (delayed or not, accepted or rejected with a plausible stamp), and fails — never hangs
//!   — for one that does not come;
//! - [`Inbox::take_newest_upto`]`(t)` returns the newest sample *released* by `t` (stamp +
//!   the port's delay) with the stamp it was sent with, and drops the older ones;
//! - [`Inbox::take_next_upto`]`(t)` returns the oldest released one;
//! - a dropped sample is never returned, every other one is;
//! - a bad sample is rejected, counted by reason and never returned; after
//!   [`crate::check::REJECT_IN_A_ROW`] in a row the port refuses with
//!   [`crate::check::BadSamples`] naming the publisher.

use rcdpr_wire::{Estimate, Message, PROTOCOL_VERSION, Role};

use crate::check::REJECT_IN_A_ROW;
use crate::error::{RuntimeError, chain};
use crate::ports::Inbox;

/// A transport under test: one channel (the estimate), its producer and its consumer.
pub trait Harness {
    /// Publishes `e` as the producer (header as given) and makes sure it is on its way.
    fn send(&mut self, e: Estimate) -> Result<(), RuntimeError>;
    /// The consumer's inbox.
    fn inbox(&mut self) -> &mut dyn Inbox<Estimate>;
    /// How long after its stamp the port releases a sample, ns (0: not impaired).
    fn delay_ns(&self) -> u64 {
        0
    }
    /// Whether the port loses the sample of tick `k` on the way (an impairment's drop or
    /// decimation; a transport of the contract loses none).
    fn dropped(&self, _k: u64) -> bool {
        false
    }
}

/// Plant ticks of 1 ms: a sample's stamp.
const MS: u64 = 1_000_000;
/// A horizon no sample of the suite reaches.
const FAR: u64 = 1 << 62;

/// A good estimate of tick `k` (1 ms ticks) with sequence number `seq`.
pub fn estimate(seq: u64, k: u64) -> Estimate {
    let mut e = Estimate::default();
    let h = e.header_mut();
    h.seq = seq;
    h.t_sim_ns = k * MS;
    h.protocol = PROTOCOL_VERSION;
    h.source = Role::Estimator.code();
    e
}

fn stamp(e: &Option<Estimate>) -> Option<u64> {
    e.map(|e| e.header().t_sim_ns / MS)
}

/// Every case, each on a fresh harness from `make`.
pub fn run_all(make: &mut dyn FnMut() -> Box<dyn Harness>) {
    delivers_in_order_and_takes_the_newest_released(&mut *make());
    takes_the_oldest_released_one_by_one(&mut *make());
    wait_for_follows_the_producer_and_fails_for_what_does_not_come(&mut *make());
    rejects_counts_and_never_returns_a_bad_sample(&mut *make());
    refuses_a_channel_of_bad_samples_naming_the_publisher(&mut *make());
    hands_over_exactly_the_samples_not_dropped(&mut *make());
}

/// The names of the cases [`run_all`] runs, in order.
pub const CASES: [&str; 6] = [
    "delivers_in_order_and_takes_the_newest_released",
    "takes_the_oldest_released_one_by_one",
    "wait_for_follows_the_producer_and_fails_for_what_does_not_come",
    "rejects_counts_and_never_returns_a_bad_sample",
    "refuses_a_channel_of_bad_samples_naming_the_publisher",
    "hands_over_exactly_the_samples_not_dropped",
];

/// Ticks 1..=5 sent; the newest released by tick 3 (+ delay) is tick 3, the older ones are
/// gone, the later ones stay.
pub fn delivers_in_order_and_takes_the_newest_released(h: &mut dyn Harness) {
    let d = h.delay_ns();
    for k in 1..=5 {
        h.send(estimate(k, k)).expect("send");
    }
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    inbox.wait_for(5 * MS, &|| "tick 5".into()).expect("wait_for tick 5");
    let e = inbox.take_newest_upto(3 * MS + d).expect("take");
    assert_eq!(stamp(&e), Some(3), "newest released by tick 3 keeps its own stamp");
    assert_eq!(e.map(|e| e.header().seq), Some(3));
    assert_eq!(stamp(&inbox.take_newest_upto(3 * MS + d).expect("take")), None, "taken once, older ones dropped");
    assert_eq!(stamp(&inbox.take_newest_upto(5 * MS + d).expect("take")), Some(5), "the later ones stayed");
    assert_eq!(inbox.rejected().total(), 0);
}

/// `take_next_upto` hands over every released sample, oldest first, and nothing unreleased.
pub fn takes_the_oldest_released_one_by_one(h: &mut dyn Harness) {
    let d = h.delay_ns();
    for k in 1..=3 {
        h.send(estimate(k, k)).expect("send");
    }
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    inbox.wait_for(3 * MS, &|| "tick 3".into()).expect("wait_for tick 3");
    assert_eq!(stamp(&inbox.take_next_upto(d).expect("take")), None, "nothing released before tick 1");
    for k in 1..=3 {
        assert_eq!(stamp(&inbox.take_next_upto(3 * MS + d).expect("take")), Some(k));
    }
    assert_eq!(stamp(&inbox.take_next_upto(FAR).expect("take")), None);
}

/// A wait returns once the producer reached the stamp, delayed or not; a wait for a sample
/// never sent is an error (a schedule violation in memory, a timeout over a transport).
pub fn wait_for_follows_the_producer_and_fails_for_what_does_not_come(h: &mut dyn Harness) {
    h.send(estimate(1, 1)).expect("send");
    h.send(estimate(2, 2)).expect("send");
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    inbox.wait_for(2 * MS, &|| "tick 2".into()).expect("wait_for tick 2 (the producer is there)");
    inbox.wait_for(MS, &|| "tick 1".into()).expect("a wait for what is already there returns at once");
    let err = inbox.wait_for(3 * MS, &|| "the estimate of tick 3".into()).expect_err("tick 3 was never sent");
    let err = chain(&err);
    assert!(err.contains("the estimate of tick 3"), "the error names what was awaited: {err}");
}

/// A NaN sample between good ones: rejected and counted as `non_finite`, never returned;
/// it still shows the producer's progress (a wait for its tick returns).
pub fn rejects_counts_and_never_returns_a_bad_sample(h: &mut dyn Harness) {
    let d = h.delay_ns();
    let mut bad = estimate(2, 2);
    bad.x[0] = f64::NAN;
    h.send(estimate(1, 1)).expect("send");
    h.send(bad).expect("send");
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    inbox.wait_for(2 * MS, &|| "tick 2".into()).expect("a rejected sample with a good stamp ends the wait");
    assert_eq!(stamp(&inbox.take_newest_upto(2 * MS + d).expect("take")), Some(1), "the NaN sample is not returned");
    h.send(estimate(3, 3)).expect("send");
    let inbox = h.inbox();
    inbox.wait_for(3 * MS, &|| "tick 3".into()).expect("wait_for tick 3");
    assert_eq!(stamp(&inbox.take_newest_upto(3 * MS + d).expect("take")), Some(3));
    let r = inbox.rejected().to_json();
    assert_eq!(inbox.rejected().total(), 1, "{r}");
    assert_eq!(r["non_finite"], 1, "{r}");
}

/// [`REJECT_IN_A_ROW`] samples of the wrong protocol in a row: the port refuses, naming the
/// estimator as their publisher.
pub fn refuses_a_channel_of_bad_samples_naming_the_publisher(h: &mut dyn Harness) {
    for k in 1..=u64::from(REJECT_IN_A_ROW) {
        let mut e = estimate(k, k);
        e.header_mut().protocol = PROTOCOL_VERSION + 1;
        h.send(e).expect("send");
    }
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    let err = (|| -> Result<(), RuntimeError> {
        inbox.wait_for(u64::from(REJECT_IN_A_ROW) * MS, &|| "the last tick".into())?;
        inbox.take_newest_upto(FAR)?;
        Ok(())
    })()
    .expect_err("a channel of bad samples is refused");
    let RuntimeError::BadSamples(bad) = &err else { panic!("not BadSamples: {err}") };
    assert_eq!(bad.publisher, Role::Estimator, "{err}");
    assert_eq!(bad.in_a_row, REJECT_IN_A_ROW);
}

/// Ticks 1..=40 sent; read one by one, the port hands over every sample it does not drop,
/// in order, and none it drops; waits follow the producer through the dropped ones.
pub fn hands_over_exactly_the_samples_not_dropped(h: &mut dyn Harness) {
    let d = h.delay_ns();
    const N: u64 = 40;
    for k in 1..=N {
        h.send(estimate(k, k)).expect("send");
    }
    let expected: Vec<u64> = (1..=N).filter(|&k| !h.dropped(k)).collect();
    let inbox = h.inbox();
    inbox.set_horizon(FAR);
    inbox.wait_for(N * MS, &|| "the last tick".into()).expect("wait_for the last tick");
    let mut got = Vec::new();
    while let Some(e) = inbox.take_next_upto(N * MS + d).expect("take") {
        got.push(e.header().t_sim_ns / MS);
    }
    assert_eq!(got, expected, "the samples handed over");
}
