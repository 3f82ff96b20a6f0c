//! The exported C functions themselves, called in-process through their C signatures (the
//! `rlib` carries the same `#[no_mangle]` symbols the `cdylib` exports): both versions step
//! like the Rust instance, refusals return `Error` and reach the FMI 3 logger with the
//! reason, and a saved FMU state replays the same noisy trajectory.

// Calling the FMI C API is what this test is for.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::Mutex;

use rcdpr_fmu::variables::{G, base_vr, variables};
use rcdpr_fmu::{Instance, token};

type Status = c_int;
type Logger3 = Option<unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char)>;

#[repr(C)]
struct Callbacks2 {
    logger: *const c_void,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    component_environment: *mut c_void,
}

unsafe extern "C" {
    fn fmi2GetVersion() -> *const c_char;
    fn fmi2Instantiate(
        name: *const c_char,
        ty: c_int,
        guid: *const c_char,
        res: *const c_char,
        cb: *const Callbacks2,
        visible: c_int,
        logging: c_int,
    ) -> *mut c_void;
    fn fmi2SetupExperiment(c: *mut c_void, td: c_int, tol: f64, t0: f64, sd: c_int, stop: f64) -> Status;
    fn fmi2EnterInitializationMode(c: *mut c_void) -> Status;
    fn fmi2ExitInitializationMode(c: *mut c_void) -> Status;
    fn fmi2SetReal(c: *mut c_void, vr: *const u32, n: usize, v: *const f64) -> Status;
    fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, v: *mut f64) -> Status;
    fn fmi2SetInteger(c: *mut c_void, vr: *const u32, n: usize, v: *const c_int) -> Status;
    fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, no_prior: c_int) -> Status;
    fn fmi2GetFMUstate(c: *mut c_void, s: *mut *mut c_void) -> Status;
    fn fmi2SetFMUstate(c: *mut c_void, s: *mut c_void) -> Status;
    fn fmi2FreeFMUstate(c: *mut c_void, s: *mut *mut c_void) -> Status;
    fn fmi2SetTime(c: *mut c_void, t: f64) -> Status;
    fn fmi2Terminate(c: *mut c_void) -> Status;
    fn fmi2FreeInstance(c: *mut c_void);

    fn fmi3GetVersion() -> *const c_char;
    fn fmi3InstantiateCoSimulation(
        name: *const c_char,
        token: *const c_char,
        res: *const c_char,
        visible: bool,
        logging: bool,
        event_mode: bool,
        early_return: bool,
        req: *const u32,
        nreq: usize,
        env: *mut c_void,
        log: Logger3,
        update: *const c_void,
    ) -> *mut c_void;
    fn fmi3EnterInitializationMode(i: *mut c_void, td: bool, tol: f64, t0: f64, sd: bool, stop: f64) -> Status;
    fn fmi3ExitInitializationMode(i: *mut c_void) -> Status;
    fn fmi3SetFloat64(i: *mut c_void, vr: *const u32, n: usize, v: *const f64, nv: usize) -> Status;
    fn fmi3GetFloat64(i: *mut c_void, vr: *const u32, n: usize, v: *mut f64, nv: usize) -> Status;
    fn fmi3SetUInt64(i: *mut c_void, vr: *const u32, n: usize, v: *const u64, nv: usize) -> Status;
    fn fmi3DoStep(
        i: *mut c_void,
        t: f64,
        h: f64,
        no_prior: bool,
        event: *mut bool,
        term: *mut bool,
        early: *mut bool,
        last: *mut f64,
    ) -> Status;
    fn fmi3Terminate(i: *mut c_void) -> Status;
    fn fmi3FreeInstance(i: *mut c_void);
}

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

unsafe extern "C" fn logger3(_env: *mut c_void, status: Status, category: *const c_char, msg: *const c_char) {
    // SAFETY: the FMU passes valid NUL-terminated strings.
    let (c, m) = unsafe { (CStr::from_ptr(category), CStr::from_ptr(msg)) };
    LOG.lock().unwrap().push(format!("{status} {} {}", c.to_string_lossy(), m.to_string_lossy()));
}

fn vr(name: &str) -> u32 {
    variables().iter().find(|v| v.name == name).unwrap().vr
}

fn outputs() -> Vec<u32> {
    (base_vr(G::Pose)..variables().len() as u32).collect()
}

/// The Rust instance's outputs after `steps` steps of `h` with noise on and seed 3.
fn rust_run(steps: usize, h: f64) -> Vec<f64> {
    let mut inst = Instance::new();
    inst.set_seed(vr("seed"), 3).unwrap();
    inst.set_f64(vr("q_lc_A"), 0.32).unwrap();
    inst.enter_initialization(0.0).unwrap();
    inst.exit_initialization().unwrap();
    for k in 0..steps {
        inst.do_step(k as f64 * h, h).unwrap();
    }
    outputs().iter().map(|r| inst.get_f64(*r).unwrap()).collect()
}

