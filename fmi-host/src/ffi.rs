//! The C ABI of the FMI functions the host calls, written by hand from the standard's
//! headers (`fmi2FunctionTypes.h`, `fmi3FunctionTypes.h`; no bindgen), and their
//! resolution from the loaded binary.
//!
//! Types: `fmi2Status`/`fmi3Status`/`fmi2Type` are C enums (`int`); `fmi2Boolean` is `int`,
//! `fmi3Boolean` is C `bool` (Rust `bool`); value references are `unsigned int`/`uint32_t`;
//! `fmi2Real`/`fmi3Float64` are `double`; strings are `const char*`.

use std::ffi::{c_char, c_int, c_void};

use libloading::Library;

/// `fmi2CallbackLogger`: variadic, so implemented in C (`fmi2_logger.c`).
pub(crate) type Fmi2Logger = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

unsafe extern "C" {
    /// The C shim (`fmi2_logger.c`): formats and forwards to [`Fmi2ShimEnv::sink`].
    pub(crate) fn rcdpr_fmi2_logger(
        env: *mut c_void,
        instance_name: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(obj: *mut c_void);
}

/// `fmi2CallbackAllocateMemory`: C's `calloc`, zeroed memory as the standard requires.
pub(crate) extern "C" fn fmi2_allocate(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc has no precondition; it returns NULL on failure, which the FMU checks.
    unsafe { calloc(nobj, size) }
}

/// `fmi2CallbackFreeMemory`: C's `free`.
pub(crate) extern "C" fn fmi2_free(obj: *mut c_void) {
    // SAFETY: the FMU passes NULL or a pointer it got from `fmi2_allocate` (calloc).
    unsafe { free(obj) }
}

/// What the C shim receives as the component environment (`struct rcdpr_fmi2_env`).
#[repr(C)]
pub(crate) struct Fmi2ShimEnv {
    /// Called with `state`, the instance name, status, category and the formatted text.
    pub sink: extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
    /// The instance's log buffer.
    pub state: *mut c_void,
}

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub(crate) struct Fmi2CallbackFunctions {
    pub logger: Fmi2Logger,
    pub allocate_memory: extern "C" fn(usize, usize) -> *mut c_void,
    pub free_memory: extern "C" fn(*mut c_void),
    /// `fmi2StepFinished`: NULL (the host never asks for asynchronous steps).
    pub step_finished: Option<extern "C" fn(*mut c_void, c_int)>,
    pub component_environment: *mut c_void,
}

/// `fmi3LogMessageCallback` (not variadic).
pub(crate) type Fmi3LogMessage = extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

/// The FMI 2.0 functions the host calls.
pub(crate) struct Fmi2Api {
    pub get_version: unsafe extern "C" fn() -> *const c_char,
    pub instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const Fmi2CallbackFunctions,
        c_int,
        c_int,
    ) -> *mut c_void,
    pub free_instance: unsafe extern "C" fn(*mut c_void),
    pub setup_experiment: unsafe extern "C" fn(*mut c_void, c_int, f64, f64, c_int, f64) -> c_int,
    pub enter_initialization_mode: unsafe extern "C" fn(*mut c_void) -> c_int,
    pub exit_initialization_mode: unsafe extern "C" fn(*mut c_void) -> c_int,
    pub terminate: unsafe extern "C" fn(*mut c_void) -> c_int,
    pub get_real: unsafe extern "C" fn(*mut c_void, *const u32, usize, *mut f64) -> c_int,
    pub set_real: unsafe extern "C" fn(*mut c_void, *const u32, usize, *const f64) -> c_int,
    pub do_step: unsafe extern "C" fn(*mut c_void, f64, f64, c_int) -> c_int,
    /// `fmi2SetInteger`, `fmi2SetBoolean` (`fmi2Boolean` is `int`): typed start values
    /// only, so optional at load: a missing one is an error when first needed.
    pub set_integer: Option<Fmi2SetInt>,
    pub set_boolean: Option<Fmi2SetInt>,
}

/// `fmi2SetInteger` / `fmi2SetBoolean`: both take `int` values.
pub(crate) type Fmi2SetInt = unsafe extern "C" fn(*mut c_void, *const u32, usize, *const c_int) -> c_int;

/// `fmi3Set<Type>` of the scalar types (`fmi3SetInt8` … `fmi3SetUInt64`, `fmi3SetBoolean`).
pub(crate) type Fmi3Set<T> = unsafe extern "C" fn(*mut c_void, *const u32, usize, *const T, usize) -> c_int;

/// The FMI 3.0 integer and boolean setters, for typed start values: optional at load (a
/// missing one is an error when first needed).
pub(crate) struct Fmi3Setters {
    pub int8: Option<Fmi3Set<i8>>,
    pub int16: Option<Fmi3Set<i16>>,
    pub int32: Option<Fmi3Set<i32>>,
    pub int64: Option<Fmi3Set<i64>>,
    pub uint8: Option<Fmi3Set<u8>>,
    pub uint16: Option<Fmi3Set<u16>>,
    pub uint32: Option<Fmi3Set<u32>>,
    pub uint64: Option<Fmi3Set<u64>>,
    pub boolean: Option<Fmi3Set<bool>>,
}

