//! Typed start values (`StartValue`, resolved by the variable's declared type) on the test
//! FMU `tests/fmus/springs.c`: its `substeps` parameter is an FMI 2 `Integer` / FMI 3
//! `UInt64`, `lock_rotation` a `Boolean`. Each value must reach the FMU (seen in the
//! motion it causes) or be refused before anything is instantiated, with an error naming
//! the variable, its type and the value.

mod support;

use std::sync::{Arc, Mutex};

use rcdpr_fmi_host::{Error, Fmu, Instance, InstanceOptions, LogRecord, StartValue, VariableMap};
use support::V;

const H: f64 = 1e-3;

fn collecting() -> (InstanceOptions, Arc<Mutex<Vec<LogRecord>>>) {
    let records = Arc::new(Mutex::new(Vec::new()));
    let r = records.clone();
    let options = InstanceOptions {
        log_sink: Arc::new(move |_fmu: &str, rec: &LogRecord| r.lock().unwrap().push(rec.clone())),
        ..Default::default()
    };
    (options, records)
}

/// Pose and velocity after `steps` steps from x0 = 0.5, phi0 = 0.1 with anchors around 0.
fn run(fmu: &Fmu, starts: &[(&str, StartValue)], steps: usize) -> ([f64; 3], [f64; 3]) {
    let map = VariableMap::resolve(fmu, &support::names::names()).unwrap();
    let mut all = vec![("x0", StartValue::Real(0.5)), ("phi0", StartValue::Real(0.1))];
    all.extend_from_slice(starts);
    let (options, _) = collecting();
    let mut inst = Instance::start_with_values(fmu, "typed", &all, &options).unwrap();
    for k in 0..steps {
        inst.do_step(k as f64 * H, H).unwrap();
    }
    let out = map.read_outputs(&mut inst).unwrap();
    (out.pose, out.velocity.unwrap())
}

fn typed_values_reach_the_fmu(v: V) {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
    let (pose, _) = run(&fmu, &[], 100);
    assert!(pose[0] < 0.49 && pose[2] < 0.099, "the default (10 substeps) moves the mass: {pose:?}");

    // No substeps: doStep only advances the time, the mass stays where it started.
    for zero in [StartValue::Integer(0), StartValue::UInt64(0), StartValue::Real(0.0)] {
        let (pose, vel) = run(&fmu, &[("substeps", zero)], 100);
        assert_eq!((pose, vel), ([0.5, 0.0, 0.1], [0.0; 3]), "substeps = {zero}");
    }
    // More substeps: the same motion to RK4's accuracy, not bit for bit (so it was set).
    let (p10, _) = run(&fmu, &[("substeps", StartValue::Integer(10))], 100);
    let (p40, _) = run(&fmu, &[("substeps", StartValue::UInt64(40))], 100);
    assert_eq!(p10, pose, "10 is the default");
    assert!(p40 != p10 && (p40[0] - p10[0]).abs() < 1e-9, "{p40:?} vs {p10:?}");

    // The rotation lock holds phi; the translation goes on.
    let (locked, vel) = run(&fmu, &[("lock_rotation", StartValue::Boolean(true))], 100);
    assert_eq!((locked[2], vel[2]), (0.1, 0.0));
    assert_eq!(locked[0], pose[0], "the translation does not depend on the lock");
    let (unlocked, _) = run(&fmu, &[("lock_rotation", false.into())], 100);
    assert_eq!(unlocked, pose);

    // A whole number for a Real parameter: the mass as 2 (the default) gives the default motion.
    let (p, _) = run(&fmu, &[("m", StartValue::Integer(2))], 100);
    assert_eq!(p, pose);
    let (p, _) = run(&fmu, &[("m", StartValue::Integer(4))], 100);
    assert!(p[0] > pose[0], "a heavier mass moves less: {p:?} vs {pose:?}");
}

#[test]
fn fmi2_integer_and_boolean_start_values_reach_the_fmu() {
    typed_values_reach_the_fmu(V::Two);
}

#[test]
fn fmi3_uint64_and_boolean_start_values_reach_the_fmu() {
    typed_values_reach_the_fmu(V::Three);
}

