//! Issue 20, "stale resources and isolation": the files a launched run creates in
//! `/dev/shm` and under iceoryx2's root (`/tmp/iceoryx2`) are its user's only while it runs,
//! another user (`nobody`, through `setpriv`) cannot open them, and after a clean run none
//! of them is left.
//!
//! A run's files are found exactly, not by name (they are named by hashes): the shared
//! memory its processes map or hold open (`/proc/<pid>/maps`, `/proc/<pid>/fd`), the
//! unix sockets of its event services (their inodes, `/proc/net/unix`), and the service and
//! node files whose content names its run id. Other runs on the machine (other tests,
//! other users) are therefore never counted.

mod common;

use std::collections::BTreeSet;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{WATCHDOG, spawn};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");
/// iceoryx2 0.10's root (its default configuration, which the bridge uses).
const ROOT: &str = "/tmp/iceoryx2";

fn children_of(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(stat) = std::fs::read_to_string(e.path().join("stat"))
            && let Some((_, rest)) = stat.rsplit_once(')')
            && rest.split_whitespace().nth(1).and_then(|pp| pp.parse::<u32>().ok()) == Some(pid)
        {
            v.push(p);
        }
    }
    v
}

/// The files of the processes `pids` in `/dev/shm` and under [`ROOT`] (module docs);
/// `run` names the run in its service and node files.
fn files_of(pids: &[u32], run: &str) -> BTreeSet<PathBuf> {
    let mut files = BTreeSet::new();
    let mut sockets = BTreeSet::new();
    for pid in pids {
        let maps = std::fs::read_to_string(format!("/proc/{pid}/maps")).unwrap_or_default();
        for line in maps.lines() {
            if let Some(i) = line.find("/dev/shm/") {
                files.insert(PathBuf::from(line[i..].trim_end_matches(" (deleted)")));
            }
        }
        for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).into_iter().flatten().flatten() {
            let Ok(target) = std::fs::read_link(fd.path()) else { continue };
            let t = target.to_string_lossy();
            if let Some(inode) = t.strip_prefix("socket:[").and_then(|s| s.strip_suffix(']')) {
                sockets.insert(inode.to_string());
            } else if t.starts_with("/dev/shm/") || t.starts_with(ROOT) {
                files.insert(target);
            }
        }
    }
    for line in std::fs::read_to_string("/proc/net/unix").unwrap_or_default().lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() >= 8 && sockets.contains(f[6]) && f[7].starts_with(ROOT) {
            files.insert(PathBuf::from(f[7]));
        }
    }
    let names_run = |f: &Path| std::fs::read(f).is_ok_and(|b| String::from_utf8_lossy(&b).contains(run));
    files.extend(walk(&Path::new(ROOT).join("services")).into_iter().filter(|f| names_run(f)));
    // A node's directory holds its details (naming the node, so the run) and empty tag
    // files of its services and ports: all of it is the run's if the details say so.
    for node in std::fs::read_dir(Path::new(ROOT).join("nodes")).into_iter().flatten().flatten() {
        let inside = walk(&node.path());
        if inside.iter().any(|f| names_run(f)) {
            files.extend(inside);
        }
    }
    // iceoryx2's one machine-wide segment (a node-id counter, shared by every user of the
    // version, world-writable by design) is not the run's.
    files.retain(|p| !p.to_string_lossy().ends_with(".global_mgmt"));
    files
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() { v.extend(walk(&p)) } else { v.push(p) }
    }
    v
}

#[test]
fn a_runs_shared_memory_is_its_users_only_and_gone_after_a_clean_run() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("isolation-{}", std::process::id()));
    let run = format!("iso{}", std::process::id());
    let mut cmd = Command::new(BIN);
    // Realtime, 3 s: long enough to look at every file while it runs.
    cmd.args(["launch", SHORT, "--clock", "realtime", "--set", "run.duration_s=3", "--set", "failure[0].at_s=2"])
        .args(["--run-id", &run, "--out", dir.to_str().unwrap()]);
    let running = spawn(cmd, "rcdpr launch".into());
    let launcher = running.child.id();
    let t = Instant::now();
    // Once every role runs (its files exist), a little more for the recorder's subscriptions.
    let mut files = BTreeSet::new();
    while t.elapsed() < WATCHDOG {
        let mut pids = children_of(launcher);
        if pids.len() == 3 && std::fs::metadata(dir.join("timeseries.csv")).is_ok_and(|m| m.len() > 0) {
            std::thread::sleep(Duration::from_millis(300));
            pids.push(launcher);
            files = files_of(&pids, &run);
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let uid = rustix::process::getuid().as_raw();
    let (mut shm, mut sockets, mut statics) = (0, 0, 0);
    let mut denied = Vec::new();
    for f in &files {
        let Ok(md) = std::fs::metadata(f) else { continue }; // removed since: fine
        let mode = md.permissions().mode() & 0o777;
        assert_eq!(md.uid(), uid, "{} belongs to the run's user", f.display());
        assert_eq!(mode & 0o077, 0, "{} is {mode:o}: the group or others have access", f.display());
        match md.file_type() {
            t if std::os::unix::fs::FileTypeExt::is_socket(&t) => sockets += 1,
            _ if f.starts_with("/dev/shm") => shm += 1,
            _ => statics += 1,
        }
        if f.starts_with("/dev/shm") && mode & 0o400 != 0 && denied.len() < 3 {
            denied.push(f.clone());
        }
    }
    println!(
        "the run's files while it ran: {shm} shared-memory segments, {sockets} event sockets, {statics} service/node files"
    );
    assert!(shm >= 10 && sockets >= 5 && statics >= 5, "found the run's files: {files:#?}");
    // Another user: even reading a segment of the run is refused (we are root; `nobody` is not).
    for f in &denied {
        let o = Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "cat"])
            .arg(f)
            .output()
            .expect("setpriv (util-linux) runs a command as another user");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("Permission denied"), "nobody reads {}: {err}", f.display());
    }
    let o = running.finish();
    assert!(o.status.success(), "{}", o.describe());
    let left: Vec<&PathBuf> = files.iter().filter(|f| f.exists()).collect();
    assert!(left.is_empty(), "after the clean run none of its files stays: {left:#?}");
    let _ = std::fs::remove_dir_all(&dir);
}
