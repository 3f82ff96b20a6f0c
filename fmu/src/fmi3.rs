//! The FMI 3.0 Co-Simulation C API over [`crate::Instance`]. Every function of
//! `fmi3Functions.h` is exported; Model Exchange, Scheduled Execution, event mode, clocks,
//! configuration mode, dependencies, derivatives and serialised states are not supported:
//! those functions log why and return `fmi3Error`.
//!
//! The C types are written out here (`fmi3PlatformTypes.h`: `fmi3Boolean` is C `bool`,
//! `fmi3Float64` `double`, value references `uint32_t`; `fmi3Status` an `int` enum).

use std::ffi::{c_char, c_int, c_void};

use crate::Instance;
use crate::ffi::{Fail, guard, slice, slice_mut, string};
use crate::xml::token;

type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;
type Vr = u32;
type Inst = *mut c_void;

/// `fmi3LogMessageCallback`: `(instanceEnvironment, status, category, message)`.
type LogMessage = Option<unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char)>;
/// `fmi3IntermediateUpdateCallback` (never called: no intermediate updates).
type IntermediateUpdate = Option<unsafe extern "C" fn(*mut c_void, f64, bool, bool, bool, bool, *mut bool, *mut f64)>;

/// What an `fmi3Instance` points to.
struct Instance3 {
    core: Instance,
    env: *mut c_void,
    log_message: LogMessage,
    logging_on: bool,
}

/// Log through the importer's callback (if any).
fn log_to(log_message: LogMessage, env: *mut c_void, status: Status, category: &str, msg: &str) {
    if let Some(f) = log_message {
        let (cat, msg) = (crate::ffi::cstring(category), crate::ffi::cstring(msg));
        // SAFETY: the importer's callback with its own environment pointer and valid
        // NUL-terminated strings that outlive the call.
        unsafe { f(env, status, cat.as_ptr(), msg.as_ptr()) };
    }
}

impl Instance3 {
    /// Errors are always logged, anything else only with debug logging on.
    fn log(&self, status: Status, category: &str, msg: &str) {
        if status >= ERROR || self.logging_on {
            log_to(self.log_message, self.env, status, category, msg);
        }
    }
}

/// Pins a closure's argument type (a `let`-bound closure loses the inference `call` gives).
fn typed<F: FnOnce(&mut Instance3) -> Result<(), Fail>>(f: F) -> F {
    f
}

/// `call` on the exported function's own instance pointer, with the closure built outside
/// the `unsafe` block (so only the pointer hand-over is unsafe, not the body).
macro_rules! forward {
    ($inst:expr, $name:expr, $body:expr) => {{
        let body = typed($body);
        // SAFETY: `$inst` is the instance argument of the exported function, which the
        // FMI contract requires to be null or a live instance of ours.
        unsafe { call($inst, $name, body) }
    }};
}

/// Run `body` on the instance behind `inst`; log and map a refusal to `fmi3Error` (a panic
/// to `fmi3Fatal`).
///
/// # Safety
/// `inst` must be null or an instance returned by [`fmi3InstantiateCoSimulation`] and not
/// yet freed.
unsafe fn call(inst: Inst, f: &str, body: impl FnOnce(&mut Instance3) -> Result<(), Fail>) -> Status {
    if inst.is_null() {
        return ERROR;
    }
    // SAFETY: by the contract above, our live `Box<Instance3>`; FMI 3.0 forbids calling
    // one instance from two threads at once.
    let i = unsafe { &mut *inst.cast::<Instance3>() };
    match guard(|| body(&mut *i)) {
        Ok(Ok(())) => OK,
        Ok(Err(Fail(m))) => {
            i.log(ERROR, "logStatusError", &format!("{f}: {m}"));
            ERROR
        }
        Err(p) => {
            i.log(FATAL, "logStatusError", &format!("{f}: internal error: {p}"));
            FATAL
        }
    }
}

