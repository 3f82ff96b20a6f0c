//! A Co-Simulation instance of an [`Fmu`]: instantiate, start values, initialisation,
//! `doStep`, real (FMI 2) / float64 (FMI 3) values by value reference, and the end of its
//! life on every path.
//!
//! Every FMI status is checked. `Warning` becomes a host log record; `Discard`, `Error`,
//! `Fatal` (and FMI 2 `Pending`, never asked for) become [`Error::Status`] with the FMU's
//! own log messages of that call. What may still be called afterwards: see [`Instance`].

use std::ffi::{CString, c_char, c_int, c_void};
use std::panic::AssertUnwindSafe;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use crate::description::{FmiVersion, ValueRef, VarType};
use crate::error::Error;
use crate::ffi::{self, Api, Fmi2CallbackFunctions, Fmi2ShimEnv, Fmi3Set};
use crate::fmu::{Fmu, Loaded};
use crate::log::{LogBuffer, LogRecord, LogSink, Origin, stderr_sink};
use crate::start::{Kind, Resolved, Scalar, StartValue};
use crate::status::Status;

impl Fmu {
    /// The value reference of the real scalar variable `name`; `Ok(None)` if the FMU has no
    /// variable of that name, an error if it has one of another type or an array.
    pub fn try_real(&self, name: &str) -> Result<Option<ValueRef>, Error> {
        let Some(v) = self.description().variable(name) else { return Ok(None) };
        let bad = |reason: String| Error::BadVariable { fmu: self.name().to_owned(), name: name.to_owned(), reason };
        if v.var_type != VarType::Float64 {
            let t = match &v.var_type {
                VarType::Other(t) => t.as_str(),
                VarType::Float64 => unreachable!(),
            };
            let want = if self.version() == FmiVersion::V2 { "Real" } else { "Float64" };
            return Err(bad(format!("is {t}, not {want}")));
        }
        if v.is_array {
            return Err(bad("is an array; the host handles scalars only".to_owned()));
        }
        Ok(Some(ValueRef(v.value_reference)))
    }

    /// The value reference of the real scalar variable `name`, which must exist.
    pub fn real(&self, name: &str) -> Result<ValueRef, Error> {
        self.try_real(name)?
            .ok_or_else(|| Error::UnknownVariable { fmu: self.name().to_owned(), name: name.to_owned() })
    }
}

/// How to instantiate and initialise.
#[derive(Clone)]
pub struct InstanceOptions {
    /// The simulation start time (s).
    pub start_time: f64,
    /// The stop time, if known (s).
    pub stop_time: Option<f64>,
    /// The tolerance the FMU's solver should use, if any.
    pub tolerance: Option<f64>,
    /// The `loggingOn` argument of instantiate: whether the FMU logs beyond errors.
    pub logging_on: bool,
    /// Where log records go as they arrive (default: standard error).
    pub log_sink: LogSink,
}

impl Default for InstanceOptions {
    fn default() -> Self {
        InstanceOptions {
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
            logging_on: false,
            log_sink: stderr_sink(),
        }
    }
}

impl std::fmt::Debug for InstanceOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InstanceOptions")
            .field("start_time", &self.start_time)
            .field("stop_time", &self.stop_time)
            .field("tolerance", &self.tolerance)
            .field("logging_on", &self.logging_on)
            .finish_non_exhaustive()
    }
}

/// Where an instance is in the standard's state machine, as far as the host needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Instantiated or in initialisation mode: set/get allowed; at the end, free only.
    Setup,
    /// Initialised, stepping.
    Stepping,
    /// A `Discard` or a terminate request: terminate and free still allowed.
    Ended,
    /// `Error` and the like: free only.
    Broken,
    /// `Fatal`: no call at all.
    Dead,
    /// Freed.
    Freed,
}

