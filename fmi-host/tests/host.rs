//! The host on real FMUs: `tests/fmus/springs.c` (a point mass on four springs), built as an
//! FMI 2.0 and an FMI 3.0 Co-Simulation FMU at test time, loaded, stepped and checked
//! against the analytic solution; then its fault modes: an error status at step N (typed
//! error with the FMU's message and the time), Discard, Fatal, Warning; the calls to
//! Terminate and FreeInstance (counted from the FMU's own log lines); the temporary
//! directory gone after drop and after a failed load.

mod support;

use std::path::Path;
use std::sync::{Arc, Mutex};

use rcdpr_fmi_host::{
    Error, FmiVersion, Fmu, Instance, InstanceOptions, LogRecord, Origin, Status, VariableMap, VariableNames,
};
use support::V;

const H: f64 = 1e-3;
const TOL: f64 = 1e-9;

/// Options whose sink collects every record.
fn collecting() -> (InstanceOptions, Arc<Mutex<Vec<LogRecord>>>) {
    let records = Arc::new(Mutex::new(Vec::new()));
    let r = records.clone();
    let options = InstanceOptions {
        log_sink: Arc::new(move |_fmu: &str, rec: &LogRecord| r.lock().unwrap().push(rec.clone())),
        ..Default::default()
    };
    (options, records)
}

fn count(records: &Mutex<Vec<LogRecord>>, prefix: &str) -> usize {
    records.lock().unwrap().iter().filter(|r| r.origin == Origin::Fmu && r.message.starts_with(prefix)).count()
}

/// `e'' + (c/m) e' + (k/m) e = 0` from `(e0, v0)` after `t`: `(e, e')` (underdamped).
fn oscillator(m: f64, c: f64, k: f64, e0: f64, v0: f64, t: f64) -> (f64, f64) {
    let sigma = c / (2.0 * m);
    let w0sq = k / m;
    let wd = (w0sq - sigma * sigma).sqrt();
    let (s, co, ex) = ((wd * t).sin(), (wd * t).cos(), (-sigma * t).exp());
    let e = ex * (e0 * co + (v0 + sigma * e0) / wd * s);
    let v = ex * (v0 * co - (sigma * v0 + w0sq * e0) / wd * s);
    (e, v)
}

/// The mass (x, y, vx, vy) after `t` towards the stiffness-weighted anchor centroid.
fn mass(k: f64, m: f64, c: f64, q: &[f64; 8], health: &[f64; 4], s0: [f64; 4], t: f64) -> [f64; 4] {
    let kk: f64 = health.iter().map(|h| k * h).sum();
    let xe: f64 = (0..4).map(|i| k * health[i] * q[i]).sum::<f64>() / kk;
    let ye: f64 = (0..4).map(|i| k * health[i] * q[4 + i]).sum::<f64>() / kk;
    let (ex, vx) = oscillator(m, c, kk, s0[0] - xe, s0[2], t);
    let (ey, vy) = oscillator(m, c, kk, s0[1] - ye, s0[3], t);
    [xe + ex, ye + ey, vx, vy]
}

fn close(what: &str, got: f64, want: f64) {
    assert!((got - want).abs() <= TOL, "{what}: got {got}, want {want} (diff {:e})", got - want);
}

