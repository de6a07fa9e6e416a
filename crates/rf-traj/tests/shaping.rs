//! Input shaping in the planner: a shaped move leaves a mode of its design
//! frequency at rest (integrated independently, RK4 on the base-excited
//! oscillator), the residual over a frequency error follows the textbook
//! curve, and the shaped plan keeps the planner's invariants.

use rf_traj::{from_csv_str, to_csv_string, Dwell, Limits, Plan, Shaper};

/// A horizontal move of 1 m at a fixed height, 1 s dwells.
fn one_move() -> Plan {
    Plan::new(
        &[[0.0, 0.5], [1.0, 0.5]],
        &Limits::PAPER,
        &Dwell::Uniform(1.0),
    )
    .unwrap()
}

/// The residual vibration amplitude at `t_end` of the oscillator
/// `q̈ + 2ζω q̇ + ω² q = −ÿ(t)` driven by the plan's `y` from rest,
/// `√(q² + ((q̇ + ζωq)/ω_d)²)`, by RK4 with step `h`.
fn residual(plan: &Plan, f: f64, zeta: f64, t_end: f64, h: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let rhs = |t: f64, q: [f64; 2]| {
        [
            q[1],
            -plan.eval_y(t)[2] - 2.0 * zeta * w * q[1] - w * w * q[0],
        ]
    };
    let n = (t_end / h).round() as usize;
    let h = t_end / n as f64;
    let mut q = [0.0, 0.0];
    for i in 0..n {
        let t = i as f64 * h;
        let k1 = rhs(t, q);
        let k2 = rhs(
            t + h / 2.0,
            [q[0] + h / 2.0 * k1[0], q[1] + h / 2.0 * k1[1]],
        );
        let k3 = rhs(
            t + h / 2.0,
            [q[0] + h / 2.0 * k2[0], q[1] + h / 2.0 * k2[1]],
        );
        let k4 = rhs(t + h, [q[0] + h * k3[0], q[1] + h * k3[1]]);
        for j in 0..2 {
            q[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    q[0].hypot((q[1] + zeta * w * q[0]) / wd)
}

#[test]
fn a_shaped_move_leaves_its_design_mode_at_rest() {
    let plan = one_move();
    // A mode whose period is comparable to the move, so the unshaped move
    // leaves a large residual.
    for (f, zeta) in [(2.0, 0.0), (2.98, 0.02), (1.3, 0.1)] {
        for sh in [Shaper::zv(f, zeta).unwrap(), Shaper::zvd(f, zeta).unwrap()] {
            let shaped = plan.shaped(&[Some(sh)]).unwrap();
            let t_end = shaped.duration();
            let bare = residual(&plan, f, zeta, t_end, 1e-4);
            let left = residual(&shaped, f, zeta, t_end, 1e-4);
            assert!(bare > 1e-4, "f={f}: unshaped residual {bare}");
            assert!(
                left < 1e-9 * bare.max(1.0) && left / bare < 1e-7,
                "f={f}: {left} of {bare}"
            );
        }
    }
}

#[test]
fn zvd_sensitivity_matches_the_textbook_curve() {
    let plan = one_move();
    let f0 = 2.0;
    for zeta in [0.0, 0.05] {
        let sh = Shaper::zvd(f0, zeta).unwrap();
        let shaped = plan.shaped(&[Some(sh)]).unwrap();
        let t_end = shaped.duration();
        for ratio in [0.6, 0.8, 0.9, 1.1, 1.25, 1.5] {
            let f = f0 * ratio;
            let measured =
                residual(&shaped, f, zeta, t_end, 1e-4) / residual(&plan, f, zeta, t_end, 1e-4);
            let textbook = sh.residual(f, zeta).unwrap();
            assert!(
                (measured - textbook).abs() < 1e-6,
                "f/f0={ratio} zeta={zeta}: {measured} vs {textbook}"
            );
            if zeta == 0.0 {
                let c = (std::f64::consts::FRAC_PI_2 * ratio).cos();
                assert!(
                    (measured - c * c).abs() < 1e-6,
                    "f/f0={ratio}: {measured} vs cos² {}",
                    c * c
                );
            }
        }
    }
}

#[test]
fn shaping_adds_move_time_and_keeps_the_dwells() {
    let wp = [
        [0.0, 0.45],
        [1.5, 1.53],
        [0.0, 0.45],
        [0.0, 0.45],
        [1.5, 1.53],
    ];
    let plan = Plan::new(&wp, &Limits::PAPER, &Dwell::Uniform(1.0)).unwrap();
    let sh = Shaper::zvd(3.0, 0.02).unwrap();
    let shaped = plan.shaped(&[Some(sh), None, Some(sh), Some(sh)]).unwrap();
    let (m0, m1) = (plan.moves(), shaped.moves());
    let td = sh.duration();
    // Move 0 shaped, move 1 not, move 2 a zero move (stays unshaped), move 3 shaped.
    assert_eq!(m1[0].t_start, m0[0].t_start);
    assert!((m1[0].duration() - (m0[0].duration() + td)).abs() < 1e-12);
    assert_eq!(m1[0].added_time(), td);
    assert!(m1[0].base_duration() >= m0[0].duration());
    assert!(m1[1].shaper.is_none() && m1[2].shaper.is_none());
    assert_eq!(m1[2].duration(), 0.0);
    assert!(m1[1].duration() >= m0[1].duration());
    for i in 1..4 {
        let gap0 = m0[i].t_start - m0[i - 1].t_end;
        let gap1 = m1[i].t_start - m1[i - 1].t_end;
        assert!((gap0 - gap1).abs() < 1e-12, "dwell {i}");
    }
    assert!((shaped.duration() - (plan.duration() + 2.0 * td)).abs() < 1e-12);
    assert_eq!(shaped.end_position(), plan.end_position());
    // x follows the unshaped polynomial from the (shifted) start.
    for i in 0..=100 {
        let t = m0[1].t_start + m0[1].duration() * i as f64 / 100.0;
        let shift = m1[1].t_start - m0[1].t_start;
        let (a, b) = (plan.eval_x(t), shaped.eval_x(t + shift));
        for j in 0..3 {
            assert!(
                (a[j] - b[j]).abs() < 1e-9 * (1.0 + a[j].abs()),
                "x{j} at {t}"
            );
        }
    }
    // Rest (derivatives 1..4 zero) at every shaped move's start and arrival,
    // and exactly the waypoint after arrival.
    for m in [m1[0], m1[3]] {
        for t in [m.t_start, m.t_end] {
            let y = shaped.eval_y(t);
            for (k, v) in y.iter().enumerate().take(5).skip(1) {
                assert!(v.abs() < 1e-9, "y{k} at {t}: {v}");
            }
        }
        assert_eq!(shaped.eval_y(m.t_end)[0], m.to[0]);
    }
    // The derivatives are those of the position (central differences), and
    // never exceed the unshaped move's analytic peaks.
    let peaks = m0[0].peaks();
    let h = 1e-5;
    let mut t = m1[0].t_start + 0.003;
    while t < m1[0].t_end - 0.003 {
        let (a, c, b) = (shaped.eval_y(t - h), shaped.eval_y(t), shaped.eval_y(t + h));
        for k in 0..4 {
            let fd = (b[k] - a[k]) / (2.0 * h);
            assert!(
                (fd - c[k + 1]).abs() < 1e-5 * (1.0 + c[k + 1].abs()),
                "y{} at {t}",
                k + 1
            );
        }
        for k in 0..3 {
            assert!(
                c[k + 1].abs() <= peaks[k] * (1.0 + 1e-12),
                "peak y{} at {t}",
                k + 1
            );
        }
        t += 0.0071;
    }
}

#[test]
fn shaping_errors_name_the_rule() {
    let plan = one_move();
    let sh = Shaper::zv(2.0, 0.0).unwrap();
    let e = plan.shaped(&[]).unwrap_err().to_string();
    assert!(e.contains("0 shapers given for 1 moves"), "{e}");
    let e = plan
        .shaped(&[Some(sh)])
        .unwrap()
        .shaped(&[Some(sh)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("move 0 is already shaped"), "{e}");
}

#[test]
fn a_shaped_trajectory_round_trips_through_csv() {
    let wp = [[0.0, 0.45], [1.5, 1.53], [0.2, 0.45]];
    let plan = Plan::new(&wp, &Limits::PAPER, &Dwell::Uniform(0.5)).unwrap();
    let shaped = plan
        .shaped(&[
            Some(Shaper::zvd(2.7, 0.013).unwrap()),
            Some(Shaper::zv(3.1, 0.0).unwrap()),
        ])
        .unwrap();
    let traj = shaped.sample(0.003).unwrap();
    let text = to_csv_string(&traj);
    assert!(text.contains("#   shaper "), "{}", &text[..600]);
    let back = from_csv_str(&text).unwrap();
    assert_eq!(back.plan, traj.plan);
    assert_eq!(back.t.len(), traj.t.len());
    for k in 0..traj.len() {
        assert_eq!(back.y[k], traj.y[k], "y[{k}]");
        assert_eq!(back.x[k], traj.x[k], "x[{k}]");
    }
    let bad = text.replacen("#   shaper ", "#   shaper 0.9@0.0 ", 1);
    let e = from_csv_str(&bad).unwrap_err().to_string();
    assert!(e.contains("column shaper"), "{e}");
}