/// A running Co-Simulation instance. What is still called after each status, following
/// the standard's state machines:
///
/// | after | then, on [`Instance::terminate`] or drop |
/// |---|---|
/// | OK / Warning, stepping | `Terminate`, `FreeInstance` |
/// | `Discard`, FMI 3 `terminateSimulation` | `Terminate`, `FreeInstance` |
/// | `Error`, `Pending`, an unknown status | `FreeInstance` only (`Terminate` is not allowed in the error state) |
/// | `Fatal` (of this or another instance of the same FMU) | nothing: the standard forbids any further call to any instance of the FMU |
/// | before initialisation ended | `FreeInstance` only |
///
/// Not `Send`: the FMU's functions are called from the
/// thread that created it. Dropping it terminates (where allowed) and frees it.
pub struct Instance {
    fmu: Arc<Loaded>,
    raw: *mut c_void,
    phase: Phase,
    time: f64,
    log: Box<LogBuffer>,
    /// FMI 2: the component environment and callback struct the FMU may keep pointers to.
    _fmi2: Option<(Box<Fmi2ShimEnv>, Box<Fmi2CallbackFunctions>)>,
    /// The strings passed to instantiate, alive as long as the instance.
    _strings: [CString; 3],
}

const FATAL_ELSEWHERE: &str = "after an instance of the FMU returned Fatal (no call to any instance is allowed then)";

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: the FMU passes NUL-terminated strings valid for the duration of the callback.
    unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

fn receive(state: *mut c_void, status: c_int, category: *const c_char, message: *const c_char) {
    if state.is_null() {
        return;
    }
    // SAFETY: `state` is the `Box<LogBuffer>` of a live instance: the box outlives the FMU
    // instance (it is dropped after `FreeInstance` returns), and `LogBuffer` is `Sync`.
    let buffer = unsafe { &*(state as *const LogBuffer) };
    let record = LogRecord {
        origin: Origin::Fmu,
        status: Status::from_raw(status),
        category: text(category),
        message: text(message),
    };
    // A panicking sink must not unwind into the FMU's C frames.
    let _ = std::panic::catch_unwind(AssertUnwindSafe(|| buffer.push(record)));
}

/// Called by the C shim with the formatted FMI 2 message.
extern "C" fn fmi2_sink(
    state: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    receive(state, status, category, message);
}

/// The FMI 3 `fmi3LogMessageCallback`.
extern "C" fn fmi3_log(env: *mut c_void, status: c_int, category: *const c_char, message: *const c_char) {
    receive(env, status, category, message);
}

/// The integer start values, in the setter's C type. Cannot fail: `resolve_start` checked
/// each value against its kind's range.
fn ints<T: TryFrom<i128>>(of_kind: &[&Resolved]) -> Vec<T> {
    of_kind
        .iter()
        .map(|r| match r.value {
            Scalar::Int(v) => T::try_from(v).unwrap_or_else(|_| unreachable!("range checked by resolve_start")),
            _ => unreachable!("an integer kind holds integers"),
        })
        .collect()
}

fn cstring(fmu: &Loaded, what: &'static str, s: &str) -> Result<CString, Error> {
    CString::new(s).map_err(|_| Error::BadVariable {
        fmu: fmu.name().to_owned(),
        name: what.to_owned(),
        reason: "contains a NUL byte".to_owned(),
    })
}

impl Instance {
    /// Instantiates `fmu` as `name` with default options; see [`Instance::with_options`].
    pub fn new(fmu: &Fmu, name: &str, start_values: &[(&str, f64)]) -> Result<Instance, Error> {
        Instance::with_options(fmu, name, start_values, &InstanceOptions::default())
    }

    /// Instantiates `fmu` (Co-Simulation) as `name`, sets the start values given by
    /// variable name (real parameters or inputs), and enters initialisation mode (FMI 2:
    /// after `fmi2SetupExperiment`). Inputs may then be set; [`Instance::exit_initialization`]
    /// ends initialisation. Start values of other types: [`Instance::with_start_values`].
    pub fn with_options(
        fmu: &Fmu,
        name: &str,
        start_values: &[(&str, f64)],
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        let typed: Vec<(&str, StartValue)> = start_values.iter().map(|&(n, v)| (n, StartValue::Real(v))).collect();
        Instance::with_start_values(fmu, name, &typed, options)
    }

