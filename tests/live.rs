//! The live view of issue 29 (`rcdpr launch --live`, `[live]`), what Rust can check
//! without a WebSocket client (the protocol client is `.ci/oracles/live_foxglove.sh`):
//!
//! - bad `[live]` values and `--live` addresses are refused by key, before anything runs;
//! - an address already in use is refused by name before the run starts (exit 2, no role
//!   started, no run id printed);
//! - `rcdpr simulate --live` is refused with what to use instead;
//! - a lockstep launch, with `--live` and without, is the run `simulate` makes:
//!   `timeseries.csv` and `run.mcap` byte for byte (with simulate's run id, which the file
//!   names), the judgement, and every `run.mcap` channel's messages in order byte for byte.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{assert_same_csv, metrics, ok, read, refused_scenario};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("live-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> common::Output {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    common::spawn(cmd, format!("rcdpr {}", args.join(" "))).finish()
}

/// The short scenario cut to 3 s (its failure moved inside), plus `extra` text.
fn short_text(extra: &str) -> String {
    let text = std::fs::read_to_string(SHORT).expect("short.toml");
    let text = text.replace("duration_s = 20.0", "duration_s = 3.0").replace("at_s = 10.0", "at_s = 1.5");
    assert!(text.contains("duration_s = 3.0") && text.contains("at_s = 1.5"), "short.toml changed: fix this test");
    format!("{text}\n{extra}")
}

#[test]
fn live_values_are_refused_by_key() {
    let err = refused_scenario(
        &short_text("[live]\naddress = \"8765\"\nevery = { \"plant/truth\" = 0, \"plant/imu\" = 5 }\n"),
        "short.toml",
        &[],
    );
    for expected in [
        "`live.address` = \"8765\": expected host:port",
        "`live.every.\"plant/truth\"` = 0: expected a whole number ≥ 1",
        "`live.every.\"plant/imu\"` = \"plant/imu\": expected a channel, one of \"plant/measurement\"",
    ] {
        assert!(err.contains(expected), "{expected:?} not in:\n{err}");
    }
    // Each names its line (the keys are where the section is).
    assert!(err.matches("line ").count() >= 3, "{err}");
    // An unknown key of the section is refused too.
    let err = refused_scenario(&short_text("[live]\nadress = \"127.0.0.1:0\"\n"), "short.toml", &[]);
    assert!(err.contains("adress"), "{err}");
    // Through --set as well.
    let err = refused_scenario(&short_text(""), "short.toml", &["live.address=\"host\""]);
    assert!(err.contains("live.address"), "{err}");
    // Good values load, and every channel not listed gets its default.
    let o: Vec<String> = Vec::new();
    let s = rcdpr::scenario::parse(
        &short_text("[live]\naddress = \"127.0.0.1:0\"\nevery = { \"plant/truth\" = 5 }\n"),
        "short.toml",
        "short",
        &o,
    )
    .expect("valid [live]");
    let live = rcdpr::live::LiveOptions::of(&s, None).expect("options").expect("served");
    assert_eq!((live.address.as_str(), live.given_by), ("127.0.0.1:0", "live.address"));
    assert_eq!(live.every, [10, 5, 10, 1, 1], "measurement, truth, estimate, command, plan");
    let flag = rcdpr::live::LiveOptions::of(&s, Some("[::1]:9000")).expect("options").expect("served");
    assert_eq!((flag.address.as_str(), flag.given_by), ("[::1]:9000", "--live"), "the flag wins");
}

#[test]
fn bad_live_flags_and_simulate_live_are_refused() {
    let dir = scratch("flags");
    let out = dir.to_str().expect("utf-8");
    let o = run(&["launch", SHORT, "--live", "nonsense", "--out", out]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("--live \"nonsense\": expected host:port"), "{}", o.describe());
    let o = run(&["simulate", SHORT, "--live", "127.0.0.1:0", "--out", out]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(
        o.stderr.contains("`rcdpr simulate` serves nothing live") && o.stderr.contains("rcdpr launch --clock realtime"),
        "{}",
        o.describe()
    );
    assert!(!dir.join("run.mcap").exists(), "nothing ran");
}

#[test]
fn an_address_in_use_is_refused_by_name_before_the_run_starts() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    let addr = taken.local_addr().expect("its address").to_string();
    let dir = scratch("in-use");
    let o = run(&["launch", SHORT, "--live", &addr, "--out", dir.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(2), "bad input: {}", o.describe());
    assert!(o.stderr.contains(&format!("--live {addr}: cannot serve there")), "{}", o.describe());
    assert!(o.stderr.to_lowercase().contains("in use"), "says why: {}", o.describe());
    assert!(!o.stdout.contains("run id:"), "refused before the run: {}", o.describe());
    assert!(!dir.join("scenario.toml").exists(), "no role was given a scenario");
    drop(taken);
}

/// `run.mcap`'s messages by topic, in file order: (log time, bytes).
type Channels = BTreeMap<String, Vec<(u64, Vec<u8>)>>;

/// A channel of `run.mcap`: topic, schema name, schema text, message encoding.
type ChannelRecord = (String, String, Vec<u8>, String);

/// The messages of `dir/run.mcap` by topic, and its channels (sorted).
fn mcap_channels(dir: &Path) -> (Channels, Vec<ChannelRecord>) {
    let bytes = read(dir, "run.mcap");
    let mut by_topic = Channels::new();
    let mut channels = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("run.mcap") {
        let m = m.expect("a message");
        let schema = m.channel.schema.as_ref().expect("a schema");
        let key =
            (m.channel.topic.clone(), schema.name.clone(), schema.data.to_vec(), m.channel.message_encoding.clone());
        if !channels.contains(&key) {
            channels.push(key);
        }
        by_topic.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.data.to_vec()));
    }
    channels.sort();
    (by_topic, channels)
}

