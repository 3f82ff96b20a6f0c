//! What an FMU logs, and where it goes: each message (the FMU's, through its logger
//! callback, and the host's own notes such as a `Warning` status) becomes a [`LogRecord`],
//! handed to the instance's [`LogSink`] and kept in a short buffer so an error can quote
//! the FMU's last words.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::status::Status;

/// Who wrote a log record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// The FMU, through its logger callback.
    Fmu,
    /// The host (e.g. "fmi2DoStep returned Warning").
    Host,
}

/// One log message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// Who wrote it.
    pub origin: Origin,
    /// The status the FMU attached to it (the host's notes: the status they are about).
    pub status: Status,
    /// The FMU's category (e.g. `logStatusError`); the host's notes: the FMI function.
    pub category: String,
    /// The message text (FMI 2: already formatted from its printf format).
    pub message: String,
}

impl std::fmt::Display for LogRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let who = match self.origin {
            Origin::Fmu => "",
            Origin::Host => "host: ",
        };
        write!(f, "[{} {}] {who}{}", self.status, self.category, self.message)
    }
}

/// Where an instance's log records go as they arrive (besides its own short buffer):
/// called with the FMU's name and the record. The default writes them to standard error.
pub type LogSink = Arc<dyn Fn(&str, &LogRecord) + Send + Sync>;

/// The default sink: one line per record on standard error, `fmu <name>: [status category] text`.
pub fn stderr_sink() -> LogSink {
    Arc::new(|fmu: &str, r: &LogRecord| eprintln!("fmu {fmu}: {r}"))
}

/// How many records an instance keeps for its error messages.
pub(crate) const KEPT: usize = 32;

/// The records of one instance: the last [`KEPT`], with a running count so a call can tell
/// which arrived while it ran.
pub(crate) struct LogBuffer {
    fmu: String,
    sink: LogSink,
    inner: Mutex<(VecDeque<LogRecord>, u64)>,
    /// The running count, also readable without the lock: every FMI call reads it (to know
    /// which records arrived during the call), and a lock per call would cost more than a
    /// near-empty `doStep`.
    count: AtomicU64,
}

impl LogBuffer {
    pub(crate) fn new(fmu: String, sink: LogSink) -> LogBuffer {
        LogBuffer { fmu, sink, inner: Mutex::new((VecDeque::with_capacity(KEPT), 0)), count: AtomicU64::new(0) }
    }

    pub(crate) fn push(&self, r: LogRecord) {
        (self.sink)(&self.fmu, &r);
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if g.0.len() == KEPT {
            g.0.pop_front();
        }
        g.0.push_back(r);
        g.1 += 1;
        // Under the lock, so the atomic and the locked count agree whenever the lock is free.
        self.count.store(g.1, Ordering::Release);
    }

    /// The number of records pushed so far.
    pub(crate) fn count(&self) -> u64 {
        self.count.load(Ordering::Acquire)
    }

    /// The FMU's records pushed since `count` was `since` (still kept); if there are none,
    /// the FMU's last record, if any.
    pub(crate) fn fmu_since(&self, since: u64) -> Vec<LogRecord> {
        let g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let new = (g.1 - since).min(g.0.len() as u64) as usize;
        let fresh: Vec<LogRecord> =
            g.0.iter().skip(g.0.len() - new).filter(|r| r.origin == Origin::Fmu).cloned().collect();
        if fresh.is_empty() {
            g.0.iter().rev().find(|r| r.origin == Origin::Fmu).cloned().into_iter().collect()
        } else {
            fresh
        }
    }

    /// The records kept, oldest first.
    pub(crate) fn records(&self) -> Vec<LogRecord> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).0.iter().cloned().collect()
    }
}
