//! The QP's solution against independent references: a dense KKT solve of
//! the same problem (every active set enumerated when bounds bind) and the
//! stationary LQR gain of the Riccati solution.

use nalgebra::{DMatrix, DVector, Matrix2, SMatrix, SVector, Vector2};
use qp_mpc::{QpError, QpSettings, QpStatus, TrackingQp};

const M: usize = 6;

/// A lightly damped oscillator, Euler-discretised with t_s = 0.05 s,
/// velocity-driven like a carriage with one elastic coordinate.
fn model(omega: f64) -> (Matrix2<f64>, Vector2<f64>) {
    let ts = 0.05;
    let a = Matrix2::new(1.0, ts, -omega * omega * ts, 1.0 - 0.1 * ts);
    (a, Vector2::new(0.0, ts * omega * omega))
}

fn weights() -> (Matrix2<f64>, f64, Matrix2<f64>) {
    let q = Matrix2::new(10.0, 1.0, 1.0, 2.0);
    let p = Matrix2::new(40.0, 3.0, 3.0, 8.0);
    (q, 0.5, p)
}

/// The QP in dense form over z = (δu, e_1..e_M): cost ½ z' H z and
/// equality constraints G z = g.
struct Dense {
    h: DMatrix<f64>,
    g: DMatrix<f64>,
    rhs: DVector<f64>,
}

fn dense<const N: usize>(
    a: &[SMatrix<f64, N, N>],
    b: &[SVector<f64, N>],
    q: &SMatrix<f64, N, N>,
    r: f64,
    p: &SMatrix<f64, N, N>,
    e0: &SVector<f64, N>,
    w: &[SVector<f64, N>],
) -> Dense {
    let m = a.len();
    let nz = m * (N + 1);
    let mut h = DMatrix::zeros(nz, nz);
    for i in 0..m {
        h[(i, i)] = 2.0 * r;
        let wgt = if i + 1 == m { p } else { q };
        let base = m + i * N;
        for rr in 0..N {
            for c in 0..N {
                h[(base + rr, base + c)] = 2.0 * wgt[(rr, c)];
            }
        }
    }
    let mut g = DMatrix::zeros(N * m, nz);
    let mut rhs = DVector::zeros(N * m);
    for i in 0..m {
        for rr in 0..N {
            g[(i * N + rr, m + i * N + rr)] = 1.0;
            g[(i * N + rr, i)] = -b[i][rr];
            if i > 0 {
                for c in 0..N {
                    g[(i * N + rr, m + (i - 1) * N + c)] = -a[i][(rr, c)];
                }
            }
        }
        let extra = if i == 0 { a[0] * e0 } else { SVector::zeros() };
        for rr in 0..N {
            rhs[i * N + rr] = w[i][rr] + extra[rr];
        }
    }
    Dense { h, g, rhs }
}

/// min ½ z'Hz s.t. Gz = g and δu_i = fixed_i for the fixed stages, by one
/// KKT solve; returns z and the multipliers of the fixed inputs.
fn kkt(d: &Dense, fixed: &[Option<f64>]) -> (DVector<f64>, Vec<f64>) {
    let nz = d.h.nrows();
    let fixed_idx: Vec<usize> = (0..fixed.len()).filter(|&i| fixed[i].is_some()).collect();
    let ne = d.g.nrows() + fixed_idx.len();
    let mut k = DMatrix::zeros(nz + ne, nz + ne);
    let mut rhs = DVector::zeros(nz + ne);
    k.view_mut((0, 0), (nz, nz)).copy_from(&d.h);
    k.view_mut((nz, 0), (d.g.nrows(), nz)).copy_from(&d.g);
    k.view_mut((0, nz), (nz, d.g.nrows()))
        .copy_from(&d.g.transpose());
    rhs.rows_mut(nz, d.g.nrows()).copy_from(&d.rhs);
    for (j, &i) in fixed_idx.iter().enumerate() {
        let row = nz + d.g.nrows() + j;
        k[(row, i)] = 1.0;
        k[(i, row)] = 1.0;
        rhs[row] = fixed[i].unwrap_or(0.0);
    }
    let sol = k.lu().solve(&rhs).expect("regular KKT system");
    let mult = (0..fixed_idx.len())
        .map(|j| sol[nz + d.g.nrows() + j])
        .collect();
    (sol.rows(0, nz).into_owned(), mult)
}

fn cost(d: &Dense, z: &DVector<f64>) -> f64 {
    0.5 * z.dot(&(&d.h * z))
}

