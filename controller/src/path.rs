//! Path following (§5.1): the scenario polyline resampled into waypoints at constant arc
//! length (eq. 16), arc-length utilities for metrics, and the constant-velocity carrot
//! follower of Fig. 7.
//!
//! **Two projections on the polyline.** [`Path::project`] measures along each segment's
//! unit direction; [`Path::nearest_arc_from`] by the fraction along the segment, with a
//! pruned search: it is the run's judgement's and `timeseries.csv`'s (`cross_track_m`,
//! `path_s_m`), whose bytes the golden test pins. They find the same nearest point up to
//! rounding, not bit for bit (on the paper run's recorded positions they differ in the last
//! bit of `s` or the distance in about 4 % of rows, by at most 1.2e-16 m), so the metrics'
//! arithmetic is kept as it is.
//!
//! **Carrot follower, as written in §5.1.** The follower holds the remaining waypoints
//! `W_1, W_2, …`; the segment tracked is `W_1 → W_2` and the robot always moves toward
//! `W_2`. With `o_W = W_1 − O` (from the robot origin `O` to `W_1`), `p̂` the unit segment
//! direction and `‖p‖ ∈ [0, l_W]` the projection of `O − W_1` on `p̂` capped to the
//! segment, the cross-track error vector is `e = o_W + ‖p‖ p̂` (from the robot to the
//! nearest segment point), the desired direction `v_d = e + v_ref p̂` and the velocity
//! `v = v_ref v̂_d`. `W_1` is dropped only when the robot is within the reach threshold
//! of `W_2`, so after a disturbance the robot returns to the path where it left it.
//!
//! `e` is a length and `v_ref p̂` a velocity: the paper adds them as they are, i.e. with an
//! implicit gain of 1 s⁻¹. We expose that gain ([`CarrotFollower::guidance`]'s
//! `cross_track_gain_per_s`); 1 s⁻¹ is the paper's formula.
//!
//! Eq. (19), the κ-limited speed `v_max √κ v̂_d`, applies only far from the path
//! (`|e| >` the far threshold): [`Guidance::velocity`].
//!
//! **Rejoin hold (ours, [`RejoinConfig`]).** With `v_d = e + v_ref p̂` a robot coming back
//! from far away keeps moving along the path as it closes in, and the carrot moves on at
//! `v_ref` the moment it is within the far threshold, still settling, so it rejoins the
//! path centimetres from where it left it (`TUNING.md`). With the hold, once the robot
//! has been beyond the far threshold the carrot heads for the return point itself
//! (`v_d = k_e e`, eq. (19)'s speed, the step ending there) and stays there until the
//! estimate has been within `radius_m` of the path at every update for `settle_s` (at
//! most `max_hold_s` after it came back within the far threshold); no waypoint is dropped
//! meanwhile. Only then does the carrot move on along the path.

use rcdpr_plant::ParamError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a polyline cannot be made into a [`Path`].
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PathError {
    /// Fewer than two distinct points.
    #[error("a path needs at least two distinct points, got {distinct}")]
    TooFewPoints {
        /// Number of distinct consecutive points.
        distinct: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("path point {index} is not finite")]
    NonFinite {
        /// Index of the offending point in the input.
        index: usize,
    },
    /// The waypoint spacing is not a finite positive length.
    #[error("waypoint spacing {spacing_m} m: expected a finite number > 0")]
    BadSpacing {
        /// The spacing given.
        spacing_m: f64,
    },
}

/// A polyline path with its constant-arc-length waypoints (eq. 16).
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// Polyline vertices (consecutive duplicates removed).
    vertices: Vec<[f64; 2]>,
    /// Arc length at each vertex.
    vertex_s: Vec<f64>,
    /// Waypoints `W_s` at arc lengths `0, Δs, 2Δs, …` and the end.
    waypoints: Vec<[f64; 2]>,
    /// Arc length of each waypoint.
    waypoint_s: Vec<f64>,
    spacing_m: f64,
    /// Each segment's midpoint and half length: every point of segment `i` lies within
    /// `segment_half[i]` of `segment_mid[i]`, which bounds its distance from below (see
    /// [`Path::nearest_arc_from`]).
    segment_mid: Vec<[f64; 2]>,
    segment_half: Vec<f64>,
}