    /// [`Instance::with_options`] with typed start values: each is resolved by its
    /// variable's declared type ([`Fmu::check_start_value`]) before anything is
    /// instantiated, then set with that type's setter (FMI 2 `fmi2SetReal`,
    /// `fmi2SetInteger`, `fmi2SetBoolean`; FMI 3 `fmi3SetFloat64`, `fmi3SetInt8` …
    /// `fmi3SetUInt64`, `fmi3SetBoolean`), in the order given within each type.
    pub fn with_start_values(
        fmu: &Fmu,
        name: &str,
        start_values: &[(&str, StartValue)],
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        let loaded = fmu.0.clone();
        if loaded.fatal.load(Ordering::SeqCst) {
            return Err(Error::State { fmu: fmu.name().to_owned(), function: "new", reason: FATAL_ELSEWHERE });
        }
        // Resolve the start values before anything is instantiated.
        let starts: Vec<Resolved> =
            start_values.iter().map(|&(var, value)| fmu.resolve_start(var, value)).collect::<Result<_, _>>()?;
        let strings = [
            cstring(&loaded, "instance name", name)?,
            cstring(&loaded, "guid / instantiation token", &loaded.description.token)?,
            cstring(
                &loaded,
                "resource location",
                &match loaded.description.fmi_version {
                    FmiVersion::V2 => loaded.resource_uri(),
                    FmiVersion::V3 => loaded.resource_path(),
                },
            )?,
        ];
        let log = Box::new(LogBuffer::new(loaded.name().to_owned(), options.log_sink.clone()));
        let log_ptr = &*log as *const LogBuffer as *mut c_void;
        let since = log.count();
        let (raw, fmi2, function) = match &loaded.api {
            Api::V2(api) => {
                let mut env = Box::new(Fmi2ShimEnv { sink: fmi2_sink, state: log_ptr });
                let callbacks = Box::new(Fmi2CallbackFunctions {
                    logger: ffi::rcdpr_fmi2_logger,
                    allocate_memory: ffi::fmi2_allocate,
                    free_memory: ffi::fmi2_free,
                    step_finished: None,
                    component_environment: &mut *env as *mut Fmi2ShimEnv as *mut c_void,
                });
                // SAFETY: the strings are NUL-terminated and outlive the instance (kept in
                // `_strings`), as do the callback struct and its environment (kept in
                // `_fmi2`); 1 = fmi2CoSimulation; visible = false.
                let raw = unsafe {
                    (api.instantiate)(
                        strings[0].as_ptr(),
                        1,
                        strings[1].as_ptr(),
                        strings[2].as_ptr(),
                        &*callbacks,
                        0,
                        options.logging_on as c_int,
                    )
                };
                (raw, Some((env, callbacks)), "fmi2Instantiate")
            }
            Api::V3(api) => {
                // SAFETY: the strings outlive the instance (kept in `_strings`); no event mode,
                // no early return, no intermediate variables (NULL, 0), no intermediate-update
                // callback; the log environment is the boxed buffer, alive until after free.
                let raw = unsafe {
                    (api.instantiate_co_simulation)(
                        strings[0].as_ptr(),
                        strings[1].as_ptr(),
                        strings[2].as_ptr(),
                        false,
                        options.logging_on,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        log_ptr,
                        Some(fmi3_log),
                        std::ptr::null(),
                    )
                };
                (raw, None, "fmi3InstantiateCoSimulation")
            }
        };
        if raw.is_null() {
            return Err(Error::Instantiate { fmu: loaded.name().to_owned(), function, messages: log.fmu_since(since) });
        }
        let mut inst = Instance {
            fmu: loaded,
            raw,
            phase: Phase::Setup,
            time: options.start_time,
            log,
            _fmi2: fmi2,
            _strings: strings,
        };
        // From here on an error drops `inst`, which frees the instance.
        let t0 = options.start_time;
        let (tol_on, tol) = options.tolerance.map_or((false, 0.0), |t| (true, t));
        let (stop_on, stop) = options.stop_time.map_or((false, 0.0), |t| (true, t));
        match &inst.fmu.api {
            Api::V2(api) => {
                let f = api.setup_experiment;
                inst.call("fmi2SetupExperiment", |c| {
                    // SAFETY: a live instance; plain values.
                    unsafe { f(c, tol_on as c_int, tol, t0, stop_on as c_int, stop) }
                })?;
            }
            Api::V3(_) => {}
        }
        inst.set_resolved(&starts)?;
        match &inst.fmu.api {
            Api::V2(api) => {
                let f = api.enter_initialization_mode;
                // SAFETY: a live instance.
                inst.call("fmi2EnterInitializationMode", |c| unsafe { f(c) })?;
            }
            Api::V3(api) => {
                let f = api.enter_initialization_mode;
                inst.call("fmi3EnterInitializationMode", |c| {
                    // SAFETY: a live instance; plain values.
                    unsafe { f(c, tol_on, tol, t0, stop_on, stop) }
                })?;
            }
        }
        Ok(inst)
    }

