//! Clocks: what paces a stage loop. Time is an input to the stages; only the clock differs
//! between a lockstep and a realtime run.
//!
//! - [`Clock::Lockstep`]: no wall clock at all. The stage loop advances sim time itself and
//!   blocks only on data (`Subscriber::wait_for`), so a run is as fast as the slowest stage
//!   allows and deterministic.
//! - [`Clock::Realtime`]: sim time `t` is due at `t0_mono + t / speed` on `CLOCK_MONOTONIC`,
//!   with `t0_mono` shared by all processes of the run (the launcher's `Running` status
//!   carries it, [`crate::Status::t0_mono_ns`]). On Linux `CLOCK_MONOTONIC` is one clock for
//!   every process of the machine (`std::time::Instant` is the same clock, but cannot be
//!   sent). Each tick sleeps to an absolute deadline (`clock_nanosleep(CLOCK_MONOTONIC,
//!   TIMER_ABSTIME)`), so sleeping never accumulates drift, and a step of the system clock
//!   (`CLOCK_REALTIME`, set by hand or by NTP) neither stalls nor bursts a run.
//!
//! Wall stamps (`t_wall_send_ns`, [`wall_now_ns`]) stay on `CLOCK_REALTIME`: they are for
//! latency statistics only. [`LoopStats`] collects period jitter and lateness (monotonic
//! ns, from [`Tick`]), deadline misses and sample ages in fixed histograms (no allocation
//! per tick).

use std::time::{SystemTime, UNIX_EPOCH};

use rustix::time::{ClockId, Timespec};

use crate::error::WireError;

/// Wall-clock now, ns since the UNIX epoch (`CLOCK_REALTIME`, shared by all processes).
/// For send stamps and latency statistics; never for pacing.
pub fn wall_now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Monotonic now, ns (`CLOCK_MONOTONIC`: since an arbitrary point, typically boot; one
/// clock for every process of a Linux machine, never stepped). Realtime pacing and loop
/// statistics use it.
pub fn mono_now_ns() -> u64 {
    let t = rustix::time::clock_gettime(ClockId::Monotonic);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// Seconds → integer nanoseconds, rounded to nearest (sim-time stamps).
pub fn secs_to_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Integer nanoseconds → seconds.
pub fn ns_to_secs(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

/// How a stage loop is paced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Sim time advanced by the stage loop; never sleeps.
    Lockstep,
    /// Paced at `speed` × real time from the shared start `t0_mono_ns` (`CLOCK_MONOTONIC`).
    Realtime(RealtimeClock),
}

/// One tick's timing, as returned by [`Clock::pace`]; `CLOCK_MONOTONIC` ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// When the tick was due, monotonic ns (lockstep: = `actual_mono_ns`).
    pub scheduled_mono_ns: u64,
    /// When the loop actually got there, monotonic ns.
    pub actual_mono_ns: u64,
}

impl Tick {
    /// How late the tick started, ns (0 if early or on time).
    pub fn lateness_ns(&self) -> u64 {
        self.actual_mono_ns.saturating_sub(self.scheduled_mono_ns)
    }
}

impl Clock {
    /// A realtime clock (validated) starting at `t0_mono_ns` (`CLOCK_MONOTONIC`).
    pub fn realtime_from_mono(t0_mono_ns: u64, speed: f64) -> Result<Clock, WireError> {
        RealtimeClock::from_mono(t0_mono_ns, speed).map(Clock::Realtime)
    }
    /// Waits until sim time `t_sim_ns` is due (realtime) or returns at once (lockstep).
    pub fn pace(&self, t_sim_ns: u64) -> Tick {
        match self {
            Clock::Lockstep => {
                let now = mono_now_ns();
                Tick { scheduled_mono_ns: now, actual_mono_ns: now }
            }
            Clock::Realtime(c) => c.sleep_until(t_sim_ns),
        }
    }
    /// True for [`Clock::Lockstep`].
    pub fn is_lockstep(&self) -> bool {
        matches!(self, Clock::Lockstep)
    }
}

/// Maps sim time to monotonic time: `t_mono = t0_mono + t_sim / speed` (`CLOCK_MONOTONIC` ns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealtimeClock {
    t0_mono_ns: u64,
    speed: f64,
}

