//! Slider redundancy resolution (§5.2.2, eq. 20).
//!
//! **Pareto choice.** §5.2.1 selects "the pareto-optimal solution maximizing both" κ and
//! λ. We scalarise with the product `κ·λ`: every maximiser of the product is Pareto
//! optimal (a point that improved one index without worsening the other would have a
//! larger product), it is zero wherever the pose is wrench-infeasible (κ = 0) or singular
//! (λ = 0), and it needs no weights.
//!
//! **Search.** `κ` is piecewise smooth with jumps (null vectors enter and leave the
//! one-signed set), so we use a derivative-free compass search over the mode's sliders,
//! each on `[0, l_b]`: try `±h` on each slider, move on improvement, halve `h` when no
//! move improves, stop at `h < h_min` or the evaluation budget. It is warm-started from
//! the current `l_s,0`, so the optimum it tracks moves continuously along the path. If
//! the start has `κ·λ = 0` (no gradient information on the plateau), a coarse grid over
//! the sliders picks the start first.
//!
//! **Thresholding, eq. (20).** `l_s,0 ← l_s,0 + clamp(l*_s − l_s,0, ±v_s,max Δt)`, slider
//! by slider (eq. 20 as printed has `min` and `max` swapped; this is its intent).
//!
//! **Two cables** ([`two_cable_sliders`]): equilibrium needs the two cables collinear and
//! the attachment diagonal on their line; the sliders place the anchor line through the
//! target, keeping its slope as close as possible to the current one (a parallel shift of
//! both anchors when that keeps the sliders in range).

use rcdpr_plant::{Cable, CableSet, Geometry, N_CABLES};
use serde::{Deserialize, Serialize};

use crate::indices::{Indices, indices};

/// Compass-search settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SliderSearchConfig {
    /// Initial step `h`, m.
    pub initial_step_m: f64,
    /// Final step `h_min`, m (0.1 mm: well below one tick of slider travel).
    pub min_step_m: f64,
    /// Objective evaluations at most per search (each ≈ 0.1 µs of inverse kinematics).
    pub max_evaluations: usize,
    /// Grid levels per slider for the plateau fallback (and a cold start).
    pub grid_levels: usize,
}

impl Default for SliderSearchConfig {
    /// Ours: a 2 cm first step (≈ 8 ticks of 4-cable slider travel), 0.1 mm resolution,
    /// 800 evaluations, a 5-level grid (625 points for four sliders).
    fn default() -> Self {
        Self { initial_step_m: 0.02, min_step_m: 1e-4, max_evaluations: 800, grid_levels: 5 }
    }
}

impl SliderSearchConfig {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<rcdpr_plant::ParamError>) {
        use rcdpr_plant::ParamError;
        ParamError::positive(errs, prefix, "initial_step_m", self.initial_step_m);
        ParamError::positive(errs, prefix, "min_step_m", self.min_step_m);
        if self.min_step_m > self.initial_step_m {
            errs.push(ParamError::new(
                format!("{prefix}.min_step_m"),
                self.min_step_m,
                format!("at most initial_step_m = {}", self.initial_step_m),
            ));
        }
        ParamError::in_range(errs, prefix, "max_evaluations", self.max_evaluations as f64, 10.0, 1e6);
        ParamError::in_range(errs, prefix, "grid_levels", self.grid_levels as f64, 2.0, 20.0);
    }
}

/// Result of a slider search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliderOptimum {
    /// Optimal sliders `l*_s` (sliders outside the cable set unchanged).
    pub ls: [f64; N_CABLES],
    /// Indices there.
    pub indices: Indices,
    /// Objective `κ·λ` there.
    pub objective: f64,
    /// Objective evaluations used.
    pub evaluations: usize,
}

/// The objective `κ·λ` of the Pareto choice.
pub fn slider_objective(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES], cables: CableSet) -> (f64, Indices) {
    let ix = indices(g, pose, ls, cables);
    (ix.kappa * ix.lambda, ix)
}

