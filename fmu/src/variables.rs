//! The one table of the FMU's variables: value reference, name, causality, variability,
//! unit, start value and description. `modelDescription.xml` (both FMI versions) is
//! generated from it and the instance stores and checks values by it, so the XML and the
//! code cannot disagree.
//!
//! Variables come in groups (one per [`G`]): a scalar, or one element per cable
//! (`_A`..`_D`) or per pose coordinate (`_x`, `_y`, `_phi`). Value references are
//! consecutive from 0 in table order (`time` is 0), so a value reference is also the index
//! of its value in the instance.

use std::sync::OnceLock;

/// Causality of a variable (both FMI versions use the same words).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// A start value the importer sets before initialisation.
    Parameter,
    /// Set by the importer before each step.
    Input,
    /// Computed by the FMU at each communication point.
    Output,
}

impl Causality {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Independent => "independent",
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
    /// The XML `variability` that goes with it here: parameters are fixed (set before
    /// initialisation, never changed), everything else continuous.
    pub fn variability(self) -> &'static str {
        match self {
            Causality::Parameter => "fixed",
            _ => "continuous",
        }
    }
}

/// Value type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    /// `Real` (FMI 2) / `Float64` (FMI 3).
    Float64,
    /// The seed: `UInt64` in FMI 3; `Integer` (32 bit, so 0..=2³¹−1) in FMI 2.
    Seed,
}

/// The variable groups, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // each group is documented by its row in `GROUPS` (and the XML)
pub enum G {
    Time,
    FrameSide,
    RailSpan,
    EeWidth,
    EeHeight,
    Mass,
    K0,
    Damping,
    SliderMass,
    SliderDamping,
    SliderGain,
    SliderMaxSpeed,
    WinchSettling,
    WinchMin,
    WinchMax,
    ProcessVar,
    PoseVar,
    JointSigma,
    NoiseScale,
    Seed,
    FailureAt,
    FailureRamp,
    Dt,
    Pose0,
    Ls0,
    Lc0,
    CmdLs,
    CmdLc,
    HealthIn,
    Pose,
    Vel,
    MeasPose,
    MeasLs,
    MeasLc,
    Ls,
    Lc,
    SliderVel,
    Tension,
    Stiffness,
    Health,
}

/// One group of the table.
#[derive(Debug)]
pub struct Group {
    /// Which group (its position in [`GROUPS`]).
    pub id: G,
    /// Base name; element names are `{base}_{suffix}`.
    pub base: &'static str,
    /// Element suffixes (empty: a scalar named `base`).
    pub suffixes: &'static [&'static str],
    /// Causality.
    pub causality: Causality,
    /// Value type.
    pub ty: Type,
    /// Unit of each element (one entry: all elements); `""` dimensionless.
    pub units: &'static [&'static str],
    /// Start value of each element (one entry: all elements); unused for outputs.
    pub start: &'static [f64],
    /// Description (the element's suffix is appended for groups).
    pub description: &'static str,
}

const CABLE: &[&str] = &["A", "B", "C", "D"];
const POSE: &[&str] = &["x", "y", "phi"];
const SCALAR: &[&str] = &[];

use Causality::{Independent, Input, Output, Parameter};

const fn row(
    id: G,
    base: &'static str,
    suffixes: &'static [&'static str],
    causality: Causality,
    units: &'static [&'static str],
    start: &'static [f64],
    description: &'static str,
) -> Group {
    Group { id, base, suffixes, causality, ty: Type::Float64, units, start, description }
}

/// The paper scenario's initial configuration (`rcdpr validate --initial
/// scenarios/paper.toml`): the default start pose and joints, and the commanded joints'
/// start values (commanded = realized at rest).
const POSE0: [f64; 3] = [0.24999999174496917, 0.4299999972919816, 0.6788347776687566];
const LS0: [f64; 4] = [0.025531250000000005, 0.24312500000000006, 0.38559374999999996, 0.28171875];
const LC0: [f64; 4] = [0.3050463638175741, 0.457268263041601, 0.30503167088054245, 0.14228489369166683];

