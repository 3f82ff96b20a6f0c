//! The port contract ([`rcdpr_core::conformance`]) against the in-memory port and the
//! impairment wrapper around it (a fixed 20 ms delay: every sample released 20 ms after its
//! stamp). The iceoryx2 port runs the same suite in `bridge/tests/ports.rs`.

use rcdpr_core::conformance::{self, Harness};
use rcdpr_core::ports::MemTopic;
use rcdpr_core::{
    Fate, Impaired, ImpairmentEntry, Impairments, Inbox, MemInbox, Rates, ReleaseClock, RuntimeError, Schedule,
};
use rcdpr_wire::{Estimate, TopicKind};

struct Mem {
    topic: MemTopic<Estimate>,
    inbox: MemInbox<Estimate>,
}

impl Mem {
    fn new() -> Mem {
        let mut topic = MemTopic::default();
        let inbox = topic.subscribe();
        Mem { topic, inbox }
    }
}

impl Harness for Mem {
    fn send(&mut self, e: Estimate) -> Result<(), RuntimeError> {
        self.topic.publish(e);
        Ok(())
    }
    fn inbox(&mut self) -> &mut dyn Inbox<Estimate> {
        &mut self.inbox
    }
}

#[test]
fn the_in_memory_port_keeps_the_port_contract() {
    conformance::run_all(&mut || Box::new(Mem::new()));
}

/// The impairment wrapper over an in-memory port (the inner port is leaked: the wrapper
/// borrows it for the harness's life, a test's).
struct Delayed {
    topic: &'static mut MemTopic<Estimate>,
    port: Impaired<'static, Estimate>,
    model: Impairments,
}

const DELAY_MS: f64 = 20.0;

impl Delayed {
    fn new() -> Delayed {
        Delayed::with_drops(0.0)
    }
    fn with_drops(drop_prob: f64) -> Delayed {
        let topic: &'static mut MemTopic<Estimate> = Box::leak(Box::default());
        let inner: &'static mut MemInbox<Estimate> = Box::leak(Box::new(topic.subscribe()));
        let rates = Rates { plant_hz: 1000.0, estimator_hz: 1000.0, lqr_hz: 50.0, ff_hz: 2.0 };
        let sched = Schedule::new(rates, 10.0, false).expect("schedule");
        let entry = ImpairmentEntry {
            channel: "estimate".into(),
            delay_ms: DELAY_MS,
            jitter_ms: 0.0,
            jitter: Default::default(),
            drop_prob,
            every: 1,
        };
        let model = Impairments::of(&[entry], 7, sched).expect("impaired");
        Delayed { topic, port: Impaired::new(inner, model.clone(), TopicKind::Estimate, ReleaseClock::Sim), model }
    }
}

impl Harness for Delayed {
    fn send(&mut self, e: Estimate) -> Result<(), RuntimeError> {
        self.topic.publish(e);
        Ok(())
    }
    fn inbox(&mut self) -> &mut dyn Inbox<Estimate> {
        &mut self.port
    }
    fn delay_ns(&self) -> u64 {
        (DELAY_MS * 1e6) as u64
    }
    fn dropped(&self, k: u64) -> bool {
        self.model.fate(TopicKind::Estimate, k) == Fate::Dropped
    }
}

#[test]
fn the_impairment_wrapper_keeps_the_port_contract() {
    conformance::run_all(&mut || Box::new(Delayed::new()));
}

#[test]
fn the_impairment_wrapper_with_drops_hands_over_exactly_what_it_does_not_drop() {
    let h = Delayed::with_drops(0.25);
    let lost = (1..=40).filter(|&k| h.dropped(k)).count();
    assert!((3..=17).contains(&lost), "a quarter of 40 lost, give or take: {lost}");
    conformance::hands_over_exactly_the_samples_not_dropped(&mut Delayed::with_drops(0.25));
}
