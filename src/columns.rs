//! The columns of `timeseries.csv`, in one table: [`Column::ALL`] in file order. The
//! recorder writes the header from it and each row in its order; the report looks columns
//! up by [`Column::name`] and checks the ones it needs against it. A column name is never
//! spelled anywhere else.
//!
//! Names carry their units (`_m`, `_rad`, `_mps`, `_N`); the prefix says where a value comes
//! from: none for the plant's truth, `est_` the estimator, `meas_` the sensors, `cmd_` the
//! controller.

use std::fmt;

use rcdpr_plant::{Cable, Mode};

/// A pose coordinate of the end-effector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseAxis {
    /// x, m.
    X,
    /// y, m.
    Y,
    /// Orientation φ, rad.
    Phi,
}

impl PoseAxis {
    /// Index in a pose `[x, y, φ]`.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A planar axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// x.
    X,
    /// y.
    Y,
}

impl Axis {
    /// Index in a planar vector `[x, y]`.
    pub fn index(self) -> usize {
        self as usize
    }

    fn letter(self) -> char {
        ['x', 'y'][self.index()]
    }
}

/// A cable's joint: its slider along the rail or its winch's cable payout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Joint {
    /// Slider position `l_s`, m along the rail.
    Slider,
    /// Cable payout `l_c`, m.
    Winch,
}

impl Joint {
    /// The symbol in the column names and the figures: `ls` or `lc`.
    pub fn symbol(self) -> &'static str {
        ["ls", "lc"][self as usize]
    }

    /// Index of cable `c`'s joint in a joint vector `[l_s A..D, l_c A..D]` (the layout of
    /// the wire samples' `q` and `joints`).
    pub fn index(self, c: Cable) -> usize {
        4 * self as usize + c.index()
    }
}

/// One column of `timeseries.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Column {
    /// Sim time, s: `t_s`.
    Time,
    /// True pose: `x_m`, `y_m`, `phi_rad`.
    TruePose(PoseAxis),
    /// True velocity, m/s: `vx_mps`, `vy_mps`.
    TrueVelocity(Axis),
    /// IMM-mixed estimate of the pose: `est_x_m`, …
    EstPose(PoseAxis),
    /// Measured pose: `meas_x_m`, …
    MeasPose(PoseAxis),
    /// IMM weight of a mode: `w1` … `w7`.
    Weight(Mode),
    /// Most probable mode (1..=7): `mode_est`.
    ModeEst,
    /// True working mode (1..=7): `mode_true`.
    ModeTrue,
    /// Commanded joint: `cmd_ls_A_m`, …, `cmd_lc_D_m`.
    CmdJoint(Joint, Cable),
    /// True joint: `ls_A_m`, …
    TrueJoint(Joint, Cable),
    /// Measured joint: `meas_ls_A_m`, …
    MeasJoint(Joint, Cable),
    /// True cable tension, N: `tension_A_N`, …
    Tension(Cable),
    /// Cable health (1 healthy, 0 failed): `health_A`, …
    Health(Cable),
    /// Wrench quality κ of the most probable mode's plan (eq. 18): `kappa`.
    Kappa,
    /// Manipulability λ of the most probable mode's plan (eq. 17): `lambda`.
    Lambda,
    /// Distance of the true position from the path polyline: `cross_track_m`.
    CrossTrack,
    /// Arc length of the path point nearest the true position: `path_s_m`.
    PathS,
    /// The carrot (the follower's target point): `carrot_x_m`, `carrot_y_m`.
    Carrot(Axis),
    /// Desired velocity, m/s: `vdes_x_mps`, `vdes_y_mps`.
    VDes(Axis),
    /// Whether the controller has reached the last waypoint (1 or 0): `path_done`.
    PathDone,
}

