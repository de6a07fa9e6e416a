//! Planning, sampling and evaluation against independent checks.

// Index loops mirror the sample/channel indices of the checks.
#![allow(clippy::needless_range_loop)]

use rf_traj::shape::{self, C1, C2, C3, PEAKS};
use rf_traj::{
    axis_min_time, min_move_time, paper_plan, paper_scenario, plan_moves, Axis, Binding, Dwell,
    LimitKind, Limits, Plan, TrajError, LAB_BEAM_LENGTH, TS_DEFAULT,
};

fn paper() -> rf_traj::Trajectory {
    paper_scenario(LAB_BEAM_LENGTH, TS_DEFAULT).unwrap()
}

/// An asymmetric sequence where different limits bind: long y (v_y binds),
/// short y (jerk or acceleration binds), x-dominated moves, a pure x move, a
/// repeated waypoint.
fn mixed() -> rf_traj::Trajectory {
    let wp = [
        [0.0, 0.3],
        [2.0, 0.4],
        [2.05, 0.41],
        [2.05, 1.6],
        [0.3, 0.2],
        [0.3, 0.2],
        [-0.5, 0.2],
    ];
    let lim = Limits::new(2.0, 6.0, 60.0, 1.5, 4.0, 30.0).unwrap();
    plan_moves(
        &wp,
        &lim,
        Dwell::Each(vec![0.2, 0.5, 0.0, 0.3, 1.0, 0.4, 0.25]),
        0.002,
    )
    .unwrap()
}

/// Derivative k+1 of an axis at t (the middle of `f` = values at t − h, t,
/// t + h) against the central difference of derivative k, relative 1e-6 of
/// the axis's peak |derivative k+1|.
fn assert_central_difference(axis: &str, t: f64, h: f64, f: [&[f64]; 3], peak: &[f64], k: usize) {
    let [a, b, c] = f;
    let fd = (c[k] - a[k]) / (2.0 * h);
    let tol = 1e-6 * peak[k + 1].max(1e-12);
    assert!(
        (fd - b[k + 1]).abs() <= tol,
        "{axis}{k}' at t={t}: fd {fd} vs {}",
        b[k + 1]
    );
}

#[test]
fn analytic_derivatives_match_central_differences() {
    for traj in [paper(), mixed()] {
        let plan = traj.plan.as_ref().unwrap();
        let (py, px) = traj.peak_abs();
        let h = 1e-5;
        let n = 20_000;
        for i in 0..=n {
            let t = plan.duration() * i as f64 / n as f64;
            // Skip points where the stencil straddles a move boundary (the
            // 5th derivative jumps there; its difference quotient would not
            // approximate the 6th derivative).
            let near_edge = plan
                .moves()
                .iter()
                .any(|m| (t - m.t_start).abs() < 2.0 * h || (t - m.t_end).abs() < 2.0 * h);
            let y = [plan.eval_y(t - h), plan.eval_y(t), plan.eval_y(t + h)];
            for k in 0..5 {
                if near_edge && k == 4 {
                    continue;
                }
                assert_central_difference("y", t, h, [&y[0], &y[1], &y[2]], &py, k);
            }
            let x = [plan.eval_x(t - h), plan.eval_x(t), plan.eval_x(t + h)];
            for k in 0..2 {
                assert_central_difference("x", t, h, [&x[0], &x[1], &x[2]], &px, k);
            }
        }
    }
}

#[test]
fn sampled_derivatives_match_central_differences_of_the_samples() {
    for traj in [paper(), mixed()] {
        let (py, px) = traj.peak_abs();
        let ts = traj.ts;
        let moves = traj.moves().to_vec();
        for k in 1..traj.len() - 1 {
            let straddles = moves.iter().any(|m| {
                (traj.t[k - 1] < m.t_start && m.t_start <= traj.t[k + 1])
                    || (traj.t[k - 1] < m.t_end && m.t_end <= traj.t[k + 1])
            });
            for i in 0..5 {
                // Across a move boundary y5 jumps, so y4 has a kink and the
                // difference quotients of y3 and y4 are only first-order there.
                if straddles && i >= 3 {
                    continue;
                }
                let fd = (traj.y[k + 1][i] - traj.y[k - 1][i]) / (2.0 * ts);
                assert!(
                    (fd - traj.y[k][i + 1]).abs() <= 2e-3 * py[i + 1],
                    "y{} at k={k}",
                    i + 1
                );
            }
            for i in 0..2 {
                let fd = (traj.x[k + 1][i] - traj.x[k - 1][i]) / (2.0 * ts);
                assert!(
                    (fd - traj.x[k][i + 1]).abs() <= 2e-3 * px[i + 1],
                    "x{} at k={k}",
                    i + 1
                );
            }
        }
    }
}

