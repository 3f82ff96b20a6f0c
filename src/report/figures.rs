//! The nine figures of the report, each an SVG and its caption, in the spirit of the
//! paper's §6 (Figs. 10–19), and the series they derive from the recording (progress
//! speed, zoom windows); the waypoints drawn are the controller's own.

use rcdpr_plant::{Cable, Mode};

use super::data::RunData;
use super::svg::{Band, Marker, Panel, Rule, Series, figure, finite_range, union};
use super::text::fmt_num;
use crate::columns::{Axis as A, Column as C, Joint, PoseAxis as P};
use rcdpr_core::metrics::moving_average;

/// Cable colours A..D (also used for their failed intervals).
const CABLE_COLOR: [&str; 4] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"];
/// Mode colours 1..7.
const MODE_COLOR: [&str; 7] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"];

/// The figures in page order (see [`super::FIGURE_TITLES`]): (svg, caption html) each.
pub(super) fn all(run: &RunData) -> [(String, String); 9] {
    [
        fig_path(run),
        fig_weights(run),
        fig_estimation(run),
        fig_speed(run),
        fig_cross_track(run),
        fig_joints(run, Joint::Slider, true),
        fig_joints(run, Joint::Winch, false),
        fig_tension(run),
        fig_indices(run),
    ]
}

impl RunData<'_> {
    /// A time panel with the run's time range and a rule at each failure onset.
    fn time_panel(&self, title: &str, ylabel: &str) -> Panel {
        let mut p = Panel::new(title, "time (s)", ylabel);
        p.xlim = Some(self.t_range);
        for (c, at) in &self.failures {
            p.rules.push(Rule { vertical: true, at: *at, color: "#333", label: format!("{} fails", c.letter()) });
        }
        p
    }

    fn failed_bands(&self, p: &mut Panel, only: Option<Cable>) {
        for (c, at) in &self.failures {
            if only.is_none_or(|o| o == *c) {
                let label = format!("cable {} failed", c.letter());
                p.bands.push(Band { x0: *at, x1: self.t_range.1, color: CABLE_COLOR[c.index()], label });
            }
        }
    }

    fn recovery_bands(&self, p: &mut Panel) {
        for (_, a, b) in &self.recovery {
            p.bands.push(Band { x0: *a, x1: *b, color: "#888", label: "recovery window".into() });
        }
    }

    fn completion_rule(&self, p: &mut Panel) {
        if let Some(tc) = self.completion {
            p.rules.push(Rule { vertical: true, at: tc, color: "#2ca02c", label: "path done".into() });
        }
    }
}

/// Centred difference `(s(t+h) − s(t−h)) / (2h)` on a sampled series, truncated at the ends.
fn centred_rate(t: &[f64], s: &[f64], h: f64) -> Vec<f64> {
    let n = t.len();
    let (mut lo, mut hi) = (0usize, 0usize);
    (0..n)
        .map(|i| {
            while lo < i && t[lo] < t[i] - h - 1e-9 {
                lo += 1;
            }
            hi = hi.max(i);
            while hi + 1 < n && t[hi + 1] <= t[i] + h + 1e-9 {
                hi += 1;
            }
            let dt = t[hi] - t[lo];
            if dt > 0.0 { (s[hi] - s[lo]) / dt } else { f64::NAN }
        })
        .collect()
}

fn scaled(x: &[f64], k: f64) -> Vec<f64> {
    x.iter().map(|v| v * k).collect()
}

