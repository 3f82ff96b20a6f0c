//! The FMI 2.0 Co-Simulation C API over [`crate::Instance`]. Every function of
//! `fmi2Functions.h` is exported; the Model Exchange ones and the few Co-Simulation ones
//! we do not support (input/output derivatives, asynchronous steps, serialised states,
//! directional derivatives) log why and return `fmi2Error`.
//!
//! The C types are written out here (`fmi2TypesPlatform.h`: `fmi2Boolean` and
//! `fmi2Integer` are `int`, `fmi2Real` is `double`, value references `unsigned int`).
//! The logger callback is variadic (`printf`-style); we only call it, always with the
//! format `"%s"` and our message as the one argument, so a `%` in a message is harmless.

use std::ffi::{CString, c_char, c_int, c_uint, c_void};

use crate::Instance;
use crate::ffi::{Fail, guard, slice, slice_mut, string};
use crate::xml::token;

type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;
type Boolean = c_int;
type Vr = c_uint;
type Component = *mut c_void;

/// `fmi2CallbackLogger`: `(env, instanceName, status, category, message, ...)`.
type Logger = Option<unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...)>;

/// `fmi2CallbackFunctions`, copied at instantiation.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct CallbackFunctions {
    logger: Logger,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

/// What an `fmi2Component` points to.
struct Component2 {
    core: Instance,
    name: CString,
    cb: CallbackFunctions,
    logging_on: bool,
    /// From `fmi2SetupExperiment`, applied at `fmi2EnterInitializationMode`.
    start_time: f64,
}

impl Component2 {
    /// Errors are always logged, anything else only with debug logging on.
    fn log(&self, status: Status, category: &str, msg: &str) {
        if status < ERROR && !self.logging_on {
            return;
        }
        if let Some(logger) = self.cb.logger {
            let (cat, msg) = (crate::ffi::cstring(category), crate::ffi::cstring(msg));
            // SAFETY: the importer's logger, called with valid NUL-terminated strings
            // that outlive the call and the format "%s" consuming exactly one string.
            unsafe {
                logger(
                    self.cb.component_environment,
                    self.name.as_ptr(),
                    status,
                    cat.as_ptr(),
                    c"%s".as_ptr(),
                    msg.as_ptr(),
                )
            };
        }
    }
}

/// Pins a closure's argument type (a `let`-bound closure loses the inference `call` gives).
fn typed<F: FnOnce(&mut Component2) -> Result<(), Fail>>(f: F) -> F {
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

/// Run `body` on the instance behind `c`; log and map a refusal to `fmi2Error` (a panic
/// to `fmi2Fatal`).
///
/// # Safety
/// `c` must be null or a component returned by [`fmi2Instantiate`] and not yet freed.
unsafe fn call(c: Component, f: &str, body: impl FnOnce(&mut Component2) -> Result<(), Fail>) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: by the contract above, `c` is our live `Box<Component2>`; the importer does
    // not call into one instance from two threads at once (FMI 2.0 §2.1.2).
    let inst = unsafe { &mut *c.cast::<Component2>() };
    match guard(|| body(&mut *inst)) {
        Ok(Ok(())) => OK,
        Ok(Err(Fail(m))) => {
            inst.log(ERROR, "logStatusError", &format!("{f}: {m}"));
            ERROR
        }
        Err(p) => {
            inst.log(FATAL, "logStatusError", &format!("{f}: internal error: {p}"));
            FATAL
        }
    }
}