impl RealtimeClock {
    /// Sim time 0 is due at `t0_mono_ns` ([`mono_now_ns`] scale); `speed` must be finite
    /// and > 0 (1 = real time, 5 = five times faster).
    ///
    /// (Up to protocol 1 this was `new(t0_wall_ns, speed)` on `CLOCK_REALTIME`; the new
    /// name makes a caller still passing a wall time fail to compile instead of sleeping
    /// for decades.)
    pub fn from_mono(t0_mono_ns: u64, speed: f64) -> Result<RealtimeClock, WireError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(WireError::InvalidClock(format!("speed must be finite and > 0, got {speed}")));
        }
        Ok(RealtimeClock { t0_mono_ns, speed })
    }
    /// The shared start, `CLOCK_MONOTONIC` ns.
    pub fn t0_mono_ns(&self) -> u64 {
        self.t0_mono_ns
    }
    /// The speed factor.
    pub fn speed(&self) -> f64 {
        self.speed
    }
    /// The monotonic time at which sim time `t_sim_ns` is due.
    pub fn mono_at(&self, t_sim_ns: u64) -> u64 {
        self.t0_mono_ns + (t_sim_ns as f64 / self.speed).round() as u64
    }
    /// The sim time due at monotonic time `t_mono_ns` (0 before the start).
    pub fn sim_at(&self, t_mono_ns: u64) -> u64 {
        (t_mono_ns.saturating_sub(self.t0_mono_ns) as f64 * self.speed).round() as u64
    }
    /// Sleeps (no spinning) until `t_sim_ns` is due, to an absolute `CLOCK_MONOTONIC`
    /// deadline; returns at once if it already is. A signal does not cut the sleep short.
    pub fn sleep_until(&self, t_sim_ns: u64) -> Tick {
        self.wait_until(t_sim_ns, 0).tick
    }
    /// Waits until `t_sim_ns` is due: sleeps to an absolute `CLOCK_MONOTONIC` deadline
    /// `spin_ns` before it, then spins on `CLOCK_MONOTONIC` to the deadline itself, so the
    /// wake-up latency of the sleep (timer interrupt, scheduler, a VM's timer emulation:
    /// tens of µs) is paid before the deadline instead of after it. `spin_ns = 0`: sleep
    /// only. Returns at once if the tick is already due.
    pub fn wait_until(&self, t_sim_ns: u64, spin_ns: u64) -> Wait {
        let scheduled = self.mono_at(t_sim_ns);
        let wake = scheduled.saturating_sub(spin_ns);
        let deadline = Timespec { tv_sec: (wake / 1_000_000_000) as i64, tv_nsec: (wake % 1_000_000_000) as _ };
        let mut now = mono_now_ns();
        while now < wake {
            // EINTR: sleep again to the same deadline; other errors cannot happen with a
            // valid clock and timespec, but would only end the sleep early.
            if let Err(e) = rustix::thread::clock_nanosleep_absolute(ClockId::Monotonic, &deadline)
                && e != rustix::io::Errno::INTR
            {
                break;
            }
            now = mono_now_ns();
        }
        let woke = now;
        while now < scheduled {
            core::hint::spin_loop();
            now = mono_now_ns();
        }
        Wait {
            tick: Tick { scheduled_mono_ns: scheduled, actual_mono_ns: now },
            spun_ns: now - woke,
            overslept: spin_ns > 0 && woke > scheduled,
        }
    }
}

/// What [`RealtimeClock::wait_until`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wait {
    /// When the tick was due and when the loop got there.
    pub tick: Tick,
    /// Time spent spinning after the sleep, ns.
    pub spun_ns: u64,
    /// With a spin window: the sleep itself ended after the deadline (the window was
    /// shorter than the wake-up latency, or the thread was preempted).
    pub overslept: bool,
}

