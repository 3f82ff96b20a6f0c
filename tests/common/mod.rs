//! Running `rcdpr` processes from a test: output collected in the background, a watchdog
//! that turns a hang into a failure (never a hung test), the process's output in every
//! failure message; and the checks of a run's output files several test binaries share.

#![allow(dead_code)] // each test binary uses part of it

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Far above any normal run (a 20 s lockstep launch takes a few seconds even in the test
/// profile on a loaded machine); only a hang reaches it.
pub const WATCHDOG: Duration = Duration::from_secs(120);

/// A finished process: how it ended and what it printed.
pub struct Output {
    /// How it ended.
    pub status: ExitStatus,
    /// What it printed on stdout.
    pub stdout: String,
    /// What it printed on stderr.
    pub stderr: String,
}

impl Output {
    /// Everything about it, for a failure message.
    pub fn describe(&self) -> String {
        format!("status {:?}\n--- stdout\n{}\n--- stderr\n{}", self.status, self.stdout, self.stderr)
    }
}

/// A started process with its output collected in the background.
pub struct Running {
    /// The process.
    pub child: Child,
    out: std::thread::JoinHandle<String>,
    err: std::thread::JoinHandle<String>,
    what: String,
}

/// Starts `cmd` (stdin closed, stdout and stderr collected); `what` names it in messages.
pub fn spawn(mut cmd: Command, what: String) -> Running {
    cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd.spawn().unwrap_or_else(|e| panic!("start {what}: {e}"));
    let mut so = child.stdout.take().expect("stdout");
    let mut se = child.stderr.take().expect("stderr");
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = so.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = se.read_to_string(&mut s);
        s
    });
    Running { child, out, err, what }
}

impl Running {
    /// Waits for the end under the watchdog; a hang kills the process and fails the test.
    pub fn finish(mut self) -> Output {
        let t = Instant::now();
        let status = loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                break st;
            }
            if t.elapsed() > WATCHDOG {
                let _ = self.child.kill();
                let _ = self.child.wait();
                let stderr = self.err.join().unwrap_or_default();
                panic!("watchdog: `{}` did not finish within {WATCHDOG:?}\n{stderr}", self.what);
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        Output { status, stdout: self.out.join().unwrap_or_default(), stderr: self.err.join().unwrap_or_default() }
    }
}

/// `o`, which must have succeeded.
pub fn ok(o: Output) -> Output {
    assert!(o.status.success(), "expected success, got {}", o.describe());
    o
}

/// The bytes of `dir/file`.
pub fn read(dir: &std::path::Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("read {}/{file}: {e}", dir.display()))
}

/// `dir/metrics.json`.
pub fn metrics(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&read(dir, "metrics.json")).expect("metrics.json is JSON")
}

/// Two `timeseries.csv` contents are the same bytes; else a panic naming the first row
/// that differs.
pub fn assert_same_csv(a: &[u8], b: &[u8], what: &str) {
    if a != b {
        let (sa, sb) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
        let first = sa.lines().zip(sb.lines()).enumerate().find(|(_, (x, y))| x != y);
        panic!(
            "{what}: timeseries.csv differs ({} vs {} lines); first difference: {first:?}",
            sa.lines().count(),
            sb.lines().count()
        );
    }
}

/// A process that has exited and waits to be reaped, or is gone.
pub fn is_zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map_or(true, |s| s.rsplit_once(')').is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')))
}

/// The message that refuses the scenario `text` (as the file `file`, e.g. `short.toml`)
/// with `overrides` (`--set` syntax); panics if it is accepted.
pub fn refused_scenario(text: &str, file: &str, overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let name = file.strip_suffix(".toml").unwrap_or(file);
    match rcdpr::scenario::parse(text, file, name, &o) {
        Ok(_) => panic!("accepted {overrides:?}"),
        Err(e) => e.to_string(),
    }
}

/// An empty scratch directory `<prefix>-<name>-<pid>` under the test target's tmp dir
/// (removed first if a previous run left it).
pub fn scratch_dir(prefix: &str, name: &str) -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{prefix}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch");
    d
}

/// Runs `rcdpr args…` under the watchdog and asserts that it succeeded.
pub fn rcdpr_ok(args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rcdpr"));
    cmd.args(args);
    let o = spawn(cmd, format!("rcdpr {}", args.join(" "))).finish();
    assert!(o.status.success(), "expected success: {}", o.describe());
    o
}