    /// [`Instance::with_options`] followed by [`Instance::exit_initialization`]: ready to step.
    pub fn start(
        fmu: &Fmu,
        name: &str,
        start_values: &[(&str, f64)],
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        let mut inst = Instance::with_options(fmu, name, start_values, options)?;
        inst.exit_initialization()?;
        Ok(inst)
    }

    /// [`Instance::with_start_values`] followed by [`Instance::exit_initialization`].
    pub fn start_with_values(
        fmu: &Fmu,
        name: &str,
        start_values: &[(&str, StartValue)],
        options: &InstanceOptions,
    ) -> Result<Instance, Error> {
        let mut inst = Instance::with_start_values(fmu, name, start_values, options)?;
        inst.exit_initialization()?;
        Ok(inst)
    }

    /// Sets resolved start values, one setter call per type.
    fn set_resolved(&mut self, starts: &[Resolved]) -> Result<(), Error> {
        let mut kinds: Vec<Kind> = starts.iter().map(|r| r.kind).collect();
        kinds.sort();
        kinds.dedup();
        for kind in kinds {
            let of_kind: Vec<&Resolved> = starts.iter().filter(|r| r.kind == kind).collect();
            let vrs: Vec<ValueRef> = of_kind.iter().map(|r| r.vr).collect();
            let flag = |r: &&Resolved| match r.value {
                Scalar::Bool(b) => b,
                _ => unreachable!("a boolean kind holds flags"),
            };
            match (&self.fmu.api, kind) {
                (_, Kind::Real) => {
                    let values: Vec<f64> = of_kind
                        .iter()
                        .map(|r| match r.value {
                            Scalar::Real(x) => x,
                            _ => unreachable!("a real kind holds reals"),
                        })
                        .collect();
                    self.set_values(&vrs, &values)?;
                }
                (Api::V2(api), Kind::Fmi2Integer | Kind::Fmi2Boolean) => {
                    let (function, f, values): (_, _, Vec<c_int>) = if kind == Kind::Fmi2Integer {
                        ("fmi2SetInteger", api.set_integer, ints(&of_kind))
                    } else {
                        ("fmi2SetBoolean", api.set_boolean, of_kind.iter().map(|r| flag(r) as c_int).collect())
                    };
                    let f = f.expect("resolve_start checked that it exists");
                    let (p, n, v) = (vrs.as_ptr() as *const u32, vrs.len(), values.as_ptr());
                    // SAFETY: `p` and `v` point to `n` elements; ValueRef is u32; a live instance.
                    self.call(function, |c| unsafe { f(c, p, n, v) })?;
                }
                (Api::V3(api), _) => {
                    let s = &api.setters;
                    match kind {
                        Kind::Int8 => self.set3("fmi3SetInt8", s.int8, &vrs, ints(&of_kind))?,
                        Kind::Int16 => self.set3("fmi3SetInt16", s.int16, &vrs, ints(&of_kind))?,
                        Kind::Int32 => self.set3("fmi3SetInt32", s.int32, &vrs, ints(&of_kind))?,
                        Kind::Int64 => self.set3("fmi3SetInt64", s.int64, &vrs, ints(&of_kind))?,
                        Kind::UInt8 => self.set3("fmi3SetUInt8", s.uint8, &vrs, ints(&of_kind))?,
                        Kind::UInt16 => self.set3("fmi3SetUInt16", s.uint16, &vrs, ints(&of_kind))?,
                        Kind::UInt32 => self.set3("fmi3SetUInt32", s.uint32, &vrs, ints(&of_kind))?,
                        Kind::UInt64 => self.set3("fmi3SetUInt64", s.uint64, &vrs, ints(&of_kind))?,
                        Kind::Fmi3Boolean => {
                            self.set3("fmi3SetBoolean", s.boolean, &vrs, of_kind.iter().map(flag).collect())?
                        }
                        Kind::Real | Kind::Fmi2Integer | Kind::Fmi2Boolean => {
                            unreachable!("FMI 2 kinds are not resolved for an FMI 3 FMU")
                        }
                    }
                }
                (Api::V2(_), _) => unreachable!("FMI 3 kinds are not resolved for an FMI 2 FMU"),
            }
        }
        Ok(())
    }

