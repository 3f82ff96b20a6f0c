//! Runs an FMU in the host and prints its real variables as CSV, one row per communication
//! point: the smallest end-to-end use of the crate, and what `.ci/oracles/fmu_pythonfmu.sh`
//! runs on an FMU built by another tool.
//!
//! ```text
//! cargo run -p rcdpr-fmi-host --example run_fmu -- FILE.fmu [--steps N] [--h H]
//!     [--start NAME=VALUE]... [--input NAME=VALUE]... [--print NAME,NAME,...] [--map]
//! ```
//!
//! `--start`: start values (parameters, set before initialisation; `true`/`false`, a whole
//! number or a real, converted to the variable's declared type); `--input`: real inputs set
//! in initialisation mode and held; `--print`: the columns after `t`. The FMU's log goes to
//! standard error. `--map`: print which of the plant's signals the FMU has under the
//! names of our exported plant (`tests/support/names.rs`, the test FMU's too) and stop. Exit status 1 with the
//! host's error message on any failure.

use std::process::ExitCode;

use rcdpr_fmi_host::{Error, Fmu, Instance, InstanceOptions, StartValue, ValueRef, VariableMap};

#[path = "../tests/support/names.rs"]
mod names;

struct Args {
    fmu: String,
    steps: u64,
    h: f64,
    start: Vec<(String, StartValue)>,
    input: Vec<(String, f64)>,
    print: Vec<String>,
    map: bool,
}

fn pair(s: &str) -> Result<(String, f64), String> {
    let (n, v) = s.split_once('=').ok_or_else(|| format!("{s:?} is not NAME=VALUE"))?;
    Ok((n.to_owned(), v.parse().map_err(|_| format!("{v:?} is not a number"))?))
}

/// `NAME=VALUE` with a typed value: `true`/`false`, a whole number, or a real.
fn start_pair(s: &str) -> Result<(String, StartValue), String> {
    let (n, v) = s.split_once('=').ok_or_else(|| format!("{s:?} is not NAME=VALUE"))?;
    let value = match v {
        "true" => StartValue::Boolean(true),
        "false" => StartValue::Boolean(false),
        _ => {
            if let Ok(i) = v.parse::<i64>() {
                StartValue::Integer(i)
            } else if let Ok(u) = v.parse::<u64>() {
                StartValue::UInt64(u)
            } else {
                StartValue::Real(v.parse().map_err(|_| format!("{v:?} is not a number, true or false"))?)
            }
        }
    };
    Ok((n.to_owned(), value))
}

fn parse() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut a =
        Args { fmu: String::new(), steps: 1000, h: 1e-3, start: vec![], input: vec![], print: vec![], map: false };
    while let Some(arg) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--steps" => a.steps = value()?.parse().map_err(|_| "--steps: not an integer")?,
            "--h" => a.h = value()?.parse().map_err(|_| "--h: not a number")?,
            "--start" => a.start.push(start_pair(&value()?)?),
            "--input" => a.input.push(pair(&value()?)?),
            "--print" => a.print.extend(value()?.split(',').map(str::to_owned)),
            "--map" => a.map = true,
            _ if a.fmu.is_empty() && !arg.starts_with("--") => a.fmu = arg,
            _ => return Err(format!("unexpected argument {arg:?}")),
        }
    }
    if a.fmu.is_empty() {
        return Err("usage: run_fmu FILE.fmu [--steps N] [--h H] [--start N=V].. [--input N=V].. [--print A,B]".into());
    }
    Ok(a)
}

fn run(a: &Args) -> Result<(), Error> {
    let fmu = Fmu::load(&a.fmu)?;
    if a.map {
        let m = VariableMap::resolve(&fmu, &names::names())?;
        let has = |b: bool| if b { "present" } else { "absent" };
        println!("{} ({}): q and pose present", fmu.name(), fmu.version());
        for (group, present) in [
            ("health inputs", m.health.is_some()),
            ("velocity", m.velocity.is_some()),
            ("joints", m.joints.is_some()),
            ("slider velocities", m.slider_vel.is_some()),
            ("tensions", m.tension.is_some()),
            ("stiffness", m.stiffness.is_some()),
            ("health outputs", m.health_out.is_some()),
            ("measured pose", m.meas_pose.is_some()),
            ("measured joints", m.meas_joints.is_some()),
        ] {
            println!("  {group}: {}", has(present));
        }
        return Ok(());
    }
    let starts: Vec<(&str, StartValue)> = a.start.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let mut inst = Instance::with_start_values(&fmu, "run_fmu", &starts, &InstanceOptions::default())?;
    let inputs: Vec<(ValueRef, f64)> =
        a.input.iter().map(|(n, v)| Ok((fmu.real(n)?, *v))).collect::<Result<_, Error>>()?;
    inst.set(&inputs)?;
    inst.exit_initialization()?;
    let cols: Vec<ValueRef> = a.print.iter().map(|n| fmu.real(n)).collect::<Result<_, _>>()?;
    let row = |inst: &mut Instance, t: f64| -> Result<(), Error> {
        let v = inst.get(&cols)?;
        let cells: Vec<String> = std::iter::once(t).chain(v).map(|x| format!("{x:?}")).collect();
        println!("{}", cells.join(","));
        Ok(())
    };
    println!("t,{}", a.print.join(","));
    row(&mut inst, 0.0)?;
    for k in 0..a.steps {
        let t = k as f64 * a.h;
        inst.do_step(t, a.h)?;
        row(&mut inst, t + a.h)?;
    }
    inst.terminate()
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("run_fmu: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("run_fmu: {e}");
            ExitCode::FAILURE
        }
    }
}
