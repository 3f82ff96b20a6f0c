//! `rcdpr`: the command-line package. The math lives in the member crates (`plant`,
//! `estimator`, `controller`), the run-time core in `core` (`rcdpr_core`); the wire contract
//! and transport in `bridge`. This library
//! holds what the binary's process roles share:
//!
//! - [`scenario`]: loading and validating a scenario file;
//! - [`simulate`]: the core over in-memory ports in one thread;
//! - [`roles`]: the core over iceoryx2, one process per role, and the recorder role;
//! - [`launch`]: the launcher that starts, supervises and tears down a multi-process run;
//! - [`live`]: `rcdpr launch --live`, the run's channels served to Foxglove as it runs;
//! - [`record`], [`columns`], [`report`]: the outputs (the judged numbers are
//!   `rcdpr_core::metrics`);
//! - [`bench_ipc`]: `rcdpr bench ipc`, the transport's latencies against plain iceoryx2;
//! - [`requirements`]: the bounds a run is judged against, and the judging;
//! - [`sweep`]: `rcdpr sweep` and `rcdpr stress`, many runs judged against their requirements;
//! - [`exit`], [`timeouts`], [`summary`]: leaves every command uses;
//! - [`cli`]: the command line, which uses everything and is used by nothing but `main`.

pub mod bench_ipc;
pub mod cli;
pub mod columns;
pub mod exit;
pub mod launch;
pub mod live;
pub mod outdir;
pub mod record;
pub mod recover;
pub mod report;
pub mod requirements;
pub mod roles;
pub mod scenario;
pub mod simulate;
pub mod summary;
pub mod sweep;
pub mod timeouts;