#[test]
fn derivatives_one_to_four_vanish_at_every_move_end() {
    for traj in [paper(), mixed()] {
        let plan = traj.plan.as_ref().unwrap();
        for m in plan.moves() {
            for t in [m.t_start, m.t_end] {
                let (y, x) = (m.eval_y(t), m.eval_x(t));
                assert_eq!(&y[1..5], &[0.0; 4], "move {m:?} at {t}");
                assert_eq!(&x[1..3], &[0.0; 2]);
                // The plan (right-continuous) agrees, and is at rest just outside.
                assert_eq!(&plan.eval_y(t)[1..5], &[0.0; 4]);
                for s in [t - 1e-12, t + 1e-12] {
                    let y = plan.eval_y(s);
                    for (k, v) in y[1..5].iter().enumerate() {
                        assert!(v.abs() < 1e-6, "y{} = {v} near {t}", k + 1);
                    }
                }
            }
            // Positions are exact at the ends.
            assert_eq!(plan.eval_y(m.t_start)[0], m.from[0]);
            assert_eq!(plan.eval_x(m.t_start)[0], m.from[1]);
            assert_eq!(plan.eval_y(m.t_end)[0], m.to[0]);
            assert_eq!(plan.eval_x(m.t_end)[0], m.to[1]);
            // The 5th derivative jumps at the ends (documented).
            if m.to[0] != m.from[0] {
                let d5 = m.eval_y(m.t_start)[5];
                let expect = 15120.0 * (m.to[0] - m.from[0]) / m.duration().powi(5);
                assert!((d5 - expect).abs() <= 1e-12 * expect.abs());
                assert_eq!(plan.eval_y(m.t_end)[5], 0.0);
            }
        }
    }
}

#[test]
fn limits_are_respected_and_tight() {
    let lim = Limits::new(2.0, 6.0, 60.0, 1.5, 4.0, 30.0).unwrap();
    let traj = mixed();
    let plan = traj.plan.as_ref().unwrap();
    let l = [lim.v_y, lim.a_y, lim.j_y, lim.v_x, lim.a_x, lim.j_x];
    let mut kinds_seen = std::collections::HashSet::new();
    for m in plan.moves() {
        // Dense-grid check of every limit (analytic evaluation).
        let n = 20_000;
        let mut peak = [0.0f64; 6];
        for i in 0..=n {
            let t = m.t_start + m.duration() * i as f64 / n as f64;
            let (y, x) = (m.eval_y(t), m.eval_x(t));
            for k in 0..3 {
                peak[k] = peak[k].max(y[k + 1].abs());
            }
            peak[3] = peak[3].max(x[1].abs());
            peak[4] = peak[4].max(x[2].abs());
        }
        // x jerk is not a sampled channel: take it from the analytic peaks.
        peak[5] = m.peaks()[5];
        for k in 0..6 {
            assert!(
                peak[k] <= l[k] * (1.0 + 1e-12),
                "move {m:?}: channel {k} {} > {}",
                peak[k],
                l[k]
            );
        }
        let Some(b) = m.binding else {
            assert_eq!(m.duration(), 0.0);
            continue;
        };
        kinds_seen.insert(b);
        // The binding limit is attained (analytically, at the shape's peak).
        let idx = rf_traj::LIMIT_FIELDS
            .iter()
            .position(|f| *f == b.field())
            .unwrap();
        let attained = m.peaks()[idx];
        assert!(
            (attained - l[idx]).abs() <= 1e-6 * l[idx],
            "{b:?}: {attained} vs {}",
            l[idx]
        );
        let order = match b.kind {
            LimitKind::Velocity => 1,
            LimitKind::Acceleration => 2,
            LimitKind::Jerk => 3,
        };
        let tp = m.t_start + shape::peak_location(order) * m.duration();
        let v = match b.axis {
            Axis::Y => m.eval_y(tp)[order],
            Axis::X if order < 3 => m.eval_x(tp)[order],
            Axis::X => attained,
        };
        assert!(
            (v.abs() - l[idx]).abs() <= 1e-9 * l[idx],
            "{b:?}: value at the peak {v}"
        );
        // Shortest: any shorter duration violates the binding limit.
        let shorter = m.duration() * (1.0 - 1e-6);
        let dy = (m.to[0] - m.from[0]).abs();
        let dx = (m.to[1] - m.from[1]).abs();
        let d = if b.axis == Axis::Y { dy } else { dx };
        let need = PEAKS[order - 1] * d / shorter.powi(order as i32);
        assert!(need > l[idx]);
    }
    // The sequence exercises velocity, acceleration/jerk and both axes.
    assert!(kinds_seen.iter().any(|b| b.axis == Axis::X));
    assert!(kinds_seen.iter().any(|b| b.axis == Axis::Y));
    assert!(
        kinds_seen.iter().any(|b| b.kind != LimitKind::Velocity),
        "{kinds_seen:?}"
    );
    // The samples respect the limits too.
    let (py, px) = traj.peak_abs();
    assert!(
        py[1] <= lim.v_y * (1.0 + 1e-12)
            && py[2] <= lim.a_y * (1.0 + 1e-12)
            && py[3] <= lim.j_y * (1.0 + 1e-12)
    );
    assert!(px[1] <= lim.v_x * (1.0 + 1e-12) && px[2] <= lim.a_x * (1.0 + 1e-12));
}