/// Remainders shorter than this (m) are merged into the last waypoint.
const MERGE_M: f64 = 1e-9;

impl Path {
    /// Resample `points` into waypoints spaced `spacing_m` apart in arc length (eq. 16); the
    /// last waypoint is the polyline's end (its interval is the remainder, in
    /// `(1e-9 m, spacing_m]`). Waypoints on one straight piece are exactly `spacing_m` apart;
    /// across a vertex the chord is shorter than the arc.
    pub fn from_polyline(points: &[[f64; 2]], spacing_m: f64) -> Result<Path, PathError> {
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(PathError::BadSpacing { spacing_m });
        }
        let mut vertices: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for (index, p) in points.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(PathError::NonFinite { index });
            }
            if vertices.last().is_none_or(|q| dist(*q, *p) > 0.0) {
                vertices.push(*p);
            }
        }
        if vertices.len() < 2 {
            return Err(PathError::TooFewPoints { distinct: vertices.len() });
        }
        let mut vertex_s = vec![0.0; vertices.len()];
        for i in 1..vertices.len() {
            vertex_s[i] = vertex_s[i - 1] + dist(vertices[i - 1], vertices[i]);
        }
        let total = vertex_s[vertices.len() - 1];
        let segment_mid = vertices.windows(2).map(|w| [0.5 * (w[0][0] + w[1][0]), 0.5 * (w[0][1] + w[1][1])]).collect();
        let segment_half = vertex_s.windows(2).map(|c| 0.5 * (c[1] - c[0])).collect();
        let mut path = Path {
            vertices,
            vertex_s,
            waypoints: Vec::new(),
            waypoint_s: Vec::new(),
            spacing_m,
            segment_mid,
            segment_half,
        };
        let mut k = 0usize;
        loop {
            let s = k as f64 * spacing_m;
            if s >= total - MERGE_M {
                break;
            }
            path.waypoints.push(path.point_at(s));
            path.waypoint_s.push(s);
            k += 1;
        }
        path.waypoints.push(*path.vertices.last().expect("two vertices"));
        path.waypoint_s.push(total);
        Ok(path)
    }

    /// The waypoints `W_s` (eq. 16), first at the start, last at the end.
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints
    }

    /// Arc length of each waypoint, m.
    pub fn waypoint_arc_lengths(&self) -> &[f64] {
        &self.waypoint_s
    }

    /// The polyline vertices (consecutive duplicates removed).
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// Waypoint spacing `Δs`, m.
    pub fn spacing_m(&self) -> f64 {
        self.spacing_m
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        *self.vertex_s.last().expect("two vertices")
    }

    /// First point of the path.
    pub fn start(&self) -> [f64; 2] {
        self.vertices[0]
    }

    /// Last point of the path.
    pub fn end(&self) -> [f64; 2] {
        *self.vertices.last().expect("two vertices")
    }

    /// The point at arc length `s` (clamped to `[0, length]`).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let s = s.clamp(0.0, self.length());
        // Last vertex index whose arc length is ≤ s, capped so that i + 1 exists.
        let i = self.vertex_s.partition_point(|&v| v <= s).saturating_sub(1).min(self.vertices.len() - 2);
        let (a, b) = (self.vertices[i], self.vertices[i + 1]);
        let l = self.vertex_s[i + 1] - self.vertex_s[i];
        let t = ((s - self.vertex_s[i]) / l).clamp(0.0, 1.0);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Nearest point of the whole polyline to `p`: `(arc_length_s, distance, nearest_point)`.
    /// On ties the smallest arc length wins.
    pub fn project(&self, p: [f64; 2]) -> (f64, f64, [f64; 2]) {
        let mut best = (0.0, f64::INFINITY, self.vertices[0]);
        for i in 0..self.vertices.len() - 1 {
            let (a, b) = (self.vertices[i], self.vertices[i + 1]);
            let proj = project_on_segment(a, b, p);
            let d = dist(proj.nearest, p);
            if d < best.1 {
                best = (self.vertex_s[i] + proj.along, d, proj.nearest);
            }
        }
        best
    }

    /// Distance from `p` to the polyline, m.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.project(p).1
    }

    /// Arc length at each vertex, m.
    pub fn vertex_arc_lengths(&self) -> &[f64] {
        &self.vertex_s
    }

    /// Nearest point of the polyline to `p` as the run's judgement measures it:
    /// `(arc length s, distance)`; see [`Path::nearest_arc_from`].
    pub fn nearest_arc(&self, p: [f64; 2]) -> (f64, f64) {
        let (s, d, _) = self.nearest_arc_from(p, 0);
        (s, d)
    }

    /// [`Path::nearest_arc`], starting the search at segment `hint` (e.g. the previous
    /// tick's, the third value returned), which makes it cheap without changing the
    /// answer. The answer is that of scanning every segment in order and keeping the first
    /// strictly nearer one, each segment `a → b` parametrised by the fraction
    /// `u = ((p − a)·(b − a) / |b − a|²)` clamped to `[0, 1]`; a segment is skipped only
    /// when its distance is certainly larger than one already found (`|p − mid| − half`
    /// bounds it from below; the margin covers rounding), and such a segment could not be
    /// that answer. (The same point as [`Path::project`] up to rounding: module docs.)
    pub fn nearest_arc_from(&self, p: [f64; 2], hint: usize) -> (f64, f64, usize) {
        let n = self.segment_mid.len();
        let mut bound = if hint < n { self.nearest_on_segment(hint, p).1 } else { f64::INFINITY };
        let mut best = (0.0, f64::INFINITY, 0);
        for i in 0..n {
            let (m, h) = (self.segment_mid[i], self.segment_half[i]);
            let dm2 = (p[0] - m[0]) * (p[0] - m[0]) + (p[1] - m[1]) * (p[1] - m[1]);
            let reach = bound + h;
            if dm2 > reach * reach * (1.0 + 1e-9) {
                continue;
            }
            let (s, dist) = self.nearest_on_segment(i, p);
            if dist < best.1 {
                best = (s, dist, i);
                bound = bound.min(dist);
            }
        }
        best
    }

    /// Nearest point of segment `i` to `p` by the fraction along it: `(arc length s,
    /// distance)`.
    fn nearest_on_segment(&self, i: usize, p: [f64; 2]) -> (f64, f64) {
        let (a, b) = (self.vertices[i], self.vertices[i + 1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let u = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0);
        let c = [a[0] + u * d[0], a[1] + u * d[1]];
        (self.vertex_s[i] + u * len2.sqrt(), (p[0] - c[0]).hypot(p[1] - c[1]))
    }
}

