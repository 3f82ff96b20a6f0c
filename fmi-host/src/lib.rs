//! Hosts a third-party FMU (FMI 2.0 or FMI 3.0, Co-Simulation) in this process: unpack the
//! `.fmu` into a temporary directory, read `modelDescription.xml`, load the binary for this
//! platform, instantiate, set start values, initialise, `doStep`, read and write real
//! variables by value reference, and terminate and free on every path. Every FMI status is
//! checked; the FMU's log messages reach a sink and the errors that quote them.
//!
//! Pure of iceoryx2 and of the plant: the plant adapter of the run-time core builds on
//! [`Fmu`], [`Instance`] and [`VariableMap`], with the variable names it gives (this crate
//! knows no particular FMU's names).
//!
//! ```no_run
//! use rcdpr_fmi_host::{Error, Fmu, Instance, VariableMap, VariableNames};
//! fn host(names: &VariableNames) -> Result<(), Error> {
//! let fmu = Fmu::load("plant.fmu")?;
//! let map = VariableMap::resolve(&fmu, names)?;
//! let mut inst = Instance::new(&fmu, "plant", &[("mass", 2.0)])?;
//! map.write_inputs(&mut inst, &[0.0; 8], None)?;
//! inst.exit_initialization()?;
//! let h = 1e-3;
//! for k in 0..1000 {
//!     inst.do_step(k as f64 * h, h)?;
//! }
//! println!("pose {:?}", map.read_outputs(&mut inst)?.pose);
//! Ok(())
//! }
//! ```
//!
//! Choices:
//! - No bindgen (the `fmi-sys` crate needs libclang): the few C signatures are written by
//!   hand in `ffi.rs` from the standard's headers and resolved with `libloading`.
//! - FMI 2's logger is variadic, which stable Rust cannot define: a small C shim
//!   (`fmi2_logger.c`, compiled by `cc` in `build.rs`) formats the message with `vsnprintf`
//!   and calls a plain `extern "C"` Rust function. FMI 3's logger is not variadic.
//! - Only real scalars are read and written: the plant's signals are all reals. Start
//!   values are typed ([`StartValue`]), resolved by the variable's declared type.
//!
//! The FMI functions it calls (resolved when the FMU is loaded; a missing one is
//! [`Error::MissingFunction`], for the typed setters only when a start value needs it):
//!
//! | FMI 2.0 | FMI 3.0 |
//! |---|---|
//! | `fmi2GetVersion` (checked against the description) | `fmi3GetVersion` (checked) |
//! | `fmi2Instantiate` (`fmi2CoSimulation`, logger shim, `calloc`/`free`) | `fmi3InstantiateCoSimulation` (no event mode, no early return) |
//! | `fmi2SetupExperiment` | — (start/stop/tolerance go to `fmi3EnterInitializationMode`) |
//! | `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode` | `fmi3EnterInitializationMode`, `fmi3ExitInitializationMode` |
//! | `fmi2SetReal`, `fmi2GetReal` | `fmi3SetFloat64`, `fmi3GetFloat64` |
//! | `fmi2SetInteger`, `fmi2SetBoolean` (typed start values; resolved if exported, required only when used) | `fmi3SetInt8` … `fmi3SetUInt64`, `fmi3SetBoolean` (likewise) |
//! | `fmi2DoStep` | `fmi3DoStep` (`terminateSimulation` → [`Error::Terminated`]) |
//! | `fmi2Terminate`, `fmi2FreeInstance` | `fmi3Terminate`, `fmi3FreeInstance` |
//!
//! Statuses: `OK`; `Warning` (a host [`LogRecord`], the call succeeds); `Discard`, `Error`,
//! `Fatal`, FMI 2 `Pending` and unknown values ([`Error::Status`]). What is still called
//! after each: [`Instance`].

// The crate's job is calling C through function pointers loaded at run time, which needs
// `unsafe`; the workspace denies it everywhere else. Each block is small and says why it holds.
#![allow(unsafe_code)]

mod description;
mod error;
mod ffi;
mod fmu;
mod instance;
mod log;
mod start;
mod status;
mod variables;

pub use description::{
    Causality, DefaultExperiment, FmiVersion, ModelDescription, ValueRef, VarType, Variability, Variable,
};
pub use error::Error;
pub use fmu::Fmu;
pub use instance::{Instance, InstanceOptions};
pub use log::{LogRecord, LogSink, Origin, stderr_sink};
pub use start::StartValue;
pub use status::Status;
pub use variables::{Outputs, VariableMap, VariableNames};
