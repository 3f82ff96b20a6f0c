//! Issue 20, "nothing lost", for the disk and a killed recorder: `rcdpr recover` turns a
//! cut `run.mcap` into a finished one that the `mcap` crate reads completely, whatever
//! byte it was cut at; a killed launcher (its recorder thread with it) leaves a recording
//! `rcdpr recover` finishes; a file-size limit reached mid-run (EFBIG, the way a full disk
//! ends a write) stops the run cleanly with everything written so far kept; an `--out`
//! that cannot be created, written or hold the run is refused before anything starts.
//! Real processes under the shared watchdog.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{Output, WATCHDOG, spawn};
use rcdpr::recover::{McapRecovery, recover};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("lost-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn rcdpr(args: &[&str]) -> Output {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    spawn(cmd, format!("rcdpr {}", args.join(" "))).finish()
}

/// Messages per topic of a finished MCAP file, read completely (summary, then every
/// message decoded); panics naming `what` if it is not.
fn read_completely(bytes: &[u8], what: &str) -> std::collections::BTreeMap<String, u64> {
    let summary = mcap::Summary::read(bytes).unwrap_or_else(|e| panic!("{what}: summary: {e}"));
    let summary = summary.unwrap_or_else(|| panic!("{what}: no summary"));
    let mut n = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap_or_else(|e| panic!("{what}: {e}")) {
        let m = m.unwrap_or_else(|e| panic!("{what}: a message does not read: {e}"));
        *n.entry(m.channel.topic.clone()).or_insert(0) += 1;
    }
    let stats = summary.stats.unwrap_or_else(|| panic!("{what}: no statistics"));
    assert_eq!(stats.message_count, n.values().sum::<u64>(), "{what}: the statistics count every message");
    n
}

/// A small finished run: 3 s of the short scenario.
fn small_run(name: &str) -> PathBuf {
    let dir = scratch(name);
    let d = dir.to_str().expect("utf-8");
    let o = rcdpr(&["simulate", SHORT, "--set", "run.duration_s=3", "--set", "failure[0].at_s=2", "--out", d]);
    assert!(o.status.success(), "{}", o.describe());
    dir
}