#[test]
fn fmi3_steps_like_the_instance_and_logs_refusals() {
    // SAFETY: the FMI 3 calling sequence with valid arguments throughout.
    unsafe {
        assert_eq!(CStr::from_ptr(fmi3GetVersion()).to_str().unwrap(), "3.0");
        let name = CString::new("plant").unwrap();
        let bad = CString::new("{not-the-token}").unwrap();
        let i = fmi3InstantiateCoSimulation(
            name.as_ptr(),
            bad.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(logger3),
            std::ptr::null(),
        );
        assert!(i.is_null());
        assert!(LOG.lock().unwrap().iter().any(|m| m.contains("does not match")));

        let tok = CString::new(token()).unwrap();
        let i = fmi3InstantiateCoSimulation(
            name.as_ptr(),
            tok.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(logger3),
            std::ptr::null(),
        );
        assert!(!i.is_null());
        assert_eq!(fmi3SetUInt64(i, &vr("seed"), 1, &3, 1), 0);
        assert_eq!(fmi3SetFloat64(i, &vr("q_lc_A"), 1, &0.32, 1), 0);
        assert_eq!(fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0), 0);
        assert_eq!(fmi3ExitInitializationMode(i), 0);
        let (mut e, mut t, mut r, mut last) = (true, true, true, 0.0);
        for k in 0..50 {
            assert_eq!(fmi3DoStep(i, k as f64 * 0.01, 0.01, true, &mut e, &mut t, &mut r, &mut last), 0);
        }
        assert!(!e && !t && !r);
        assert_eq!(last, 50.0 * 0.01);
        let vrs = outputs();
        let mut got = vec![0.0; vrs.len()];
        assert_eq!(fmi3GetFloat64(i, vrs.as_ptr(), vrs.len(), got.as_mut_ptr(), got.len()), 0);
        assert_eq!(got, rust_run(50, 0.01));

        assert_eq!(fmi3DoStep(i, 0.5, 0.0015, true, &mut e, &mut t, &mut r, &mut last), 3);
        assert!(
            LOG.lock()
                .unwrap()
                .iter()
                .any(|m| m.starts_with("3 logStatusError fmi3DoStep:") && m.contains("whole multiple"))
        );
        assert_eq!(fmi3SetFloat64(i, &vr("mass"), 1, &1.0, 1), 3);
        assert_eq!(fmi3Terminate(i), 0);
        fmi3FreeInstance(i);
    }
}

#[test]
fn fmi2_steps_like_the_instance_and_a_saved_state_replays() {
    // SAFETY: the FMI 2 calling sequence with valid arguments throughout.
    unsafe {
        assert_eq!(CStr::from_ptr(fmi2GetVersion()).to_str().unwrap(), "2.0");
        let cb = Callbacks2 {
            logger: std::ptr::null(),
            allocate_memory: std::ptr::null(),
            free_memory: std::ptr::null(),
            step_finished: std::ptr::null(),
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new("plant").unwrap();
        let guid = CString::new(token()).unwrap();
        // Model Exchange is refused.
        assert!(fmi2Instantiate(name.as_ptr(), 0, guid.as_ptr(), std::ptr::null(), &cb, 0, 0).is_null());
        let c = fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
        assert!(!c.is_null());
        assert_eq!(fmi2SetInteger(c, &vr("seed"), 1, &3), 0);
        assert_eq!(fmi2SetReal(c, &vr("q_lc_A"), 1, &0.32), 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        let vrs = outputs();
        let get = |c| {
            let mut v = vec![0.0; vrs.len()];
            assert_eq!(fmi2GetReal(c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()), 0);
            v
        };
        for k in 0..20 {
            assert_eq!(fmi2DoStep(c, k as f64 * 0.005, 0.005, 1), 0);
        }
        let mut state = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut state), 0);
        for k in 20..40 {
            assert_eq!(fmi2DoStep(c, k as f64 * 0.005, 0.005, 1), 0);
        }
        let first = get(c);
        assert_eq!(first, rust_run(40, 0.005));
        assert_eq!(fmi2SetFMUstate(c, state), 0);
        for k in 20..40 {
            assert_eq!(fmi2DoStep(c, k as f64 * 0.005, 0.005, 0), 0);
        }
        assert_eq!(get(c), first, "the restored state replays the same noisy trajectory");
        assert_eq!(fmi2FreeFMUstate(c, &mut state), 0);
        assert!(state.is_null());
        assert_eq!(fmi2SetTime(c, 1.0), 3, "Model Exchange functions are refused");
        assert_eq!(fmi2Terminate(c), 0);
        fmi2FreeInstance(c);
    }
}