/// `fmi3GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3InstantiateCoSimulation`: the token must be ours; no event mode, no early return.
///
/// # Safety
/// FMI 3.0 contract: strings NUL-terminated or null.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    _instance_name: *const c_char,
    instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const Vr,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: IntermediateUpdate,
) -> Inst {
    // SAFETY: NUL-terminated or null (FMI contract).
    let tok = unsafe { string(instantiation_token) };
    let refuse = if tok != token() {
        Some(format!("instantiation token `{tok}` does not match this binary's `{}`", token()))
    } else if event_mode_used {
        Some("eventModeUsed = true, but this FMU has no event mode (hasEventMode = false)".to_string())
    } else {
        None
    };
    if let Some(m) = refuse {
        log_to(
            log_message,
            instance_environment,
            ERROR,
            "logStatusError",
            &format!("fmi3InstantiateCoSimulation: {m}"),
        );
        return std::ptr::null_mut();
    }
    let inst = Instance3 { core: Instance::new(), env: instance_environment, log_message, logging_on };
    Box::into_raw(Box::new(inst)).cast()
}

/// `fmi3InstantiateModelExchange`: not supported (Co-Simulation only); logs, returns null.
///
/// # Safety
/// FMI 3.0 contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
) -> Inst {
    log_to(
        log_message,
        instance_environment,
        ERROR,
        "logStatusError",
        "Model Exchange is not supported (Co-Simulation only)",
    );
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: not supported; logs, returns null.
///
/// # Safety
/// FMI 3.0 contract.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _clock_update: *mut c_void,
    _lock_preemption: *mut c_void,
    _unlock_preemption: *mut c_void,
) -> Inst {
    log_to(
        log_message,
        instance_environment,
        ERROR,
        "logStatusError",
        "Scheduled Execution is not supported (Co-Simulation only)",
    );
    std::ptr::null_mut()
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `inst` null or a live instance; not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(inst: Inst) {
    if !inst.is_null() {
        // SAFETY: our `Box<Instance3>`, freed once.
        drop(unsafe { Box::from_raw(inst.cast::<Instance3>()) });
    }
}

/// `fmi3SetDebugLogging`: switches logging of non-error messages (errors are always logged).
///
/// # Safety
/// `inst` null or a live instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    inst: Inst,
    logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    forward!(inst, "fmi3SetDebugLogging", |i| {
        i.logging_on = logging_on;
        Ok(())
    })
}

/// `fmi3EnterInitializationMode`: the start time (tolerance and stop time are not used).
///
/// # Safety
/// `inst` null or a live instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    inst: Inst,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    forward!(inst, "fmi3EnterInitializationMode", |i| {
        if !start_time.is_finite() {
            return Err(Fail(format!("start time {start_time} is not finite")));
        }
        Ok(i.core.enter_initialization(start_time)?)
    })
}

/// `fmi3ExitInitializationMode`: builds the plant; the instance is then in Step Mode.
///
/// # Safety
/// `inst` null or a live instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(inst: Inst) -> Status {
    forward!(inst, "fmi3ExitInitializationMode", |i| Ok(i.core.exit_initialization()?))
}

/// `fmi3Terminate`.
///
/// # Safety
/// `inst` null or a live instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(inst: Inst) -> Status {
    forward!(inst, "fmi3Terminate", |i| Ok(i.core.terminate()?))
}

/// `fmi3Reset`: back to the start values.
///
/// # Safety
/// `inst` null or a live instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(inst: Inst) -> Status {
    forward!(inst, "fmi3Reset", |i| {
        i.core.reset();
        Ok(())
    })
}