/// Projection of a point on a segment, capped to the segment.
#[derive(Clone, Copy, Debug)]
struct SegmentProjection {
    /// Unit direction `p̂`.
    dir: [f64; 2],
    /// Segment length `l_W`.
    len: f64,
    /// Capped projection `‖p‖ ∈ [0, l_W]`.
    along: f64,
    /// `W_1 + ‖p‖ p̂`.
    nearest: [f64; 2],
}

fn project_on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> SegmentProjection {
    let len = dist(a, b);
    let dir = if len > 0.0 { [(b[0] - a[0]) / len, (b[1] - a[1]) / len] } else { [0.0, 0.0] };
    let along = ((p[0] - a[0]) * dir[0] + (p[1] - a[1]) * dir[1]).clamp(0.0, len);
    SegmentProjection { dir, len, along, nearest: [a[0] + along * dir[0], a[1] + along * dir[1]] }
}

#[inline]
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[inline]
fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// What the carrot follower asks for at one position (§5.1, Fig. 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guidance {
    /// Index (into [`Path::waypoints`]) of `W_1`, the start of the tracked segment.
    pub segment: usize,
    /// `W_1`.
    pub from: [f64; 2],
    /// `W_2`, the waypoint the robot moves toward.
    pub to: [f64; 2],
    /// Unit segment direction `p̂`.
    pub direction: [f64; 2],
    /// Segment length `l_W`, m.
    pub segment_length_m: f64,
    /// Capped projection `‖p‖ ∈ [0, l_W]`, m.
    pub along_m: f64,
    /// Cross-track error vector `e = o_W + ‖p‖ p̂`, from the robot to the segment, m; when
    /// far, from the robot to the return point (see [`CarrotFollower`]).
    pub e: [f64; 2],
    /// Desired direction `v_d = k_e e + v_ref p̂` (k_e = 1 s⁻¹ in the paper), m/s.
    pub v_d: [f64; 2],
    /// Carrot velocity `v = v_ref v̂_d` (|v| = v_ref, or 0 if `v_d = 0` or completed), m/s.
    pub v: [f64; 2],
    /// Whether the distance to the segment exceeds the far threshold (eq. 19 applies).
    pub far: bool,
    /// Whether the robot is rejoining the path at the return point ([`RejoinConfig`]):
    /// `e` points at it, `v_d = k_e e`, and eq. (19) applies near the path too.
    pub rejoining: bool,
    /// The point a carrot step must not go past: `W₂`, or the return point when rejoining.
    pub goal: [f64; 2],
    /// Whether the path is completed (every waypoint but the last was dropped): `v = 0`.
    pub completed: bool,
}