/// The FMI 3.0 functions the host calls.
pub(crate) struct Fmi3Api {
    pub get_version: unsafe extern "C" fn() -> *const c_char,
    #[allow(clippy::type_complexity)]
    pub instantiate_co_simulation: unsafe extern "C" fn(
        *const c_char,
        *const c_char,
        *const c_char,
        bool,
        bool,
        bool,
        bool,
        *const u32,
        usize,
        *mut c_void,
        Option<Fmi3LogMessage>,
        *const c_void,
    ) -> *mut c_void,
    pub free_instance: unsafe extern "C" fn(*mut c_void),
    pub enter_initialization_mode: unsafe extern "C" fn(*mut c_void, bool, f64, f64, bool, f64) -> c_int,
    pub exit_initialization_mode: unsafe extern "C" fn(*mut c_void) -> c_int,
    pub terminate: unsafe extern "C" fn(*mut c_void) -> c_int,
    pub get_float64: unsafe extern "C" fn(*mut c_void, *const u32, usize, *mut f64, usize) -> c_int,
    pub set_float64: unsafe extern "C" fn(*mut c_void, *const u32, usize, *const f64, usize) -> c_int,
    #[allow(clippy::type_complexity)]
    pub do_step: unsafe extern "C" fn(*mut c_void, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int,
    pub setters: Fmi3Setters,
}

/// One FMI version's function table.
pub(crate) enum Api {
    V2(Fmi2Api),
    V3(Fmi3Api),
}

/// Looks `name` up in `lib` as a function of type `T`.
///
/// # Safety
/// `T` must be the `unsafe extern "C" fn` type of the C function called `name`.
unsafe fn sym<T: Copy>(lib: &Library, name: &'static str) -> Result<T, &'static str> {
    // SAFETY: the caller guarantees T matches the symbol's C type; the pointer is copied out
    // and stays valid while `lib` is loaded (the caller keeps both together in `Loaded`).
    unsafe { lib.get::<T>(name.as_bytes()) }.map(|s| *s).map_err(|_| name)
}

/// [`sym`], `None` when the binary does not export it.
///
/// # Safety
/// As [`sym`].
unsafe fn optional<T: Copy>(lib: &Library, name: &'static str) -> Option<T> {
    // SAFETY: the caller's guarantee, passed on.
    unsafe { sym(lib, name) }.ok()
}

impl Fmi2Api {
    /// Resolves every function; the error is the first one missing.
    pub(crate) fn resolve(lib: &Library) -> Result<Fmi2Api, &'static str> {
        // SAFETY (each `sym`): the field types above are those of fmi2FunctionTypes.h.
        unsafe {
            Ok(Fmi2Api {
                get_version: sym(lib, "fmi2GetVersion")?,
                instantiate: sym(lib, "fmi2Instantiate")?,
                free_instance: sym(lib, "fmi2FreeInstance")?,
                setup_experiment: sym(lib, "fmi2SetupExperiment")?,
                enter_initialization_mode: sym(lib, "fmi2EnterInitializationMode")?,
                exit_initialization_mode: sym(lib, "fmi2ExitInitializationMode")?,
                terminate: sym(lib, "fmi2Terminate")?,
                get_real: sym(lib, "fmi2GetReal")?,
                set_real: sym(lib, "fmi2SetReal")?,
                do_step: sym(lib, "fmi2DoStep")?,
                set_integer: optional(lib, "fmi2SetInteger"),
                set_boolean: optional(lib, "fmi2SetBoolean"),
            })
        }
    }
}

impl Fmi3Api {
    /// Resolves every function; the error is the first one missing.
    pub(crate) fn resolve(lib: &Library) -> Result<Fmi3Api, &'static str> {
        // SAFETY (each `sym`): the field types above are those of fmi3FunctionTypes.h.
        unsafe {
            Ok(Fmi3Api {
                get_version: sym(lib, "fmi3GetVersion")?,
                instantiate_co_simulation: sym(lib, "fmi3InstantiateCoSimulation")?,
                free_instance: sym(lib, "fmi3FreeInstance")?,
                enter_initialization_mode: sym(lib, "fmi3EnterInitializationMode")?,
                exit_initialization_mode: sym(lib, "fmi3ExitInitializationMode")?,
                terminate: sym(lib, "fmi3Terminate")?,
                get_float64: sym(lib, "fmi3GetFloat64")?,
                set_float64: sym(lib, "fmi3SetFloat64")?,
                do_step: sym(lib, "fmi3DoStep")?,
                setters: Fmi3Setters {
                    int8: optional(lib, "fmi3SetInt8"),
                    int16: optional(lib, "fmi3SetInt16"),
                    int32: optional(lib, "fmi3SetInt32"),
                    int64: optional(lib, "fmi3SetInt64"),
                    uint8: optional(lib, "fmi3SetUInt8"),
                    uint16: optional(lib, "fmi3SetUInt16"),
                    uint32: optional(lib, "fmi3SetUInt32"),
                    uint64: optional(lib, "fmi3SetUInt64"),
                    boolean: optional(lib, "fmi3SetBoolean"),
                },
            })
        }
    }
}

impl Api {
    /// What the binary's `GetVersion` returns.
    pub(crate) fn version(&self) -> String {
        let f = match self {
            Api::V2(a) => a.get_version,
            Api::V3(a) => a.get_version,
        };
        // SAFETY: GetVersion takes nothing and returns a static NUL-terminated string (or,
        // from a broken FMU, NULL, checked).
        let p = unsafe { f() };
        if p.is_null() {
            return String::new();
        }
        // SAFETY: non-NULL, NUL-terminated per the standard, static for the library's life.
        unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}