fn springs_match_the_analytic_solution(v: V) {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
    assert_eq!(fmu.version(), if v == V::Two { FmiVersion::V2 } else { FmiVersion::V3 });
    let map = VariableMap::resolve(&fmu, &support::names::names()).unwrap();
    assert!(map.health.is_some() && map.velocity.is_some() && map.tension.is_some() && map.stiffness.is_some());
    assert!(map.joints.is_none() && map.slider_vel.is_none() && map.health_out.is_none(), "absent groups: {map:?}");
    assert!(map.meas_pose.is_none() && map.meas_joints.is_none(), "absent groups: {map:?}");

    let (m, k, c) = (2.0, 25.0, 3.0);
    let (k_phi, c_phi, j) = (4.0, 0.5, 0.1);
    let starts = [("m", m), ("x0", 0.5), ("y0", -0.2), ("phi0", 0.1)];
    let (options, records) = collecting();
    let mut inst = Instance::with_options(&fmu, "springs", &starts, &options).unwrap();
    let q = [-0.9, 1.1, 1.1, -0.9, -0.8, -0.8, 1.2, 1.2];
    let mut health = [1.0; 4];
    map.write_inputs(&mut inst, &q, Some(&health)).unwrap();
    inst.exit_initialization().unwrap();
    let out = map.read_outputs(&mut inst).unwrap();
    assert_eq!(out.pose, [0.5, -0.2, 0.1], "start values reached the FMU");

    let mut t = 0.0;
    for _ in 0..1000 {
        inst.do_step(t, H).unwrap();
        t += H;
    }
    let out = map.read_outputs(&mut inst).unwrap();
    let s1 = mass(k, m, c, &q, &health, [0.5, -0.2, 0.0, 0.0], 1.0);
    let (phi, omega) = oscillator(j, c_phi, k_phi, 0.1, 0.0, 1.0);
    let vel = out.velocity.unwrap();
    for (what, got, want) in [
        ("x(1)", out.pose[0], s1[0]),
        ("y(1)", out.pose[1], s1[1]),
        ("phi(1)", out.pose[2], phi),
        ("vx(1)", vel[0], s1[2]),
        ("vy(1)", vel[1], s1[3]),
        ("omega(1)", vel[2], omega),
    ] {
        close(what, got, want);
    }

    // Spring 2 fails (health input 0) and the anchors move: a new equilibrium and frequency.
    health[1] = 0.0;
    let q2 = [-0.5, 1.1, 1.3, -0.9, -0.6, -0.8, 1.0, 1.4];
    map.write_inputs(&mut inst, &q2, Some(&health)).unwrap();
    for _ in 0..500 {
        inst.do_step(t, H).unwrap();
        t += H;
    }
    assert!((inst.time() - 1.5).abs() < 1e-12);
    let out = map.read_outputs(&mut inst).unwrap();
    let s2 = mass(k, m, c, &q2, &health, s1, 0.5);
    close("x(1.5)", out.pose[0], s2[0]);
    close("y(1.5)", out.pose[1], s2[1]);
    close("vx(1.5)", out.velocity.unwrap()[0], s2[2]);
    assert_eq!(out.stiffness.unwrap(), [25.0, 0.0, 25.0, 25.0]);
    let tension = out.tension.unwrap();
    for i in 0..4 {
        let d = ((q2[i] - out.pose[0]).powi(2) + (q2[4 + i] - out.pose[1]).powi(2)).sqrt();
        close("tension", tension[i], k * health[i] * d);
    }

    let (term, free) =
        if v == V::Two { ("fmi2Terminate", "fmi2FreeInstance") } else { ("fmi3Terminate", "fmi3FreeInstance") };
    assert_eq!((count(&records, term), count(&records, free)), (0, 0));
    inst.terminate().unwrap();
    assert_eq!((count(&records, term), count(&records, free)), (1, 1), "terminated and freed once: {records:?}");
    assert!(
        records
            .lock()
            .unwrap()
            .iter()
            .any(|r| r.message == "fmi2FreeInstance after 1500 steps"
                || r.message == "fmi3FreeInstance after 1500 steps")
    );
}

#[test]
fn fmi2_springs_match_the_analytic_solution() {
    springs_match_the_analytic_solution(V::Two);
}

#[test]
fn fmi3_springs_match_the_analytic_solution() {
    springs_match_the_analytic_solution(V::Three);
}

/// Runs the FMU with `fail_at_step = 7` and the given status; returns the error of step 7
/// and the records after the instance is dropped.
fn fail_at_step_7(v: V, status: f64) -> (Error, Vec<LogRecord>) {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
    let (options, records) = collecting();
    let mut inst =
        Instance::start(&fmu, "faulty", &[("fail_at_step", 7.0), ("fail_status", status)], &options).unwrap();
    let mut t = 0.0;
    let err = loop {
        match inst.do_step(t, H) {
            Ok(()) => t += H,
            Err(e) => break e,
        }
        assert!(t < 1.0, "the FMU never failed");
    };
    // Nothing more is called after an error.
    assert!(matches!(inst.do_step(t, H), Err(Error::State { .. })), "a step after the error is refused");
    drop(inst);
    let records = records.lock().unwrap().clone();
    (err, records)
}

fn error_at_step_n_is_typed(v: V) {
    let (err, records) = fail_at_step_7(v, 3.0);
    let function = if v == V::Two { "fmi2DoStep" } else { "fmi3DoStep" };
    match &err {
        Error::Status { fmu, function: f, status, time, messages } => {
            assert_eq!((fmu.as_str(), *f, *status), ("springs", function, Status::Error));
            assert!((time - 6.0 * H).abs() < 1e-12, "the communication point of step 7: {time}");
            assert_eq!(messages.len(), 1, "{messages:?}");
            // FMI 2: the shim formatted the printf arguments.
            assert_eq!(messages[0].message, "simulated failure: spring 2 snapped at step 7 (t = 0.006 s)");
            assert_eq!(messages[0].category, "logStatusError");
            assert_eq!(messages[0].status, Status::Error);
        }
        other => panic!("not a status error: {other}"),
    }
    let text = err.to_string();
    for part in ["springs", function, "returned Error", "t = 0.006", "spring 2 snapped at step 7"] {
        assert!(text.contains(part), "{part:?} missing from: {text}");
    }
    // The error state allows FreeInstance but not Terminate.
    let free = if v == V::Two { "fmi2FreeInstance after 7 steps" } else { "fmi3FreeInstance after 7 steps" };
    assert_eq!(records.iter().filter(|r| r.message == free).count(), 1, "{records:?}");
    assert!(!records.iter().any(|r| r.message.contains("Terminate")), "{records:?}");
}