/// `fmi3GetFloat64` (all our variables are scalars: `nValues == nValueReferences`).
///
/// # Safety
/// `inst` null or a live instance; `vr` of `nvr` and `values` of `n_values` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    inst: Inst,
    vr: *const Vr,
    nvr: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    forward!(inst, "fmi3GetFloat64", |i| {
        if n_values != nvr {
            return Err(Fail(format!("nValues = {n_values}, expected {nvr} (all variables are scalars)")));
        }
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, out) = unsafe { (slice(vr, nvr), slice_mut(values, nvr)) };
        let (vrs, out) = (vrs.ok_or(Fail::null("valueReferences"))?, out.ok_or(Fail::null("values"))?);
        for (r, o) in vrs.iter().zip(out) {
            *o = i.core.get_f64(*r)?;
        }
        Ok(())
    })
}

/// `fmi3SetFloat64`.
///
/// # Safety
/// `inst` null or a live instance; `vr` of `nvr` and `values` of `n_values` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(
    inst: Inst,
    vr: *const Vr,
    nvr: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    forward!(inst, "fmi3SetFloat64", |i| {
        if n_values != nvr {
            return Err(Fail(format!("nValues = {n_values}, expected {nvr} (all variables are scalars)")));
        }
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, vals) = unsafe { (slice(vr, nvr), slice(values, nvr)) };
        let (vrs, vals) = (vrs.ok_or(Fail::null("valueReferences"))?, vals.ok_or(Fail::null("values"))?);
        for (r, v) in vrs.iter().zip(vals) {
            i.core.set_f64(*r, *v)?;
        }
        Ok(())
    })
}

/// `fmi3GetUInt64`: the seed.
///
/// # Safety
/// `inst` null or a live instance; `vr` of `nvr` and `values` of `n_values` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetUInt64(
    inst: Inst,
    vr: *const Vr,
    nvr: usize,
    values: *mut u64,
    n_values: usize,
) -> Status {
    forward!(inst, "fmi3GetUInt64", |i| {
        if n_values != nvr {
            return Err(Fail(format!("nValues = {n_values}, expected {nvr}")));
        }
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, out) = unsafe { (slice(vr, nvr), slice_mut(values, nvr)) };
        let (vrs, out) = (vrs.ok_or(Fail::null("valueReferences"))?, out.ok_or(Fail::null("values"))?);
        for (r, o) in vrs.iter().zip(out) {
            *o = i.core.get_seed(*r)?;
        }
        Ok(())
    })
}

/// `fmi3SetUInt64`: the seed.
///
/// # Safety
/// `inst` null or a live instance; `vr` of `nvr` and `values` of `n_values` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetUInt64(
    inst: Inst,
    vr: *const Vr,
    nvr: usize,
    values: *const u64,
    n_values: usize,
) -> Status {
    forward!(inst, "fmi3SetUInt64", |i| {
        if n_values != nvr {
            return Err(Fail(format!("nValues = {n_values}, expected {nvr}")));
        }
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, vals) = unsafe { (slice(vr, nvr), slice(values, nvr)) };
        let (vrs, vals) = (vrs.ok_or(Fail::null("valueReferences"))?, vals.ok_or(Fail::null("values"))?);
        for (r, v) in vrs.iter().zip(vals) {
            i.core.set_seed(*r, *v)?;
        }
        Ok(())
    })
}

/// `fmi3DoStep`: whole plant steps (the step must be a multiple of `dt`); never asks for
/// event handling, termination or an early return.
///
/// # Safety
/// `inst` null or a live instance; the four out-pointers null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    inst: Inst,
    t: f64,
    h: f64,
    _no_set_fmu_state_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    forward!(inst, "fmi3DoStep", |i| {
        let r = i.core.do_step(t, h);
        // SAFETY: each pointer null or valid for one write (contract).
        unsafe {
            for p in [event_handling_needed, terminate_simulation, early_return] {
                if !p.is_null() {
                    *p = false;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.core.time();
            }
        }
        Ok(r?)
    })
}

