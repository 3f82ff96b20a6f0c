//! The robot of `docs/MODEL.md`: cables, working modes, geometry and physical
//! parameters, with the defaults (and where each comes from) and their validation.

use serde::{Deserialize, Serialize};

use crate::ParamError;

/// Number of cables.
pub const N_CABLES: usize = 4;
/// Number of working modes (§4.1, as resolved in docs/MODEL.md).
pub const N_MODES: usize = 7;

/// One of the four cables, named by the rail its winch rides on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Cable {
    /// Bottom rail.
    A,
    /// Right rail.
    B,
    /// Top rail.
    C,
    /// Left rail.
    D,
}

impl Cable {
    /// All cables in index order.
    pub const ALL: [Cable; N_CABLES] = [Cable::A, Cable::B, Cable::C, Cable::D];

    /// Index 0..4.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The cable with index `i` (0..4).
    pub fn from_index(i: usize) -> Option<Cable> {
        Self::ALL.get(i).copied()
    }

    /// Parse "A".."D".
    pub fn parse(s: &str) -> Option<Cable> {
        match s {
            "A" => Some(Cable::A),
            "B" => Some(Cable::B),
            "C" => Some(Cable::C),
            "D" => Some(Cable::D),
            _ => None,
        }
    }

    /// The letter.
    pub fn letter(self) -> char {
        ['A', 'B', 'C', 'D'][self.index()]
    }
}

/// A set of cables, bit `i` for cable `i`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct CableSet(pub u8);

impl CableSet {
    /// No cable.
    pub const EMPTY: CableSet = CableSet(0);
    /// All four cables.
    pub const ALL: CableSet = CableSet(0b1111);

    /// Whether `c` is in the set.
    pub fn contains(self, c: Cable) -> bool {
        self.0 & (1 << c.index()) != 0
    }
    /// Whether cable index `i` is in the set.
    pub fn contains_index(self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
    /// Whether every cable of `other` is in the set.
    pub fn includes(self, other: CableSet) -> bool {
        self.0 & other.0 == other.0
    }
    /// The set with `c` added.
    pub fn with(self, c: Cable) -> CableSet {
        CableSet(self.0 | (1 << c.index()))
    }
    /// The complement within the four cables.
    pub fn complement(self) -> CableSet {
        CableSet(!self.0 & 0b1111)
    }
    /// Number of cables in the set.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The cables in the set, in index order.
    pub fn iter(self) -> impl Iterator<Item = Cable> {
        Cable::ALL.into_iter().filter(move |c| self.contains(*c))
    }
    /// 1.0 for cables in the set, 0.0 otherwise: the stiffness scale of a mode model.
    pub fn mask(self) -> [f64; N_CABLES] {
        core::array::from_fn(|i| if self.contains_index(i) { 1.0 } else { 0.0 })
    }
}

/// The number of taut cables a motion model has (§4.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MotionModel {
    /// Over-constrained: four cables (mode 1).
    FourCables,
    /// Fully constrained: three cables (modes 2–5).
    ThreeCables,
    /// Under-constrained: two opposite cables (modes 6–7).
    TwoCables,
}

impl MotionModel {
    /// Index 0 (four cables), 1 (three), 2 (two).
    pub fn index(self) -> usize {
        match self {
            MotionModel::FourCables => 0,
            MotionModel::ThreeCables => 1,
            MotionModel::TwoCables => 2,
        }
    }
}

/// A working mode 1..=7: 1 none failed, 2–5 A/B/C/D failed, 6 A+C, 7 B+D (docs/MODEL.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Mode(u8);

impl Mode {
    /// All seven modes in order.
    pub const ALL: [Mode; N_MODES] = [Mode(1), Mode(2), Mode(3), Mode(4), Mode(5), Mode(6), Mode(7)];

    /// The mode with number `n` (1..=7).
    pub fn new(n: u8) -> Option<Mode> {
        (1..=7).contains(&n).then_some(Mode(n))
    }
    /// The mode at index `i` (0..7).
    pub fn from_index(i: usize) -> Option<Mode> {
        Self::ALL.get(i).copied()
    }
    /// The mode number 1..=7 (the paper's numbering).
    pub fn number(self) -> u8 {
        self.0
    }
    /// Index 0..7.
    pub fn index(self) -> usize {
        self.0 as usize - 1
    }
    /// The cables this mode assumes failed.
    pub fn failed(self) -> CableSet {
        match self.0 {
            1 => CableSet::EMPTY,
            2 => CableSet::EMPTY.with(Cable::A),
            3 => CableSet::EMPTY.with(Cable::B),
            4 => CableSet::EMPTY.with(Cable::C),
            5 => CableSet::EMPTY.with(Cable::D),
            6 => CableSet::EMPTY.with(Cable::A).with(Cable::C),
            _ => CableSet::EMPTY.with(Cable::B).with(Cable::D),
        }
    }
    /// The cables this mode assumes intact.
    pub fn healthy(self) -> CableSet {
        self.failed().complement()
    }
    /// The mode whose failed set is exactly `failed`, if it is a working mode.
    pub fn from_failed(failed: CableSet) -> Option<Mode> {
        Self::ALL.into_iter().find(|m| m.failed() == failed)
    }
    /// The motion model of this mode.
    pub fn motion_model(self) -> MotionModel {
        match self.0 {
            1 => MotionModel::FourCables,
            2..=5 => MotionModel::ThreeCables,
            _ => MotionModel::TwoCables,
        }
    }
}

