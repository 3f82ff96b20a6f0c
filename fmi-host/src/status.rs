//! The FMI status a call returns (`fmi2Status`, `fmi3Status`): a leaf both the log
//! records (the status a message is about) and the errors (the status that failed a call)
//! are written in terms of.

/// An FMI status (`fmi2Status`, `fmi3Status`: the same values; FMI 3 has no `Pending`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// `OK`.
    Ok,
    /// `Warning`: logged, the call succeeded.
    Warning,
    /// `Discard`: the call did not do its job (e.g. a step not completed); an error here.
    Discard,
    /// `Error`: the instance is unusable; an error.
    Error,
    /// `Fatal`: every instance of the FMU is unusable; an error.
    Fatal,
    /// FMI 2 `Pending` (asynchronous `doStep`, which the host never asks for); an error.
    Pending,
    /// A value outside the enumeration; an error.
    Unknown(i32),
}

impl Status {
    /// From the C enum value.
    pub fn from_raw(v: i32) -> Status {
        match v {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            4 => Status::Fatal,
            5 => Status::Pending,
            other => Status::Unknown(other),
        }
    }

    /// Whether the call did its job (`OK` or `Warning`).
    pub fn is_success(self) -> bool {
        matches!(self, Status::Ok | Status::Warning)
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Ok => f.write_str("OK"),
            Status::Warning => f.write_str("Warning"),
            Status::Discard => f.write_str("Discard"),
            Status::Error => f.write_str("Error"),
            Status::Fatal => f.write_str("Fatal"),
            Status::Pending => f.write_str("Pending"),
            Status::Unknown(v) => write!(f, "an unknown status ({v})"),
        }
    }
}