/// The exact box-constrained optimum by enumerating all 3^M active sets.
fn brute_force(d: &Dense, lo: &[f64], hi: &[f64]) -> DVector<f64> {
    let m = lo.len();
    let mut best: Option<(f64, DVector<f64>)> = None;
    for code in 0..3usize.pow(m as u32) {
        let mut c = code;
        let fixed: Vec<Option<f64>> = (0..m)
            .map(|i| {
                let s = c % 3;
                c /= 3;
                match s {
                    0 => None,
                    1 => Some(lo[i]),
                    _ => Some(hi[i]),
                }
            })
            .collect();
        let (z, _) = kkt(d, &fixed);
        let feasible = (0..m).all(|i| z[i] >= lo[i] - 1e-12 && z[i] <= hi[i] + 1e-12);
        if feasible {
            let j = cost(d, &z);
            if best.as_ref().is_none_or(|(bj, _)| j < *bj) {
                best = Some((j, z));
            }
        }
    }
    best.expect("a feasible active set").1
}

/// Stage models and reference mismatches of a time-varying case.
type Case = (Vec<Matrix2<f64>>, Vec<Vector2<f64>>, Vec<Vector2<f64>>);

fn ltv_case() -> Case {
    let mut a = vec![];
    let mut b = vec![];
    let mut w = vec![];
    for i in 0..M {
        let (ai, bi) = model(3.0 + 0.4 * i as f64);
        a.push(ai);
        b.push(bi);
        w.push(Vector2::new(
            0.01 * (i as f64 - 2.0),
            -0.02 * (i % 2) as f64,
        ));
    }
    (a, b, w)
}

fn build(a: &[Matrix2<f64>], b: &[Vector2<f64>]) -> TrackingQp<2> {
    let (q, r, p) = weights();
    let mut qp = TrackingQp::new(M, &q, r, &p, &a[0], &b[0], QpSettings::default()).expect("qp");
    for i in 0..M {
        qp.set_stage(i, &a[i], &b[i]).expect("stage");
    }
    qp
}

/// The time-varying case from `e0`: the QP, the mismatches w and its dense form.
fn ltv_problem(e0: Vector2<f64>) -> (TrackingQp<2>, Vec<Vector2<f64>>, Dense) {
    let (a, b, w) = ltv_case();
    let (q, r, p) = weights();
    let d = dense(&a, &b, &q, r, &p, &e0, &w);
    (build(&a, &b), w, d)
}

#[test]
fn inactive_bounds_give_the_equality_constrained_optimum() {
    let (mut qp, w, d) = ltv_problem(Vector2::new(0.3, -0.2));
    let (lo, hi) = ([-100.0; M], [100.0; M]);
    let mut du = vec![0.0; M];
    let info = qp
        .solve(&Vector2::new(0.3, -0.2), &w, &lo, &hi, &mut du)
        .expect("solve");
    assert_eq!(info.status, QpStatus::Solved);
    assert_eq!(info.active, 0);
    let (z, _) = kkt(&d, &[None; M]);
    let scale = z.rows(0, M).amax();
    for i in 0..M {
        assert!(
            (du[i] - z[i]).abs() <= 1e-6 * scale,
            "{i}: {} vs {}",
            du[i],
            z[i]
        );
    }
}

#[test]
fn binding_bounds_give_the_enumerated_optimum_and_hold_exactly() {
    let e0 = Vector2::new(1.5, -0.4);
    let (mut qp, w, d) = ltv_problem(e0);
    let (free, _) = kkt(&d, &[None; M]);
    // A box that cuts the unconstrained plan: asymmetric, per stage.
    let peak = free.rows(0, M).amax();
    let lo: Vec<f64> = (0..M).map(|i| -0.3 * peak - 0.01 * i as f64).collect();
    let hi: Vec<f64> = (0..M).map(|i| 0.4 * peak + 0.02 * i as f64).collect();
    assert!(
        (0..M).any(|i| free[i] < lo[i] || free[i] > hi[i]),
        "bounds must bind"
    );
    let mut du = vec![0.0; M];
    let info = qp.solve(&e0, &w, &lo, &hi, &mut du).expect("solve");
    assert_eq!(info.status, QpStatus::Solved);
    let z = brute_force(&d, &lo, &hi);
    let mut at_bound = 0;
    for i in 0..M {
        assert!(
            du[i] >= lo[i] && du[i] <= hi[i],
            "{i}: {} outside [{}, {}]",
            du[i],
            lo[i],
            hi[i]
        );
        assert!(
            (du[i] - z[i]).abs() <= 1e-6 * peak,
            "{i}: {} vs {}",
            du[i],
            z[i]
        );
        if (z[i] - lo[i]).abs() < 1e-12 || (z[i] - hi[i]).abs() < 1e-12 {
            at_bound += 1;
        }
    }
    assert!(at_bound >= 1);
    assert_eq!(info.active, at_bound);
}

/// P of the DARE by Riccati iteration in Joseph form (a reference
/// independent of any doubling algorithm).
fn dare(a: &Matrix2<f64>, b: &Vector2<f64>, q: &Matrix2<f64>, r: f64) -> Matrix2<f64> {
    let mut p = *q;
    for _ in 0..20_000 {
        let k = (b.transpose() * p * a) / (r + b.dot(&(p * b)));
        let a_cl = a - b * k;
        p = a_cl.transpose() * p * a_cl + q + k.transpose() * k * r;
        p = (p + p.transpose()) * 0.5;
    }
    p
}