#[test]
fn single_axis_minimum_times() {
    let (v, a, j) = (2.0, 6.0, 60.0);
    // Long move: velocity binds.
    let (t, k) = axis_min_time(1.5, v, a, j);
    assert_eq!(k, Some(LimitKind::Velocity));
    assert_eq!(t, C1 * 1.5 / 2.0);
    // Medium: acceleration binds; short: jerk binds.
    let (t, k) = axis_min_time(-0.05, v, a, j);
    assert_eq!(k, Some(LimitKind::Jerk));
    assert_eq!(t, (C3 * 0.05 / j).cbrt());
    let (t, k) = axis_min_time(0.3, 2.0, 6.0, 600.0);
    assert_eq!(k, Some(LimitKind::Acceleration));
    assert_eq!(t, (C2 * 0.3 / 6.0).sqrt());
    assert_eq!(axis_min_time(0.0, v, a, j), (0.0, None));
}

#[test]
fn moves_are_synchronous() {
    for traj in [paper(), mixed()] {
        for m in traj.moves() {
            let dy = m.to[0] - m.from[0];
            let dx = m.to[1] - m.from[1];
            // The common duration is at least each axis's own minimum.
            let l = *traj.plan.as_ref().unwrap().limits().unwrap();
            assert!(m.duration() >= axis_min_time(dy, l.v_y, l.a_y, l.j_y).0);
            assert!(m.duration() >= axis_min_time(dx, l.v_x, l.a_x, l.j_x).0);
            // Both axes move over the same interval with the same normalised shape.
            for i in 1..100 {
                let t = m.t_start + m.duration() * i as f64 / 100.0;
                let (y, x) = (m.eval_y(t), m.eval_x(t));
                if dy != 0.0 && dx != 0.0 {
                    let sy = (y[0] - m.from[0]) / dy;
                    let sx = (x[0] - m.from[1]) / dx;
                    assert!((sy - sx).abs() < 1e-12);
                    assert!(y[1] != 0.0 && x[1] != 0.0);
                }
            }
        }
        // Outside moves, every derivative is zero on both axes.
        for k in 0..traj.len() {
            let t = traj.t[k];
            if traj.moves().iter().all(|m| !m.is_active(t)) {
                assert!(traj.y[k][1..].iter().all(|v| *v == 0.0));
                assert!(traj.x[k][1..].iter().all(|v| *v == 0.0));
            }
        }
    }
}

#[test]
fn common_duration_is_the_larger_minimum() {
    let lim = Limits::PAPER;
    // y alone would need 1.5·c1/2; x 1.8·c1/1.5 (larger): x binds.
    // (target, binding axis, duration)
    for (to, axis, duration) in [
        ([1.5, 1.8], Axis::X, C1 * 1.8 / 1.5),
        ([1.5, 0.3], Axis::Y, C1 * 1.5 / 2.0),
    ] {
        let (t, b) = min_move_time([0.0, 0.0], to, &lim);
        let kind = LimitKind::Velocity;
        assert_eq!(b, Some(Binding { axis, kind }), "to {to:?}");
        assert_eq!(t, duration, "to {to:?}");
    }
    assert_eq!(min_move_time([1.0, 1.0], [1.0, 1.0], &lim), (0.0, None));
}