/// A log-linear histogram of non-negative integers (ns) with 64 sub-buckets per power of
/// two: every value is resolved to within 1/64 ≈ 1.6 % (exactly below 128). Fixed storage
/// (≈ 21 kB) allocated once; the exact minimum and maximum are kept beside it.
#[derive(Debug, Clone)]
pub struct Histogram {
    counts: Box<[u64]>,
    n: u64,
    min: u64,
    max: u64,
    sum: f64,
}

const SUB_BITS: u32 = 6;
const SUB: u64 = 1 << SUB_BITS;
const N_BUCKETS: usize = ((64 - SUB_BITS as usize) + 1) * SUB as usize;

impl Default for Histogram {
    fn default() -> Self {
        Histogram { counts: vec![0; N_BUCKETS].into_boxed_slice(), n: 0, min: u64::MAX, max: 0, sum: 0.0 }
    }
}

impl Histogram {
    fn bucket(v: u64) -> usize {
        if v < 2 * SUB {
            return v as usize;
        }
        let e = 63 - v.leading_zeros(); // v in [2^e, 2^(e+1)), e ≥ SUB_BITS + 1
        let shift = e - SUB_BITS;
        let mantissa = (v >> shift) - SUB; // 0..SUB
        ((shift as u64 + 1) * SUB + mantissa) as usize
    }
    /// The smallest and largest value of bucket `b`.
    fn bucket_range(b: usize) -> (u64, u64) {
        let b = b as u64;
        if b < 2 * SUB {
            return (b, b);
        }
        let shift = b / SUB - 1;
        let mantissa = b % SUB;
        let lo = (SUB + mantissa) << shift;
        (lo, lo + ((1u64 << shift) - 1))
    }
    /// Adds one value.
    pub fn record(&mut self, v: u64) {
        self.counts[Self::bucket(v)] += 1;
        self.n += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        self.sum += v as f64;
    }
    /// Number of values.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Exact maximum (0 when empty).
    pub fn max(&self) -> u64 {
        self.max
    }
    /// Exact minimum (0 when empty).
    pub fn min(&self) -> u64 {
        if self.n == 0 { 0 } else { self.min }
    }
    /// Mean (0 when empty).
    pub fn mean(&self) -> f64 {
        if self.n == 0 { 0.0 } else { self.sum / self.n as f64 }
    }
    /// The `q`-quantile (`q` in [0, 1]), nearest-rank: the value of rank `⌈q n⌉`, reported
    /// as the middle of its bucket clamped to the exact [min, max]; 0 when empty.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let (lo, hi) = Self::bucket_range(b);
                return (lo + (hi - lo) / 2).clamp(self.min, self.max);
            }
        }
        self.max
    }
}

/// Timing statistics of one loop: period jitter, lateness, deadline misses, sample age and
/// transport latency. All inputs in ns; nothing allocates after [`LoopStats::new`].
#[derive(Debug, Clone)]
pub struct LoopStats {
    period_ns: u64,
    miss_threshold_ns: u64,
    last: Option<(u64, u64)>,
    ticks: u64,
    misses: u64,
    jitter: Histogram,
    lateness: Histogram,
    age: Histogram,
    latency: Histogram,
}

/// What [`LoopStats::summary`] reports; seconds as `f64`, counts as `u64`. Plain data, for
/// the root crate to serialise under `timing` in `metrics.json`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimingSummary {
    /// Nominal period of the loop, s.
    pub period_s: f64,
    /// Ticks recorded.
    pub ticks: u64,
    /// Period jitter |actual period − scheduled period|: median, s.
    pub jitter_p50_s: f64,
    /// … 99th percentile, s.
    pub jitter_p99_s: f64,
    /// … maximum (exact), s.
    pub jitter_max_s: f64,
    /// Lateness (actual − scheduled start of a tick): median, s.
    pub lateness_p50_s: f64,
    /// … 99th percentile, s.
    pub lateness_p99_s: f64,
    /// … maximum (exact), s.
    pub lateness_max_s: f64,
    /// Ticks that started later than the miss threshold (default: one period).
    pub deadline_misses: u64,
    /// Ages recorded.
    pub age_count: u64,
    /// Age of the samples used (tick time − sample stamp): median, s.
    pub age_p50_s: f64,
    /// … 99th percentile, s.
    pub age_p99_s: f64,
    /// … maximum (exact), s.
    pub age_max_s: f64,
    /// Latencies recorded.
    pub latency_count: u64,
    /// Transport latency (receive wall time − `t_wall_send_ns`): median, s.
    pub latency_p50_s: f64,
    /// … 99th percentile, s.
    pub latency_p99_s: f64,
    /// … maximum (exact), s.
    pub latency_max_s: f64,
}

