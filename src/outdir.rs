//! The output directory, checked before a run starts (issue 20, "nothing lost"): it exists
//! or can be created, a file can be created and written in it, and its file system has room
//! for what the run will write ([`estimate_bytes`]). Each failure is bad input (exit 2) with
//! a message naming the directory and what it lacks, so a full disk or a read-only `--out`
//! is refused up front rather than found an hour into a run. (During a run a write error
//! still stops it cleanly: `Recorder::finish_with` keeps what was written.)

use std::io::Write;
use std::path::Path;

use rcdpr_bridge::{Command, Estimate, Measurement, Plan, TopicKind, Truth};

use crate::exit::{ExitCode, ExitError};
use crate::scenario::{RecordCompression, Scenario};

/// Bytes of MCAP framing per message beyond its payload: the record's opcode and length
/// (9), the message header (22), the CDR encapsulation (4) and its message-index entry (16).
pub const MCAP_OVERHEAD_PER_MESSAGE: u64 = 9 + 22 + 4 + 16;
/// What a compressed chunk keeps of the messages, at most: zstd level 1 keeps 72 % of the
/// paper run's (README, "run.mcap"), LZ4 a little more; 0.85 leaves a margin.
pub const COMPRESSED_FRACTION: f64 = 0.85;
/// Bytes per number of a `timeseries.csv` row, at most on average (shortest round-trip
/// digits: the short scenario's rows hold 62 numbers in 1100 bytes, ≈ 18 each).
pub const CSV_BYTES_PER_VALUE: u64 = 22;
/// `report.html`, `metrics.json`, `scenario.toml`, `initial.json` and the timing files
/// together, at most (the paper run's report is about 1 MB).
pub const OTHER_OUTPUTS_BYTES: u64 = 8 << 20;

/// What a run of `s` writes into its output directory, bytes, an upper estimate from its
/// duration, rates and `[record]` section: `run.mcap` (each recorded stream's samples ×
/// their size and framing, × [`COMPRESSED_FRACTION`] if compressed), `timeseries.csv` (a
/// row per 10 ms) and the rest ([`OTHER_OUTPUTS_BYTES`]).
pub fn estimate_bytes(s: &Scenario) -> u64 {
    let d = s.file.run.duration_s;
    let r = &s.file.rates;
    let rec = &s.file.record;
    let stream = |kind: TopicKind, hz: f64, size: usize| -> f64 {
        if rec.records(&kind.short_name()) {
            (d * hz).ceil() * (size as u64 + MCAP_OVERHEAD_PER_MESSAGE) as f64
        } else {
            0.0
        }
    };
    let raw = stream(TopicKind::Truth, r.plant_hz, size_of::<Truth>())
        + stream(TopicKind::Measurement, r.plant_hz, size_of::<Measurement>())
        + stream(TopicKind::Estimate, r.estimator_hz, size_of::<Estimate>())
        + stream(TopicKind::Command, r.lqr_hz, size_of::<Command>())
        + stream(TopicKind::Plan, r.ff_hz, size_of::<Plan>());
    let mcap = match rec.compression {
        RecordCompression::None => raw,
        RecordCompression::Zstd | RecordCompression::Lz4 => raw * COMPRESSED_FRACTION,
    };
    let rows = (d * r.plant_hz.min(100.0)).ceil() + 2.0;
    let csv = rows * (crate::columns::Column::ALL.len() as u64 * CSV_BYTES_PER_VALUE) as f64;
    (mcap + csv) as u64 + OTHER_OUTPUTS_BYTES
}

/// Checks that `dir` can take the outputs of a run of `s` (module docs); creates it.
pub fn check(dir: &Path, s: &Scenario) -> Result<(), ExitError> {
    check_room(dir, estimate_bytes(s))
}

fn mib(b: u64) -> String {
    format!("{:.1} MiB", b as f64 / (1 << 20) as f64)
}

/// [`check`] with the space needed given, bytes.
pub fn check_room(dir: &Path, need: u64) -> Result<(), ExitError> {
    let bad = |msg: String| ExitError::msg(ExitCode::BadInput, msg);
    let shown = dir.display();
    std::fs::create_dir_all(dir)
        .map_err(|e| bad(format!("the output directory {shown} cannot be created: {e} (choose another --out)")))?;
    // Permission bits do not stop root and a read-only mount is not in them: try it.
    let probe = dir.join(format!(".rcdpr-write-check-{}", std::process::id()));
    let written = std::fs::File::create(&probe).and_then(|mut f| f.write_all(b"rcdpr\n").and_then(|()| f.sync_all()));
    let _ = std::fs::remove_file(&probe);
    written.map_err(|e| {
        bad(format!(
            "the output directory {shown} is not writable: creating a file in it failed: {e} (choose another --out)"
        ))
    })?;
    let st = rustix::fs::statvfs(dir)
        .map_err(|e| bad(format!("cannot read the free space of the output directory {shown}: {e}")))?;
    let free = st.f_bavail.saturating_mul(st.f_frsize);
    if free < need {
        return Err(bad(format!(
            "the output directory {shown} has {} free; this run writes about {} (run.mcap, timeseries.csv, \
             report.html: from the run's duration, rates and [record] channels): free some space, choose another \
             --out, or record fewer channels (`--set 'record.channels=[…]'`)",
            mib(free),
            mib(need)
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_covers_the_paper_run_without_doubling_it() {
        // Measured: the paper run's run.mcap is 143 MB with all five channels (README).
        let s = crate::scenario::load(Path::new("scenarios/paper.toml"), &[]).expect("paper scenario");
        let e = estimate_bytes(&s) as f64;
        assert!(e > 143e6 + 16e6, "at least run.mcap and timeseries.csv: {e}");
        assert!(e < 2.0 * 165e6, "not far above them: {e}");
        let fewer = crate::scenario::load(
            Path::new("scenarios/paper.toml"),
            &[r#"record.channels=["plant/measurement"]"#.into()],
        )
        .expect("one channel");
        assert!((estimate_bytes(&fewer) as f64) < e / 3.0, "fewer channels, less room needed");
    }

    #[test]
    fn a_directory_under_a_regular_file_is_refused_by_name() {
        // Root ignores permission bits; a path under a regular file fails for everyone.
        let e = check_room(Path::new("Cargo.toml/out"), 1).unwrap_err();
        assert_eq!(e.code, ExitCode::BadInput);
        let msg = e.error.to_string();
        assert!(msg.contains("Cargo.toml/out") && msg.contains("cannot be created"), "{msg}");
    }

    #[test]
    fn more_than_the_free_space_is_refused_saying_how_much() {
        let dir = std::env::temp_dir().join(format!("rcdpr-outdir-{}", std::process::id()));
        let e = check_room(&dir, u64::MAX / 2).unwrap_err();
        let msg = e.error.to_string();
        assert!(msg.contains(&dir.display().to_string()) && msg.contains("free; this run writes about"), "{msg}");
        check_room(&dir, 1).expect("one byte fits");
        let _ = std::fs::remove_dir_all(dir);
    }
}