impl Guidance {
    /// The velocity command: `v` on the path, eq. (19) `v_max √κ v̂_d` when far from it
    /// or rejoining it.
    pub fn velocity(&self, v_max: f64, kappa: f64) -> [f64; 2] {
        if self.completed || !(self.far || self.rejoining) {
            return self.v;
        }
        let n = norm(self.v_d);
        if n == 0.0 {
            return [0.0, 0.0];
        }
        let speed = v_max * kappa.max(0.0).sqrt();
        [speed * self.v_d[0] / n, speed * self.v_d[1] / n]
    }
}

/// The rejoin hold after a far excursion (`[controller.feedforward.rejoin]`, module docs).
///
/// It brings the robot back onto the path at the break point instead of centimetres further
/// on. It costs a little elsewhere: it ends by the controller's own test, not the metric's
/// centred average, so it can outlast the recovery window while `v_ref` runs on; and the
/// robot reaches the second failure a little further back along the path. Measured with and
/// without it: `TUNING.md`.
///
/// Defaults: `radius_m` = 2 mm, about twice the raw cross-track RMS under Table-1 noise, so
/// that a settled robot is seldom found outside it; `settle_s` = 1 s, the recovery window's
/// own "stayed below for 1 s"; `max_hold_s` = 3 s (neighbouring values measured:
/// `TUNING.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RejoinConfig {
    /// Whether to hold at the return point (false: §5.1's follower, moving on at once).
    pub hold: bool,
    /// The estimate counts as back on the path within this distance of it, m.
    pub radius_m: f64,
    /// How long the estimate must stay within `radius_m` before the carrot moves on, s.
    pub settle_s: f64,
    /// The hold ends at the latest this long after the robot came back within the far
    /// threshold, s.
    pub max_hold_s: f64,
}

impl Default for RejoinConfig {
    fn default() -> Self {
        Self { hold: true, radius_m: 0.002, settle_s: 1.0, max_hold_s: 3.0 }
    }
}

impl RejoinConfig {
    /// Check ranges; keys are reported under `prefix`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "radius_m", self.radius_m);
        ParamError::non_negative(errs, prefix, "settle_s", self.settle_s);
        ParamError::non_negative(errs, prefix, "max_hold_s", self.max_hold_s);
    }
}

/// Where a follower with the rejoin hold is in it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rejoin {
    /// On the path (or the hold is off).
    Off,
    /// Beyond the far threshold since the last update.
    Away,
    /// Back within the far threshold since `back`, within the hold radius of the path
    /// since `within` (if it is).
    Holding { back: f64, within: Option<f64> },
}