/// The table. Defaults are `rcdpr-plant`'s (`Robot::default()`, `PlantParams::default()`,
/// noise scale 1, seed 1, plant rate 1 kHz), i.e. the paper scenario's plant.
pub static GROUPS: [Group; 40] = [
    row(G::Time, "time", SCALAR, Independent, &["s"], &[0.0], "Simulation time"),
    row(G::FrameSide, "frame_side", SCALAR, Parameter, &["m"], &[0.86], "Side L of the square frame"),
    row(G::RailSpan, "rail_span", SCALAR, Parameter, &["m"], &[0.56], "Slider travel l_b (Table 1)"),
    row(G::EeWidth, "ee_width", SCALAR, Parameter, &["m"], &[0.16], "End-effector width b"),
    row(G::EeHeight, "ee_height", SCALAR, Parameter, &["m"], &[0.08], "End-effector height h"),
    row(G::Mass, "mass", SCALAR, Parameter, &["kg"], &[0.5], "End-effector mass m (Table 1)"),
    row(G::K0, "k0", SCALAR, Parameter, &["N"], &[5.0], "Cable stiffness constant k0 = k * free length"),
    row(
        G::Damping,
        "damping",
        POSE,
        Parameter,
        &["N.s/m", "N.s/m", "N.m.s"],
        &[1.0, 1.0, 0.01],
        "Diagonal of the end-effector damping D",
    ),
    row(G::SliderMass, "slider_mass", SCALAR, Parameter, &["kg"], &[0.2], "Slider moving mass m_s, eq. (1)"),
    row(G::SliderDamping, "slider_damping", SCALAR, Parameter, &["N.s/m"], &[16.0], "Slider friction d_s"),
    row(G::SliderGain, "slider_gain", SCALAR, Parameter, &["N/m"], &[320.0], "Slider proportional gain g_p"),
    row(G::SliderMaxSpeed, "slider_max_speed", SCALAR, Parameter, &["m/s"], &[0.05], "Slider speed limit"),
    row(G::WinchSettling, "winch_settling", SCALAR, Parameter, &["s"], &[0.01], "Winch lag time constant T_s, eq. (2)"),
    row(G::WinchMin, "winch_min", SCALAR, Parameter, &["m"], &[0.05], "Shortest winch payout"),
    row(G::WinchMax, "winch_max", SCALAR, Parameter, &["m"], &[1.5], "Longest winch payout"),
    Group {
        id: G::ProcessVar,
        base: "process_var",
        suffixes: &["x", "y", "phi", "vx", "vy", "omega"],
        causality: Parameter,
        ty: Type::Float64,
        units: &["m2/s", "m2/s", "rad2/s", "m2/s3", "m2/s3", "rad2/s3"],
        start: &[1e-10, 1e-10, 1e-10, 1e-3, 1e-3, 1e-3],
        description: "Process noise intensity Q (Table 1), entering as w*sqrt(dt), eq. (7)",
    },
    row(
        G::PoseVar,
        "pose_var",
        POSE,
        Parameter,
        &["m2", "m2", "rad2"],
        &[1e-5],
        "Pose measurement noise variance R (Table 1)",
    ),
    row(G::JointSigma, "joint_sigma", SCALAR, Parameter, &["m"], &[1e-4], "Joint measurement noise std dev"),
    row(G::NoiseScale, "noise_scale", SCALAR, Parameter, &[""], &[1.0], "Multiplies every noise std dev (0 = off)"),
    Group {
        id: G::Seed,
        base: "seed",
        suffixes: SCALAR,
        causality: Parameter,
        ty: Type::Seed,
        units: &[""],
        start: &[1.0],
        description: "Seed of the plant's ChaCha8 noise stream (the scenario's run.seed)",
    },
    row(
        G::FailureAt,
        "failure_at",
        CABLE,
        Parameter,
        &["s"],
        &[-1.0],
        "Onset of the FMU's own failure ramp of the cable (negative: never)",
    ),
    row(G::FailureRamp, "failure_ramp", SCALAR, Parameter, &["s"], &[0.1], "Failure stiffness ramp (Table 1)"),
    row(G::Dt, "dt", SCALAR, Parameter, &["s"], &[0.001], "Plant integration step; communication steps are multiples"),
    row(G::Pose0, "pose0", POSE, Parameter, &["m", "m", "rad"], &POSE0, "Initial pose (at rest)"),
    row(G::Ls0, "ls0", CABLE, Parameter, &["m"], &LS0, "Initial slider position"),
    row(G::Lc0, "lc0", CABLE, Parameter, &["m"], &LC0, "Initial winch payout"),
    row(G::CmdLs, "q_ls", CABLE, Input, &["m"], &LS0, "Commanded slider position"),
    row(G::CmdLc, "q_lc", CABLE, Input, &["m"], &LC0, "Commanded winch payout"),
    row(
        G::HealthIn,
        "health_in",
        CABLE,
        Input,
        &[""],
        &[1.0],
        "Cable health input (1 intact, 0 failed), multiplies the stiffness, held over the step",
    ),
    row(G::Pose, "pose", POSE, Output, &["m", "m", "rad"], &[0.0], "True pose"),
    row(G::Vel, "vel", POSE, Output, &["m/s", "m/s", "rad/s"], &[0.0], "True velocity"),
    row(G::MeasPose, "meas_pose", POSE, Output, &["m", "m", "rad"], &[0.0], "Measured pose (with noise)"),
    row(G::MeasLs, "meas_ls", CABLE, Output, &["m"], &[0.0], "Measured slider position (with noise)"),
    row(G::MeasLc, "meas_lc", CABLE, Output, &["m"], &[0.0], "Measured winch payout (with noise)"),
    row(G::Ls, "ls", CABLE, Output, &["m"], &[0.0], "True slider position"),
    row(G::Lc, "lc", CABLE, Output, &["m"], &[0.0], "True winch payout"),
    row(G::SliderVel, "slider_vel", CABLE, Output, &["m/s"], &[0.0], "True slider velocity"),
    row(G::Tension, "tension", CABLE, Output, &["N"], &[0.0], "Cable tension"),
    row(G::Stiffness, "stiffness", CABLE, Output, &["N/m"], &[0.0], "Cable stiffness"),
    row(G::Health, "health", CABLE, Output, &[""], &[0.0], "Applied cable health (own ramp x input)"),
];

