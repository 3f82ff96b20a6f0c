//! What a run prints on the terminal: a progress bar while it runs, and at the end of
//! `simulate`, `launch` and `rcdpr recorder` the headline numbers of `metrics.json`, one
//! line each.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The headline numbers of a run, one line each.
pub fn print_summary(m: &crate::record::Metrics) {
    let j = &m.judgement;
    println!(
        "{}: {:.1} s simulated in {:.2} s wall ({:.0}x real time), seed {}, noise {}",
        m.scenario, m.sim_time_s, m.wall_time_s, m.realtime_factor, m.seed, m.noise_scale
    );
    for f in &j.failures {
        if !f.at_s.is_finite() {
            println!("  cable {}: never failed (the run did not reach its at_path_m)", f.cable);
            continue;
        }
        let opt = |v: Option<f64>, unit: &str, scale: f64| {
            v.map_or("never".to_string(), |v| format!("{:.3} {unit}", v * scale))
        };
        println!(
            "  cable {} at {:.1} s: detected after {}, recovered in {}, rejoined {} along the path, max cross-track {:.2} mm in 5 s",
            f.cable,
            f.at_s,
            opt(f.detection_delay_s, "s", 1.0),
            opt(f.recovery_time_s, "s", 1.0),
            opt(f.rejoin_offset_m, "mm", 1e3),
            f.post_failure_max_cross_track_m * 1e3
        );
    }
    println!(
        "  cross-track rms {:.3} mm, max {:.3} mm (smoothed {:.3} mm); speed error rms {:.3} mm/s; min healthy tension {:.3} N",
        j.cross_track_rms_m * 1e3,
        j.cross_track_max_m * 1e3,
        j.cross_track_smoothed_max_m * 1e3,
        j.speed_rms_error_mps * 1e3,
        j.min_tension_healthy_n
    );
    println!(
        "  wrong mode {:.2} %, estimation rms {:.3} mm, path completed: {}{}",
        j.wrong_mode_fraction * 100.0,
        j.estimation_rms_m * 1e3,
        j.path_completed,
        j.completion_time_s.map_or(String::new(), |t| format!(" at {t:.1} s"))
    );
}

/// A progress bar on a terminal, hidden otherwise.
pub fn progress(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} s sim ({elapsed}, eta {eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}
