//! IMM cable-failure estimator (§3.3, §4): a bank of seven EKFs.