#[test]
fn dwells_are_placed_before_between_and_after() {
    let wp = [[0.0, 0.5], [1.0, 0.5], [1.0, 1.0]];
    let p = Plan::new(&wp, &Limits::PAPER, &Dwell::Each(vec![0.4, 0.7, 0.9])).unwrap();
    let m = p.moves();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0].t_start, 0.4);
    assert_eq!(m[1].t_start, m[0].t_end + 0.7);
    assert_eq!(p.duration(), m[1].t_end + 0.9);
    let u = Plan::new(&wp, &Limits::PAPER, &Dwell::Uniform(1.0)).unwrap();
    assert_eq!(u.moves()[0].t_start, 1.0);
    assert!(
        (u.duration() - (3.0 + u.moves()[0].duration() + u.moves()[1].duration())).abs() < 1e-12
    );
}

/// `waypoints` planned with the paper's limits, a uniform dwell, t_s = 3 ms.
fn paper_limits(waypoints: &[[f64; 2]], dwell: f64) -> rf_traj::Trajectory {
    plan_moves(waypoints, &Limits::PAPER, dwell, 0.003).unwrap()
}

#[test]
fn pure_dwell_and_zero_moves() {
    // A single waypoint: the whole trajectory is a dwell.
    let traj = paper_limits(&[[0.2, 0.7]], 0.5);
    assert!(traj.moves().is_empty());
    assert_eq!(traj.len(), (0.5f64 / 0.003).ceil() as usize + 1);
    assert!(traj.y.iter().all(|y| *y == [0.2, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(traj.x.iter().all(|x| *x == [0.7, 0.0, 0.0]));
    assert!(*traj.t.last().unwrap() >= 0.5);
    // A repeated waypoint gives a zero-length move (a dwell).
    let traj = paper_limits(&[[0.0, 0.5], [0.0, 0.5], [1.0, 0.5]], 1.0);
    let m = traj.moves();
    assert_eq!(m[0].duration(), 0.0);
    assert_eq!(m[0].binding, None);
    assert_eq!(m[1].t_start, 2.0);
    // Δ = 0 on one axis: that axis stays put while the other moves.
    assert!(traj.x.iter().all(|x| *x == [0.5, 0.0, 0.0]));
    // A zero dwell joins moves directly.
    let traj = paper_limits(&[[0.0, 0.5], [1.0, 0.5], [0.0, 0.5]], 0.0);
    assert_eq!(traj.moves()[0].t_start, 0.0);
    assert_eq!(traj.moves()[1].t_start, traj.moves()[0].t_end);
}

#[test]
fn evaluation_holds_rest_values_outside_the_plan() {
    let traj = paper();
    let plan = traj.plan.as_ref().unwrap();
    let end = plan.end_position();
    for t in [plan.duration(), plan.duration() + 0.105, 1e6] {
        assert_eq!(traj.eval_y(t), [end[0], 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(traj.eval_x(t), [end[1], 0.0, 0.0]);
    }
    let s = plan.start();
    assert_eq!(traj.eval_y(-1.0)[0], s[0]);
    assert_eq!(traj.eval_x(-1.0)[0], s[1]);
    // Index access beyond the samples (the controller's horizon).
    let n = traj.len();
    assert_eq!(traj.y_at_index(n + 35), [end[0], 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(traj.x_at_index(n + 35), [end[1], 0.0, 0.0]);
    assert_eq!(traj.y_at_index(100), traj.y[100]);
    // The samples are the evaluator at the sample times.
    for k in (0..n).step_by(97) {
        assert_eq!(traj.y[k], traj.eval_y(traj.t[k]));
        assert_eq!(traj.x[k], traj.eval_x(traj.t[k]));
        assert_eq!(traj.t[k], k as f64 * traj.ts);
    }
}

#[test]
fn rest_mask_follows_the_moves() {
    let traj = paper();
    let m = traj.moves().to_vec();
    assert!(traj.is_at_rest(0.5, 0.5));
    assert!(!traj.is_at_rest(m[0].t_start + 0.1, 0.5));
    assert!(!traj.is_at_rest(m[0].t_end + 0.49, 0.5));
    assert!(traj.is_at_rest(m[0].t_end + 0.5, 0.5));
    assert!(traj.is_at_rest(m[1].t_start - 1e-9, 0.5));
    assert!(!traj.is_at_rest(m[1].t_start, 0.5));
    let mask = traj.rest_mask(0.5);
    let rest = mask.iter().filter(|b| **b).count() as f64 * traj.ts;
    // 1 s initial dwell + 3×0.5 s + 0.5 s after the last move (≈ 3 s).
    assert!((rest - 3.0).abs() < 0.02, "{rest}");
}

#[test]
fn paper_scenario_figures() {
    let traj = paper();
    let plan = paper_plan(LAB_BEAM_LENGTH).unwrap();
    assert_eq!(traj.plan.as_ref(), Some(&plan));
    let m = plan.moves();
    assert_eq!(m.len(), 4);
    let expect = C1 * 1.5 / 2.0; // v_y binds: 1.845703125 s
    for mv in m {
        assert_eq!(mv.duration(), expect);
        assert_eq!(
            mv.binding,
            Some(Binding {
                axis: Axis::Y,
                kind: LimitKind::Velocity
            })
        );
        assert!((mv.peak_speed() - 2.0f64.hypot(0.6 * 1.8 * C1 / expect)).abs() < 1e-12);
    }
    let peak = m[0].peaks();
    println!(
        "paper scenario (l = 1.8 m): {} moves of {:.6} s, total {:.6} s, {} samples",
        m.len(),
        expect,
        plan.duration(),
        traj.len()
    );
    println!(
        "  per-axis minima: y {:?} s, x {:?} s",
        rf_traj::axis_min_times(1.5, 2.0, 6.0, 60.0),
        rf_traj::axis_min_times(0.6 * 1.8, 1.5, 6.0, 60.0)
    );
    println!(
        "  peaks: |y1| {:.6} |y2| {:.6} |y3| {:.6} |x1| {:.6} |x2| {:.6} |x3| {:.6}",
        peak[0], peak[1], peak[2], peak[3], peak[4], peak[5]
    );
    println!(
        "  peak TCP speed: analytic {:.6} m/s, sampled {:.6} m/s",
        m[0].peak_speed(),
        traj.peak_speed()
    );
    assert!((expect - 1.85).abs() < 0.01);
    assert!((m[0].peak_speed() - 2.5).abs() < 0.05);
    assert!((plan.duration() - (5.0 + 4.0 * expect)).abs() < 1e-12);
    assert!((peak[0] - 2.0).abs() < 1e-12);
    assert!(peak[1] < 6.0 && peak[2] < 60.0 && peak[3] < 1.5 && peak[4] < 6.0 && peak[5] < 60.0);
    // x scales with l.
    let p2 = paper_plan(2.0).unwrap();
    assert_eq!(p2.start(), [0.0, 0.5]);
    assert!((p2.moves()[0].to[1] - 1.7).abs() < 1e-15);
    let _ = C2;
}

#[test]
fn errors_name_the_offending_input() {
    let good = Limits::PAPER;
    for (i, field) in rf_traj::LIMIT_FIELDS.iter().enumerate() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut a = good.as_array();
            a[i] = bad;
            let e = Limits::from_array(a).unwrap_err();
            match &e {
                TrajError::InvalidLimit { field: f, value } => {
                    assert_eq!(f, field);
                    assert!(value.to_bits() == bad.to_bits());
                }
                other => panic!("{other:?}"),
            }
            assert!(e.to_string().contains(field), "{e}");
            // Unvalidated limits are caught by the planner too.
            let l = Limits {
                v_y: a[0],
                a_y: a[1],
                j_y: a[2],
                v_x: a[3],
                a_x: a[4],
                j_x: a[5],
            };
            assert!(matches!(
                plan_moves(&[[0.0, 0.0], [1.0, 1.0]], &l, 1.0, 0.003),
                Err(TrajError::InvalidLimit { .. })
            ));
        }
    }
    let wp = [[0.0, 0.0], [1.0, 1.0]];
    assert!(matches!(
        plan_moves(&[], &good, 1.0, 0.003),
        Err(TrajError::NoWaypoints)
    ));
    let e = plan_moves(&[[0.0, 0.0], [1.0, f64::NAN]], &good, 1.0, 0.003).unwrap_err();
    assert!(
        matches!(
            e,
            TrajError::NonFiniteWaypoint {
                index: 1,
                axis: "x",
                ..
            }
        ),
        "{e:?}"
    );
    for d in [-0.1, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            plan_moves(&wp, &good, d, 0.003),
            Err(TrajError::InvalidDwell { index: 0, .. })
        ));
    }
    let e = plan_moves(&wp, &good, vec![1.0, -2.0], 0.003).unwrap_err();
    assert!(
        matches!(e, TrajError::InvalidDwell { index: 1, .. }),
        "{e:?}"
    );
    let e = plan_moves(&wp, &good, vec![1.0, 1.0, 1.0], 0.003).unwrap_err();
    assert!(
        matches!(
            e,
            TrajError::DwellCount {
                moves: 1,
                expected: 2,
                got: 3
            }
        ),
        "{e}"
    );
    for ts in [0.0, -0.003, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            plan_moves(&wp, &good, 1.0, ts),
            Err(TrajError::InvalidTs(_))
        ));
    }
    assert!(matches!(
        plan_moves(&wp, &good, 1e9, 1e-3),
        Err(TrajError::TooManySamples { .. })
    ));
    for l in [0.0, -1.8, f64::NAN] {
        assert!(matches!(
            paper_scenario(l, 0.003),
            Err(TrajError::InvalidBeamLength(_))
        ));
    }
    assert!(matches!(
        paper_scenario(1.8, 0.0),
        Err(TrajError::InvalidTs(_))
    ));
}

#[test]
fn from_samples_validates() {
    let t = vec![0.0, 0.1, 0.2];
    let y = vec![[0.0; 6]; 3];
    let x = vec![[0.0; 3]; 3];
    assert!(rf_traj::Trajectory::from_samples(0.1, t.clone(), y.clone(), x.clone()).is_ok());
    assert!(
        rf_traj::Trajectory::from_samples(0.1, vec![0.0, 0.1, 0.25], y.clone(), x.clone()).is_err()
    );
    assert!(rf_traj::Trajectory::from_samples(0.1, t.clone(), y[..2].to_vec(), x.clone()).is_err());
    let mut yn = y.clone();
    yn[1][3] = f64::NAN;
    assert!(rf_traj::Trajectory::from_samples(0.1, t.clone(), yn, x.clone()).is_err());
    assert!(rf_traj::Trajectory::from_samples(0.0, t, y, x).is_err());
}

#[test]
fn industrial_scenario_fits_a_30_m_mast() {
    use rf_traj::{industrial_plan, industrial_scenario, INDUSTRIAL_DWELL};
    let l = 30.0;
    let plan = industrial_plan(l).unwrap();
    let traj = industrial_scenario(l, 0.003).unwrap();
    assert_eq!(traj.plan.as_ref(), Some(&plan));
    assert_eq!(plan.start(), [0.0, 7.5]);
    let m = plan.moves();
    assert_eq!(m.len(), 4);
    let lim = Limits::INDUSTRIAL;
    // Each axis' own minimum time; the move takes the longer one, and the two
    // are within a second of each other (the axes are used together).
    let ty = rf_traj::axis_min_time(15.0, lim.v_y, lim.a_y, lim.j_y).0;
    let tx = rf_traj::axis_min_time(0.2 * l, lim.v_x, lim.a_x, lim.j_x).0;
    assert!((ty - tx).abs() < 1.0, "t_y {ty} t_x {tx}");
    for mv in m {
        assert!((mv.duration() - ty.max(tx)).abs() < 1e-9);
        let pk = mv.peaks();
        assert!(pk[0] <= lim.v_y + 1e-12 && pk[1] <= lim.a_y + 1e-12 && pk[2] <= lim.j_y + 1e-9);
        assert!(pk[3] <= lim.v_x + 1e-12 && pk[4] <= lim.a_x + 1e-12 && pk[5] <= lim.j_x + 1e-9);
    }
    let expect = 5.0 * INDUSTRIAL_DWELL + 4.0 * ty.max(tx);
    assert!((plan.duration() - expect).abs() < 1e-9);
}
