//! The test FMU's process-killing faults, each in a child process (this test binary run
//! again on its one ignored test): `crash_at_step` ends the child with SIGSEGV inside
//! `doStep`; `hang_at_step` leaves it running inside `doStep` until it is killed. What
//! the process-level tests of the plant role will rely on; the host itself cannot (and
//! does not try to) survive either in-process. Everything the child unpacks goes under a
//! directory the parent owns and removes, since a killed process cleans up nothing.

mod support;

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Child, Command, Stdio};

use rcdpr_fmi_host::{Fmu, Instance, InstanceOptions};
use support::V;

const FAULT: &str = "RCDPR_FMI_TEST_FAULT";
const DIR: &str = "RCDPR_FMI_TEST_DIR";

/// The child: builds the FMU under `$RCDPR_FMI_TEST_DIR`, sets `$RCDPR_FMI_TEST_FAULT = 3`
/// and steps, printing `step k` before each step.
#[test]
#[ignore = "the child process of the tests below"]
fn child_steps_a_faulty_fmu() {
    let (Ok(fault), Ok(dir)) = (std::env::var(FAULT), std::env::var(DIR)) else { return };
    let dir = std::path::Path::new(&dir);
    let fmu = Fmu::load_in(support::build(V::Two, dir), dir).unwrap();
    let mut inst = Instance::start(&fmu, "child", &[(fault.as_str(), 3.0)], &InstanceOptions::default()).unwrap();
    for k in 0..10 {
        eprintln!("step {k}");
        inst.do_step(k as f64 * 1e-3, 1e-3).unwrap();
    }
    eprintln!("no fault");
}

fn child(fault: &str, dir: &std::path::Path) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "child_steps_a_faulty_fmu", "--nocapture", "--test-threads=1"])
        .env(FAULT, fault)
        .env(DIR, dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_crashing_fmu_ends_its_process_with_sigsegv_in_the_third_step() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = child("crash_at_step", dir.path());
    let stderr = BufReader::new(c.stderr.take().unwrap());
    let lines: Vec<String> = stderr.lines().map_while(Result::ok).collect();
    let status = c.wait().unwrap();
    assert_eq!(status.signal(), Some(libc_sigsegv()), "{status:?}; stderr: {lines:?}");
    assert!(lines.iter().any(|l| l == "step 2"), "{lines:?}");
    assert!(!lines.iter().any(|l| l == "step 3" || l == "no fault"), "{lines:?}");
}

#[test]
fn a_hanging_fmu_stays_inside_the_third_step_until_killed() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = child("hang_at_step", dir.path());
    let mut stderr = BufReader::new(c.stderr.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the child ended before the third step");
        if line.trim() == "step 2" {
            break;
        }
    }
    // In step 3 now (it prints nothing more); still there a while later.
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(c.try_wait().unwrap().is_none(), "the child left the hanging step");
    c.kill().unwrap();
    assert_eq!(c.wait().unwrap().signal(), Some(9));
}

/// SIGSEGV on Linux (no libc dependency for one number).
fn libc_sigsegv() -> i32 {
    11
}
