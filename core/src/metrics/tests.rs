//! The judged numbers' unit tests: projections, recoveries, stretches.

use super::*;

/// A path through `points`, waypoints every 10 mm (which the metrics do not use).
fn path(points: &[[f64; 2]]) -> Path {
    Path::from_polyline(points, 0.01).expect("a valid path")
}

fn straight() -> Path {
    path(&[[0.2, 0.4], [0.6, 0.4]])
}

fn ticks(n: usize, dt: f64, f: impl Fn(f64) -> TickSample) -> Vec<TickSample> {
    (0..n).map(|i| f(i as f64 * dt)).collect()
}

fn base(t: f64, x: f64, y: f64) -> TickSample {
    TickSample { t, pos: [x, y], est: [x, y], most_probable: 1, true_mode: 1, tension: [1.0; 4], ..Default::default() }
}

/// The projection as it was before the search was pruned: every segment, in order.
fn project_every_segment(path: &Path, p: [f64; 2]) -> (f64, f64) {
    let mut best = (0.0, f64::INFINITY);
    for (i, w) in path.vertices().windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let u = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0);
        let c = [a[0] + u * d[0], a[1] + u * d[1]];
        let dist = (p[0] - c[0]).hypot(p[1] - c[1]);
        if dist < best.1 {
            best = (path.vertex_arc_lengths()[i] + u * len2.sqrt(), dist);
        }
    }
    best
}