fn fig_path(r: &RunData) -> (String, String) {
    let pathsec = &r.scenario.file.path;
    let wps = r.path.waypoints();
    let (x, y, ex, ey) =
        (r.col(C::TruePose(P::X)), r.col(C::TruePose(P::Y)), r.col(C::EstPose(P::X)), r.col(C::EstPose(P::Y)));
    let poly_x: Vec<f64> = pathsec.points.iter().map(|p| p[0]).collect();
    let poly_y: Vec<f64> = pathsec.points.iter().map(|p| p[1]).collect();
    let wp_x: Vec<f64> = wps.iter().map(|p| p[0]).collect();
    let wp_y: Vec<f64> = wps.iter().map(|p| p[1]).collect();
    let fail_pts: Vec<(Cable, [f64; 2])> =
        r.failures.iter().map(|(c, at)| (*c, [r.at(C::TruePose(P::X), *at), r.at(C::TruePose(P::Y), *at)])).collect();

    // `window`: the failed cable, the centre and half-width of a zoom.
    let build = |title: &str, window: Option<(Cable, [f64; 2], f64)>| {
        let mut p = Panel::new(title, "x (m)", "y (m)");
        p.equal_aspect = true;
        let keep = |xs: &[f64], ys: &[f64]| -> (Vec<f64>, Vec<f64>) {
            match window {
                None => (xs.to_vec(), ys.to_vec()),
                Some((_, c, h)) => clip_xy(xs, ys, c, 3.0 * h),
            }
        };
        let (px, py) = keep(&poly_x, &poly_y);
        p.series.push(Series::line("path", "#2ca02c", px, py).width(2.0));
        let (wx, wy) = keep(&wp_x, &wp_y);
        p.series.push(
            Series::line(&format!("waypoints ({} mm)", fmt_num(pathsec.spacing_m * 1e3)), "#1f77b4", wx, wy).dots(2.5),
        );
        let (tx, ty) = keep(x, y);
        p.series.push(Series::line("true", "#d62728", tx, ty).stride());
        let (sx, sy) = keep(ex, ey);
        p.series.push(Series::line("estimated", "#9467bd", sx, sy).stride().width(1.0).dash());
        for (c, q) in &fail_pts {
            p.markers.push(Marker { x: q[0], y: q[1], label: c.letter().to_string(), hollow: false });
        }
        if let Some((cable, c, h)) = window {
            for (_, t) in r.rejoin.iter().filter(|(l, _)| l.starts_with(cable.letter())) {
                let cable = cable.letter();
                let label = format!("{cable} rejoined");
                p.markers.push(Marker {
                    x: r.at(C::TruePose(P::X), *t),
                    y: r.at(C::TruePose(P::Y), *t),
                    label,
                    hollow: true,
                });
            }
            p.xlim = Some((c[0] - h, c[0] + h));
            p.ylim = Some((c[1] - h, c[1] + h));
        } else {
            p.markers.push(Marker { x: x[0], y: y[0], label: "start".into(), hollow: true });
        }
        p
    };
    // Main panel as tall as equal scales want, within limits.
    let xr = union(finite_range(poly_x.iter()), finite_range(x.iter()));
    let yr = union(finite_range(poly_y.iter()), finite_range(y.iter()));
    let aspect = match (xr, yr) {
        (Some(a), Some(b)) if a.1 > a.0 => (b.1 - b.0) / (a.1 - a.0),
        _ => 0.5,
    };
    let main_h = (1022.0 * aspect * 1.1 + 80.0).clamp(360.0, 720.0);
    let mut placed = vec![(build("whole path", None), [0.0, 0.0, 1100.0, main_h])];
    let n = fail_pts.len().min(4);
    for (k, (c, q)) in fail_pts.iter().take(n).enumerate() {
        let mut h = r.post_max[k].map_or(0.006, |m| (2.5 * m).clamp(0.004, 0.05));
        // Wide enough to show where this failure's recovery ended.
        for (_, t) in r.rejoin.iter().filter(|(l, _)| l.starts_with(c.letter())) {
            let d = (r.at(C::TruePose(P::X), *t) - q[0]).abs().max((r.at(C::TruePose(P::Y), *t) - q[1]).abs());
            h = h.max((1.4 * d).min(0.05));
        }
        let at = r.failures[k].1;
        let title = format!("near the failure of cable {} (t = {} s)", c.letter(), fmt_num(at));
        let w = 1100.0 / n as f64;
        placed.push((build(&title, Some((*c, *q, h))), [k as f64 * w, main_h, w, 360.0]));
    }
    let height = if n > 0 { main_h + 360.0 } else { main_h };
    let caption = format!(
        "The scenario polyline (green), its waypoints every {} mm of arc length (blue dots), the true \
         trajectory of the end-effector centre (red) and the estimated one (purple, dashed). Black dots mark \
         the true position at each failure onset, labelled with the failed cable; the lower panels zoom on \
         them, with a hollow dot where the recovery window ended. Equal scales on both axes. Cf. paper Fig. 10.",
        fmt_num(pathsec.spacing_m * 1e3)
    );
    (figure("f1", 1100.0, height, &placed), caption)
}

