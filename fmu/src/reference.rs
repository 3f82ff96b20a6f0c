//! The oracle experiment shared by the reference example, the Rust tests and
//! `.ci/oracles/fmu_fmpy.sh`: the FMU's default plant with noise off, fixed joint inputs
//! (slider A and the winches of A and C moved from the initial configuration) and the FMU's
//! own failure ramp of cable B at 5 s, over 10 s, sampled every 10 ms (the communication
//! step: 10 plant steps per `doStep`).
//!
//! [`native`] runs it on `rcdpr_plant::Plant` directly, without this crate's instance, so
//! comparing the FMU (through FMPy, or [`crate::Instance`] in the tests) with it compares
//! the FMU with the native plant.

use rcdpr_plant::{Cable, CableFailure, Joints, Plant, PlantParams, PlantState, Robot};

/// Stop time, s.
pub const STOP_S: f64 = 10.0;
/// Communication step (output interval), s.
pub const STEP_S: f64 = 0.01;
/// Plant step, s (the FMU's default `dt`).
pub const DT_S: f64 = 0.001;
/// Onset of cable B's failure, s (FMU parameter `failure_at_B`).
pub const FAILURE_B_S: f64 = 5.0;

/// The fixed joint inputs `(FMU variable, value)`: `q_*` inputs set once before
/// initialisation and held.
pub const INPUTS: [(&str, f64); 8] = [
    ("q_ls_A", 0.1),
    ("q_ls_B", 0.24312500000000006),
    ("q_ls_C", 0.38559374999999996),
    ("q_ls_D", 0.28171875),
    ("q_lc_A", 0.32),
    ("q_lc_B", 0.457268263041601),
    ("q_lc_C", 0.29),
    ("q_lc_D", 0.14228489369166683),
];

/// The start values the experiment sets besides [`INPUTS`].
pub const PARAMETERS: [(&str, f64); 2] = [("noise_scale", 0.0), ("failure_at_B", FAILURE_B_S)];

/// The compared outputs (FMU variable names), the CSV columns after `time`.
pub const COLUMNS: [&str; 15] = [
    "pose_x",
    "pose_y",
    "pose_phi",
    "vel_x",
    "vel_y",
    "vel_phi",
    "ls_A",
    "lc_A",
    "lc_B",
    "lc_C",
    "lc_D",
    "tension_A",
    "tension_B",
    "tension_C",
    "tension_D",
];

/// One output row of the native plant: `time` then [`COLUMNS`].
pub type Row = [f64; 16];

/// The experiment on the native plant (`rcdpr-plant` with its own defaults, which the
/// FMU's start values are meant to equal), one row per communication point from 0 s.
pub fn native() -> Vec<Row> {
    let init = PlantState::at_rest(
        [0.24999999174496917, 0.4299999972919816, 0.6788347776687566],
        Joints {
            ls: [0.025531250000000005, 0.24312500000000006, 0.38559374999999996, 0.28171875],
            lc: [0.3050463638175741, 0.457268263041601, 0.30503167088054245, 0.14228489369166683],
        },
    );
    let params = PlantParams {
        noise_scale: 0.0,
        failures: vec![CableFailure { cable: Cable::B, at_s: FAILURE_B_S, ramp_s: 0.1 }],
        ..PlantParams::default()
    };
    let mut plant = Plant::new(Robot::default(), params, init, 1);
    let q: Vec<f64> = INPUTS.iter().map(|(_, v)| *v).collect();
    let cmd = Joints::from_array(q.as_slice().try_into().expect("8 joints"));
    let per = (STEP_S / DT_S).round() as u64;
    let n = (STOP_S / STEP_S).round() as u64;
    let mut rows = Vec::new();
    for k in 0..=n * per {
        if k > 0 {
            plant.integrate((k - 1) as f64 * DT_S, DT_S, &cmd);
        }
        let t = k as f64 * DT_S;
        let _ = plant.measure(t);
        if k % per == 0 {
            let tr = plant.truth(t);
            let (x, j) = (tr.state.x, tr.state.joints);
            rows.push([
                t,
                x[0],
                x[1],
                x[2],
                x[3],
                x[4],
                x[5],
                j.ls[0],
                j.lc[0],
                j.lc[1],
                j.lc[2],
                j.lc[3],
                tr.tension[0],
                tr.tension[1],
                tr.tension[2],
                tr.tension[3],
            ]);
        }
    }
    rows
}

/// Rows as CSV (`time` and [`COLUMNS`], shortest round-trip numbers).
pub fn to_csv(rows: &[Row]) -> String {
    let mut s = String::from("time");
    for c in COLUMNS {
        s.push(',');
        s.push_str(c);
    }
    s.push('\n');
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    s
}