/// The constant-velocity carrot follower (§5.1): the remaining waypoints of one path.
///
/// **Return point (ours).** Far from the path, `e` points at the segment point nearest
/// the robot at the last [`update`](Self::update) that found it near, i.e. where it left
/// the path, not at the segment point nearest it now: so the robot returns to the point
/// of failure (§6.2). Where the segment slopes, the nearest point to a robot that fell far
/// below it is the segment's end `W₂`, up to one waypoint spacing ahead: after cable C
/// (noise off) the robot came back to the path 16 mm ahead of the break point, with the
/// return point 11 mm (the rest is the end-effector's own drift along its cable line).
#[derive(Clone, Debug, PartialEq)]
pub struct CarrotFollower {
    waypoints: Vec<[f64; 2]>,
    /// Index of `W_1` (the first remaining waypoint).
    first: usize,
    reach_threshold_m: f64,
    far_threshold_m: f64,
    /// The segment point nearest the robot at the last update that found it near.
    return_point: Option<[f64; 2]>,
    /// The rejoin hold's settings, if it is on.
    hold: Option<RejoinConfig>,
    rejoin: Rejoin,
}

impl CarrotFollower {
    /// A follower at the start of `path`: `W_1` = the path start.
    pub fn new(path: &Path, reach_threshold_m: f64, far_threshold_m: f64) -> Self {
        Self {
            waypoints: path.waypoints().to_vec(),
            first: 0,
            reach_threshold_m,
            far_threshold_m,
            return_point: None,
            hold: None,
            rejoin: Rejoin::Off,
        }
    }

    /// The same follower with the rejoin hold of `cfg` (none if `cfg.hold` is false; see
    /// the module docs).
    pub fn with_rejoin(mut self, cfg: RejoinConfig) -> Self {
        self.hold = cfg.hold.then_some(cfg);
        self
    }

    /// Whether the robot is rejoining the path: away from it, or held at the return point.
    pub fn is_rejoining(&self) -> bool {
        self.rejoin != Rejoin::Off
    }

    /// Index of `W_1` in the path's waypoints; the waypoints before it were dropped.
    pub fn first_remaining(&self) -> usize {
        self.first
    }

    /// The remaining waypoints `W_1, W_2, …`.
    pub fn remaining(&self) -> &[[f64; 2]] {
        &self.waypoints[self.first..]
    }

    /// Whether every waypoint but the last has been dropped (the last one was reached).
    pub fn is_completed(&self) -> bool {
        self.first + 1 >= self.waypoints.len()
    }

    /// The reach threshold, m.
    pub fn reach_threshold_m(&self) -> f64 {
        self.reach_threshold_m
    }