/// Keep the points of a trajectory inside the square `c ± h`, NaN where it leaves (a gap).
fn clip_xy(xs: &[f64], ys: &[f64], c: [f64; 2], h: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut ox, mut oy) = (Vec::new(), Vec::new());
    for (x, y) in xs.iter().zip(ys) {
        if (x - c[0]).abs() <= h && (y - c[1]).abs() <= h {
            ox.push(*x);
            oy.push(*y);
        } else if ox.last().is_some_and(|v: &f64| v.is_finite()) {
            ox.push(f64::NAN);
            oy.push(f64::NAN);
        }
    }
    (ox, oy)
}

fn fig_weights(r: &RunData) -> (String, String) {
    let mut p = r.time_panel("IMM mode probabilities", "weight");
    p.ylim = Some((0.0, 1.0));
    for (i, mode) in Mode::ALL.iter().enumerate() {
        let failed: Vec<String> = mode.failed().iter().map(|c| c.letter().to_string()).collect();
        let what = if failed.is_empty() { "none failed".to_string() } else { format!("{} failed", failed.join("+")) };
        let name = format!("w{} ({what})", mode.number());
        p.series.push(Series::line(&name, MODE_COLOR[i], r.t.to_vec(), r.col(C::Weight(*mode)).to_vec()));
    }
    let caption = "The IMM weight of each working mode (w1 = all four cables; w2..w5 = cable A..D failed; \
                   w6 = A+C, w7 = B+D failed). Vertical lines mark the failure onsets: the weight of the true \
                   mode should take over within a fraction of a second. Cf. paper Fig. 11.";
    (figure("f2", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

fn fig_estimation(r: &RunData) -> (String, String) {
    let (x, y, ex, ey) =
        (r.col(C::TruePose(P::X)), r.col(C::TruePose(P::Y)), r.col(C::EstPose(P::X)), r.col(C::EstPose(P::Y)));
    let pos: Vec<f64> = (0..r.t.len()).map(|i| 1e3 * (ex[i] - x[i]).hypot(ey[i] - y[i])).collect();
    let (phi, ephi) = (r.col(C::TruePose(P::Phi)), r.col(C::EstPose(P::Phi)));
    let ang: Vec<f64> =
        (0..r.t.len()).map(|i| 1e3 * (ephi[i] - phi[i]).sin().atan2((ephi[i] - phi[i]).cos()).abs()).collect();
    let mut a = r.time_panel("position", "|est − true| (mm)");
    a.series.push(Series::line("position error", "#d62728", r.t.to_vec(), pos));
    if let Some(rms) = r.estimation_rms {
        a.rules.push(Rule {
            vertical: false,
            at: rms * 1e3,
            color: "#000",
            label: format!("RMS {} mm", fmt_num(rms * 1e3)),
        });
    }
    let mut b = r.time_panel("orientation", "|φ_est − φ| (mrad)");
    b.series.push(Series::line("orientation error", "#1f77b4", r.t.to_vec(), ang));
    let caption = "Distance between the estimated (IMM-mixed) and the true end-effector position (top; the \
                   horizontal line is estimation_rms_m), and the absolute orientation error (bottom). \
                   Cf. paper Fig. 12.";
    (figure("f3", 1100.0, 520.0, &[(a, [0.0, 0.0, 1100.0, 260.0]), (b, [0.0, 260.0, 1100.0, 260.0])]), caption.into())
}

fn fig_speed(r: &RunData) -> (String, String) {
    let progress = scaled(&centred_rate(r.t, r.col(C::PathS), 0.5), 1e3);
    let (vx, vy) = (r.col(C::TrueVelocity(A::X)), r.col(C::TrueVelocity(A::Y)));
    let vabs: Vec<f64> = vx.iter().zip(vy).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let dt = (r.t_range.1 - r.t_range.0) / (r.t.len() - 1) as f64;
    let (mx, my) = (moving_average(vx, dt, 1.0), moving_average(vy, dt, 1.0));
    let vmean: Vec<f64> = mx.iter().zip(&my).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let (dx, dy) = (r.col(C::VDes(A::X)), r.col(C::VDes(A::Y)));
    let vdes: Vec<f64> = dx.iter().zip(dy).map(|(a, b)| 1e3 * a.hypot(*b)).collect();
    let mut p = r.time_panel("speed", "speed (mm/s)");
    r.recovery_bands(&mut p);
    r.completion_rule(&mut p);
    p.series.push(Series::line("|true velocity|", "#d9d9d9", r.t.to_vec(), vabs).width(1.0).no_range());
    p.series.push(Series::line("|1 s mean of true velocity|", "#777777", r.t.to_vec(), vmean).width(1.2).robust());
    p.series.push(Series::line("progress speed ds/dt (1 s centred)", "#1f77b4", r.t.to_vec(), progress).robust());
    p.series.push(Series::line("|v_des|", "#ff7f0e", r.t.to_vec(), vdes).dash());
    let vref = r.scenario.file.path.speed_mps * 1e3;
    p.rules.push(Rule { vertical: false, at: vref, color: "#000", label: format!("v_ref {} mm/s", fmt_num(vref)) });
    let caption = "The commanded speed |v_des| (orange, dashed), the progress speed along the path — \
                   (s(t+0.5 s) − s(t−0.5 s)) / 1 s of the arc length s of the nearest path point (blue) — and \
                   the magnitude of the true end-effector velocity, raw (light grey, clipped to the axes: with \
                   Table 1 noise it is dominated by vibration) and of its centred 1 s mean (grey). Shaded: \
                   recovery windows. Cf. paper Fig. 13.";
    (figure("f4", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

fn fig_cross_track(r: &RunData) -> (String, String) {
    let ct = r.col(C::CrossTrack);
    let n = r.t.len();
    let dt = (r.t_range.1 - r.t_range.0) / (n - 1) as f64;
    let smooth = moving_average(ct, dt, 1.0);
    let mut p = r.time_panel("cross-track error", "error (mm)");
    r.recovery_bands(&mut p);
    r.completion_rule(&mut p);
    p.series.push(Series::line("raw", "#f4a6a6", r.t.to_vec(), scaled(ct, 1e3)).width(1.0));
    p.series.push(Series::line("1 s centred mean", "#b22222", r.t.to_vec(), scaled(&smooth, 1e3)));
    let th = r.scenario.file.metrics.recovery_threshold_m * 1e3;
    p.rules.push(Rule {
        vertical: false,
        at: th,
        color: "#000",
        label: format!("recovery threshold {} mm", fmt_num(th)),
    });
    let caption = "Distance of the true end-effector position from the path polyline, raw (light) and \
                   smoothed by a centred 1 s mean (dark). Shaded: the recovery windows of metrics.json, from \
                   each onset until the smoothed error has stayed below the threshold for 1 s (to the end of \
                   the run if it never does). Cf. paper Fig. 14.";
    (figure("f5", 1100.0, 340.0, &[(p, [0.0, 0.0, 1100.0, 340.0])]), caption.into())
}

/// Sliders (`ls`, with measurements) or winches (`lc`): one panel per cable.
fn fig_joints(r: &RunData, joint: Joint, measured: bool) -> (String, String) {
    let q = joint.symbol();
    let mut placed = Vec::new();
    for c in Cable::ALL {
        let l = c.letter();
        let what = if joint == Joint::Slider { "slider" } else { "winch payout" };
        let mut p = r.time_panel(&format!("{what} {l}"), &format!("{q},{l} (m)"));
        p.rules.retain(|x| x.label.starts_with(l));
        r.failed_bands(&mut p, Some(c));
        if measured {
            p.series.push(
                Series::line("measured", "#f5b971", r.t.to_vec(), r.col(C::MeasJoint(joint, c)).to_vec()).width(1.0),
            );
        }
        p.series.push(Series::line(
            "true",
            CABLE_COLOR[c.index()],
            r.t.to_vec(),
            r.col(C::TrueJoint(joint, c)).to_vec(),
        ));
        p.series.push(
            Series::line("commanded", "#000", r.t.to_vec(), r.col(C::CmdJoint(joint, c)).to_vec()).width(1.0).dash(),
        );
        let i = c.index();
        placed.push((p, [(i % 2) as f64 * 550.0, (i / 2) as f64 * 270.0, 550.0, 270.0]));
    }
    let caption = if joint == Joint::Slider {
        "Slider positions l_s (m along each rail): commanded (the mixed LQR input, black dashed), true \
         (colour) and measured (light orange, 0.1 mm noise). Shaded: the cable has failed — its slider keeps \
         moving with the mixed input but no longer acts on the end-effector. Cf. paper Figs. 15 and 16."
    } else {
        "Winch positions (cable payouts l_c, m): commanded (black dashed) and true (colour). Shaded: the cable \
         has failed. Cf. paper Fig. 17."
    };
    (figure(if joint == Joint::Slider { "f6" } else { "f7" }, 1100.0, 540.0, &placed), caption.into())
}

fn fig_tension(r: &RunData) -> (String, String) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in Cable::ALL {
        for v in r.col(C::Tension(c)).iter().filter(|v| v.is_finite()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    let mut placed = Vec::new();
    for c in Cable::ALL {
        let l = c.letter();
        let mut p = r.time_panel(&format!("cable {l}"), "tension (N)");
        p.rules.retain(|x| x.label.starts_with(l));
        if lo.is_finite() {
            let pad = 0.05 * (hi - lo).max(1e-6);
            p.ylim = Some((lo.min(0.0) - pad, hi + pad));
        }
        r.failed_bands(&mut p, Some(c));
        if let Some(m) = r.min_tension {
            p.rules.push(Rule {
                vertical: false,
                at: m,
                color: "#555",
                label: format!("least healthy {} N", fmt_num(m)),
            });
        }
        p.series.push(Series::line(
            "true tension",
            CABLE_COLOR[c.index()],
            r.t.to_vec(),
            r.col(C::Tension(c)).to_vec(),
        ));
        let i = c.index();
        placed.push((p, [(i % 2) as f64 * 550.0, (i / 2) as f64 * 270.0, 550.0, 270.0]));
    }
    let caption = "True cable tensions, one panel per cable on a common scale. Shaded: the cable's failed \
                   interval (from its onset to the end). The horizontal line is min_tension_healthy_n, the \
                   least tension of a healthy cable outside recovery windows. Cf. paper Fig. 18.";
    (figure("f8", 1100.0, 540.0, &placed), caption.into())
}

fn fig_indices(r: &RunData) -> (String, String) {
    let mut a = r.time_panel("wrench quality κ (eq. 18)", "κ");
    a.series.push(Series::line("κ", "#1f77b4", r.t.to_vec(), r.col(C::Kappa).to_vec()));
    let mut b = r.time_panel("manipulability λ = σ_min/σ_max (eq. 17)", "λ");
    b.series.push(Series::line("λ", "#ff7f0e", r.t.to_vec(), r.col(C::Lambda).to_vec()));
    let caption = "Wrench quality κ and manipulability λ of the most probable mode's planned configuration \
                   (the slider redundancy resolution maximises both, eq. 20). Cf. paper Fig. 19.";
    (figure("f9", 1100.0, 520.0, &[(a, [0.0, 0.0, 1100.0, 260.0]), (b, [0.0, 260.0, 1100.0, 260.0])]), caption.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_speed_of_a_uniform_motion() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let s: Vec<f64> = t.iter().map(|t| 0.005 * t).collect();
        for v in centred_rate(&t, &s, 0.5) {
            assert!((v - 0.005).abs() < 1e-12, "{v}");
        }
    }
}
