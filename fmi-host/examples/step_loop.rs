//! The host's cost per step, for `benches/vs_fmpy.sh`: loads an FMU, sets start values,
//! then times `steps` iterations of what a plant adapter does each tick — set the given
//! real inputs (one set call), `doStep`, read the given real outputs (one get call) — and
//! prints the wall time per step in nanoseconds (the figure compared with FMPy doing the
//! same loop on the same FMU). `--build-springs DIR` instead writes the test FMUs
//! (`tests/fmus/springs.c`, FMI 2.0 and 3.0) as `DIR/springs2.fmu` and `DIR/springs3.fmu`.
//!
//! ```text
//! cargo run --release -p rcdpr-fmi-host --example step_loop -- FILE.fmu --inputs A,B,.. \
//!     --values 0.1,0.2,.. --outputs X,Y,.. [--steps N] [--h H] [--start NAME=VALUE]..
//! cargo run --release -p rcdpr-fmi-host --example step_loop -- --build-springs DIR
//! ```

#[path = "../tests/support/mod.rs"]
mod support;

use std::process::ExitCode;
use std::time::Instant;

use rcdpr_fmi_host::{Error, Fmu, Instance, InstanceOptions, LogRecord, StartValue, ValueRef};

struct Args {
    fmu: String,
    steps: u64,
    h: f64,
    start: Vec<(String, StartValue)>,
    inputs: Vec<String>,
    values: Vec<f64>,
    outputs: Vec<String>,
}

fn list(s: &str) -> Vec<String> {
    s.split(',').filter(|x| !x.is_empty()).map(str::to_owned).collect()
}

fn start_value(v: &str) -> Result<StartValue, String> {
    Ok(match v {
        "true" => StartValue::Boolean(true),
        "false" => StartValue::Boolean(false),
        _ => match v.parse::<i64>() {
            Ok(i) => StartValue::Integer(i),
            Err(_) => StartValue::Real(v.parse().map_err(|_| format!("{v:?} is not a number, true or false"))?),
        },
    })
}

fn parse(mut it: impl Iterator<Item = String>) -> Result<Args, String> {
    let mut a = Args {
        fmu: String::new(),
        steps: 100_000,
        h: 1e-3,
        start: vec![],
        inputs: vec![],
        values: vec![],
        outputs: vec![],
    };
    while let Some(arg) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--steps" => a.steps = value()?.parse().map_err(|_| "--steps: not a whole number")?,
            "--h" => a.h = value()?.parse().map_err(|_| "--h: not a number")?,
            "--start" => {
                let v = value()?;
                let (n, x) = v.split_once('=').ok_or_else(|| format!("--start {v:?} is not NAME=VALUE"))?;
                a.start.push((n.to_owned(), start_value(x)?));
            }
            "--inputs" => a.inputs = list(&value()?),
            "--values" => {
                a.values = list(&value()?)
                    .iter()
                    .map(|x| x.parse().map_err(|_| format!("--values: {x:?} is not a number")))
                    .collect::<Result<_, _>>()?
            }
            "--outputs" => a.outputs = list(&value()?),
            _ if a.fmu.is_empty() && !arg.starts_with("--") => a.fmu = arg,
            _ => return Err(format!("unexpected argument {arg:?}")),
        }
    }
    if a.fmu.is_empty() || a.inputs.len() != a.values.len() || a.steps == 0 {
        return Err("usage: step_loop FILE.fmu --inputs A,B --values 1,2 --outputs X,Y [--steps N>0] [--h H] \
                    [--start N=V].. (as many values as inputs) | step_loop --build-springs DIR"
            .into());
    }
    Ok(a)
}

fn run(a: &Args) -> Result<f64, Error> {
    let fmu = Fmu::load(&a.fmu)?;
    let quiet = InstanceOptions { log_sink: std::sync::Arc::new(|_: &str, _: &LogRecord| {}), ..Default::default() };
    let starts: Vec<(&str, StartValue)> = a.start.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let mut inst = Instance::start_with_values(&fmu, "step_loop", &starts, &quiet)?;
    let inputs: Vec<ValueRef> = a.inputs.iter().map(|n| fmu.real(n)).collect::<Result<_, _>>()?;
    let outputs: Vec<ValueRef> = a.outputs.iter().map(|n| fmu.real(n)).collect::<Result<_, _>>()?;
    let mut out = vec![0.0; outputs.len()];
    let h = a.h;
    let mut checksum = 0.0;
    let begin = Instant::now();
    for k in 0..a.steps {
        inst.set_values(&inputs, &a.values)?;
        // From k·h, as vs_fmpy.py does: rcdpr-fmu refuses an accumulated t += h that has
        // drifted more than 1e-9·dt from its own count of plant steps.
        inst.do_step(k as f64 * h, h)?;
        inst.get_into(&outputs, &mut out)?;
        checksum += out.first().copied().unwrap_or(0.0);
    }
    let elapsed = begin.elapsed();
    inst.terminate()?;
    // Printed so the loop's reads cannot be optimised away.
    eprintln!("step_loop: {} steps, checksum {checksum:e}", a.steps);
    Ok(elapsed.as_nanos() as f64 / a.steps as f64)
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1).peekable();
    if args.peek().map(String::as_str) == Some("--build-springs") {
        let Some(dir) = args.nth(1) else {
            eprintln!("step_loop: --build-springs needs a directory");
            return ExitCode::from(2);
        };
        for v in [support::V::Two, support::V::Three] {
            println!("{}", support::build(v, std::path::Path::new(&dir)).display());
        }
        return ExitCode::SUCCESS;
    }
    let a = match parse(args) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("step_loop: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&a) {
        Ok(ns) => {
            println!("{ns:.1}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("step_loop: {e}");
            ExitCode::FAILURE
        }
    }
}