#[test]
fn fmi2_error_at_step_n_is_typed_with_the_fmus_message() {
    error_at_step_n_is_typed(V::Two);
}

#[test]
fn fmi3_error_at_step_n_is_typed_with_the_fmus_message() {
    error_at_step_n_is_typed(V::Three);
}

#[test]
fn discard_is_an_error_and_still_terminates_and_frees() {
    for v in [V::Two, V::Three] {
        let (err, records) = fail_at_step_7(v, 2.0);
        assert!(matches!(err, Error::Status { status: Status::Discard, .. }), "{err}");
        let n = |p: &str| records.iter().filter(|r| r.message.contains(p)).count();
        assert_eq!((n("Terminate at t = 0.006"), n("FreeInstance after 7 steps")), (1, 1), "{records:?}");
    }
}

#[test]
fn fatal_is_an_error_and_nothing_is_called_after_it() {
    let (err, records) = fail_at_step_7(V::Two, 4.0);
    assert!(matches!(err, Error::Status { status: Status::Fatal, .. }), "{err}");
    assert!(
        !records.iter().any(|r| r.message.contains("Terminate") || r.message.contains("FreeInstance")),
        "{records:?}"
    );
}

#[test]
fn fatal_in_one_instance_stops_every_instance_of_the_fmu() {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(V::Two, tmp.path())).unwrap();
    let (options, records) = collecting();
    let mut healthy = Instance::start(&fmu, "healthy", &[], &options).unwrap();
    let mut faulty = Instance::start(&fmu, "faulty", &[("fail_at_step", 1.0), ("fail_status", 4.0)], &options).unwrap();
    healthy.do_step(0.0, H).unwrap();
    assert!(matches!(faulty.do_step(0.0, H), Err(Error::Status { status: Status::Fatal, .. })));
    let e = healthy.do_step(H, H).unwrap_err();
    assert!(matches!(e, Error::State { .. }) && e.to_string().contains("Fatal"), "{e}");
    assert!(Instance::start(&fmu, "third", &[], &options).is_err(), "no new instance either");
    drop((healthy, faulty));
    let records = records.lock().unwrap().clone();
    assert!(
        !records.iter().any(|r| r.message.contains("Terminate") || r.message.contains("FreeInstance")),
        "{records:?}"
    );
}

#[test]
fn a_warning_is_logged_and_the_run_goes_on() {
    for v in [V::Two, V::Three] {
        let tmp = tempfile::tempdir().unwrap();
        let fmu = Fmu::load(support::build(v, tmp.path())).unwrap();
        let (options, records) = collecting();
        let mut inst = Instance::start(&fmu, "w", &[("warn_at_step", 3.0)], &options).unwrap();
        for k in 0..5 {
            inst.do_step(k as f64 * H, H).unwrap();
        }
        let records = records.lock().unwrap().clone();
        let fmu_says = records.iter().find(|r| r.origin == Origin::Fmu && r.status == Status::Warning).unwrap();
        assert_eq!(fmu_says.message, "step 3: spring stretched beyond its rating");
        let host_says = records.iter().find(|r| r.origin == Origin::Host).unwrap();
        assert_eq!(host_says.status, Status::Warning);
        assert!(host_says.message.contains("DoStep returned Warning at t = 0.002"), "{host_says}");
    }
}

fn is_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).unwrap().next().is_none()
}

#[test]
fn the_unpacked_directory_lives_as_long_as_the_fmu_or_an_instance() {
    for v in [V::Two, V::Three] {
        let tmp = tempfile::tempdir().unwrap();
        let path = support::build(v, tmp.path());
        let parent = tempfile::tempdir().unwrap();
        let fmu = Fmu::load_in(&path, parent.path()).unwrap();
        let dir = fmu.unpacked_dir().to_path_buf();
        assert!(dir.join("modelDescription.xml").is_file() && dir.join("resources/readme.txt").is_file());
        let (options, records) = collecting();
        let inst = Instance::start(&fmu, "d", &[], &options).unwrap();
        drop(fmu);
        assert!(dir.is_dir(), "still used by the instance");
        drop(inst);
        assert!(!dir.exists(), "removed with the last user");
        assert!(is_empty(parent.path()));
        // Dropped without a step: Terminate and FreeInstance all the same.
        assert_eq!(records.lock().unwrap().iter().filter(|r| r.category == "logEvents").count(), 2);
    }
}

