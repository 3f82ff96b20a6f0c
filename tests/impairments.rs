//! Channel impairments (`[[impairment]]`, issue 19), end to end:
//!
//! - a fixed delay of d ms on a channel shifts what its consumer uses by exactly d ms in
//!   lockstep (the estimate channel: the controller's command at tick k is the one computed
//!   from the estimate of tick k − d, as the run's own recording shows);
//! - drops fall within binomial tolerance of `drop_prob`, the same seed gives the same
//!   drops, another seed others;
//! - `launch` ≡ `simulate` with every channel impaired;
//! - an entry that impairs nothing (delay 0, jitter 0, drop 0, every 1) on any channel, or
//!   on all three, leaves the run as it is without one: `rcdpr stress` appends one per
//!   link and leaves the links a run's channel does not touch at zero;
//! - at zero age the delay compensation is the identity: the `predict` design's run is the
//!   paper design's byte for byte (issue 27), and its `[controller.delay]` is validated with
//!   the key named.

mod common;

use std::path::{Path, PathBuf};

use common::{Output, assert_same_csv, metrics};
use rcdpr_bridge::{Estimate, TopicKind};
use rcdpr_core::{Fate, Impaired, Impairments, Inbox, MemBus, Outbox, ReleaseClock, Sample, Schedule};

const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("impair", name)
}

fn run(args: &[&str]) -> Output {
    common::rcdpr_ok(args)
}

