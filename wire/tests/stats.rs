//! Loop statistics on data with known answers: histogram quantiles within the stated 1/64
//! resolution (exact below 128 ns and at min/max), jitter from the scheduled spacing,
//! deadline misses, realtime clock mapping.

use rcdpr_wire::clock::{Histogram, mono_now_ns, secs_to_ns};
use rcdpr_wire::{Clock, LoopStats, RealtimeClock, WireError};

#[test]
fn histogram_quantiles_of_known_data() {
    let mut h = Histogram::default();
    for v in 1..=100u64 {
        h.record(v);
    }
    // Exact below 128: nearest rank.
    assert_eq!((h.quantile(0.5), h.quantile(0.99), h.quantile(1.0)), (50, 99, 100));
    assert_eq!((h.min(), h.max(), h.count()), (1, 100, 100));
    assert!((h.mean() - 50.5).abs() < 1e-12);

    // 1..=100_000 ns: p50 = 50_000, p99 = 99_000 within 1/64.
    let mut h = Histogram::default();
    for v in 1..=100_000u64 {
        h.record(v);
    }
    for (q, want) in [(0.5, 50_000.0), (0.99, 99_000.0), (0.1, 10_000.0)] {
        let got = h.quantile(q) as f64;
        assert!((got - want).abs() / want <= 1.0 / 64.0, "q{q}: {got} vs {want}");
    }
    assert_eq!(h.max(), 100_000);

    // A constant is reported exactly (clamped to [min, max]).
    let mut h = Histogram::default();
    for _ in 0..10 {
        h.record(1_234_567);
    }
    assert_eq!((h.quantile(0.5), h.quantile(0.99)), (1_234_567, 1_234_567));
    assert_eq!(Histogram::default().quantile(0.5), 0);
    // The largest values fit.
    let mut h = Histogram::default();
    h.record(u64::MAX);
    assert_eq!(h.quantile(0.5), u64::MAX);
}

#[test]
fn loop_stats_jitter_lateness_misses() {
    let period = 1_000_000u64; // 1 ms
    let mut s = LoopStats::new(period);
    // 100 ticks on time except: tick 10 starts 300 µs late, tick 50 starts 1.5 ms late.
    for k in 0..100u64 {
        let scheduled = 10_000_000_000 + k * period;
        let late = match k {
            10 => 300_000,
            50 => 1_500_000,
            _ => 0,
        };
        s.record_tick(scheduled, scheduled + late);
    }
    for age in [0u64, 1_000_000, 2_000_000, 3_000_000] {
        s.record_age(age);
    }
    let t = s.summary();
    assert_eq!(t.ticks, 100);
    assert_eq!(t.deadline_misses, 1, "only the tick more than one period late");
    // Jitter: ticks 10, 11, 50, 51 deviate (300, 300, 1500, 1500 µs), the rest 0.
    assert_eq!(t.jitter_p50_s, 0.0);
    assert!((t.jitter_max_s - 1.5e-3).abs() < 1e-12);
    assert!((t.jitter_p99_s - 1.5e-3).abs() / 1.5e-3 <= 1.0 / 64.0);
    assert!((t.lateness_max_s - 1.5e-3).abs() < 1e-12);
    assert_eq!(t.lateness_p50_s, 0.0);
    assert_eq!(t.age_count, 4);
    assert!((t.age_max_s - 3e-3).abs() < 1e-12);
    assert!((t.age_p50_s - 1e-3).abs() / 1e-3 <= 1.0 / 64.0);
    assert_eq!(t.period_s, 1e-3);
}

#[test]
fn realtime_clock_maps_sim_to_monotonic_time() {
    let c = RealtimeClock::from_mono(1_000_000_000, 5.0).unwrap();
    assert_eq!(c.t0_mono_ns(), 1_000_000_000);
    assert_eq!(c.mono_at(0), 1_000_000_000);
    assert_eq!(c.mono_at(secs_to_ns(10.0)), 1_000_000_000 + secs_to_ns(2.0));
    assert_eq!(c.sim_at(1_000_000_000 + secs_to_ns(2.0)), secs_to_ns(10.0));
    assert_eq!(c.sim_at(0), 0);
    assert!(matches!(RealtimeClock::from_mono(0, 0.0), Err(WireError::InvalidClock(_))));
    assert!(matches!(Clock::realtime_from_mono(0, f64::NAN), Err(WireError::InvalidClock(_))));
    // Long past (1 s after boot): pacing returns at once, reporting the lateness.
    let tick = Clock::Realtime(c).pace(0);
    assert_eq!(tick.scheduled_mono_ns, 1_000_000_000);
    assert!(tick.lateness_ns() > 0);
    let tick = Clock::Lockstep.pace(123);
    assert_eq!(tick.lateness_ns(), 0);
}

/// Pacing sleeps to absolute `CLOCK_MONOTONIC` deadlines: each tick starts at or after its
/// deadline (never before), ticks do not drift apart however long each sleep was, and the
/// monotonic clock is `Instant`'s.
#[test]
fn realtime_pacing_hits_absolute_monotonic_deadlines() {
    let before = std::time::Instant::now();
    let now = mono_now_ns();
    let t0 = now + 20_000_000; // 20 ms from now
    let clock = Clock::realtime_from_mono(t0, 2.0).unwrap(); // twice real time: 10 ms sim = 5 ms
    let mut stats = LoopStats::new(5_000_000);
    for k in 0..10u64 {
        let tick = clock.pace(k * 10_000_000);
        assert_eq!(tick.scheduled_mono_ns, t0 + k * 5_000_000);
        assert!(tick.actual_mono_ns >= tick.scheduled_mono_ns, "tick {k} started early: {tick:?}");
        assert!(tick.actual_mono_ns <= mono_now_ns());
        stats.record(tick);
    }
    let t = stats.summary();
    assert_eq!(t.ticks, 10);
    // Generous bounds for a loaded CI machine; what matters is that lateness does not add up.
    assert!(t.lateness_max_s < 0.05, "lateness {t:?}");
    // Instant runs on the same clock: what it measured brackets what mono_now_ns did.
    let mono = mono_now_ns() - now;
    let inst = before.elapsed().as_nanos() as u64;
    assert!(mono <= inst && inst - mono < 5_000_000, "mono {mono} ns vs Instant {inst} ns");
}

/// A busy-wait window: the sleep ends `spin` before each deadline and the rest is spun, so
/// a tick still starts at or after its deadline, never before, and what was spun is at
/// most the window plus the spin past the deadline.
#[test]
fn busy_waiting_ends_at_the_deadline_not_before() {
    let t0 = mono_now_ns() + 5_000_000;
    let clock = RealtimeClock::from_mono(t0, 1.0).unwrap();
    let spin = 200_000; // 200 µs
    let mut spun_any = false;
    for k in 0..20u64 {
        let w = clock.wait_until(k * 1_000_000, spin);
        assert_eq!(w.tick.scheduled_mono_ns, t0 + k * 1_000_000);
        assert!(w.tick.actual_mono_ns >= w.tick.scheduled_mono_ns, "tick {k} started early: {w:?}");
        assert!(w.spun_ns <= spin + w.tick.lateness_ns(), "tick {k} spun more than its window: {w:?}");
        spun_any |= w.spun_ns > 0;
    }
    // 20 sleeps that each end 200 µs early: unless every one overslept, some spinning happened.
    assert!(spun_any, "no tick spun");
    // Without a window nothing is spun.
    let w = clock.wait_until(25_000_000, 0);
    assert_eq!((w.spun_ns, w.overslept), (0, false));
}