impl LoopStats {
    /// Statistics of a loop with nominal period `period_ns`; a tick is a deadline miss when
    /// it starts more than one period late (the next tick was already due).
    pub fn new(period_ns: u64) -> LoopStats {
        LoopStats::with_miss_threshold(period_ns, period_ns)
    }
    /// As [`LoopStats::new`] with an explicit deadline-miss threshold (lateness, ns).
    pub fn with_miss_threshold(period_ns: u64, miss_threshold_ns: u64) -> LoopStats {
        LoopStats {
            period_ns,
            miss_threshold_ns,
            last: None,
            ticks: 0,
            misses: 0,
            jitter: Histogram::default(),
            lateness: Histogram::default(),
            age: Histogram::default(),
            latency: Histogram::default(),
        }
    }
    /// Records a tick that was due at `scheduled_ns` and started at `actual_ns`
    /// (`CLOCK_MONOTONIC` ns, as in [`Tick`]).
    /// Jitter is measured from the second tick on, against the scheduled spacing.
    pub fn record_tick(&mut self, scheduled_ns: u64, actual_ns: u64) {
        let late = actual_ns.saturating_sub(scheduled_ns);
        self.lateness.record(late);
        if late > self.miss_threshold_ns {
            self.misses += 1;
        }
        if let Some((s0, a0)) = self.last {
            let scheduled_period = scheduled_ns as i128 - s0 as i128;
            let actual_period = actual_ns as i128 - a0 as i128;
            self.jitter.record((actual_period - scheduled_period).unsigned_abs() as u64);
        }
        self.last = Some((scheduled_ns, actual_ns));
        self.ticks += 1;
    }
    /// [`LoopStats::record_tick`] from a [`Tick`].
    pub fn record(&mut self, tick: Tick) {
        self.record_tick(tick.scheduled_mono_ns, tick.actual_mono_ns);
    }
    /// Records the age of a sample used at a tick (e.g. tick sim time − sample `t_sim_ns`,
    /// converted to real ns by the speed; the caller decides and documents).
    pub fn record_age(&mut self, age_ns: u64) {
        self.age.record(age_ns);
    }
    /// Records a transport latency (receive [`wall_now_ns`] − `t_wall_send_ns`: both
    /// `CLOCK_REALTIME`, the only clock the header carries).
    pub fn record_latency(&mut self, latency_ns: u64) {
        self.latency.record(latency_ns);
    }
    /// The jitter histogram.
    pub fn jitter(&self) -> &Histogram {
        &self.jitter
    }
    /// The summary.
    pub fn summary(&self) -> TimingSummary {
        let s = |v: u64| v as f64 * 1e-9;
        TimingSummary {
            period_s: s(self.period_ns),
            ticks: self.ticks,
            jitter_p50_s: s(self.jitter.quantile(0.5)),
            jitter_p99_s: s(self.jitter.quantile(0.99)),
            jitter_max_s: s(self.jitter.max()),
            lateness_p50_s: s(self.lateness.quantile(0.5)),
            lateness_p99_s: s(self.lateness.quantile(0.99)),
            lateness_max_s: s(self.lateness.max()),
            deadline_misses: self.misses,
            age_count: self.age.count(),
            age_p50_s: s(self.age.quantile(0.5)),
            age_p99_s: s(self.age.quantile(0.99)),
            age_max_s: s(self.age.max()),
            latency_count: self.latency.count(),
            latency_p50_s: s(self.latency.quantile(0.5)),
            latency_p99_s: s(self.latency.quantile(0.99)),
            latency_max_s: s(self.latency.max()),
        }
    }
}