/// `fmi2GetTypesPlatform`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`: Co-Simulation only; the GUID must be ours.
///
/// # Safety
/// FMI 2.0 contract: strings NUL-terminated or null, `functions` null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    _resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null, points to the importer's callback struct (copied here).
    let cb = unsafe { *functions };
    // SAFETY: NUL-terminated or null (FMI contract).
    let (name, guid) = unsafe { (string(instance_name), string(guid)) };
    let inst = Component2 {
        core: Instance::new(),
        name: crate::ffi::cstring(&name),
        cb,
        logging_on: logging_on != 0,
        start_time: 0.0,
    };
    let refuse = if fmu_type != 1 {
        Some("this FMU supports Co-Simulation only (fmuType must be fmi2CoSimulation)".to_string())
    } else if guid != token() {
        Some(format!("GUID `{guid}` does not match this binary's `{}`", token()))
    } else {
        None
    };
    if let Some(m) = refuse {
        inst.log(ERROR, "logStatusError", &format!("fmi2Instantiate: {m}"));
        return std::ptr::null_mut();
    }
    Box::into_raw(Box::new(inst)).cast()
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` null or a live component; not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    if !c.is_null() {
        // SAFETY: our `Box<Component2>` from `fmi2Instantiate`, freed once.
        drop(unsafe { Box::from_raw(c.cast::<Component2>()) });
    }
}

/// `fmi2SetDebugLogging`: switches logging of non-error messages (errors are always logged).
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    logging_on: Boolean,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    forward!(c, "fmi2SetDebugLogging", |i| {
        i.logging_on = logging_on != 0;
        Ok(())
    })
}

/// `fmi2SetupExperiment`: the start time (tolerance and stop time are not used).
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tolerance_defined: Boolean,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: Boolean,
    _stop_time: f64,
) -> Status {
    forward!(c, "fmi2SetupExperiment", |i| {
        if !start_time.is_finite() {
            return Err(Fail(format!("start time {start_time} is not finite")));
        }
        i.start_time = start_time;
        Ok(())
    })
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
    forward!(c, "fmi2EnterInitializationMode", |i| Ok(i.core.enter_initialization(i.start_time)?))
}

/// `fmi2ExitInitializationMode`: builds the plant from the parameters.
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
    forward!(c, "fmi2ExitInitializationMode", |i| Ok(i.core.exit_initialization()?))
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
    forward!(c, "fmi2Terminate", |i| Ok(i.core.terminate()?))
}

/// `fmi2Reset`: back to the start values.
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
    forward!(c, "fmi2Reset", |i| {
        i.core.reset();
        i.start_time = 0.0;
        Ok(())
    })
}

/// `fmi2GetReal`.
///
/// # Safety
/// `c` null or a live component; `vr` and `value` arrays of `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const Vr, nvr: usize, value: *mut f64) -> Status {
    forward!(c, "fmi2GetReal", |i| {
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        let (vrs, out) = (vrs.ok_or(Fail::null("vr"))?, out.ok_or(Fail::null("value"))?);
        for (r, o) in vrs.iter().zip(out) {
            *o = i.core.get_f64(*r)?;
        }
        Ok(())
    })
}

/// `fmi2SetReal`.
///
/// # Safety
/// `c` null or a live component; `vr` and `value` arrays of `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const Vr, nvr: usize, value: *const f64) -> Status {
    forward!(c, "fmi2SetReal", |i| {
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, vals) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        let (vrs, vals) = (vrs.ok_or(Fail::null("vr"))?, vals.ok_or(Fail::null("value"))?);
        for (r, v) in vrs.iter().zip(vals) {
            i.core.set_f64(*r, *v)?;
        }
        Ok(())
    })
}

/// `fmi2GetInteger`: the seed (`fmi2Integer` is 32 bit: seeds above 2³¹−1 are refused).
///
/// # Safety
/// `c` null or a live component; `vr` and `value` arrays of `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const Vr, nvr: usize, value: *mut c_int) -> Status {
    forward!(c, "fmi2GetInteger", |i| {
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        let (vrs, out) = (vrs.ok_or(Fail::null("vr"))?, out.ok_or(Fail::null("value"))?);
        for (r, o) in vrs.iter().zip(out) {
            let s = i.core.get_seed(*r)?;
            *o = c_int::try_from(s).map_err(|_| Fail(format!("seed {s} does not fit fmi2Integer")))?;
        }
        Ok(())
    })
}

/// `fmi2SetInteger`: the seed, ≥ 0.
///
/// # Safety
/// `c` null or a live component; `vr` and `value` arrays of `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const Vr, nvr: usize, value: *const c_int) -> Status {
    forward!(c, "fmi2SetInteger", |i| {
        // SAFETY: arrays of `nvr` elements (FMI contract).
        let (vrs, vals) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        let (vrs, vals) = (vrs.ok_or(Fail::null("vr"))?, vals.ok_or(Fail::null("value"))?);
        for (r, v) in vrs.iter().zip(vals) {
            let s = u64::try_from(*v).map_err(|_| Fail(format!("seed {v} is negative")))?;
            i.core.set_seed(*r, s)?;
        }
        Ok(())
    })
}

/// `fmi2DoStep`: whole plant steps (the step must be a multiple of `dt`).
///
/// # Safety
/// `c` null or a live component.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_set_fmu_state_prior: Boolean) -> Status {
    forward!(c, "fmi2DoStep", |i| Ok(i.core.do_step(t, h)?))
}

/// `fmi2GetFMUstate`: a copy of the whole instance (plant state, noise generator, values).
///
/// # Safety
/// `c` null or a live component; `state` null or a valid pointer holding null or a state
/// from this function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    forward!(c, "fmi2GetFMUstate", |i| {
        if state.is_null() {
            return Err(Fail::null("FMUstate"));
        }
        // SAFETY: valid pointer (contract); a non-null `*state` is a `Box<Instance>` of ours.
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

/// `fmi2SetFMUstate`.
///
/// # Safety
/// `c` null or a live component; `state` null or from [`fmi2GetFMUstate`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: *mut c_void) -> Status {
    forward!(c, "fmi2SetFMUstate", |i| {
        if state.is_null() {
            return Err(Fail::null("FMUstate"));
        }
        // SAFETY: a live `Box<Instance>` from `fmi2GetFMUstate` (contract).
        i.core = unsafe { &*state.cast::<Instance>() }.clone();
        Ok(())
    })
}