/// Maximise `κ·λ` over the sliders of `cables` at `pose`, starting from `ls_start`.
pub fn optimal_sliders(
    g: &Geometry,
    pose: &[f64; 3],
    ls_start: &[f64; N_CABLES],
    cables: CableSet,
    cfg: &SliderSearchConfig,
) -> SliderOptimum {
    let lb = g.rail_span_m;
    let idx: Vec<usize> = cables.iter().map(Cable::index).collect();
    let mut x = ls_start.map(|v| v.clamp(0.0, lb));
    let mut evals = 1;
    let (mut f, mut ix) = slider_objective(g, pose, &x, cables);
    if f <= 0.0 {
        let (gx, gf, gix, ge) = grid_start(g, pose, &x, cables, &idx, cfg.grid_levels.max(2));
        evals += ge;
        if gf > f {
            (x, f, ix) = (gx, gf, gix);
        }
    }
    let mut h = cfg.initial_step_m;
    while h >= cfg.min_step_m && evals < cfg.max_evaluations {
        let mut moved = false;
        for &i in &idx {
            for sign in [1.0, -1.0] {
                let mut y = x;
                y[i] = (x[i] + sign * h).clamp(0.0, lb);
                if y[i] == x[i] {
                    continue;
                }
                let (fy, iy) = slider_objective(g, pose, &y, cables);
                evals += 1;
                if fy > f {
                    (x, f, ix) = (y, fy, iy);
                    moved = true;
                    break;
                }
            }
        }
        if !moved {
            h *= 0.5;
        }
    }
    SliderOptimum { ls: x, indices: ix, objective: f, evaluations: evals }
}

/// A cold search (no warm start): the best point of a `grid_levels`-per-slider grid, then
/// the compass search from it.
pub fn optimal_sliders_cold(
    g: &Geometry,
    pose: &[f64; 3],
    cables: CableSet,
    cfg: &SliderSearchConfig,
) -> SliderOptimum {
    let idx: Vec<usize> = cables.iter().map(Cable::index).collect();
    let base = [0.5 * g.rail_span_m; N_CABLES];
    let (x, _, _, ge) = grid_start(g, pose, &base, cables, &idx, cfg.grid_levels.max(2));
    let mut opt = optimal_sliders(g, pose, &x, cables, cfg);
    opt.evaluations += ge;
    opt
}

fn grid_start(
    g: &Geometry,
    pose: &[f64; 3],
    base: &[f64; N_CABLES],
    cables: CableSet,
    idx: &[usize],
    levels: usize,
) -> ([f64; N_CABLES], f64, Indices, usize) {
    let lb = g.rail_span_m;
    let total = levels.pow(idx.len() as u32);
    let mut best = (*base, f64::NEG_INFINITY, Indices { kappa: 0.0, lambda: 0.0 });
    for code in 0..total {
        let mut y = *base;
        let mut c = code;
        for &i in idx {
            // Cell centres: (k + ½) l_b / levels, away from the rail ends.
            y[i] = (((c % levels) as f64) + 0.5) * lb / levels as f64;
            c /= levels;
        }
        let (f, ix) = slider_objective(g, pose, &y, cables);
        if f > best.1 {
            best = (y, f, ix);
        }
    }
    (best.0, best.1, best.2, total)
}

/// Eq. (20): move each slider of `cables` from `ls0` toward `ls_star` by at most
/// `max_step_m` (= `v_s,max Δt_ff`); sliders outside the set keep their value.
pub fn threshold_sliders(
    ls0: &[f64; N_CABLES],
    ls_star: &[f64; N_CABLES],
    max_step_m: f64,
    cables: CableSet,
) -> [f64; N_CABLES] {
    core::array::from_fn(|i| {
        if cables.contains_index(i) { ls0[i] + (ls_star[i] - ls0[i]).clamp(-max_step_m, max_step_m) } else { ls0[i] }
    })
}

/// The two-cable pair of a mode: `(B, D)` for mode 6 (A and C failed), `(A, C)` for
/// mode 7, ordered (right/left) or (bottom/top); `None` for a set that is not an
/// opposite pair.
pub fn opposite_pair(cables: CableSet) -> Option<(Cable, Cable)> {
    if cables == CableSet::EMPTY.with(Cable::B).with(Cable::D) {
        Some((Cable::B, Cable::D))
    } else if cables == CableSet::EMPTY.with(Cable::A).with(Cable::C) {
        Some((Cable::A, Cable::C))
    } else {
        None
    }
}

/// World position of a rail coordinate along its line, as `(along-frame coordinate)`:
/// for the vertical rails B, D the anchor's `y`, for the horizontal rails A, C its `x`.
fn anchor_coordinate(g: &Geometry, c: Cable, ls: f64) -> f64 {
    let a = g.anchor(c.index(), ls);
    match c {
        Cable::A | Cable::C => a[0],
        Cable::B | Cable::D => a[1],
    }
}