/// `fmi3GetFMUState`: a copy of the whole instance (plant state, noise generator, values).
///
/// # Safety
/// `inst` null or a live instance; `state` valid, holding null or a state from here.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(inst: Inst, state: *mut *mut c_void) -> Status {
    forward!(inst, "fmi3GetFMUState", |i| {
        if state.is_null() {
            return Err(Fail::null("FMUState"));
        }
        // SAFETY: valid pointer (contract); a non-null `*state` is our `Box<Instance>`.
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(i.core.clone())).cast();
            } else {
                *(*state).cast::<Instance>() = i.core.clone();
            }
        }
        Ok(())
    })
}

/// `fmi3SetFMUState`.
///
/// # Safety
/// `inst` null or a live instance; `state` null or from [`fmi3GetFMUState`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(inst: Inst, state: *mut c_void) -> Status {
    forward!(inst, "fmi3SetFMUState", |i| {
        if state.is_null() {
            return Err(Fail::null("FMUState"));
        }
        // SAFETY: a live `Box<Instance>` from `fmi3GetFMUState` (contract).
        i.core = unsafe { &*state.cast::<Instance>() }.clone();
        Ok(())
    })
}

/// `fmi3FreeFMUState`.
///
/// # Safety
/// `inst` null or a live instance; `state` null or valid, holding null or a state from
/// [`fmi3GetFMUState`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(inst: Inst, state: *mut *mut c_void) -> Status {
    forward!(inst, "fmi3FreeFMUState", |_| {
        // SAFETY: valid pointer (contract); a non-null `*state` is our `Box<Instance>`,
        // freed once and nulled.
        unsafe {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw((*state).cast::<Instance>()));
                *state = std::ptr::null_mut();
            }
        }
        Ok(())
    })
}

/// Get/set functions of a type the FMU has no variables of: an empty request is fine, any
/// value reference is an error.
macro_rules! no_variables {
    ($($name:ident($($arg:ident: $ty:ty),*) $ty_name:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: the FMU has no ", $ty_name, " variables; an empty request returns `fmi3OK`, any value reference `fmi3Error`.")]
        ///
        /// # Safety
        /// `inst` null or a live instance.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(inst: Inst, vr: *const Vr, nvr: usize, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)* vr);
            forward!(inst, stringify!($name), |_| match nvr {
                    0 => Ok(()),
                    _ => Err(Fail(concat!("the FMU has no ", $ty_name, " variables").to_string())),
                })
        }
    )*};
}

no_variables! {
    fmi3GetFloat32(v: *mut f32, n: usize) "Float32";
    fmi3SetFloat32(v: *const f32, n: usize) "Float32";
    fmi3GetInt8(v: *mut i8, n: usize) "Int8";
    fmi3SetInt8(v: *const i8, n: usize) "Int8";
    fmi3GetUInt8(v: *mut u8, n: usize) "UInt8";
    fmi3SetUInt8(v: *const u8, n: usize) "UInt8";
    fmi3GetInt16(v: *mut i16, n: usize) "Int16";
    fmi3SetInt16(v: *const i16, n: usize) "Int16";
    fmi3GetUInt16(v: *mut u16, n: usize) "UInt16";
    fmi3SetUInt16(v: *const u16, n: usize) "UInt16";
    fmi3GetInt32(v: *mut i32, n: usize) "Int32";
    fmi3SetInt32(v: *const i32, n: usize) "Int32";
    fmi3GetUInt32(v: *mut u32, n: usize) "UInt32";
    fmi3SetUInt32(v: *const u32, n: usize) "UInt32";
    fmi3GetInt64(v: *mut i64, n: usize) "Int64";
    fmi3SetInt64(v: *const i64, n: usize) "Int64";
    fmi3GetBoolean(v: *mut bool, n: usize) "Boolean";
    fmi3SetBoolean(v: *const bool, n: usize) "Boolean";
    fmi3GetString(v: *mut *const c_char, n: usize) "String";
    fmi3SetString(v: *const *const c_char, n: usize) "String";
    fmi3GetBinary(sizes: *mut usize, v: *mut *const u8, n: usize) "Binary";
    fmi3SetBinary(sizes: *const usize, v: *const *const u8, n: usize) "Binary";
    fmi3GetClock(v: *mut bool) "Clock";
    fmi3SetClock(v: *const bool) "Clock";
}