#[test]
fn load_errors_name_the_problem_and_leave_no_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let parent = tempfile::tempdir().unwrap();

    // No binary for this platform.
    let no_bin = tmp.path().join("nobin.fmu");
    support::zip(&no_bin, &[("modelDescription.xml".into(), support::model_description(V::Two).into_bytes())]);
    let e = Fmu::load_in(&no_bin, parent.path()).unwrap_err();
    assert!(matches!(e, Error::NoBinary { .. }), "{e}");
    assert!(e.to_string().contains("binaries/linux64/springs2.so"), "{e}");
    assert!(is_empty(parent.path()), "the temporary directory is removed on error");

    // Not a zip.
    let junk = tmp.path().join("junk.fmu");
    std::fs::write(&junk, b"not a zip").unwrap();
    assert!(matches!(Fmu::load_in(&junk, parent.path()), Err(Error::Zip { .. })));

    // A file that does not exist.
    assert!(matches!(Fmu::load_in(tmp.path().join("missing.fmu"), parent.path()), Err(Error::Io { .. })));

    // No Co-Simulation interface.
    let me_only = support::build_with(V::Two, tmp.path(), |s| {
        s.replace("<CoSimulation modelIdentifier=\"springs2\"", "<ModelExchange modelIdentifier=\"springs2\"")
    });
    let e = Fmu::load_in(&me_only, parent.path()).unwrap_err();
    assert!(e.to_string().contains("Co-Simulation"), "{e}");
    assert!(is_empty(parent.path()));
}

#[test]
fn instantiate_failure_quotes_the_fmu() {
    for v in [V::Two, V::Three] {
        let tmp = tempfile::tempdir().unwrap();
        let path = support::build_with(v, tmp.path(), |s| s.replace(v.token(), "{wrong}"));
        let fmu = Fmu::load(&path).unwrap();
        let (options, _records) = collecting();
        let e = Instance::start(&fmu, "i", &[], &options).unwrap_err();
        match &e {
            Error::Instantiate { messages, .. } => {
                assert_eq!(messages.len(), 1, "{messages:?}");
                if v == V::Two {
                    // printf arguments formatted by the shim, %d and %s.
                    assert!(messages[0].message.contains("bad type 1, guid \"{wrong}\""), "{e}");
                }
            }
            other => panic!("{other}"),
        }
    }
}

#[test]
fn variables_are_checked_by_name_and_kind() {
    let tmp = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(support::build(V::Two, tmp.path())).unwrap();
    let (options, _records) = collecting();
    let e = Instance::with_options(&fmu, "v", &[("mass", 1.0)], &options).unwrap_err();
    assert!(matches!(&e, Error::UnknownVariable { name, .. } if name == "mass"), "{e}");
    let e = Instance::with_options(&fmu, "v", &[("pose_x", 1.0)], &options).unwrap_err();
    assert!(matches!(&e, Error::BadVariable { name, .. } if name == "pose_x"), "{e}");

    // A group half there is an error; an input mapped to an output too.
    let mut names = support::names::names();
    names.tension[3] = "tension_E".into();
    let e = VariableMap::resolve(&fmu, &names).unwrap_err();
    assert!(e.to_string().contains("tension_E") && e.to_string().contains("3 of the 4"), "{e}");
    let mut names = support::names::names();
    names.q[0] = "pose_x".into();
    let e = VariableMap::resolve(&fmu, &names).unwrap_err();
    assert!(e.to_string().contains("not input"), "{e}");
    let mut names = support::names::names();
    names.pose[2] = "theta".into();
    assert!(VariableMap::resolve(&fmu, &names).is_err(), "the pose is required");
    let names = VariableNames { health: std::array::from_fn(|i| format!("h{i}")), ..support::names::names() };
    assert_eq!(VariableMap::resolve(&fmu, &names).unwrap().health, None, "health inputs are optional");

    // Value references are checked by the FMU itself: a bad one is its error, typed.
    let mut inst = Instance::start(&fmu, "v", &[], &options).unwrap();
    let e = inst.get(&[rcdpr_fmi_host::ValueRef(999)]).unwrap_err();
    assert!(
        e.to_string().contains("fmi2GetReal returned Error") && e.to_string().contains("unknown value reference 999"),
        "{e}"
    );
}