/// Inverse of [`anchor_coordinate`].
fn slider_of_coordinate(g: &Geometry, c: Cable, coord: f64) -> f64 {
    let (l, o) = (g.frame_side_m, g.offset());
    match c {
        Cable::A => coord - o,
        Cable::B => coord - o,
        Cable::C => l - o - coord,
        Cable::D => l - o - coord,
    }
}

/// Two-cable geometry of a slider setting: the anchor line and the end-effector
/// orientation that puts the attachment diagonal on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoCableLine {
    /// A point of the anchor line (the first cable's anchor).
    pub origin: [f64; 2],
    /// Unit direction from the second cable's anchor to the first's.
    pub direction: [f64; 2],
    /// Orientation `φ` with the attachment diagonal along `direction`.
    pub phi: f64,
}

/// The anchor line of the pair in `cables` at sliders `ls`, and the orientation that
/// aligns the attachment diagonal with it (the value closest to `phi_near` modulo 2π).
pub fn two_cable_line(g: &Geometry, ls: &[f64; N_CABLES], cables: CableSet, phi_near: f64) -> Option<TwoCableLine> {
    let (c1, c2) = opposite_pair(cables)?;
    let a1 = g.anchor(c1.index(), ls[c1.index()]);
    let a2 = g.anchor(c2.index(), ls[c2.index()]);
    let d = [a1[0] - a2[0], a1[1] - a2[1]];
    let n = d[0].hypot(d[1]);
    let direction = [d[0] / n, d[1] / n];
    // Attachment diagonal from cable 2's corner to cable 1's, in the body frame.
    let (r1, r2) = (g.attachment(c1.index()), g.attachment(c2.index()));
    let diag = (r1[1] - r2[1]).atan2(r1[0] - r2[0]);
    let theta = direction[1].atan2(direction[0]);
    let mut phi = theta - diag;
    let two_pi = 2.0 * core::f64::consts::PI;
    phi += two_pi * ((phi_near - phi) / two_pi).round();
    Some(TwoCableLine { origin: a1, direction, phi })
}

/// Sliders of the opposite pair in `cables` that put the anchor line through `p`, with
/// the slope closest to that of the current sliders `ls` such that both sliders stay in
/// `[0, l_b]` (a parallel shift when possible). Other sliders keep their value. `None`
/// if no line through `p` reaches both rails.
pub fn two_cable_sliders(g: &Geometry, p: [f64; 2], ls: &[f64; N_CABLES], cables: CableSet) -> Option<[f64; N_CABLES]> {
    let (c1, c2) = opposite_pair(cables)?;
    let (l, o, lb) = (g.frame_side_m, g.offset(), g.rail_span_m);
    // Work in coordinates where the rails are "vertical": (s, t) with s across the rails
    // (cable 1's rail at s = L, cable 2's at s = 0) and t along them.
    let (ps, pt) = match c1 {
        Cable::B => (p[0], p[1]),
        _ => (p[1], p[0]), // A (bottom, "s = 0") and C (top): swap; c1 = A is at s = 0.
    };
    // Current slope dt/ds between the anchors (cable at s = L minus cable at s = 0).
    let t1 = anchor_coordinate(g, c1, ls[c1.index()]);
    let t2 = anchor_coordinate(g, c2, ls[c2.index()]);
    // For (B, D): c1 = B at s = L, c2 = D at s = 0. For (A, C): c1 = A at s = 0, c2 = C at s = L.
    let (t_at_l, t_at_0) = if c1 == Cable::B { (t1, t2) } else { (t2, t1) };
    let slope_now = (t_at_l - t_at_0) / l;
    // Line t(s) = pt + slope (s − ps); both ends in [o, L − o].
    let (lo_t, hi_t) = (o, l - o);
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for s in [0.0, l] {
        let ds = s - ps;
        if ds.abs() < 1e-12 {
            if !(lo_t..=hi_t).contains(&pt) {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo_t - pt) / ds, (hi_t - pt) / ds);
        lo = lo.max(a.min(b));
        hi = hi.min(a.max(b));
    }
    if lo > hi {
        return None;
    }
    let slope = slope_now.clamp(lo, hi);
    let t_l = (pt + slope * (l - ps)).clamp(lo_t, hi_t);
    let t_0 = (pt - slope * ps).clamp(lo_t, hi_t);
    let (t_c1, t_c2) = if c1 == Cable::B { (t_l, t_0) } else { (t_0, t_l) };
    let mut out = *ls;
    out[c1.index()] = slider_of_coordinate(g, c1, t_c1).clamp(0.0, lb);
    out[c2.index()] = slider_of_coordinate(g, c2, t_c2).clamp(0.0, lb);
    Some(out)
}
