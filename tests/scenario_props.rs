//! Issue 20, "bad input never panics": the scenario loader under a property test.
//!
//! Each case takes a shipped scenario (`paper.toml`, `short.toml`, `paper-ff-only.toml`),
//! mutates its bytes (lines deleted, duplicated or swapped; a value replaced by NaN, ±inf,
//! 1e308, -0, huge integers, strings, arrays or tables; a cut at a random byte; random
//! bytes inserted, invalid UTF-8 included) and adds random `--set` overrides (every key of
//! the resolved scenario, unknown keys, `failure[99].at_s`, malformed ones). It pins:
//!
//! - loading never panics: it returns a `Scenario` or a `ScenarioError`;
//! - every rejection says where: a TOML error its line and column, a range error its key
//!   (and its line when the key is written), an override error the override;
//! - every accepted scenario holds finite numbers only, prints to TOML that loads back to
//!   the same scenario, and its schedule, initial state and stages are built without a
//!   panic (an `Err` is an answer, a panic is a bug).
//!
//! The number of cases is bounded (`CASES`) so the test stays a few seconds long in the
//! default `cargo test`; `PROPTEST_CASES=N` runs more.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use proptest::prelude::*;
use rcdpr::scenario::{self, Scenario, ScenarioError};
use rcdpr_core::{Assembly, NativePlant, Schedule};

/// Cases per run in the default test command.
const CASES: u32 = 256;

const BASES: [(&str, &str); 3] = [
    ("paper", include_str!("../scenarios/paper.toml")),
    ("short", include_str!("../scenarios/short.toml")),
    ("paper-ff-only", include_str!("../scenarios/paper-ff-only.toml")),
];

/// Values that have broken loaders before: non-finite and extreme numbers, wrong types.
const EVIL: &[&str] = &[
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "-0",
    "-0.0",
    "0",
    "0.0",
    "1",
    "-1",
    "1e9",
    "1e-9",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999999",
    "\"\"",
    "\"A\"",
    "\"realtime\"",
    "''",
    "[]",
    "[[]]",
    "[1.0, 2.0]",
    "[0.3, 0.4, 0.5]",
    "[[0.3, 0.4]]",
    "[[0.3, 0.4], [0.3, 0.4]]",
    "[nan, inf]",
    "{}",
    "{ a = 1 }",
    "true",
    "1979-05-27T07:32:00Z",
    "",
];

/// Keys of the resolved paper scenario (every section, defaults included), as `--set` keys.
fn known_keys() -> Vec<String> {
    let s = scenario::parse(BASES[0].1, "paper.toml", "paper", &[]).unwrap();
    let v: toml::Value = toml::from_str(&s.to_toml()).unwrap();
    let mut keys = Vec::new();
    fn walk(prefix: &str, v: &toml::Value, keys: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&key, v, keys);
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
                for (i, x) in a.iter().enumerate() {
                    walk(&format!("{prefix}[{i}]"), x, keys);
                }
            }
            _ => keys.push(prefix.to_string()),
        }
    }
    walk("", &v, &mut keys);
    keys.extend(
        [
            "run",
            "model.geometry",
            "run.seed.deeper",
            "nosuch.key",
            "run.nosuch",
            "failure[99].at_s",
            "failure[1].nosuch",
            "failure[-1].at_s",
            "failure[18446744073709551616].at_s",
            "failure[].at_s",
            "failure.at_s",
            "path.points[0]",
            "controller.nosuch.deeper",
            "run..seed",
            ".run",
            "run.",
            " run.seed ",
        ]
        .map(String::from),
    );
    keys
}

/// A random value: an evil one, any float or integer, or a random string.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(EVIL).prop_map(String::from),
        2 => any::<f64>().prop_map(toml_float),
        1 => any::<i64>().prop_map(|x| x.to_string()),
        3 => (0.0..200.0f64).prop_map(|x| format!("{x}")),
        2 => (0.0..2.0f64).prop_map(|x| format!("{x}")),
        1 => "[ -~]{0,12}",
        1 => "\\PC{0,6}",
    ]
}

/// A `--set` override: a known or odd key with a random value, or a malformed one.
fn an_override(keys: Vec<String>) -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (proptest::sample::select(keys), value()).prop_map(|(k, v)| format!("{k}={v}")),
        1 => proptest::sample::select(vec!["run.seed", "=", "=1", "run.seed=", "failure[0].at_s=", "", "run.seed==1"])
            .prop_map(String::from),
        1 => "[ -~]{0,20}",
    ]
}

