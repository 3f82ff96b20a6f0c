//! Fault-tolerant controller (§5).