/// `fmi2FreeFMUstate`.
///
/// # Safety
/// `c` null or a live component; `state` null or a valid pointer holding null or a state
/// from [`fmi2GetFMUstate`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    forward!(c, "fmi2FreeFMUstate", |_| {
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

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` only.
///
/// # Safety
/// `c` null or a live component; `value` valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> Status {
    forward!(c, "fmi2GetRealStatus", |i| {
        if kind != 2 {
            return Err(Fail(format!("status kind {kind} has no Real value (only fmi2LastSuccessfulTime)")));
        }
        if value.is_null() {
            return Err(Fail::null("value"));
        }
        // SAFETY: non-null, valid for one write (contract).
        unsafe { *value = i.core.time() };
        Ok(())
    })
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` only (always false: the plant never asks to stop).
///
/// # Safety
/// `c` null or a live component; `value` valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Component, kind: c_int, value: *mut Boolean) -> Status {
    forward!(c, "fmi2GetBooleanStatus", |_| {
        if kind != 3 {
            return Err(Fail(format!("status kind {kind} has no Boolean value (only fmi2Terminated)")));
        }
        if value.is_null() {
            return Err(Fail::null("value"));
        }
        // SAFETY: non-null, valid for one write (contract).
        unsafe { *value = 0 };
        Ok(())
    })
}

/// Exported functions we do not support: each logs that and returns `fmi2Error`.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*) $why:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not supported (", $why, "); logs and returns `fmi2Error`.")]
        ///
        /// # Safety
        /// `c` null or a live component.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: Component, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)*);
            forward!(c, stringify!($name), |_| Err(Fail(concat!("not supported: ", $why).to_string())))
        }
    )*};
}

unsupported! {
    fmi2SerializedFMUstateSize(state: *mut c_void, size: *mut usize) "canSerializeFMUstate is false";
    fmi2SerializeFMUstate(state: *mut c_void, bytes: *mut u8, size: usize) "canSerializeFMUstate is false";
    fmi2DeSerializeFMUstate(bytes: *const u8, size: usize, state: *mut *mut c_void) "canSerializeFMUstate is false";
    fmi2GetDirectionalDerivative(u: *const Vr, nu: usize, k: *const Vr, nk: usize, dk: *const f64, du: *mut f64) "providesDirectionalDerivative is false";
    fmi2SetRealInputDerivatives(vr: *const Vr, nvr: usize, order: *const c_int, value: *const f64) "canInterpolateInputs is false";
    fmi2GetRealOutputDerivatives(vr: *const Vr, nvr: usize, order: *const c_int, value: *mut f64) "maxOutputDerivativeOrder is 0";
    fmi2CancelStep() "doStep never returns fmi2Pending";
    fmi2GetStatus(kind: c_int, value: *mut Status) "doStep is synchronous, there is no pending status";
    fmi2GetIntegerStatus(kind: c_int, value: *mut c_int) "no Integer status kind exists";
    fmi2GetStringStatus(kind: c_int, value: *mut *const c_char) "doStep is synchronous, there is no pending status";
    fmi2EnterEventMode() "Co-Simulation only, no Model Exchange";
    fmi2NewDiscreteStates(info: *mut c_void) "Co-Simulation only, no Model Exchange";
    fmi2EnterContinuousTimeMode() "Co-Simulation only, no Model Exchange";
    fmi2CompletedIntegratorStep(no_prior: Boolean, enter: *mut Boolean, term: *mut Boolean) "Co-Simulation only, no Model Exchange";
    fmi2SetTime(time: f64) "Co-Simulation only, no Model Exchange";
    fmi2SetContinuousStates(x: *const f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi2GetDerivatives(dx: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi2GetEventIndicators(z: *mut f64, nz: usize) "Co-Simulation only, no Model Exchange";
    fmi2GetContinuousStates(x: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
    fmi2GetNominalsOfContinuousStates(x: *mut f64, nx: usize) "Co-Simulation only, no Model Exchange";
}

/// Get/set functions of a type the FMU has no variables of: an empty request is fine, any
/// value reference is an error.
macro_rules! no_variables {
    ($($name:ident($($arg:ident: $ty:ty),*) $ty_name:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: the FMU has no ", $ty_name, " variables; an empty request returns `fmi2OK`, any value reference `fmi2Error`.")]
        ///
        /// # Safety
        /// `c` null or a live component.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: Component, vr: *const Vr, nvr: usize, $($arg: $ty),*) -> Status {
            let _ = ($($arg,)* vr);
            forward!(c, stringify!($name), |_| match nvr {
                    0 => Ok(()),
                    _ => Err(Fail(concat!("the FMU has no ", $ty_name, " variables").to_string())),
                })
        }
    )*};
}

no_variables! {
    fmi2GetBoolean(value: *mut Boolean) "Boolean";
    fmi2SetBoolean(value: *const Boolean) "Boolean";
    fmi2GetString(value: *mut *const c_char) "String";
    fmi2SetString(value: *const *const c_char) "String";
}
