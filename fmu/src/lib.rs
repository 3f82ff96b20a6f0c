//! The rCDPR plant (`rcdpr-plant`) as an FMI Co-Simulation FMU, FMI 2.0 and FMI 3.0 from
//! one shared library: the FMI 2 functions are `fmi2*`, the FMI 3 ones `fmi3*`, so the
//! names do not clash and the same `librcdpr_fmu.so` goes into both `.fmu` archives
//! (only `modelDescription.xml` and the platform directory differ).
//!
//! It is the same plant as the native one: the same `Plant` code, integration and noise
//! stream for the same seed (see [`instance`] for how a `doStep` maps onto plant steps and
//! how cable health enters).
//!
//! - [`variables`]: the one table of variables the XML and the code share;
//! - [`instance`]: the instance behind both C APIs (what the tests drive);
//! - [`xml`]: `modelDescription.xml` for each version and the instantiation token;
//! - [`package`](mod@package): the `.fmu` archive;
//! - `fmi2`, `fmi3` (private): the exported C functions.
//!
//! Build and package (see the crate README):
//! `cargo build --release -p rcdpr-fmu && cargo run --release -p rcdpr-fmu --bin
//! rcdpr-fmu-export -- --fmi 3 --out target/rcdpr_plant_fmi3.fmu`.

// The FMI C API is the point of this crate: exported `extern "C"` functions that take raw
// pointers from the importer. `unsafe` is allowed here only (the workspace denies it);
// every `unsafe` block is small and says why it is sound.
#![allow(unsafe_code)]

mod ffi;
mod fmi2;
mod fmi3;
pub mod instance;
pub mod package;
pub mod reference;
pub mod variables;
pub mod xml;

pub use instance::{FmuError, Instance, Phase};
pub use package::{PackageError, package};
pub use xml::{FmiVersion, MODEL_IDENTIFIER, model_description, token};
