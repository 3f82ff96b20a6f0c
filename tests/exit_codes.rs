//! Issue 26, "a typed error instead of `anyhow` plus downcasts": each command's exit code is
//! decided where its error is still typed (a scenario error is bad input, a bridge error has
//! the bridge's code, a failed write is a failed command), not read back from an `anyhow`
//! chain. These cases pin, byte for byte, the exit code and the whole standard error of the
//! command paths that used to rely on that chain — the scenario `simulate` is given, the
//! files `recover` is given, the library and output `fmu export` is given — as the binary
//! printed them before the change. (The codes of the launcher and the roles are pinned by
//! `tests/faults.rs` and `tests/multiprocess.rs`.)

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `rcdpr args…`: its exit code and standard error.
fn rcdpr(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rcdpr"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rcdpr");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A fresh scratch directory of this test binary.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("exit-codes-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// The first 8 bytes of every MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

#[test]
fn a_malformed_scenario_given_to_simulate_is_bad_input_naming_the_file_and_line() {
    let dir = scratch("scenario");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[run]\nduration_s = \"x\"\n").unwrap();
    let out = dir.join("out");
    let (code, err) = rcdpr(&["simulate", path(&bad), "--out", path(&out)]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err,
        format!(
            "error: {}: TOML parse error at line 2, column 14\n  |\n2 | duration_s = \"x\"\n  |              ^^^\n\
             invalid type: string \"x\", expected f64\n\n",
            bad.display()
        )
    );
    let none = dir.join("none.toml");
    let (code, err) = rcdpr(&["simulate", path(&none), "--out", path(&out)]);
    assert_eq!(code, Some(2), "{err}");
    let enoent = "No such file or directory (os error 2)";
    assert_eq!(err, format!("error: cannot read scenario {}: {enoent}: {enoent}\n", none.display()));
    assert!(!out.exists(), "nothing ran");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn recover_refuses_a_bad_file_as_bad_input_and_fails_on_a_failed_read() {
    let dir = scratch("recover");
    let refusal = |p: &Path| {
        format!(
            "error: {} exists already: a recovery keeps the original there and never overwrites one (move it \
             away first)\n",
            p.display()
        )
    };
    // Not MCAP at all.
    let not_mcap = dir.join("not-mcap");
    std::fs::create_dir_all(&not_mcap).unwrap();
    std::fs::write(not_mcap.join("run.mcap"), b"PK\x03\x04 not mcap").unwrap();
    let (code, err) = rcdpr(&["recover", path(&not_mcap)]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err,
        format!(
            "error: recover {}: not an MCAP file: it does not start with the MCAP magic bytes (13 bytes long)\n",
            not_mcap.join("run.mcap").display()
        )
    );
    // A cut run.mcap whose `.partial` is in the way.
    let mcap_partial = dir.join("mcap-partial");
    std::fs::create_dir_all(&mcap_partial).unwrap();
    std::fs::write(mcap_partial.join("run.mcap"), MCAP_MAGIC).unwrap();
    std::fs::write(mcap_partial.join("run.mcap.partial"), MCAP_MAGIC).unwrap();
    let (code, err) = rcdpr(&["recover", path(&mcap_partial)]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err, refusal(&mcap_partial.join("run.mcap.partial")));
    // A torn timeseries.csv whose `.partial` is in the way.
    let csv_partial = dir.join("csv-partial");
    std::fs::create_dir_all(&csv_partial).unwrap();
    std::fs::write(csv_partial.join("run.mcap"), MCAP_MAGIC).unwrap();
    std::fs::write(csv_partial.join("timeseries.csv"), "a,b\n1,2\n3,").unwrap();
    std::fs::write(csv_partial.join("timeseries.csv.partial"), "").unwrap();
    let (code, err) = rcdpr(&["recover", path(&csv_partial)]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err, refusal(&csv_partial.join("timeseries.csv.partial")));
    // A timeseries.csv that cannot be read (a directory): the command failed, exit 1.
    let unreadable = dir.join("unreadable");
    std::fs::create_dir_all(unreadable.join("timeseries.csv")).unwrap();
    std::fs::write(unreadable.join("run.mcap"), MCAP_MAGIC).unwrap();
    let (code, err) = rcdpr(&["recover", path(&unreadable)]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(
        err,
        format!("error: read {}: Is a directory (os error 21)\n", unreadable.join("timeseries.csv").display())
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fmu_export_refuses_a_missing_library_and_an_output_it_cannot_write_as_bad_input() {
    let dir = scratch("fmu");
    let lib = dir.join("librcdpr_fmu.so");
    let fmu = dir.join("x.fmu");
    let (code, err) = rcdpr(&["fmu", "export", "--fmi", "2", "--out", path(&fmu), "--lib", path(&lib)]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err,
        format!(
            "error: {}: no such shared library; build it with `cargo build --release -p rcdpr-fmu`\n",
            lib.display()
        )
    );
    // Any file does as the library here: the output under a regular file cannot be created.
    std::fs::write(&lib, b"not a library").unwrap();
    let under_file = dir.join("librcdpr_fmu.so/x.fmu");
    let (code, err) = rcdpr(&["fmu", "export", "--fmi", "3", "--out", path(&under_file), "--lib", path(&lib)]);
    assert_eq!(code, Some(2), "{err}");
    let enotdir = "Not a directory (os error 20)";
    assert_eq!(err, format!("error: creating `{}`: {enotdir}: {enotdir}\n", under_file.display()));
    assert!(!fmu.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
