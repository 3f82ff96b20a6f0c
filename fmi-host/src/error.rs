//! The host's one error type: what can go wrong loading and running an FMU, each variant
//! naming the FMU, the failed calls quoting its log.

use std::path::PathBuf;

use crate::log::LogRecord;
use crate::status::Status;

fn quoted(messages: &[LogRecord]) -> String {
    if messages.is_empty() {
        return "; the FMU logged nothing".to_owned();
    }
    let lines: Vec<String> = messages.iter().map(|m| m.to_string()).collect();
    format!("; the FMU logged: {}", lines.join(" | "))
}

/// What can go wrong loading and running an FMU. Every variant names the FMU (its path or
/// model name) so a message read in a log points at the right file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file cannot be read or unpacked.
    #[error("FMU {path}: {what}: {source}")]
    Io {
        /// The `.fmu`.
        path: PathBuf,
        /// What the host was doing.
        what: &'static str,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a zip archive, or an entry cannot be extracted.
    #[error("FMU {path}: not a readable zip archive: {source}")]
    Zip {
        /// The `.fmu`.
        path: PathBuf,
        /// The cause.
        #[source]
        source: zip::result::ZipError,
    },
    /// `modelDescription.xml` is missing or wrong.
    #[error("FMU {path}: modelDescription.xml: {reason}")]
    Description {
        /// The `.fmu`.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The FMU has no binary for this platform.
    #[error("FMU {path}: no binary for this platform: {expected} is not in the archive (it has: {available})")]
    NoBinary {
        /// The `.fmu`.
        path: PathBuf,
        /// The path inside the archive the host looked for.
        expected: String,
        /// The binaries it has.
        available: String,
    },
    /// The binary cannot be loaded.
    #[error("FMU {path}: cannot load {binary}: {source}{hint}")]
    Load {
        /// The `.fmu`.
        path: PathBuf,
        /// The binary inside the archive.
        binary: String,
        /// A hint for a known cause (empty if none).
        hint: &'static str,
        /// The cause (the dynamic loader's message).
        #[source]
        source: libloading::Error,
    },
    /// The binary lacks a function the host needs.
    #[error("FMU {path}: {binary} does not export {function}")]
    MissingFunction {
        /// The `.fmu`.
        path: PathBuf,
        /// The binary inside the archive.
        binary: String,
        /// The function.
        function: &'static str,
    },
    /// The binary's `GetVersion` disagrees with the model description.
    #[error("FMU {path}: {binary} says it implements FMI {reported}, its modelDescription.xml says {described}")]
    VersionMismatch {
        /// The `.fmu`.
        path: PathBuf,
        /// The binary inside the archive.
        binary: String,
        /// What `fmi2GetVersion` / `fmi3GetVersion` returned.
        reported: String,
        /// What the description says.
        described: String,
    },
    /// A variable named in the configuration does not exist.
    #[error("FMU {fmu}: no variable named {name:?}")]
    UnknownVariable {
        /// The FMU's model name.
        fmu: String,
        /// The name asked for.
        name: String,
    },
    /// A variable exists but cannot be used the way asked.
    #[error("FMU {fmu}: variable {name:?} {reason}")]
    BadVariable {
        /// The FMU's model name.
        fmu: String,
        /// The variable.
        name: String,
        /// Why it cannot be used ("is Integer, not a real", "is an output, not settable", …).
        reason: String,
    },
    /// An FMI function returned a status other than `OK` or `Warning`.
    #[error("FMU {fmu}: {function} returned {status} at t = {time} s{}", quoted(.messages))]
    Status {
        /// The FMU's model name.
        fmu: String,
        /// The FMI function (`fmi2DoStep`, …).
        function: &'static str,
        /// What it returned.
        status: Status,
        /// The instance's time when it was called (s): the communication point of a step.
        time: f64,
        /// The FMU's log messages of that call (or, if it logged none then, its last one).
        messages: Vec<LogRecord>,
    },
    /// `fmi2Instantiate` / `fmi3InstantiateCoSimulation` returned no instance.
    #[error("FMU {fmu}: {function} returned no instance{}", quoted(.messages))]
    Instantiate {
        /// The FMU's model name.
        fmu: String,
        /// The FMI function.
        function: &'static str,
        /// The FMU's log messages.
        messages: Vec<LogRecord>,
    },
    /// The FMU asked to end the simulation (FMI 3 `terminateSimulation` from `fmi3DoStep`).
    #[error("FMU {fmu}: {function} asked to terminate the simulation at t = {time} s{}", quoted(.messages))]
    Terminated {
        /// The FMU's model name.
        fmu: String,
        /// The FMI function.
        function: &'static str,
        /// The communication point of the step (s).
        time: f64,
        /// The FMU's log messages.
        messages: Vec<LogRecord>,
    },
    /// A call the instance's state does not allow (e.g. a step before initialisation ended,
    /// or anything after an error).
    #[error("FMU {fmu}: {function} called {reason}")]
    State {
        /// The FMU's model name.
        fmu: String,
        /// The host function called.
        function: &'static str,
        /// Why it cannot be called now.
        reason: &'static str,
    },
    /// Value references and values of different lengths.
    #[error("FMU {fmu}: {function} with {refs} value references and {values} values")]
    Length {
        /// The FMU's model name.
        fmu: String,
        /// The host function called.
        function: &'static str,
        /// Number of value references.
        refs: usize,
        /// Number of values.
        values: usize,
    },
}

#[cfg(test)]
mod tests {
    /// The root package turns it into `anyhow::Error`, which needs these bounds.
    #[test]
    fn error_is_send_sync_static() {
        fn check<T: std::error::Error + Send + Sync + 'static>() {}
        check::<super::Error>();
    }
}