#[test]
fn pruned_projection_gives_the_full_scan_bit_for_bit() {
    // SplitMix64: deterministic, good enough to scatter test points.
    let mut state = 7u64;
    let mut uniform = |lo: f64, hi: f64| {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        lo + (hi - lo) * ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    // A sine like the paper's, a zig-zag folding back on itself, and random walks.
    let sine: Vec<[f64; 2]> = (0..=36)
        .map(|i| [0.25 + 0.01 * i as f64, 0.43 + 0.1 * (i as f64 / 36.0 * std::f64::consts::TAU).sin()])
        .collect();
    let zigzag: Vec<[f64; 2]> = (0..40).map(|i| [0.3 + 0.2 * (i % 2) as f64, 0.4 + 0.001 * i as f64]).collect();
    let mut paths = vec![sine, zigzag];
    for _ in 0..20 {
        let mut p = vec![[0.4, 0.4]];
        for _ in 0..30 {
            let l = *p.last().unwrap();
            p.push([l[0] + uniform(-0.05, 0.05), l[1] + uniform(-0.05, 0.05)]);
        }
        paths.push(p);
    }
    for pts in &paths {
        let path = path(pts);
        let n = pts.len() - 1;
        let mut hint = 0;
        for k in 0..2000 {
            // Points near the path (as a robot's), far away, and on vertices (ties).
            let q = match k % 4 {
                0 => pts[k % pts.len()],
                1 => [uniform(-1.0, 2.0), uniform(-1.0, 2.0)],
                _ => {
                    let v = pts[(uniform(0.0, pts.len() as f64) as usize).min(pts.len() - 1)];
                    [v[0] + uniform(-0.003, 0.003), v[1] + uniform(-0.003, 0.003)]
                }
            };
            let (s0, d0) = project_every_segment(&path, q);
            // The controller's projection finds the same distance, up to rounding.
            assert!((path.project(q).1 - d0).abs() < 1e-12, "point {q:?}");
            for h in [hint, 0, n - 1, n + 5] {
                let (s, d, seg) = path.nearest_arc_from(q, h);
                assert_eq!((s.to_bits(), d.to_bits()), (s0.to_bits(), d0.to_bits()), "point {q:?}, hint {h}");
                hint = seg;
            }
        }
    }
}

#[test]
fn projection_on_and_off_the_polyline() {
    let p = path(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
    assert_eq!(p.length(), 2.0);
    let (s, d) = p.nearest_arc([0.5, 0.1]);
    assert!((s - 0.5).abs() < 1e-15 && (d - 0.1).abs() < 1e-15);
    let (s, d) = p.nearest_arc([1.2, 0.5]);
    assert!((s - 1.5).abs() < 1e-15 && (d - 0.2).abs() < 1e-15);
    // Beyond the start the nearest point is the end point.
    let (s, d) = p.nearest_arc([-0.3, -0.4]);
    assert!(s.abs() < 1e-15 && (d - 0.5).abs() < 1e-15);
}

#[test]
fn constant_offset_gives_that_offset_as_rms_and_max() {
    let dt = 1e-3;
    let tk = ticks(10_000, dt, |t| base(t, 0.25 + 0.005 * t, 0.403));
    let j = judge(&tk, dt, &straight(), &[], 0.005, 0.001);
    assert!((j.cross_track_rms_m - 0.003).abs() < 1e-12);
    assert!((j.cross_track_max_m - 0.003).abs() < 1e-12);
    assert!((j.cross_track_smoothed_max_m - 0.003).abs() < 1e-12);
    // Moving at exactly v_ref along the path: no speed error.
    assert!(j.speed_rms_error_mps < 1e-9, "{}", j.speed_rms_error_mps);
    assert_eq!(j.wrong_mode_fraction, 0.0);
    assert_eq!(j.min_tension_healthy_n, 1.0);
    assert!(!j.path_completed);
}

#[test]
fn speed_error_and_estimation_error_known_answers() {
    let dt = 1e-3;
    // Twice v_ref; estimate 2 mm off in x and y: |e| = 2√2 mm.
    let tk = ticks(10_000, dt, |t| {
        let mut k = base(t, 0.25 + 0.01 * t, 0.4);
        k.est = [k.pos[0] + 0.002, k.pos[1] - 0.002];
        k
    });
    let j = judge(&tk, dt, &straight(), &[], 0.005, 0.001);
    assert!((j.speed_rms_error_mps - 0.005).abs() < 1e-9);
    assert!((j.estimation_rms_m - 0.002 * 2f64.sqrt()).abs() < 1e-12);
}

#[test]
fn failure_detection_recovery_and_rejoin_known_answers() {
    let dt = 1e-3;
    let onset = 5.0;
    // The IMM switches 0.2 s after onset, after one 0.1 s false start at +0.05 s;
    // the end-effector jumps 20 mm off the path, decays linearly back within 2 s,
    // and progress along the path stops while off it.
    let tk = ticks(20_000, dt, |t| {
        let (mut x, mut y) = (0.25 + 0.005 * t.min(onset), 0.4);
        if t >= onset {
            let e = (0.02 * (1.0 - (t - onset) / 2.0)).max(0.0);
            y += e;
            x += 0.005 * (t - onset - 2.0).max(0.0);
        }
        let mut k = base(t, x, y);
        if t >= onset {
            k.true_mode = 2;
            k.failed[0] = true;
            k.tension[0] = 0.0;
            let false_start = (onset + 0.05..onset + 0.15).contains(&t);
            k.most_probable = if t >= onset + 0.2 || false_start { 2 } else { 1 };
        }
        k.path_done = t >= 19.0;
        k
    });
    let onsets = [Onset { cable: 'A', at_s: onset, mode: 2 }];
    let j = judge(&tk, dt, &straight(), &onsets, 0.005, 0.001);
    let f = &j.failures[0];
    assert!((f.detection_delay_s.unwrap() - 0.2).abs() < 1.5e-3, "{:?}", f.detection_delay_s);
    assert!((f.post_failure_max_cross_track_m - 0.02).abs() < 1e-9);
    // The smoothed error drops below 1 mm shortly before the raw one reaches 0 at +2 s
    // (the centred average looks ahead): +1.9 s, then 1 s more.
    let rec = f.recovery_time_s.unwrap();
    assert!(rec > 2.7 && rec < 3.1, "{rec}");
    // Progress resumed at +2 s at v_ref, so the rejoin offset is v_ref × (rec − 2).
    assert!((f.rejoin_offset_m.unwrap() - 0.005 * (rec - 2.0)).abs() < 1e-4, "{:?}", f.rejoin_offset_m);
    // Wrong modes: the IMM lagged only inside the first second after onset: none counted.
    assert_eq!(j.wrong_mode_fraction, 0.0);
    // Outside the recovery window the robot is on the path: the jump is not counted.
    assert!(j.cross_track_max_m < 1e-12);
    // The failed cable's zero tension is not counted.
    assert_eq!(j.min_tension_healthy_n, 1.0);
    assert!(j.path_completed);
    assert!((j.completion_time_s.unwrap() - 19.0).abs() < 1e-9);
}

#[test]
fn a_failure_transient_does_not_leak_into_the_stretch_before_its_onset() {
    let dt = 1e-3;
    let onset = 6.0;
    // On the path at v_ref until the onset, then 50 mm off for 3 s, then back.
    let tk = ticks(15_000, dt, |t| {
        let off = if (onset..onset + 3.0).contains(&t) { 0.05 } else { 0.0 };
        let mut k = base(t, 0.25 + 0.005 * t, 0.4 + off);
        if t >= onset {
            k.true_mode = 2;
            k.most_probable = 2;
            k.failed[0] = true;
        }
        k
    });
    let onsets = [Onset { cable: 'A', at_s: onset, mode: 2 }];
    let j = judge(&tk, dt, &straight(), &onsets, 0.005, 0.001);
    assert!(j.failures[0].recovery_time_s.is_some());
    assert!(j.cross_track_smoothed_max_m < 1e-12, "{}", j.cross_track_smoothed_max_m);
    assert!(j.speed_rms_error_mps < 1e-9, "{}", j.speed_rms_error_mps);
}

#[test]
fn each_judged_stretch_has_its_own_figures() {
    let dt = 1e-3;
    let onset = 6.0;
    // Mode 1: 3 mm off the path at v_ref, every cable at 1 N. At the onset 50 mm off
    // for 3 s; then mode 2: 0.5 mm off at 2 v_ref, the healthy cables at 2 N.
    let tk = ticks(15_000, dt, |t| {
        if t < onset {
            return base(t, 0.25 + 0.005 * t, 0.403);
        }
        let off = if t < onset + 3.0 { 0.05 } else { 0.0005 };
        let mut k = base(t, 0.25 + 0.005 * onset + 0.01 * (t - onset), 0.4 + off);
        k.true_mode = 2;
        k.most_probable = 2;
        k.failed[0] = true;
        k.tension = [0.0, 2.0, 2.0, 2.0];
        k
    });
    let onsets = [Onset { cable: 'A', at_s: onset, mode: 2 }];
    let j = judge(&tk, dt, &straight(), &onsets, 0.005, 0.001);
    let rec_end = onset + j.failures[0].recovery_time_s.expect("recovers");
    assert_eq!(j.stretches.len(), 2, "{:?}", j.stretches);
    let (a, b) = (&j.stretches[0], &j.stretches[1]);
    assert_eq!((a.true_mode, b.true_mode), (1, 2));
    assert!((a.from_s - 2.0).abs() < 1e-9 && (a.to_s - (onset - dt)).abs() < 1e-9, "{a:?}");
    assert!((b.from_s - rec_end).abs() < 1e-9 && (b.to_s - 14.999).abs() < 1e-9, "{b:?}");
    for (st, off) in [(a, 0.003), (b, 0.0005)] {
        assert!((st.cross_track_rms_m - off).abs() < 1e-12, "{st:?}");
        assert!((st.cross_track_max_m - off).abs() < 1e-12, "{st:?}");
        assert!((st.cross_track_smoothed_max_m - off).abs() < 1e-12, "{st:?}");
    }
    assert!(a.speed_rms_error_mps < 1e-9 && (b.speed_rms_error_mps - 0.005).abs() < 1e-9, "{a:?} {b:?}");
    assert_eq!((a.min_tension_healthy_n, b.min_tension_healthy_n), (1.0, 2.0));
    // The whole run's figures are the stretches' together.
    let (na, nb) = (4000.0, (15.0 - rec_end) / dt);
    let rms = ((na * 0.003f64.powi(2) + nb * 0.0005f64.powi(2)) / (na + nb)).sqrt();
    assert!((j.cross_track_rms_m - rms).abs() < 1e-6 * rms, "{} vs {rms}", j.cross_track_rms_m);
    assert_eq!((j.cross_track_max_m, j.min_tension_healthy_n), (a.cross_track_max_m, 1.0));
}

#[test]
fn wrong_mode_fraction_counts_ticks_outside_the_first_second() {
    let dt = 1e-3;
    let tk = ticks(10_000, dt, |t| {
        let mut k = base(t, 0.3, 0.4);
        // Wrong for 0.5 s out of 10.
        if (3.0..3.5).contains(&t) {
            k.most_probable = 4;
        }
        k
    });
    let j = judge(&tk, dt, &straight(), &[], 0.005, 0.001);
    assert!((j.wrong_mode_fraction - 0.05).abs() < 2e-4, "{}", j.wrong_mode_fraction);
}

#[test]
fn moving_average_is_centred_and_truncated() {
    let x: Vec<f64> = (0..11).map(|i| i as f64).collect();
    let m = moving_average(&x, 0.1, 0.4); // half-window 2 samples
    assert_eq!(m[5], 5.0);
    assert_eq!(m[0], 1.0); // mean of 0, 1, 2
    assert_eq!(m[10], 9.0); // mean of 8, 9, 10
}
