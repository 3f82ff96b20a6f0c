//! Failures placed by path position (`[[failure]] at_path_m`): a cable fails — its ramp
//! starts — at the first plant tick at which the true end-effector's progress along the
//! path reaches a given arc length. Progress is the metrics' `path_s`: the arc length of
//! the path point nearest the true position, as [`Path::nearest_arc_from`] measures it
//! (the first strictly nearest point of a scan over the segments in order; the pruned
//! search gives the same answer from any hint).
//!
//! [`PathTriggers`] is one decision, used in two places that must agree: the plant stage
//! fires the failure into its model at that tick ([`crate::PlantStage`]), and the join
//! ([`crate::ticks::TickJoin`]) finds the same tick from the truth it records, which makes
//! the onset that `metrics.json` reports the time the failure actually happened, for every
//! plant (a foreign plant does the same from its own true pose: the contract). The onset is
//! the tick's time `k / plant_hz`, so a run with the failure at `at_s` = that time is the
//! same run, byte for byte.

use rcdpr_controller::Path;
use rcdpr_plant::{Cable, CableFailure};

/// A failure placed by path position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathFailure {
    /// The cable.
    pub cable: Cable,
    /// The progress along the path at which it fails, m (`0 < at_path_m <` path length).
    pub at_path_m: f64,
    /// Stiffness ramp, s.
    pub ramp_s: f64,
}

/// The failures placed by path position that have not happened yet, and the projection
/// that decides when they do (module docs).
#[derive(Clone, Debug)]
pub struct PathTriggers {
    path: Path,
    pending: Vec<PathFailure>,
    hint: usize,
}

impl PathTriggers {
    /// Watching `failures` along `path` (the run's polyline, as the metrics project on it).
    pub fn new(path: Path, failures: &[PathFailure]) -> PathTriggers {
        PathTriggers { path, pending: failures.to_vec(), hint: 0 }
    }

    /// The failures that have not happened yet.
    pub fn pending(&self) -> &[PathFailure] {
        &self.pending
    }

    /// Whether every failure has happened.
    pub fn is_done(&self) -> bool {
        self.pending.is_empty()
    }

    /// The failures that happen at the tick of time `t_s` with the true position `pos`:
    /// those whose `at_path_m` the progress has reached, as time-scheduled failures with
    /// onset `t_s`. Feed every tick in order (the search starts from the last tick's
    /// segment; it finds the same point from any start).
    pub fn fire(&mut self, t_s: f64, pos: [f64; 2]) -> Vec<CableFailure> {
        if self.pending.is_empty() {
            return Vec::new();
        }
        let (s, _, seg) = self.path.nearest_arc_from(pos, self.hint);
        self.hint = seg;
        let mut fired = Vec::new();
        self.pending.retain(|f| {
            let due = s >= f.at_path_m;
            if due {
                fired.push(CableFailure { cable: f.cable, at_s: t_s, ramp_s: f.ramp_s });
            }
            !due
        });
        fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> Path {
        Path::from_polyline(&[[0.0, 0.0], [1.0, 0.0]], 0.01).unwrap()
    }

    #[test]
    fn fires_once_at_the_first_tick_reaching_the_position() {
        let f = PathFailure { cable: Cable::C, at_path_m: 0.5, ramp_s: 0.1 };
        let mut t = PathTriggers::new(line(), &[f]);
        assert!(t.fire(0.0, [0.49, 0.1]).is_empty());
        // Off the path, the progress is the nearest point's arc length.
        let fired = t.fire(0.001, [0.5, 0.3]);
        assert_eq!(fired, vec![CableFailure { cable: Cable::C, at_s: 0.001, ramp_s: 0.1 }]);
        assert!(t.is_done());
        // Never again, even going back and forth.
        assert!(t.fire(0.002, [0.2, 0.0]).is_empty());
        assert!(t.fire(0.003, [0.9, 0.0]).is_empty());
    }

    #[test]
    fn two_failures_past_at_one_tick_both_fire_there() {
        let fs = [
            PathFailure { cable: Cable::A, at_path_m: 0.3, ramp_s: 0.1 },
            PathFailure { cable: Cable::C, at_path_m: 0.6, ramp_s: 0.0 },
        ];
        let mut t = PathTriggers::new(line(), &fs);
        assert_eq!(t.fire(1.0, [0.4, 0.0]).len(), 1);
        let later = t.fire(2.0, [0.7, 0.0]);
        assert_eq!(later, vec![CableFailure { cable: Cable::C, at_s: 2.0, ramp_s: 0.0 }]);
    }
}
