//! Writes `tests/reference/dare_systems.json`: the linear systems the DARE reference covers
//! (textbook cases and the discretised linearised robot in each motion model at the
//! default LQR period and weights). `tests/reference/gen_dare_reference.py` reads it and
//! writes `dare_reference.json` with scipy's solution of each.
//!
//! `cargo run -p rcdpr-controller --example dump_lqr_systems`

#[path = "../tests/common/operating_points.rs"]
mod operating_points;

use rcdpr_controller::ControllerConfig;
use rcdpr_plant::{Mode, Robot};
use serde_json::json;

fn main() {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    let mut systems = operating_points::textbook_systems();
    for n in operating_points::REFERENCE_MODES {
        let mode = Mode::new(n).expect("mode number");
        let w = cfg.weights.get(mode.motion_model());
        systems.push(operating_points::robot_system(&robot, mode, w, cfg.lqr_period_s));
    }
    // One system per line: diffs stay readable, numbers round-trip exactly (shortest repr).
    let lines: Vec<String> =
        systems.iter().map(|s| json!({"name": s.name, "a": s.a, "b": s.b, "q": s.q, "r": s.r}).to_string()).collect();
    let text = format!("{{\"systems\": [\n{}\n]}}\n", lines.join(",\n"));
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference/dare_systems.json");
    std::fs::write(path, text).expect("write dare_systems.json");
    println!("wrote {} systems to {path}", systems.len());
}