/// Exported functions we do not support: each logs that and returns `fmi3Error`.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*) $why:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not supported (", $why, "); logs and returns `fmi3Error`.")]
        ///
        /// # Safety
        /// `inst` null or a live instance.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(inst: Inst, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)*);
            forward!(inst, stringify!($name), |_| Err(Fail(concat!("not supported: ", $why).to_string())))
        }
    )*};
}

unsupported! {
    fmi3EnterEventMode() "hasEventMode is false";
    fmi3EnterStepMode() "no event mode, so Step Mode is entered by fmi3ExitInitializationMode";
    fmi3GetNumberOfVariableDependencies(vr: Vr, n: *mut usize) "no per-element dependencies are provided";
    fmi3GetVariableDependencies(vr: Vr, ei: *mut usize, ind: *mut Vr, eii: *mut usize, kinds: *mut c_int, n: usize) "no per-element dependencies are provided";
    fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize) "canSerializeFMUState is false";
    fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize) "canSerializeFMUState is false";
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void) "canSerializeFMUState is false";
    fmi3GetDirectionalDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) "providesDirectionalDerivatives is false";
    fmi3GetAdjointDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) "providesAdjointDerivatives is false";
    fmi3EnterConfigurationMode() "the FMU has no structural parameters";
    fmi3ExitConfigurationMode() "the FMU has no structural parameters";
    fmi3GetIntervalDecimal(vr: *const Vr, n: usize, iv: *mut f64, q: *mut c_int) "the FMU has no clocks";
    fmi3GetIntervalFraction(vr: *const Vr, n: usize, c: *mut u64, r: *mut u64, q: *mut c_int) "the FMU has no clocks";
    fmi3GetShiftDecimal(vr: *const Vr, n: usize, s: *mut f64) "the FMU has no clocks";
    fmi3GetShiftFraction(vr: *const Vr, n: usize, c: *mut u64, r: *mut u64) "the FMU has no clocks";
    fmi3SetIntervalDecimal(vr: *const Vr, n: usize, iv: *const f64) "the FMU has no clocks";
    fmi3SetIntervalFraction(vr: *const Vr, n: usize, c: *const u64, r: *const u64) "the FMU has no clocks";
    fmi3SetShiftDecimal(vr: *const Vr, n: usize, s: *const f64) "the FMU has no clocks";
    fmi3SetShiftFraction(vr: *const Vr, n: usize, c: *const u64, r: *const u64) "the FMU has no clocks";
    fmi3EvaluateDiscreteStates() "hasEventMode is false";
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, t: *mut f64) "hasEventMode is false";
    fmi3EnterContinuousTimeMode() "Co-Simulation only, no Model Exchange";
    fmi3CompletedIntegratorStep(no_prior: bool, enter: *mut bool, term: *mut bool) "Co-Simulation only, no Model Exchange";
    fmi3SetTime(time: f64) "Co-Simulation only, no Model Exchange";
    fmi3SetContinuousStates(x: *const f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi3GetContinuousStateDerivatives(dx: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi3GetEventIndicators(z: *mut f64, nz: usize) "Co-Simulation only, no Model Exchange";
    fmi3GetContinuousStates(x: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi3GetNominalsOfContinuousStates(x: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi3GetNumberOfEventIndicators(n: *mut usize) "Co-Simulation only, no Model Exchange";
    fmi3GetNumberOfContinuousStates(n: *mut usize) "Co-Simulation only, no Model Exchange";
    fmi3GetOutputDerivatives(vr: *const Vr, nvr: usize, orders: *const i32, v: *mut f64, n: usize) "maxOutputDerivativeOrder is 0";
    fmi3ActivateModelPartition(clock: Vr, t: f64) "Co-Simulation only, no Scheduled Execution";
}