    /// One FMI 3 scalar setter call (`values` of `vrs`).
    fn set3<T>(
        &mut self,
        function: &'static str,
        f: Option<Fmi3Set<T>>,
        vrs: &[ValueRef],
        values: Vec<T>,
    ) -> Result<(), Error> {
        let f = f.expect("resolve_start checked that it exists");
        self.same_len(function, vrs.len(), values.len())?;
        let (p, n, v) = (vrs.as_ptr() as *const u32, vrs.len(), values.as_ptr());
        // SAFETY: `p` and `v` point to `n` elements (checked above); ValueRef is u32;
        // scalars, so nValues = nValueReferences; a live instance.
        self.call(function, |c| unsafe { f(c, p, n, v, n) })
    }

    /// Ends initialisation mode; the instance can then step.
    pub fn exit_initialization(&mut self) -> Result<(), Error> {
        self.require(&[Phase::Setup], "exit_initialization", "after initialisation ended or after an error")?;
        let (function, f) = match &self.fmu.api {
            Api::V2(api) => ("fmi2ExitInitializationMode", api.exit_initialization_mode),
            Api::V3(api) => ("fmi3ExitInitializationMode", api.exit_initialization_mode),
        };
        // SAFETY: a live instance.
        self.call(function, |c| unsafe { f(c) })?;
        self.phase = Phase::Stepping;
        Ok(())
    }

    /// Sets real variables: `values[i]` to `vrs[i]`.
    pub fn set_values(&mut self, vrs: &[ValueRef], values: &[f64]) -> Result<(), Error> {
        self.require(&[Phase::Setup, Phase::Stepping], "set", "after an error or the end")?;
        self.same_len("set", vrs.len(), values.len())?;
        let (p, n, v) = (vrs.as_ptr() as *const u32, vrs.len(), values.as_ptr());
        match &self.fmu.api {
            Api::V2(api) => {
                let f = api.set_real;
                // SAFETY: `p` and `v` point to `n` elements (checked above); ValueRef is u32.
                self.call("fmi2SetReal", |c| unsafe { f(c, p, n, v) })
            }
            Api::V3(api) => {
                let f = api.set_float64;
                // SAFETY: as above; scalars, so nValues = nValueReferences.
                self.call("fmi3SetFloat64", |c| unsafe { f(c, p, n, v, n) })
            }
        }
    }

    /// Sets real variables from `(value reference, value)` pairs.
    pub fn set(&mut self, pairs: &[(ValueRef, f64)]) -> Result<(), Error> {
        let (vrs, values): (Vec<ValueRef>, Vec<f64>) = pairs.iter().copied().unzip();
        self.set_values(&vrs, &values)
    }

    /// Reads real variables into `out` (`out[i]` ← `vrs[i]`).
    pub fn get_into(&mut self, vrs: &[ValueRef], out: &mut [f64]) -> Result<(), Error> {
        self.require(&[Phase::Setup, Phase::Stepping], "get", "after an error or the end")?;
        self.same_len("get", vrs.len(), out.len())?;
        let (p, n, v) = (vrs.as_ptr() as *const u32, vrs.len(), out.as_mut_ptr());
        match &self.fmu.api {
            Api::V2(api) => {
                let f = api.get_real;
                // SAFETY: `p` and `v` point to `n` elements (checked above); ValueRef is u32.
                self.call("fmi2GetReal", |c| unsafe { f(c, p, n, v) })
            }
            Api::V3(api) => {
                let f = api.get_float64;
                // SAFETY: as above; scalars, so nValues = nValueReferences.
                self.call("fmi3GetFloat64", |c| unsafe { f(c, p, n, v, n) })
            }
        }
    }

    /// Reads real variables.
    pub fn get(&mut self, vrs: &[ValueRef]) -> Result<Vec<f64>, Error> {
        let mut out = vec![0.0; vrs.len()];
        self.get_into(vrs, &mut out)?;
        Ok(out)
    }

