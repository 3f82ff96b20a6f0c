//! The variable names of the test FMU (`tests/fmus/springs.c`), which follows our plant
//! FMU's naming: per cable `_A`..`_D`, per pose coordinate `_x`/`_y`/`_phi` — inputs
//! `q_ls_*`, `q_lc_*`, `health_in_*`; outputs `pose_*`, `vel_*`, `ls_*`, `lc_*`,
//! `slider_vel_*`, `tension_*`, `stiffness_*`, `health_*`, `meas_pose_*`, `meas_ls_*`,
//! `meas_lc_*`.

use rcdpr_fmi_host::VariableNames;

const CABLES: [&str; 4] = ["A", "B", "C", "D"];
const POSE: [&str; 3] = ["x", "y", "phi"];

fn cables(base: &str) -> [String; 4] {
    CABLES.map(|c| format!("{base}_{c}"))
}

fn pose(base: &str) -> [String; 3] {
    POSE.map(|c| format!("{base}_{c}"))
}

/// Sliders then cable lengths: `[{ls}_A..D, {lc}_A..D]`.
fn joints(ls: &str, lc: &str) -> [String; 8] {
    let (s, c) = (cables(ls), cables(lc));
    std::array::from_fn(|i| if i < 4 { s[i].clone() } else { c[i - 4].clone() })
}

/// The names of every signal.
pub fn names() -> VariableNames {
    VariableNames {
        q: joints("q_ls", "q_lc"),
        health: cables("health_in"),
        pose: pose("pose"),
        velocity: pose("vel"),
        joints: joints("ls", "lc"),
        slider_vel: cables("slider_vel"),
        tension: cables("tension"),
        stiffness: cables("stiffness"),
        health_out: cables("health"),
        meas_pose: pose("meas_pose"),
        meas_joints: joints("meas_ls", "meas_lc"),
    }
}
