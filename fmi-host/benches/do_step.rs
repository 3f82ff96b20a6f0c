//! The host's cost per plant tick on the test FMU (`tests/fmus/springs.c`, FMI 2.0 and
//! 3.0): one `doStep`, and a whole tick as the plant adapter does it (set 12 inputs, step,
//! read the 14 outputs). The FMU's own work (ten RK4 substeps of a 6-state linear model) is
//! part of it; compare with FMPy stepping the same FMU in a loop (issue 18's closing note).

#[path = "../tests/support/mod.rs"]
mod support;

use rcdpr_fmi_host::{Fmu, Instance, InstanceOptions, VariableMap};
use support::V;

fn main() {
    divan::main();
}

/// Silent: the FMU's Terminate/FreeInstance lines would interleave with the table.
fn quiet() -> InstanceOptions {
    InstanceOptions { log_sink: std::sync::Arc::new(|_: &str, _: &rcdpr_fmi_host::LogRecord| {}), ..Default::default() }
}

fn setup(v: V) -> (tempfile::TempDir, Fmu) {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
    (tmp, fmu)
}

#[divan::bench(args = [V::Two, V::Three])]
fn do_step(bencher: divan::Bencher, v: V) {
    let (_tmp, fmu) = setup(v);
    let mut inst = Instance::start(&fmu, "bench", &[], &quiet()).unwrap();
    let mut t = 0.0;
    bencher.bench_local(|| {
        inst.do_step(t, 1e-3).unwrap();
        t += 1e-3;
    });
}

#[divan::bench(args = [V::Two, V::Three])]
fn plant_tick(bencher: divan::Bencher, v: V) {
    let (_tmp, fmu) = setup(v);
    let map = VariableMap::resolve(&fmu, &support::names::names()).unwrap();
    let mut inst = Instance::start(&fmu, "bench", &[], &quiet()).unwrap();
    let q = [-0.9, 1.1, 1.1, -0.9, -0.8, -0.8, 1.2, 1.2];
    let health = [1.0; 4];
    let mut t = 0.0;
    bencher.bench_local(|| {
        map.write_inputs(&mut inst, divan::black_box(&q), Some(&health)).unwrap();
        inst.do_step(t, 1e-3).unwrap();
        t += 1e-3;
        map.read_outputs(&mut inst).unwrap()
    });
}