/// One scalar variable of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Value reference (= index in [`variables`]).
    pub vr: u32,
    /// Name.
    pub name: String,
    /// Group.
    pub group: G,
    /// Causality.
    pub causality: Causality,
    /// Value type.
    pub ty: Type,
    /// Unit, `""` dimensionless.
    pub unit: &'static str,
    /// Start value (parameters, inputs; `None` for outputs and time).
    pub start: Option<f64>,
    /// Description.
    pub description: String,
}

/// Length of group `g`.
pub fn len(g: G) -> usize {
    GROUPS[g as usize].suffixes.len().max(1)
}

/// Value reference of element 0 of group `g`.
pub fn base_vr(g: G) -> u32 {
    static OFFSETS: OnceLock<Vec<u32>> = OnceLock::new();
    OFFSETS.get_or_init(|| {
        let mut o = Vec::with_capacity(GROUPS.len());
        let mut n = 0;
        for gr in &GROUPS {
            o.push(n);
            n += len(gr.id) as u32;
        }
        o
    })[g as usize]
}

/// Every scalar variable, in value-reference order.
pub fn variables() -> &'static [Var] {
    static VARS: OnceLock<Vec<Var>> = OnceLock::new();
    VARS.get_or_init(|| {
        let mut v = Vec::new();
        for gr in &GROUPS {
            for i in 0..len(gr.id) {
                let (name, description) = match gr.suffixes.get(i) {
                    Some(s) => (format!("{}_{s}", gr.base), format!("{} ({s})", gr.description)),
                    None => (gr.base.to_string(), gr.description.to_string()),
                };
                let pick = |a: &[f64]| a[if a.len() == 1 { 0 } else { i }];
                let start = matches!(gr.causality, Parameter | Input).then(|| pick(gr.start));
                let unit = gr.units[if gr.units.len() == 1 { 0 } else { i }];
                v.push(Var {
                    vr: v.len() as u32,
                    name,
                    group: gr.id,
                    causality: gr.causality,
                    ty: gr.ty,
                    unit,
                    start,
                    description,
                });
            }
        }
        v
    })
}

/// The variable with value reference `vr`.
pub fn var(vr: u32) -> Option<&'static Var> {
    variables().get(vr as usize)
}

/// The units the table uses, with their SI base-unit exponents `(kg, m, s, rad)`, for
/// `<UnitDefinitions>`.
pub const UNITS: &[(&str, [i32; 4])] = &[
    ("s", [0, 0, 1, 0]),
    ("m", [0, 1, 0, 0]),
    ("rad", [0, 0, 0, 1]),
    ("kg", [1, 0, 0, 0]),
    ("N", [1, 1, -2, 0]),
    ("N.s/m", [1, 0, -1, 0]),
    ("N.m.s", [1, 2, -1, 0]),
    ("N/m", [1, 0, -2, 0]),
    ("m/s", [0, 1, -1, 0]),
    ("rad/s", [0, 0, -1, 1]),
    ("m2", [0, 2, 0, 0]),
    ("rad2", [0, 0, 0, 2]),
    ("m2/s", [0, 2, -1, 0]),
    ("rad2/s", [0, 0, -1, 2]),
    ("m2/s3", [0, 2, -3, 0]),
    ("rad2/s3", [0, 0, -3, 2]),
];