/// The short scenario with `tables` (TOML) appended, written into `dir`.
fn scenario_with(dir: &Path, tables: &str) -> PathBuf {
    let text = std::fs::read_to_string(SHORT).unwrap() + "\n" + tables;
    let p = dir.join("short-impaired.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn load(p: &Path, sets: &[String]) -> rcdpr::scenario::Scenario {
    rcdpr::scenario::load(p, sets).expect("valid scenario")
}

fn csv(dir: &Path) -> String {
    String::from_utf8(std::fs::read(dir.join("timeseries.csv")).unwrap()).unwrap()
}

#[test]
fn a_fixed_delay_shifts_the_channel_by_exactly_that_many_ms() {
    let dir = scratch("fixed");
    // 20 ms on the estimate channel.
    let p = scenario_with(&dir, "[[impairment]]\nchannel = \"estimate\"\ndelay_ms = 20.0\n");
    let s = load(&p, &[]);
    let sched = Schedule::of(&s.run_config()).unwrap();
    let imp = Impairments::of(&s.file.impairment, s.file.run.seed, sched).expect("impaired");
    for k in [20, 40, 1000, 20000] {
        assert_eq!(imp.release_ns(TopicKind::Estimate, k), Some(sched.t_ns(k) + 20_000_000), "tick {k}");
        assert_eq!(imp.release_ns(TopicKind::Measurement, k), Some(sched.t_ns(k)), "not impaired");
    }
    // The port the controller reads: estimates published every tick; at each controller
    // tick k it gets the one of tick k − 20 (the prior at tick 0, nothing new at tick 20).
    let mut bus = MemBus::default();
    let mut raw = bus.estimate.subscribe();
    let mut port = Impaired::new(&mut raw, imp.clone(), TopicKind::Estimate, ReleaseClock::Sim);
    for k in 0..=2000u64 {
        let mut e = Estimate::default();
        e.header.t_sim_ns = sched.t_ns(k);
        e.header.seq = k;
        e.header.protocol = rcdpr_bridge::PROTOCOL_VERSION;
        e.header.source = rcdpr_bridge::Role::Estimator.code();
        bus.send(Sample::Estimate(e), true).unwrap();
        if k % 20 == 0 {
            // As the driver does: the latest plausible stamp, a little ahead of the tick.
            port.set_horizon(sched.t_ns(k + 100));
            port.wait_for(sched.t_ns(k), &|| format!("estimate {k}")).unwrap();
            let got = port.take_newest_upto(sched.t_ns(k)).unwrap().map(|e| sched.tick_of(e.header.t_sim_ns));
            let want = if k == 0 {
                Some(0)
            } else if k < 40 {
                None // the prior again: nothing new
            } else {
                Some(k - 20)
            };
            assert_eq!(got, want, "controller tick {k}");
        }
    }
    // The recording's figures say the same.
    let out = dir.join("run");
    run(&["simulate", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "--set", "model.noise_scale=0"]);
    let m = metrics(&out);
    let e = &m["impairments"]["estimate"];
    assert_eq!((e["dropped"].as_u64(), e["decimated"].as_u64()), (Some(0), Some(0)), "{e}");
    assert_eq!(e["delayed"].as_u64().unwrap(), e["samples"].as_u64().unwrap() - 1, "all but the prior: {e}");
    assert_eq!(e["age_at_release_max_ms"], 20.0, "{e}");
}

#[test]
fn the_delay_is_exact_in_what_the_consumer_sees() {
    // The model itself: with `delay_ms = d` on the measurement channel, the estimator's
    // newest measurement at its tick j is the one of tick j − d (d in ticks), exactly.
    let dir = scratch("model");
    let p = scenario_with(&dir, "[[impairment]]\nchannel = \"measurement\"\ndelay_ms = 7.0\n");
    let s = load(&p, &[]);
    let sched = Schedule::of(&s.run_config()).unwrap();
    let imp = Impairments::of(&s.file.impairment, s.file.run.seed, sched).unwrap();
    for j in [7, 8, 100, 19_999] {
        assert_eq!(imp.estimate_stamp_at(j), j - 7, "tick {j}");
    }
    assert_eq!(imp.estimate_stamp_at(3), 0, "before the first delayed sample: the prior");
    // And the estimate stamped j − 7 is sent at j.
    assert_eq!(imp.send_ns(TopicKind::Estimate, 93), sched.t_ns(100));
}

#[test]
fn drops_are_binomial_and_fixed_by_the_seed() {
    let dir = scratch("drops");
    let p = scenario_with(&dir, "[[impairment]]\nchannel = \"measurement\"\ndrop_prob = 0.1\n");
    let fates = |seed: u64| -> Vec<bool> {
        let s = load(&p, &[format!("run.seed={seed}")]);
        let imp = Impairments::of(&s.file.impairment, s.file.run.seed, Schedule::of(&s.run_config()).unwrap()).unwrap();
        (1..=20_000).map(|k| imp.fate(TopicKind::Measurement, k) == Fate::Dropped).collect()
    };
    let a = fates(1);
    let n = a.len() as f64;
    let dropped = a.iter().filter(|d| **d).count() as f64;
    // Binomial(20000, 0.1): σ = 42.4; 5σ.
    let sigma = (n * 0.1 * 0.9).sqrt();
    assert!((dropped - 0.1 * n).abs() < 5.0 * sigma, "{dropped} dropped of {n}");
    assert_eq!(a, fates(1), "same seed, same drops");
    let b = fates(2);
    assert_ne!(a, b, "another seed, other drops");
    // Independent streams: the overlap of two seeds' drops is ≈ p² n.
    let both = a.iter().zip(&b).filter(|(x, y)| **x && **y).count() as f64;
    assert!((both - 0.01 * n).abs() < 5.0 * (n * 0.01 * 0.99).sqrt(), "{both} dropped in both");
    // The recording counts them.
    let out = dir.join("run");
    run(&["simulate", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let m = metrics(&out);
    assert_eq!(m["impairments"]["measurement"]["dropped"].as_f64(), Some(dropped), "{}", m["impairments"]);
}

#[test]
fn decimation_passes_every_nth_sample() {
    let dir = scratch("every");
    let p = scenario_with(&dir, "[[impairment]]\nchannel = \"command\"\nevery = 2\n");
    let s = load(&p, &[]);
    let imp = Impairments::of(&s.file.impairment, s.file.run.seed, Schedule::of(&s.run_config()).unwrap()).unwrap();
    // Commands every 20 ticks: those of ticks 40, 80, … pass, 20, 60, … are decimated.
    assert_eq!(imp.fate(TopicKind::Command, 40), Fate::Delayed(0));
    assert_eq!(imp.fate(TopicKind::Command, 60), Fate::Decimated);
}

#[test]
fn launch_is_byte_identical_to_simulate_with_every_channel_impaired() {
    let dir = scratch("launch");
    let p = scenario_with(
        &dir,
        "[[impairment]]\nchannel = \"estimate\"\ndelay_ms = 20.0\njitter_ms = 5.0\ndrop_prob = 0.01\n\n\
         [[impairment]]\nchannel = \"measurement\"\ndelay_ms = 2.0\njitter_ms = 1.0\njitter = \"exponential\"\ndrop_prob = 0.02\n\n\
         [[impairment]]\nchannel = \"command\"\ndelay_ms = 4.0\ndrop_prob = 0.02\n",
    );
    let (sim, launch) = (dir.join("sim"), dir.join("launch"));
    let sets = ["--set", "controller.delay_compensation=predict"];
    let mut a = vec!["simulate", p.to_str().unwrap(), "--out", sim.to_str().unwrap()];
    a.extend_from_slice(&sets);
    run(&a);
    let id = format!("t{}-impair", std::process::id());
    let mut b = vec!["launch", p.to_str().unwrap(), "--out", launch.to_str().unwrap(), "--run-id", &id];
    b.extend_from_slice(&sets);
    run(&b);
    assert!(csv(&sim) == csv(&launch), "timeseries.csv differs between simulate and launch");
    let (ms, ml) = (metrics(&sim), metrics(&launch));
    assert_eq!(ms["impairments"], ml["impairments"]);
    assert_eq!(ms["failures"], ml["failures"]);
    // The consumers' own counts agree with the model's.
    let t = &ml["timing"];
    assert_eq!(t["controller"]["impairment"]["dropped"], ms["impairments"]["estimate"]["dropped"], "{t}");
    assert_eq!(t["plant"]["impairment"]["dropped"], ms["impairments"]["command"]["dropped"], "{t}");
}

#[test]
fn an_impairment_of_nothing_leaves_the_run_byte_identical() {
    let dir = scratch("zero");
    let zero = |c: &str| {
        format!(
            "[[impairment]]\nchannel = \"{c}\"\ndelay_ms = 0.0\njitter_ms = 0.0\njitter = \"exponential\"\n\
             drop_prob = 0.0\nevery = 1\n"
        )
    };
    let simulate = |name: &str, tables: &str| -> PathBuf {
        let sub = dir.join(name);
        std::fs::create_dir_all(&sub).unwrap();
        let p = scenario_with(&sub, tables);
        let out = sub.join("out");
        // Cable A fails at 10 s: the run takes the estimator through a mode switch.
        let sets = ["--set", "run.duration_s=12", "--set", "controller.delay_compensation=predict"];
        let mut a = vec!["simulate", p.to_str().unwrap(), "--out", out.to_str().unwrap()];
        a.extend_from_slice(&sets);
        run(&a);
        out
    };
    let plain = simulate("plain", "");
    let (csv0, m0) = (std::fs::read(plain.join("timeseries.csv")).unwrap(), metrics(&plain));
    let all = [zero("measurement"), zero("estimate"), zero("command")].concat();
    for (name, tables) in [
        ("measurement", zero("measurement")),
        ("estimate", zero("estimate")),
        ("command", zero("command")),
        ("all", all),
    ] {
        let out = simulate(name, &tables);
        common::assert_same_csv(&std::fs::read(out.join("timeseries.csv")).unwrap(), &csv0, name);
        // metrics.json: the same but for what the impairment did (nothing: counted), and
        // the wall-clock figures of any two runs.
        let m = metrics(&out);
        let strip = |m: &serde_json::Value| {
            let mut m = m.clone();
            for k in ["impairments", "timing", "wall_time_s", "realtime_factor"] {
                m.as_object_mut().unwrap().remove(k);
            }
            m
        };
        assert_eq!(strip(&m), strip(&m0), "{name}");
        for (channel, counts) in m["impairments"].as_object().expect("counted") {
            for k in ["decimated", "dropped", "delayed"] {
                assert_eq!(counts[k].as_u64(), Some(0), "{name}: {channel}.{k}");
            }
            assert_eq!(counts["age_at_release_max_ms"].as_f64(), Some(0.0), "{name}: {channel}");
        }
    }
}

/// Issue 27: with nothing to compensate (no impairment, or a channel impaired by 0 ms) the
/// `predict` design's run is the paper's, byte for byte.
#[test]
fn the_predict_design_at_zero_age_is_the_papers_run_byte_for_byte() {
    let dir = scratch("zero-age");
    for (name, tables) in [("clean", ""), ("zero", "[[impairment]]\nchannel = \"estimate\"\ndelay_ms = 0.0\n")] {
        let p = scenario_with(&dir, tables);
        let out = |d: &str| dir.join(format!("{name}-{d}"));
        for (d, value) in [("paper", "none"), ("predict", "predict")] {
            let set = format!("controller.delay_compensation={value}");
            run(&["simulate", p.to_str().unwrap(), "--out", out(d).to_str().unwrap(), "--set", &set]);
        }
        assert_same_csv(csv(&out("paper")).as_bytes(), csv(&out("predict")).as_bytes(), name);
    }
}

#[test]
fn a_command_latency_out_of_range_is_refused_with_its_key() {
    let text = std::fs::read_to_string(SHORT).unwrap();
    let e = common::refused_scenario(&text, "short.toml", &["controller.delay.command_latency_ms=-5"]);
    assert!(e.contains("controller.delay.command_latency_ms"), "{e}");
    let e = common::refused_scenario(&text, "short.toml", &["controller.delay.latency_ms=5"]);
    assert!(e.contains("latency_ms"), "{e}");
}