/// The error of instantiating with `starts`; nothing may have been instantiated.
fn refused(fmu: &Fmu, starts: &[(&str, StartValue)]) -> Error {
    let (options, records) = collecting();
    let e = Instance::with_start_values(fmu, "bad", starts, &options).unwrap_err();
    assert!(records.lock().unwrap().is_empty(), "nothing instantiated, nothing freed: {records:?}");
    // `check_start_value` finds the same problem without instantiating.
    let first_bad = starts.iter().find_map(|&(n, v)| fmu.check_start_value(n, v).err()).expect("one is refused");
    assert_eq!(first_bad.to_string(), e.to_string());
    e
}

fn says(e: &Error, parts: &[&str]) {
    let text = e.to_string();
    for p in parts {
        assert!(text.contains(p), "{p:?} missing from: {text}");
    }
}

#[test]
fn values_that_do_not_fit_the_declared_type_are_refused_by_name() {
    for v in [V::Two, V::Three] {
        let tmp = tempfile::tempdir().unwrap();
        let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
        let int = if v == V::Two { "is Integer" } else { "is UInt64" };
        let e = refused(&fmu, &[("substeps", StartValue::Real(2.5))]);
        assert!(matches!(&e, Error::BadVariable { name, .. } if name == "substeps"), "{e}");
        says(&e, &["\"substeps\"", int, "2.5 is not a whole number"]);
        says(&refused(&fmu, &[("substeps", StartValue::Boolean(true))]), &[int, "true is a flag, not a number"]);
        says(&refused(&fmu, &[("lock_rotation", StartValue::Real(1.0))]), &["is Boolean", "not true or false"]);
        says(&refused(&fmu, &[("lock_rotation", StartValue::Integer(1))]), &["is Boolean", "not true or false"]);
        let real = if v == V::Two { "is Real" } else { "is Float64" };
        says(&refused(&fmu, &[("m", StartValue::Boolean(false))]), &["\"m\"", real, "flag"]);
        says(&refused(&fmu, &[("pose_x", StartValue::Real(0.0))]), &["\"pose_x\"", "only non-constant parameters"]);
        let e = refused(&fmu, &[("seed", StartValue::UInt64(1))]);
        assert!(matches!(&e, Error::UnknownVariable { name, .. } if name == "seed"), "{e}");
        // A good value before a bad one: still nothing instantiated.
        says(&refused(&fmu, &[("m", 1.0.into()), ("substeps", StartValue::Real(0.5))]), &["0.5 is not a whole number"]);
    }
    // The ranges are the declared type's: FMI 2 Integer is 32 bits, FMI 3 UInt64 is 64.
    let tmp = tempfile::tempdir().unwrap();
    let two = Fmu::load(support::build(V::Two, tmp.path())).unwrap();
    says(
        &refused(&two, &[("substeps", StartValue::Integer(1 << 31))]),
        &["2147483648 is out of its range -2147483648..=2147483647"],
    );
    let three = Fmu::load(support::build(V::Three, tmp.path())).unwrap();
    three.check_start_value("substeps", StartValue::UInt64(u64::MAX)).unwrap();
    says(
        &refused(&three, &[("substeps", StartValue::Integer(-1))]),
        &["-1 is out of its range 0..=18446744073709551615"],
    );
    // In the range of FMI 2 Integer but refused by the FMU itself: its status, its message.
    let (options, records) = collecting();
    let e = Instance::with_start_values(&two, "neg", &[("substeps", StartValue::Integer(-1))], &options).unwrap_err();
    assert!(matches!(&e, Error::Status { function: "fmi2SetInteger", .. }), "{e}");
    says(&e, &["fmi2SetInteger returned Error", "value reference 60, value -1"]);
    let records = records.lock().unwrap();
    assert_eq!(records.iter().filter(|r| r.message.starts_with("fmi2FreeInstance")).count(), 1, "{records:?}");
}

#[test]
fn a_setter_the_binary_lacks_is_an_error_before_instantiating() {
    let tmp = tempfile::tempdir().unwrap();
    // The FMU's fmi3SetUInt64 compiled under another name: the binary does not export it.
    let path = support::build_full(V::Three, tmp.path(), |s| s, &["-Dfmi3SetUInt64=springs_hidden_set_uint64"]);
    let fmu = Fmu::load(path).unwrap();
    let e = refused(&fmu, &[("substeps", StartValue::UInt64(3)), ("m", 1.0.into())]);
    assert!(matches!(&e, Error::MissingFunction { function: "fmi3SetUInt64", .. }), "{e}");
    // Real start values and booleans need no fmi3SetUInt64.
    let (options, _) = collecting();
    Instance::start_with_values(&fmu, "ok", &[("m", 1.0.into()), ("lock_rotation", true.into())], &options).unwrap();
}