    /// One communication step `t → t + h`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), Error> {
        self.require(&[Phase::Stepping], "do_step", "before initialisation ended, after an error or the end")?;
        self.time = t;
        match &self.fmu.api {
            Api::V2(api) => {
                let f = api.do_step;
                // SAFETY: a live instance; noSetFMUStatePriorToCurrentPoint = true (the host
                // never rolls back).
                self.call("fmi2DoStep", |c| unsafe { f(c, t, h, 1) })?;
            }
            Api::V3(api) => {
                let f = api.do_step;
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
                let since = self.log.count();
                self.call("fmi3DoStep", |c| {
                    // SAFETY: a live instance; the four out-pointers are to locals.
                    unsafe { f(c, t, h, true, &mut event, &mut terminate, &mut early, &mut last) }
                })?;
                // No event mode and no early return were asked for: `eventHandlingNeeded`
                // and `earlyReturn` carry nothing the host must act on.
                if terminate {
                    self.phase = Phase::Ended;
                    return Err(Error::Terminated {
                        fmu: self.fmu.name().to_owned(),
                        function: "fmi3DoStep",
                        time: t,
                        messages: self.log.fmu_since(since),
                    });
                }
            }
        }
        self.time = t + h;
        Ok(())
    }

    /// Terminates and frees the instance now, reporting a failing `Terminate` (drop does the
    /// same silently, logging the failure to the sink).
    pub fn terminate(mut self) -> Result<(), Error> {
        self.shutdown()
    }

    /// The instance's time: the end of the last step (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The last log records (at most 32), oldest first.
    pub fn log(&self) -> Vec<LogRecord> {
        self.log.records()
    }

    /// The FMU.
    pub fn fmu_name(&self) -> &str {
        self.fmu.name()
    }

    fn require(&mut self, allowed: &[Phase], function: &'static str, reason: &'static str) -> Result<(), Error> {
        if self.fmu.fatal.load(Ordering::SeqCst) {
            self.phase = Phase::Dead;
            return Err(Error::State { fmu: self.fmu.name().to_owned(), function, reason: FATAL_ELSEWHERE });
        }
        if allowed.contains(&self.phase) {
            Ok(())
        } else {
            Err(Error::State { fmu: self.fmu.name().to_owned(), function, reason })
        }
    }

    fn same_len(&self, function: &'static str, refs: usize, values: usize) -> Result<(), Error> {
        if refs == values {
            Ok(())
        } else {
            Err(Error::Length { fmu: self.fmu.name().to_owned(), function, refs, values })
        }
    }

    /// Calls an FMI function on the instance and checks its status.
    fn call(&mut self, function: &'static str, f: impl FnOnce(*mut c_void) -> c_int) -> Result<(), Error> {
        let since = self.log.count();
        let status = Status::from_raw(f(self.raw));
        match status {
            Status::Ok => Ok(()),
            Status::Warning => {
                self.log.push(LogRecord {
                    origin: Origin::Host,
                    status,
                    category: function.to_owned(),
                    message: format!("{function} returned Warning at t = {} s", self.time),
                });
                Ok(())
            }
            _ => {
                self.phase = match status {
                    Status::Discard => Phase::Ended,
                    Status::Fatal => {
                        self.fmu.fatal.store(true, Ordering::SeqCst);
                        Phase::Dead
                    }
                    _ => Phase::Broken,
                };
                Err(Error::Status {
                    fmu: self.fmu.name().to_owned(),
                    function,
                    status,
                    time: self.time,
                    messages: self.log.fmu_since(since),
                })
            }
        }
    }

    /// Terminate where the state allows it, then free where allowed; idempotent.
    fn shutdown(&mut self) -> Result<(), Error> {
        if self.fmu.fatal.load(Ordering::SeqCst) && self.phase != Phase::Freed {
            self.phase = Phase::Dead;
        }
        let mut result = Ok(());
        if matches!(self.phase, Phase::Stepping | Phase::Ended) {
            let (function, f) = match &self.fmu.api {
                Api::V2(api) => ("fmi2Terminate", api.terminate),
                Api::V3(api) => ("fmi3Terminate", api.terminate),
            };
            // SAFETY: a live instance.
            result = self.call(function, |c| unsafe { f(c) });
        }
        if self.phase != Phase::Dead && self.phase != Phase::Freed {
            let f = match &self.fmu.api {
                Api::V2(api) => api.free_instance,
                Api::V3(api) => api.free_instance,
            };
            // SAFETY: a live instance, freed once (the phase becomes Freed); the callbacks and
            // log buffer it may use while freeing are still alive (fields of `self`).
            unsafe { f(self.raw) };
        }
        self.phase = Phase::Freed;
        self.raw = std::ptr::null_mut();
        result
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if let Err(e) = self.shutdown() {
            self.log.push(LogRecord {
                origin: Origin::Host,
                status: Status::Error,
                category: "drop".to_owned(),
                message: e.to_string(),
            });
        }
    }
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("fmu", &self.fmu.name())
            .field("phase", &self.phase)
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}