/// One mutation of the file's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// The value of the `n`-th `key = value` line becomes this.
    ReplaceValue(usize, String),
    /// Cut at this byte (possibly inside a UTF-8 sequence).
    Truncate(usize),
    /// Insert these bytes (possibly not UTF-8) at this byte.
    Insert(usize, Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let n = 1usize << 16; // reduced modulo the length when applied
    prop_oneof![
        2 => (0..n).prop_map(Mutation::DeleteLine),
        1 => (0..n).prop_map(Mutation::DuplicateLine),
        1 => (0..n, 0..n).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        6 => (0..n, value()).prop_map(|(i, v)| Mutation::ReplaceValue(i, v)),
        1 => (0..n).prop_map(Mutation::Truncate),
        1 => (0..n, prop_oneof![
            proptest::collection::vec(any::<u8>(), 1..4),
            proptest::sample::select(vec![&b"["[..], b"]", b"\"", b"=", b"\n", b"[[failure]]\n", b"\xff", b"\xc3", b"#"])
                .prop_map(|b| b.to_vec()),
        ])
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
    ]
}

fn apply(text: &mut Vec<u8>, m: &Mutation) {
    let mut lines: Vec<Vec<u8>> = text.split(|b| *b == b'\n').map(<[u8]>::to_vec).collect();
    let nl = lines.len();
    match m {
        Mutation::DeleteLine(i) => {
            lines.remove(i % nl);
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i % nl].clone();
            lines.insert(i % nl, l);
        }
        Mutation::SwapLines(a, b) => lines.swap(a % nl, b % nl),
        Mutation::ReplaceValue(i, v) => {
            let assignments: Vec<usize> = (0..nl)
                .filter(|&j| !lines[j].starts_with(b"#") && !lines[j].starts_with(b"[") && lines[j].contains(&b'='))
                .collect();
            if let Some(&j) = assignments.get(i % assignments.len().max(1)) {
                let l = &lines[j];
                let eq = l.iter().position(|b| *b == b'=').unwrap();
                let end = l.iter().position(|b| *b == b'#').unwrap_or(l.len());
                let mut new = l[..=eq].to_vec();
                new.push(b' ');
                new.extend_from_slice(v.as_bytes());
                new.push(b' ');
                new.extend_from_slice(&l[end.max(eq + 1)..]);
                lines[j] = new;
            }
        }
        Mutation::Truncate(i) => {
            let at = i % (text.len() + 1);
            text.truncate(at);
            return;
        }
        Mutation::Insert(i, bytes) => {
            let at = i % (text.len() + 1);
            text.splice(at..at, bytes.iter().copied());
            return;
        }
    }
    *text = lines.join(&b'\n');
}

/// Where a scenario file is written when its bytes are not UTF-8 (`load` reads bytes).
fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rcdpr-scenario-props-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("mutated.toml")
}

/// Every float of the resolved scenario, with its key, that is not finite.
fn non_finite(s: &Scenario) -> Result<Vec<String>, String> {
    fn walk(key: &str, v: &toml::Value, bad: &mut Vec<String>) {
        match v {
            toml::Value::Float(x) if !x.is_finite() => bad.push(format!("{key} = {x}")),
            toml::Value::Table(t) => t.iter().for_each(|(k, v)| walk(&format!("{key}.{k}"), v, bad)),
            toml::Value::Array(a) => a.iter().enumerate().for_each(|(i, v)| walk(&format!("{key}[{i}]"), v, bad)),
            _ => {}
        }
    }
    let mut bad = Vec::new();
    let v = toml::Value::try_from(&s.file).map_err(|e| format!("accepted, but does not print as TOML: {e}"))?;
    walk("", &v, &mut bad);
    Ok(bad)
}

/// The rejection says where: a line and column, a key, or the override.
fn check_error(e: &ScenarioError, overrides: &[String]) -> Result<(), String> {
    let msg = e.to_string();
    let ok = match e {
        ScenarioError::Io { source, .. } => source.kind() == std::io::ErrorKind::InvalidData,
        ScenarioError::Override(o) | ScenarioError::OverrideIndex { key: o, .. } => {
            overrides.contains(o) && msg.contains(o.as_str())
        }
        ScenarioError::Parse { message, .. } => message.contains("line ") && message.contains("column "),
        ScenarioError::Invalid { errors, .. } => {
            !errors.is_empty()
                && errors.iter().all(|l| {
                    let shown = l.to_string();
                    !l.error.key.is_empty() && shown.contains(&l.error.key)
                })
        }
    };
    if ok { Ok(()) } else { Err(format!("unclear rejection: {msg}")) }
}