#[test]
fn a_lockstep_launch_with_live_or_without_is_the_simulated_run_byte_for_byte() {
    // The scenario's name gives simulate its run id (`simulate-<name>`); the launch takes the
    // same id, so the channels' metadata match, and a name of this test's own keeps its
    // iceoryx2 services apart from any other run.
    let dir = scratch("lockstep");
    std::fs::create_dir_all(&dir).expect("scratch");
    let name = format!("live-{}", std::process::id());
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, short_text("")).expect("scenario");
    let file = file.to_str().expect("utf-8");
    let (sim, launched) = (dir.join("simulate"), dir.join("launch"));
    ok(run(&["simulate", file, "--out", sim.to_str().expect("utf-8")]));
    let id = format!("simulate-{name}");
    let o = ok(run(&[
        "launch",
        file,
        "--live",
        "127.0.0.1:0",
        "--run-id",
        &id,
        "--out",
        launched.to_str().expect("utf-8"),
    ]));
    assert!(o.stderr.contains("live: ws://127.0.0.1:"), "the address is printed: {}", o.describe());
    assert!(!o.stderr.contains("ws://127.0.0.1:0 "), "the actual port, not 0: {}", o.describe());
    assert_same_csv(&read(&sim, "timeseries.csv"), &read(&launched, "timeseries.csv"), "launch --live vs simulate");
    let (ms, ml) = (metrics(&sim), metrics(&launched));
    for key in ["cross_track_rms_m", "estimation_rms_m", "wrong_mode_fraction", "failures", "sim_time_s"] {
        assert_eq!(ms[key], ml[key], "{key}");
    }
    let (sim_msgs, sim_channels) = mcap_channels(&sim);
    let (live_msgs, live_channels) = mcap_channels(&launched);
    assert_eq!(sim_channels, live_channels, "the same channels and schemas");
    assert_eq!(sim_msgs.len(), 5, "five data channels: {:?}", sim_msgs.keys());
    for (topic, msgs) in &sim_msgs {
        assert!(live_msgs.get(topic) == Some(msgs), "{topic}: the same messages, in order, byte for byte");
    }
    // The whole file: the recorder writes the channels in one order, whatever order its
    // subscriptions deliver them in (`record.rs`, `McapOrder`); the same without --live.
    assert!(read(&sim, "run.mcap") == read(&launched, "run.mcap"), "launch --live: run.mcap byte for byte");
    let plain = dir.join("launch-plain");
    ok(run(&["launch", file, "--run-id", &id, "--out", plain.to_str().expect("utf-8")]));
    assert!(read(&sim, "run.mcap") == read(&plain, "run.mcap"), "launch: run.mcap byte for byte");
    assert_same_csv(&read(&sim, "timeseries.csv"), &read(&plain, "timeseries.csv"), "launch vs simulate");
}

/// The fields of a ros2msg definition of ours: name → element count.
fn fields(schema: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for line in schema.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some((ty, name)) = line.split_once(' ') else { continue };
        let n = ty.split_once('[').map_or(1, |(_, n)| n.trim_end_matches(']').parse().expect("an array length"));
        out.insert(name.trim().to_string(), n);
    }
    out
}

#[test]
fn the_foxglove_layout_names_the_recordings_topics_and_fields() {
    use rcdpr_bridge::Message;
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/foxglove/rcdpr.json"))
        .expect("examples/foxglove/rcdpr.json");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
    let schemas: BTreeMap<&str, String> = [
        ("/plant/measurement", rcdpr_bridge::Measurement::schema_ros2msg()),
        ("/plant/truth", rcdpr_bridge::Truth::schema_ros2msg()),
        ("/estimator/estimate", rcdpr_bridge::Estimate::schema_ros2msg()),
        ("/controller/command", rcdpr_bridge::Command::schema_ros2msg()),
        ("/controller/plan", rcdpr_bridge::Plan::schema_ros2msg()),
    ]
    .into();
    let script = layout["userNodes"]["pose_error"]["sourceCode"].as_str().expect("the pose error script");
    let mut paths = Vec::new();
    for panel in layout["configById"].as_object().expect("panels").values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            paths.push(p["value"].as_str().expect("a path").to_string());
        }
        if let Some(x) = panel["xAxisPath"]["value"].as_str() {
            paths.push(x.to_string());
        }
    }
    assert!(paths.len() > 20, "{paths:?}");
    for path in &paths {
        let (topic, field) = path.split_once('.').expect("topic.field");
        if topic == "/studio_script/pose_error" {
            let name = field.split('[').next().unwrap_or(field);
            assert!(script.contains(&format!("{name}:")), "{path}: the script outputs {name}");
            continue;
        }
        let schema = schemas.get(topic).unwrap_or_else(|| panic!("{path}: not a channel of the recording"));
        let (name, index) = match field.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().expect("an index"))),
            None => (field, None),
        };
        let n = fields(schema).get(name).copied().unwrap_or_else(|| panic!("{path}: {topic} has no field {name}"));
        assert!(index.is_none_or(|i| i < n), "{path}: {name} has {n} elements");
    }
    for topic in ["/plant/truth", "/estimator/estimate"] {
        assert!(script.contains(&format!("\"{topic}\"")), "the script reads {topic}");
    }
}