#[test]
fn a_recording_cut_at_any_byte_recovers_to_a_file_that_reads_completely() {
    let good = small_run("good");
    let bytes = std::fs::read(good.join("run.mcap")).expect("run.mcap");
    let csv = std::fs::read(good.join("timeseries.csv")).expect("timeseries.csv");
    let full = read_completely(&bytes, "the uncut file");
    let total: u64 = full.values().sum();
    // The finished file is left alone.
    match recover(&good).expect("recover a finished run") {
        r @ rcdpr::recover::Recovery { mcap: McapRecovery::AlreadyFinished { .. }, .. } => {
            assert!(r.report().contains("finished already"), "{}", r.report())
        }
        r => panic!("a finished file was rewritten: {r:?}"),
    }
    // Offsets: inside the magic, the header record, the first chunk's header, chunk
    // boundaries' neighbourhood, the summary, the last byte; and pseudo-random ones.
    let n = bytes.len();
    let mut offsets = vec![0, 1, 7, 8, 9, 16, 60, 100, 108, 120, 500, 5000, n / 7, n / 4, n / 3, n / 2, 2 * n / 3];
    offsets.extend([n - 200, n - 40, n - 9, n - 1]);
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..8 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        offsets.push((x % n as u64) as usize);
    }
    offsets.sort_unstable();
    let mut last_kept = 0u64;
    for &cut in &offsets {
        let dir = scratch(&format!("cut-{cut}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("run.mcap"), &bytes[..cut]).unwrap();
        let csv_cut = csv.len() * cut / n;
        std::fs::write(dir.join("timeseries.csv"), &csv[..csv_cut]).unwrap();
        let what = format!("cut at byte {cut} of {n}");
        let r = match recover(&dir) {
            Ok(r) => r,
            Err(e) => {
                assert!(cut < 8, "{what}: refused: {:#}", e.error);
                assert_eq!(e.code, rcdpr::exit::ExitCode::BadInput, "{what}");
                assert!(format!("{:#}", e.error).contains("not an MCAP file"), "{what}: {:#}", e.error);
                let _ = std::fs::remove_dir_all(&dir);
                continue;
            }
        };
        let recovered = std::fs::read(dir.join("run.mcap")).unwrap();
        let kept = read_completely(&recovered, &what);
        let sum: u64 = kept.values().sum();
        for (topic, k) in &kept {
            assert!(*k <= full[topic], "{what}: {topic}: {k} > {} messages", full[topic]);
        }
        assert!(sum >= last_kept, "{what}: a longer prefix keeps no fewer messages ({sum} < {last_kept})");
        last_kept = sum;
        // Never lose data: the original is kept byte for byte.
        assert_eq!(std::fs::read(dir.join("run.mcap.partial")).unwrap(), &bytes[..cut], "{what}: the original kept");
        if let McapRecovery::Recovered { channels, .. } = &r.mcap {
            let reported: u64 = channels.iter().map(|c| c.messages).sum();
            assert_eq!(reported, sum, "{what}: the report counts what the file holds");
        }
        let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        assert!(text.is_empty() || text.ends_with('\n'), "{what}: timeseries.csv ends with a whole line");
        // A second recovery finds the file finished.
        assert!(matches!(recover(&dir).expect("again").mcap, McapRecovery::AlreadyFinished { .. }), "{what}");
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(last_kept > total / 2, "a file cut near its end keeps most messages: {last_kept} of {total}");
    // Damage in the middle (not a cut): the chunks before it are kept.
    let dir = scratch("garbled");
    std::fs::create_dir_all(&dir).unwrap();
    let mut garbled = bytes.clone();
    let chunks = mcap::Summary::read(&bytes).unwrap().unwrap().chunk_indexes;
    assert!(chunks.len() >= 3, "a few chunks: {}", chunks.len());
    let inside = chunks[1].chunk_start_offset as usize + 200;
    garbled[inside..inside + 64].fill(0xA5);
    std::fs::write(dir.join("run.mcap"), &garbled).unwrap();
    recover(&dir).expect("recover a garbled file");
    let kept: u64 = read_completely(&std::fs::read(dir.join("run.mcap")).unwrap(), "garbled").values().sum();
    assert!(kept > 0 && kept < total, "the chunks before the damage: {kept} of {total}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&good);
}

#[test]
fn recover_refuses_what_is_not_a_run_by_name() {
    let o = rcdpr(&["recover", "/nonexistent/run"]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("/nonexistent/run is not a directory"), "{}", o.describe());
    let dir = scratch("empty");
    std::fs::create_dir_all(&dir).unwrap();
    let o = rcdpr(&["recover", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("run.mcap: no such file"), "{}", o.describe());
    std::fs::write(dir.join("run.mcap"), b"PK\x03\x04 not mcap at all").unwrap();
    let o = rcdpr(&["recover", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("not an MCAP file"), "{}", o.describe());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Processes whose command line mentions `needle` (not zombies).
fn alive_with(needle: &str) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if pid == std::process::id() || common::is_zombie(pid) {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline"))
            && String::from_utf8_lossy(&cmd).contains(needle)
        {
            v.push(pid);
        }
    }
    v
}

#[test]
fn a_killed_launcher_leaves_a_recording_that_recover_finishes() {
    let dir = scratch("kill9");
    let id = format!("lost-kill9-{}", std::process::id());
    let mut cmd = Command::new(BIN);
    cmd.args(["launch", SHORT, "--clock", "realtime", "--speed", "2", "--run-id", &id])
        .args(["--out", dir.to_str().unwrap()]);
    let running = spawn(cmd, "rcdpr launch (to be killed)".into());
    // Mid-run: some chunks of run.mcap on disk (≈ 1 MB of sim-time per second at ×2).
    let t = Instant::now();
    let size = || std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
    while size() < 2_500_000 && t.elapsed() < WATCHDOG {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(alive_with(&id).len(), 4, "the launcher and its three roles run");
    let pid = rustix::process::Pid::from_raw(running.child.id() as i32).expect("pid");
    rustix::process::kill_process(pid, rustix::process::Signal::KILL).expect("SIGKILL the launcher");
    let killed = Instant::now();
    let o = running.finish();
    assert!(!o.status.success(), "{}", o.describe());
    while !alive_with(&id).is_empty() && killed.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let gone_after = killed.elapsed();
    let left = alive_with(&id);
    assert!(left.is_empty(), "no role of the killed launcher lingers: {left:?}");
    println!("roles gone {:.1} ms after kill -9 of the launcher", gone_after.as_secs_f64() * 1e3);
    let cut = std::fs::read(dir.join("run.mcap")).unwrap();
    assert!(!matches!(mcap::Summary::read(&cut), Ok(Some(_))), "the killed recorder did not finish run.mcap");
    let o = rcdpr(&["recover", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", o.describe());
    assert!(o.stdout.contains("run.mcap: recovered") && o.stdout.contains("/plant/truth"), "{}", o.describe());
    let kept = read_completely(&std::fs::read(dir.join("run.mcap")).unwrap(), "the recovered recording");
    assert!(kept.get("/plant/truth").is_some_and(|&k| k > 1000), "more than a second of the run: {kept:?}");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert!(csv.ends_with('\n'), "timeseries.csv without a torn last line");
    println!("{}", o.stdout);
    // The next launch needs no clean-up.
    let again = scratch("kill9-again");
    let o = rcdpr(&[
        "launch",
        SHORT,
        "--set",
        "run.duration_s=2",
        "--set",
        "failure[0].at_s=1",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "the launch after a killed one: {}", o.describe());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

/// `rcdpr args…` under a file-size limit of `bytes` with SIGXFSZ ignored, so a write past
/// it fails with EFBIG as a full disk fails with ENOSPC (no root needed).
fn under_file_size_limit(bytes: u64, args: &[&str]) -> Output {
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(format!("trap '' XFSZ; exec prlimit --fsize={bytes} \"$0\" \"$@\"")).arg(BIN).args(args);
    spawn(cmd, format!("rcdpr {} under a {bytes}-byte file-size limit", args.join(" "))).finish()
}

#[test]
fn a_write_error_mid_run_is_a_clean_stop_that_keeps_what_was_written() {
    for command in ["launch", "simulate"] {
        let dir = scratch(&format!("efbig-{command}"));
        // Above the largest iceoryx2 segment (the limit applies to those files in /dev/shm too: at
        // 1.5 MB the estimator cannot create its publisher), far below the run's run.mcap.
        let limit = 3_000_000u64;
        let o = under_file_size_limit(limit, &[command, SHORT, "--out", dir.to_str().unwrap()]);
        let what = format!("{command} under a file-size limit");
        assert!(!o.stderr.contains("panicked"), "{what}: {}", o.describe());
        assert_eq!(o.status.code(), Some(1), "{what}: {}", o.describe());
        assert!(o.stderr.contains("File too large"), "{what}: says what failed: {}", o.describe());
        assert!(o.stderr.contains("run.mcap") || o.stderr.contains("timeseries.csv"), "{what}: names the file");
        assert!(o.stderr.contains("rcdpr recover"), "{what}: says how to finish run.mcap: {}", o.describe());
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).expect("metrics.json")).unwrap();
        let f = &m["fault"];
        assert!(f["message"].as_str().is_some_and(|s| s.contains("File too large")), "{what}: the fault object: {f}");
        if command == "launch" {
            assert_eq!(f["process"], "recorder", "{what}: {f}");
        }
        let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
        assert!(csv.ends_with('\n') && csv.lines().count() > 50, "{what}: whole rows kept");
        let fields = csv.lines().next().unwrap().split(',').count();
        assert!(csv.lines().all(|l| l.split(',').count() == fields), "{what}: every row whole");
        assert!(std::fs::metadata(dir.join("run.mcap")).unwrap().len() <= limit);
        let o = rcdpr(&["recover", dir.to_str().unwrap()]);
        assert!(o.status.success(), "{what}: recover: {}", o.describe());
        let kept = read_completely(&std::fs::read(dir.join("run.mcap")).unwrap(), &what);
        assert!(kept.values().sum::<u64>() > 1000, "{what}: what was written is kept: {kept:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn an_out_that_cannot_take_the_run_is_refused_before_it_starts() {
    // We run as root, so permission bits stop nothing: a path under a regular file, and
    // /proc (no regular file can be created there), fail for every user.
    for (out, says) in [("/etc/passwd/x", "cannot be created"), ("/proc", "is not writable")] {
        for command in ["simulate", "launch"] {
            let o = rcdpr(&[command, SHORT, "--out", out]);
            assert_eq!(o.status.code(), Some(2), "{command} --out {out}: {}", o.describe());
            assert!(o.stderr.contains(&format!("the output directory {out} {says}")), "{}", o.describe());
            assert!(!o.stdout.contains("run id"), "nothing started: {}", o.describe());
        }
    }
    // More than the free space: a run far longer than the disk can record.
    let dir = scratch("full");
    let st = rustix::fs::statvfs(Path::new(env!("CARGO_TARGET_TMPDIR"))).expect("statvfs");
    let free = st.f_bavail * st.f_frsize;
    // ≈ 1 MB of output per simulated second with every channel.
    let duration = format!("run.duration_s={}", (free / 500_000).max(1000));
    let o = rcdpr(&["launch", SHORT, "--set", &duration, "--out", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("free; this run writes about"), "{}", o.describe());
    assert!(!dir.join("run.mcap").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}