impl Column {
    /// Every column, in file order.
    pub const ALL: [Column; 62] = {
        use Axis as A;
        use Cable::{A as CA, B as CB, C as CC, D as CD};
        use Column::*;
        use Joint::{Slider as LS, Winch as LC};
        use PoseAxis as P;
        let w = Mode::ALL;
        [
            Time,
            TruePose(P::X),
            TruePose(P::Y),
            TruePose(P::Phi),
            TrueVelocity(A::X),
            TrueVelocity(A::Y),
            EstPose(P::X),
            EstPose(P::Y),
            EstPose(P::Phi),
            MeasPose(P::X),
            MeasPose(P::Y),
            MeasPose(P::Phi),
            Weight(w[0]),
            Weight(w[1]),
            Weight(w[2]),
            Weight(w[3]),
            Weight(w[4]),
            Weight(w[5]),
            Weight(w[6]),
            ModeEst,
            ModeTrue,
            CmdJoint(LS, CA),
            CmdJoint(LS, CB),
            CmdJoint(LS, CC),
            CmdJoint(LS, CD),
            CmdJoint(LC, CA),
            CmdJoint(LC, CB),
            CmdJoint(LC, CC),
            CmdJoint(LC, CD),
            TrueJoint(LS, CA),
            TrueJoint(LS, CB),
            TrueJoint(LS, CC),
            TrueJoint(LS, CD),
            TrueJoint(LC, CA),
            TrueJoint(LC, CB),
            TrueJoint(LC, CC),
            TrueJoint(LC, CD),
            MeasJoint(LS, CA),
            MeasJoint(LS, CB),
            MeasJoint(LS, CC),
            MeasJoint(LS, CD),
            MeasJoint(LC, CA),
            MeasJoint(LC, CB),
            MeasJoint(LC, CC),
            MeasJoint(LC, CD),
            Tension(CA),
            Tension(CB),
            Tension(CC),
            Tension(CD),
            Health(CA),
            Health(CB),
            Health(CC),
            Health(CD),
            Kappa,
            Lambda,
            CrossTrack,
            PathS,
            Carrot(A::X),
            Carrot(A::Y),
            VDes(A::X),
            VDes(A::Y),
            PathDone,
        ]
    };

    /// The column's name in the header.
    pub fn name(self) -> String {
        self.to_string()
    }
}

impl fmt::Display for Column {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const POSE: [&str; 3] = ["x_m", "y_m", "phi_rad"];
        let joint = |f: &mut fmt::Formatter<'_>, prefix: &str, j: Joint, c: Cable| {
            write!(f, "{prefix}{}_{}_m", j.symbol(), c.letter())
        };
        match *self {
            Column::Time => f.write_str("t_s"),
            Column::TruePose(a) => f.write_str(POSE[a.index()]),
            Column::TrueVelocity(a) => write!(f, "v{}_mps", a.letter()),
            Column::EstPose(a) => write!(f, "est_{}", POSE[a.index()]),
            Column::MeasPose(a) => write!(f, "meas_{}", POSE[a.index()]),
            Column::Weight(m) => write!(f, "w{}", m.number()),
            Column::ModeEst => f.write_str("mode_est"),
            Column::ModeTrue => f.write_str("mode_true"),
            Column::CmdJoint(j, c) => joint(f, "cmd_", j, c),
            Column::TrueJoint(j, c) => joint(f, "", j, c),
            Column::MeasJoint(j, c) => joint(f, "meas_", j, c),
            Column::Tension(c) => write!(f, "tension_{}_N", c.letter()),
            Column::Health(c) => write!(f, "health_{}", c.letter()),
            Column::Kappa => f.write_str("kappa"),
            Column::Lambda => f.write_str("lambda"),
            Column::CrossTrack => f.write_str("cross_track_m"),
            Column::PathS => f.write_str("path_s_m"),
            Column::Carrot(a) => write!(f, "carrot_{}_m", a.letter()),
            Column::VDes(a) => write!(f, "vdes_{}_mps", a.letter()),
            Column::PathDone => f.write_str("path_done"),
        }
    }
}

/// The header line of `timeseries.csv` (without the newline): the names of
/// [`Column::ALL`], comma-separated.
pub fn header() -> String {
    Column::ALL.map(Column::name).join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_distinct_and_each_variant_is_listed_once() {
        let names = Column::ALL.map(Column::name);
        for (i, n) in names.iter().enumerate() {
            assert!(!names[..i].contains(n), "{n} twice");
        }
        // Every parametrised family is complete: all modes, cables, axes and joints.
        let count = |f: fn(&Column) -> bool| Column::ALL.iter().filter(|c| f(c)).count();
        assert_eq!(count(|c| matches!(c, Column::Weight(_))), 7);
        for f in [
            (|c: &Column| matches!(c, Column::CmdJoint(..))) as fn(&Column) -> bool,
            |c| matches!(c, Column::TrueJoint(..)),
            |c| matches!(c, Column::MeasJoint(..)),
        ] {
            assert_eq!(count(f), 8);
        }
        assert_eq!(header().split(',').count(), Column::ALL.len());
        // The joint layout `[l_s A..D, l_c A..D]`.
        assert_eq!((Joint::Slider.index(Cable::D), Joint::Winch.index(Cable::A)), (3, 4));
    }
}
