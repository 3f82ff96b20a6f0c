//! `rcdpr-fmu-export --fmi 2|3 --out <file.fmu> [--lib <librcdpr_fmu.so>]`: package the
//! built shared library as an FMI 2.0 or 3.0 Co-Simulation FMU. The library defaults to
//! `librcdpr_fmu.so` next to this executable, where `cargo build [--release] -p rcdpr-fmu`
//! puts both (the library target must be built: `cargo run --bin` alone builds only the
//! rlib).

use std::path::PathBuf;
use std::process::ExitCode;

use rcdpr_fmu::{FmiVersion, package};

const USAGE: &str = "usage: rcdpr-fmu-export --fmi 2|3 --out <file.fmu> [--lib <librcdpr_fmu.so>]";

fn run() -> Result<PathBuf, String> {
    let mut args = std::env::args().skip(1);
    let (mut version, mut out, mut lib) = (None, None, None);
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or_else(|| format!("{a} needs a value\n{USAGE}"));
        match a.as_str() {
            "--fmi" => {
                version = Some(match val()?.as_str() {
                    "2" => FmiVersion::V2,
                    "3" => FmiVersion::V3,
                    v => return Err(format!("--fmi {v}: expected 2 or 3")),
                })
            }
            "--out" => out = Some(PathBuf::from(val()?)),
            "--lib" => lib = Some(PathBuf::from(val()?)),
            "-h" | "--help" => return Err(USAGE.to_string()),
            _ => return Err(format!("unexpected argument `{a}`\n{USAGE}")),
        }
    }
    let version = version.ok_or_else(|| format!("--fmi is required\n{USAGE}"))?;
    let out = out.ok_or_else(|| format!("--out is required\n{USAGE}"))?;
    let lib = match lib {
        Some(l) => l,
        None => std::env::current_exe()
            .map_err(|e| format!("locating this executable: {e}"))?
            .with_file_name("librcdpr_fmu.so"),
    };
    if !lib.is_file() {
        return Err(format!(
            "{} not found: build it with `cargo build --release -p rcdpr-fmu` or pass --lib",
            lib.display()
        ));
    }
    package(version, &lib, &out).map_err(|e| e.to_string())?;
    Ok(out)
}

fn main() -> ExitCode {
    match run() {
        Ok(out) => {
            println!("{}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("rcdpr-fmu-export: {e}");
            ExitCode::FAILURE
        }
    }
}