#[test]
fn dare_terminal_weight_gives_the_stationary_lqr_gain() {
    let (a, b) = model(4.0);
    let (q, r, _) = weights();
    let p = dare(&a, &b, &q, r);
    let mut qp = TrackingQp::new(M, &q, r, &p, &a, &b, QpSettings::default()).expect("qp");
    let k = (a.transpose() * p * b) / (r + b.dot(&(p * b)));
    let w = vec![Vector2::zeros(); M];
    let mut du = vec![0.0; M];
    for e0 in [Vector2::new(0.2, 0.0), Vector2::new(-0.05, 0.3)] {
        qp.solve(&e0, &w, &[-50.0; M], &[50.0; M], &mut du)
            .expect("solve");
        let lqr = -k.dot(&e0);
        assert!(
            (du[0] - lqr).abs() <= 1e-6 * lqr.abs().max(1e-3),
            "{} vs {lqr}",
            du[0]
        );
        // The whole plan is the closed loop of the stationary gain.
        let mut e = e0;
        for (i, &d) in du.iter().enumerate() {
            let u = -k.dot(&e);
            assert!((d - u).abs() <= 1e-6 * lqr.abs(), "stage {i}: {d} vs {u}");
            e = a * e + b * u;
        }
    }
}

#[test]
fn set_all_and_terminal_weight_updates_take_effect() {
    let (a1, b1) = model(3.0);
    let (a2, b2) = model(5.0);
    let (q, r, p) = weights();
    let e0 = Vector2::new(0.3, 0.1);
    let w = vec![Vector2::new(0.001, 0.0); M];
    let (lo, hi) = (vec![-10.0; M], vec![10.0; M]);
    // Built at one model and weight, then updated, versus built at the other.
    let mut updated = TrackingQp::new(M, &q, r, &p, &a1, &b1, QpSettings::default()).expect("qp");
    updated.set_all(&a2, &b2).expect("set_all");
    updated.set_terminal_weight(&(p * 3.0)).expect("p");
    let mut fresh =
        TrackingQp::new(M, &q, r, &(p * 3.0), &a2, &b2, QpSettings::default()).expect("qp");
    let (mut u1, mut u2) = (vec![0.0; M], vec![0.0; M]);
    updated.solve(&e0, &w, &lo, &hi, &mut u1).expect("solve");
    fresh.solve(&e0, &w, &lo, &hi, &mut u2).expect("solve");
    for i in 0..M {
        assert!(
            (u1[i] - u2[i]).abs() <= 1e-7 * u2[0].abs(),
            "{i}: {} vs {}",
            u1[i],
            u2[i]
        );
    }
}

#[test]
fn repeated_solves_are_bit_identical() {
    let (a, b, w) = ltv_case();
    let e0 = Vector2::new(1.5, -0.4);
    let lo = vec![-0.5; M];
    let hi = vec![0.5; M];
    let run = || {
        let mut qp = build(&a, &b);
        let mut out = vec![];
        let mut du = vec![0.0; M];
        for k in 0..3 {
            let e = e0 * (1.0 - 0.3 * k as f64);
            qp.solve(&e, &w, &lo, &hi, &mut du).expect("solve");
            out.extend(du.iter().map(|v| v.to_bits()));
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let (a, b) = model(3.0);
    let (q, r, p) = weights();
    let bad = QpSettings {
        tol_feas: 0.0,
        ..QpSettings::default()
    };
    match TrackingQp::new(M, &q, r, &p, &a, &b, bad) {
        Err(QpError::InvalidSetting { field, .. }) => assert_eq!(field, "qp_mpc.tol_feas"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        TrackingQp::new(M, &q, 0.0, &p, &a, &b, QpSettings::default()),
        Err(QpError::InvalidSetting { field: "r", .. })
    ));
    let mut qp = TrackingQp::new(M, &q, r, &p, &a, &b, QpSettings::default()).expect("qp");
    let w = vec![Vector2::zeros(); M];
    let mut du = vec![0.0; M];
    let e0 = Vector2::new(0.1, 0.0);
    assert!(matches!(
        qp.solve(&e0, &w[..2], &[0.0; M], &[1.0; M], &mut du),
        Err(QpError::LengthMismatch { what: "w", .. })
    ));
    let mut lo = vec![-1.0; M];
    lo[3] = 2.0;
    assert!(matches!(
        qp.solve(&e0, &w, &lo, &[1.0; M], &mut du),
        Err(QpError::InvalidBounds { stage: 3, .. })
    ));
    assert!(matches!(
        qp.solve(
            &Vector2::new(f64::NAN, 0.0),
            &w,
            &[-1.0; M],
            &[1.0; M],
            &mut du
        ),
        Err(QpError::NonFinite { what: "e0" })
    ));
}