    /// Advance the rejoin hold to time `t` (s), then, unless it holds, drop `W_1` while the
    /// robot at `p` is within the reach threshold of `W_2`, in order (never skipping a
    /// waypoint); returns how many waypoints were dropped.
    pub fn update(&mut self, t: f64, p: [f64; 2]) -> usize {
        // The rejoin hold first, on the segment the robot left: while it lasts no waypoint
        // is dropped, so the return point stays on the tracked segment.
        if let Some(h) = self.hold.filter(|_| self.return_point.is_some()) {
            let d = dist(p, self.project(p).nearest);
            self.rejoin = match self.rejoin {
                _ if d > self.far_threshold_m => Rejoin::Away,
                Rejoin::Off => Rejoin::Off,
                Rejoin::Away => Self::hold_at(&h, t, t, None, d),
                Rejoin::Holding { back, within } => Self::hold_at(&h, t, back, within, d),
            };
        }
        if self.is_rejoining() {
            return 0;
        }
        let mut dropped = 0;
        loop {
            if self.is_completed() {
                break;
            }
            let (a, b) = (self.waypoints[self.first], self.waypoints[self.first + 1]);
            let reached = dist(p, b) <= self.reach_threshold_m;
            // Our addition: a waypoint the robot has gone past along its segment while
            // staying within the far threshold of it also counts as reached. Without it, a
            // robot that passes W₂ a few millimetres to the side (a fast recovery move between
            // two 2 Hz updates) stops: beyond the segment end `e` points back at W₂ and
            // cancels `v_ref p̂` in `v_d = e + v_ref p̂`. A robot thrown off the path by more
            // than the far threshold still returns to the waypoint it left.
            let len = dist(a, b);
            let along =
                if len > 0.0 { ((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / len } else { 0.0 };
            let passed = along >= len && dist(p, b) <= self.far_threshold_m;
            if !(reached || passed) {
                break;
            }
            self.first += 1;
            dropped += 1;
        }
        let nearest = self.project(p).nearest;
        if dist(p, nearest) <= self.far_threshold_m {
            self.return_point = Some(nearest);
        }
        dropped
    }

    /// The hold at time `t` for a robot back near the path since `back`, within the radius
    /// of it since `within`, now `d` from it.
    fn hold_at(h: &RejoinConfig, t: f64, back: f64, within: Option<f64>, d: f64) -> Rejoin {
        // Update times are multiples of a period: a small tolerance keeps `settle_s = 1`
        // at 2 Hz three updates, not four.
        const EPS_S: f64 = 1e-9;
        let within = if d <= h.radius_m { Some(within.unwrap_or(t)) } else { None };
        let settled = within.is_some_and(|w| t - w >= h.settle_s - EPS_S);
        if settled || t - back >= h.max_hold_s - EPS_S { Rejoin::Off } else { Rejoin::Holding { back, within } }
    }

    /// The segment point a robot far from the path returns to (see [`CarrotFollower`]).
    pub fn return_point(&self) -> Option<[f64; 2]> {
        self.return_point
    }

    /// The tracked segment `(W_1, W_2)`: the last one once completed.
    fn segment(&self) -> (usize, usize) {
        let last = self.waypoints.len() - 1;
        if self.is_completed() { (last.saturating_sub(1), last) } else { (self.first, self.first + 1) }
    }

    /// `p` projected on the tracked segment.
    fn project(&self, p: [f64; 2]) -> SegmentProjection {
        let (i, j) = self.segment();
        project_on_segment(self.waypoints[i], self.waypoints[j], p)
    }

    /// The carrot guidance at position `p` (does not drop waypoints: call
    /// [`update`](Self::update) first). `cross_track_gain_per_s` multiplies `e` in `v_d`
    /// (1 s⁻¹ is §5.1's formula).
    pub fn guidance(&self, p: [f64; 2], v_ref: f64, cross_track_gain_per_s: f64) -> Guidance {
        let (i, j) = self.segment();
        let (from, to) = (self.waypoints[i], self.waypoints[j]);
        let proj = project_on_segment(from, to, p);
        // e = o_W + ‖p‖ p̂ with o_W = W_1 − O; far from the path, to the return point.
        let e_segment = [proj.nearest[0] - p[0], proj.nearest[1] - p[1]];
        let far = norm(e_segment) > self.far_threshold_m;
        let rejoin_at = self.return_point.filter(|_| self.is_rejoining());
        let e = match self.return_point {
            Some(r) if far || rejoin_at.is_some() => [r[0] - p[0], r[1] - p[1]],
            _ => e_segment,
        };
        // Rejoining, the carrot heads for the return point alone (no `v_ref p̂`).
        let along = if rejoin_at.is_some() { 0.0 } else { v_ref };
        let v_d =
            [cross_track_gain_per_s * e[0] + along * proj.dir[0], cross_track_gain_per_s * e[1] + along * proj.dir[1]];
        let completed = self.is_completed();
        let n = norm(v_d);
        let v = if completed || n == 0.0 { [0.0, 0.0] } else { [v_ref * v_d[0] / n, v_ref * v_d[1] / n] };
        Guidance {
            segment: i,
            from,
            to,
            direction: proj.dir,
            segment_length_m: proj.len,
            along_m: proj.along,
            e,
            v_d,
            v,
            far,
            rejoining: rejoin_at.is_some(),
            goal: rejoin_at.unwrap_or(to),
            completed,
        }
    }
}
