//! `rcdpr`: the command-line package. The math lives in the member crates (`plant`,
//! `estimator`, `controller`); the wire contract and transport in `bridge`. This library
//! holds what the binary's process roles share: scenario loading and validation, the
//! closed-loop stages, the recorder, metrics and reports.

pub mod cli;
pub mod columns;
pub mod launch;
pub mod metrics;
pub mod record;
pub mod report;
pub mod roles;
pub mod scenario;
pub mod simulate;
pub mod stages;