/// What an accepted scenario must allow: finite values, a round trip through its resolved
/// TOML, and a schedule, initial state and stages built without a panic.
fn check_accepted(s: &Scenario) -> Result<(), String> {
    let bad = non_finite(s)?;
    if !bad.is_empty() {
        return Err(format!("accepted non-finite values: {bad:?}"));
    }
    let again = scenario::parse(&s.to_toml(), "resolved", &s.name, &[])
        .map_err(|e| format!("the resolved configuration does not load back: {e}"))?;
    if again.file != s.file {
        return Err("the resolved configuration loads back to another scenario".into());
    }
    let built = catch_unwind(AssertUnwindSafe(|| {
        // The scenario's checks include the schedule's: a validated scenario has one.
        let run = s.run_config();
        Schedule::of(&run).map_err(|e| format!("accepted, but it has no schedule: {e}"))?;
        // The rest may refuse (an `Err` names the stage), but never panic.
        let Ok(parts) = Assembly::of(&run) else { return Ok(()) };
        let _plant = parts.plant_with(NativePlant::new(run.robot.clone(), run.plant.clone(), &parts.initial, run.seed));
        let _ = parts.estimator();
        let _ = parts.controller();
        Ok(())
    }));
    built.map_err(|p| format!("building the run panicked: {}", panic_text(&p)))?
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()
}

/// `x` as a TOML float (`nan`, `inf` and `-inf` spelt as TOML spells them).
fn toml_float(x: f64) -> String {
    match x {
        x if x.is_nan() => "nan".into(),
        x if x.is_infinite() => if x > 0.0 { "inf" } else { "-inf" }.into(),
        x => format!("{x:?}"),
    }
}

/// One case: mutate, load, judge.
fn run_case(base: usize, mutations: &[Mutation], overrides: &[String]) -> Result<(), String> {
    let (name, text) = BASES[base];
    let mut bytes = text.as_bytes().to_vec();
    mutations.iter().for_each(|m| apply(&mut bytes, m));
    let loaded = catch_unwind(AssertUnwindSafe(|| match std::str::from_utf8(&bytes) {
        Ok(text) => scenario::parse(text, "mutated.toml", name, overrides),
        Err(_) => {
            let path = scratch();
            std::fs::write(&path, &bytes).unwrap();
            scenario::load(&path, overrides)
        }
    }))
    .map_err(|p| format!("the loader panicked: {}", panic_text(&p)))?;
    match loaded {
        Ok(s) => check_accepted(&s),
        Err(e) => check_error(&e, overrides),
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(CASES),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_scenarios_never_panic_and_every_rejection_says_where(
        base in 0..BASES.len(),
        mutations in proptest::collection::vec(mutation(), 0..4),
        overrides in proptest::collection::vec(an_override(known_keys()), 0..3),
    ) {
        if let Err(e) = run_case(base, &mutations, &overrides) {
            return Err(TestCaseError::fail(e));
        }
    }

    #[test]
    fn random_rates_and_durations_never_panic(
        base in 0..BASES.len(),
        // Mostly rates that divide each other (so that some cases are accepted and built),
        // then edge values and any float.
        plant in prop_oneof![
            6 => proptest::sample::select(vec![1000.0, 2000.0, 500.0, 100.0]),
            1 => proptest::sample::select(vec![1e9, 1e-9, 1e16, 3.0, 0.5]),
            1 => 0.0..1e4f64,
            1 => any::<f64>(),
        ],
        est in prop_oneof![
            6 => proptest::sample::select(vec![1000.0, 500.0, 100.0, 250.0]),
            1 => 0.0..2e3f64,
            1 => any::<f64>(),
        ],
        lqr in prop_oneof![
            6 => proptest::sample::select(vec![50.0, 100.0, 10.0, 1000.0]),
            1 => 0.0..2e3f64,
            1 => any::<f64>(),
        ],
        ff in prop_oneof![
            6 => proptest::sample::select(vec![2.0, 1.0, 5.0, 10.0, 50.0]),
            1 => 0.0..100.0f64,
            1 => any::<f64>(),
        ],
        duration in prop_oneof![
            6 => proptest::sample::select(vec![150.0, 100.0, 20.0]),
            1 => proptest::sample::select(vec![1e308, 1e-9, 0.001, 1e6, 1.1e6]),
            1 => 0.0..1e4f64,
            1 => any::<f64>(),
        ],
        speed in prop_oneof![
            6 => proptest::sample::select(vec![1.0, 5.0, 0.001, 1000.0]),
            1 => proptest::sample::select(vec![1e-308, 1e308, 0.0, -1.0]),
            1 => any::<f64>(),
        ],
    ) {
        let overrides: Vec<String> = [
            ("rates.plant_hz", plant),
            ("rates.estimator_hz", est),
            ("rates.lqr_hz", lqr),
            ("rates.ff_hz", ff),
            ("run.duration_s", duration),
            ("run.speed", speed),
        ]
        .iter()
        .map(|(k, v)| format!("{k}={}", toml_float(*v)))
        .collect();
        if let Err(e) = run_case(base, &[], &overrides) {
            return Err(TestCaseError::fail(e));
        }
    }
}