/// Frame, rails and end-effector (docs/MODEL.md "Geometry").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// Side `L` of the square frame, m (2022 public setup).
    pub frame_side_m: f64,
    /// Slider travel `l_b`, m (Table 1, "base span").
    pub rail_span_m: f64,
    /// End-effector width `b`, m (Table 1).
    pub ee_width_m: f64,
    /// End-effector height `h`, m (Table 1).
    pub ee_height_m: f64,
}

impl Default for Geometry {
    fn default() -> Self {
        Self { frame_side_m: 0.86, rail_span_m: 0.56, ee_width_m: 0.16, ee_height_m: 0.08 }
    }
}

impl Geometry {
    /// Offset of each rail's start from the frame corner, `o = (L − l_b)/2`.
    pub fn offset(&self) -> f64 {
        0.5 * (self.frame_side_m - self.rail_span_m)
    }

    /// Start of rail `i` (its base frame {S1}) in the world frame.
    pub fn rail_start(&self, i: usize) -> [f64; 2] {
        let (l, o) = (self.frame_side_m, self.offset());
        match i {
            0 => [o, 0.0],
            1 => [l, o],
            2 => [l - o, l],
            _ => [0.0, l - o],
        }
    }

    /// Unit direction `R(φ_i) [1, 0]ᵀ` of rail `i` (`φ_i = 0, π/2, π, 3π/2`).
    pub fn rail_dir(&self, i: usize) -> [f64; 2] {
        match i {
            0 => [1.0, 0.0],
            1 => [0.0, 1.0],
            2 => [-1.0, 0.0],
            _ => [0.0, -1.0],
        }
    }

    /// Cable `i`'s anchor for slider coordinate `l_s`: `start_i + R(φ_i) [l_s, 0]ᵀ`.
    #[inline]
    pub fn anchor<T: crate::Scalar>(&self, i: usize, ls: T) -> [T; 2] {
        let s = self.rail_start(i);
        let d = self.rail_dir(i);
        [ls * d[0] + s[0], ls * d[1] + s[1]]
    }

    /// Attachment point of cable `i` in the end-effector frame.
    pub fn attachment(&self, i: usize) -> [f64; 2] {
        let (hb, hh) = (0.5 * self.ee_width_m, 0.5 * self.ee_height_m);
        match i {
            0 => [-hb, -hh],
            1 => [hb, -hh],
            2 => [hb, hh],
            _ => [-hb, hh],
        }
    }

    /// Check ranges; keys are reported under `prefix`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "frame_side_m", self.frame_side_m);
        ParamError::positive(errs, prefix, "rail_span_m", self.rail_span_m);
        ParamError::positive(errs, prefix, "ee_width_m", self.ee_width_m);
        ParamError::positive(errs, prefix, "ee_height_m", self.ee_height_m);
        if self.rail_span_m > self.frame_side_m {
            errs.push(ParamError::new(
                format!("{prefix}.rail_span_m"),
                self.rail_span_m,
                format!("at most frame_side_m = {}", self.frame_side_m),
            ));
        }
        if self.ee_width_m.max(self.ee_height_m) >= 0.5 * self.frame_side_m {
            errs.push(ParamError::new(
                format!("{prefix}.ee_width_m"),
                self.ee_width_m,
                "an end-effector smaller than half the frame".to_string(),
            ));
        }
    }
}

/// Rigid-body and cable parameters of eq. (3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Body {
    /// End-effector mass `m`, kg (Table 1).
    pub mass_kg: f64,
    /// Cable stiffness constant `k0` (stiffness × free length), N (Table 1).
    pub k0_n: f64,
    /// Diagonal of the damping matrix `D`: N·s/m, N·s/m, N·m·s (2022 setup; docs/MODEL.md).
    pub damping: [f64; 3],
}

impl Default for Body {
    fn default() -> Self {
        Self { mass_kg: 0.5, k0_n: 5.0, damping: [1.0, 1.0, 0.01] }
    }
}

impl Body {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "mass_kg", self.mass_kg);
        ParamError::positive(errs, prefix, "k0_n", self.k0_n);
        for (i, d) in self.damping.iter().enumerate() {
            if !(d.is_finite() && *d >= 0.0) {
                errs.push(ParamError::new(format!("{prefix}.damping[{i}]"), *d, "a finite value ≥ 0".into()));
            }
        }
    }
}

/// The parameters of the motion model shared by plant, estimator and controller:
/// geometry and body.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Robot {
    /// Geometry.
    pub geometry: Geometry,
    /// Body and cable constants.
    pub body: Body,
}

impl Robot {
    /// Moment of inertia `I = m (b² + h²) / 12` of the rectangular end-effector.
    pub fn inertia(&self) -> f64 {
        let g = &self.geometry;
        self.body.mass_kg * (g.ee_width_m.powi(2) + g.ee_height_m.powi(2)) / 12.0
    }
    /// Diagonal of `M = diag(m, m, I)`.
    pub fn mass_diag(&self) -> [f64; 3] {
        [self.body.mass_kg, self.body.mass_kg, self.inertia()]
    }
}
