//! The horizontal law is a seam: every law runs on the same estimator,
//! design model, reference and vertical channel, and the MPC through the
//! seam is the controller it was before.

mod common;

use common::config;
use nalgebra::{DMatrix, DVector, Matrix4, Vector4};
use rf_control::lqr_preview::{solve_dare, LqrPreview};
use rf_control::reference::discrete_model;
use rf_control::{
    simulate, simulate_with_plant, ControllerConfig, HorizontalLaw, LqrTuning, PlantModel,
    PlantSettings, SimConfig, SimResult,
};
use rf_model::plant::DesignPlant;
use rf_model::Params;

/// The robust preset's closed loop on the mismatched truth plant with rig
/// sensors, noise and a two-sample delay.
fn on_mismatched_truth(cfg: ControllerConfig) -> SimResult {
    let p = Params::lab_rig();
    let plant_p = p
        .with("m_K", p.m_K * 1.2)
        .unwrap()
        .with("E", p.E * 0.95)
        .unwrap();
    let traj = rf_traj::paper_scenario(p.l, cfg.ts).unwrap();
    let sim = PlantSettings {
        kind: PlantModel::Truth,
        noise: true,
        delay_steps: 2,
        seed: 7,
        ..PlantSettings::default()
    }
    .sim_config(Some(plant_p))
    .unwrap();
    simulate(&traj, &p, &cfg, &sim).unwrap()
}

/// The paper's controller with the horizontal law `law`.
fn paper_with(law: HorizontalLaw) -> ControllerConfig {
    ControllerConfig {
        law,
        ..ControllerConfig::paper()
    }
}

/// The paper's closed loop on the design plant with the state measured.
fn on_design(cfg: ControllerConfig) -> SimResult {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, cfg.ts).unwrap();
    let sim = PlantSettings::default().sim_config(None).unwrap();
    simulate(&traj, &p, &cfg, &sim).unwrap()
}

/// FNV-1a over the bits of the recorded commands and outputs.
fn digest(r: &SimResult) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for s in [&r.u_y, &r.u_x, &r.y_K, &r.x_K, &r.v_1] {
        for v in s.iter() {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// The digests were recorded with the controller as it was before the law
/// became a setting (the MPC and the `mpc = false` feedforward inline in
/// `Controller::cycle`). They change only if the controller's numbers do,
/// or if the simulated plant's (then re-record them from the commit before
/// and compare again). The robust row was re-recorded when the modal
/// observer's κ grid moved to fixed-size arithmetic (rounding only).
#[test]
fn mpc_and_feedforward_through_the_seam_reproduce_their_rows_bit_for_bit() {
    let robust = on_mismatched_truth(ControllerConfig::robust());
    assert_eq!(robust.u_y.len(), 4129);
    assert_eq!(digest(&robust), 0x6a65_eb21_b017_e955, "robust MPC row");
    let ff = |base| ControllerConfig {
        law: HorizontalLaw::FeedforwardOnly,
        ..base
    };
    for (r, expected, row) in [
        (
            on_mismatched_truth(ff(ControllerConfig::robust())),
            0xc64f_5985_fba5_165b,
            "feedforward row",
        ),
        (
            on_design(ControllerConfig::paper()),
            0xba7f_8d8e_c387_6cfb,
            "paper MPC row",
        ),
        (
            on_design(ff(ControllerConfig::paper())),
            0xdfa3_ef90_3645_9ecc,
            "paper feedforward row",
        ),
    ] {
        assert_eq!(digest(&r), expected, "{row}");
    }
}

#[test]
fn the_vertical_channel_is_the_same_for_every_law() {
    // Eq. (16) fed the same estimate: on the design plant with the state
    // measured the cage's commands do not depend on the horizontal law.
    let base = on_design(ControllerConfig::paper());
    for law in [
        HorizontalLaw::LqrPreview,
        HorizontalLaw::Flatness2Dof,
        HorizontalLaw::FeedforwardOnly,
        HorizontalLaw::QpMpc,
    ] {
        let r = on_design(paper_with(law));
        assert_eq!(r.u_x, base.u_x, "{law:?}");
        assert_ne!(r.u_y, base.u_y, "{law:?} must change the carriage command");
    }
}

fn weight(t: &LqrTuning) -> Matrix4<f64> {
    Matrix4::from_diagonal(&Vector4::new(t.q_y_S, t.q_v_1, t.q_y_S_dot, t.q_v_1_dot))
}

#[test]
fn the_riccati_solution_solves_the_dare() {
    let p = Params::lab_rig();
    let cfg = ControllerConfig::robust();
    let q = weight(&cfg.lqr);
    let r = cfg.lqr.r;
    for kappa in [0.0, 0.37, 1.0] {
        let (a, b) =
            discrete_model(&p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia).unwrap();
        let x = solve_dare(&a, &b, &q, r).unwrap();
        let pb = x * b;
        let res = a.transpose() * x * a
            - (a.transpose() * pb) * (pb.transpose() * a) / (r + b.dot(&pb))
            + q
            - x;
        assert!(
            res.norm() <= 1e-9 * x.norm(),
            "kappa {kappa}: residual {}",
            res.norm()
        );
        assert!(x.symmetric_eigenvalues().min() > 0.0);
        // The closed loop it gives is stable.
        let k = (a.transpose() * pb) / (r + b.dot(&pb));
        let a_cl = a - b * k.transpose();
        let rho = a_cl
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0, "kappa {kappa}: spectral radius {rho}");
    }
}

#[test]
fn lqr_preview_is_the_least_squares_solution_of_its_window() {
    // The same finite-horizon problem solved by brute force: the stacked
    // deviations e = F e_0 + G δu + c, min |Q^½ e|² + r |δu|² with the
    // terminal weight P, as one dense least-squares problem.
    let p = Params::lab_rig();
    let cfg = ControllerConfig {
        horizon: 12,
        ..ControllerConfig::robust()
    };
    let m = cfg.horizon;
    let kappa = 0.4; // a grid point of the 11-point grid: no interpolation
    let (a, b) = discrete_model(&p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia).unwrap();
    let mut lqr = LqrPreview::new(&p, &cfg).unwrap();
    let x_r: Vec<Vector4<f64>> = (0..=m)
        .map(|i| {
            let t = i as f64;
            Vector4::new(
                0.01 * t,
                1e-4 * (0.7 * t).sin(),
                0.3 + 0.01 * t,
                1e-3 * (0.3 * t).cos(),
            )
        })
        .collect();
    let u_d: Vec<f64> = (0..m).map(|i| 0.3 + 0.02 * (i as f64).sin()).collect();
    lqr.reference_mut().copy_from_slice(&x_r);
    let x0 = x_r[0] + Vector4::new(2e-3, -5e-4, 0.02, 0.01);
    let v = lqr.input(kappa, &a, &b, &x0, &u_d);

    let q = weight(&cfg.lqr);
    let pt = solve_dare(&a, &b, &q, cfg.lqr.r).unwrap();
    // Rows: √w-weighted e_1 … e_M (e_0 is fixed), then √r δu.
    let n = 4 * m + m;
    let mut lhs = DMatrix::<f64>::zeros(n, m);
    let mut rhs = DVector::<f64>::zeros(n);
    let sq = |w: &Matrix4<f64>| w.cholesky().unwrap().l().transpose();
    let (sq_q, sq_p) = (sq(&q), sq(&pt));
    let mut e_free = x0 - x_r[0]; // e_i with δu = 0
    let mut cols = vec![Vector4::<f64>::zeros(); m]; // ∂e_i/∂δu_j
    for i in 0..m {
        let w = a * x_r[i] + b * u_d[i] - x_r[i + 1];
        e_free = a * e_free + w;
        for c in cols.iter_mut().take(i) {
            *c = a * *c;
        }
        cols[i] = b;
        let s = if i + 1 == m { sq_p } else { sq_q };
        let row = 4 * i;
        let f = s * e_free;
        for r in 0..4 {
            rhs[row + r] = -f[r];
            for (j, c) in cols.iter().enumerate().take(i + 1) {
                lhs[(row + r, j)] = (s * c)[r];
            }
        }
    }
    for j in 0..m {
        lhs[(4 * m + j, j)] = cfg.lqr.r.sqrt();
    }
    let du = lhs.svd(true, true).solve(&rhs, 1e-14).unwrap();
    let brute = u_d[0] + du[0];
    assert!(
        (v - brute).abs() <= 1e-8 * (1.0 + brute.abs()),
        "recursion {v} vs least squares {brute}"
    );
}

#[test]
fn peer_laws_track_the_paper_scenario_on_the_design_plant() {
    let ff = on_design(paper_with(HorizontalLaw::FeedforwardOnly));
    for law in [
        HorizontalLaw::LqrPreview,
        HorizontalLaw::Flatness2Dof,
        HorizontalLaw::QpMpc,
    ] {
        let r = on_design(paper_with(law));
        let (m, f) = (&r.metrics, &ff.metrics);
        println!("{law:?}: {m:?}");
        // The feedforward alone drifts (its u_d is the continuous model's,
        // the plan's rest error accumulates): feedback must remove most of it.
        assert!(
            m.max_abs_e_y_motion < 0.5 * f.max_abs_e_y_motion,
            "{law:?}: {m:?} vs ff {f:?}"
        );
        assert!(
            m.max_abs_e_y_rest < 0.1 * f.max_abs_e_y_rest,
            "{law:?}: {m:?} vs ff {f:?}"
        );
    }
}

/// The plant starts `offset` beside the plan's start; the plan rests for 2 s.
fn rest_from_offset(cfg: ControllerConfig, offset: f64) -> SimResult {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, cfg.ts).unwrap();
    let y0 = traj.y_at_index(0)[0];
    let x0 = traj.x_at_index(0)[0];
    let mut plant = DesignPlant::new(p, y0 + offset, x0, 4).unwrap();
    simulate_with_plant(&traj, &p, &cfg, &SimConfig::default(), &mut plant).unwrap()
}

#[test]
fn feedback_laws_remove_an_initial_carriage_offset_the_feedforward_keeps() {
    let offset = 5e-3;
    let k_end = 300; // 0.9 s, before the first move starts at 1 s
    let ff = rest_from_offset(paper_with(HorizontalLaw::FeedforwardOnly), offset);
    let e_ff = (ff.y_K[k_end] - ff.y_Kd[k_end]).abs();
    assert!(
        (e_ff - offset).abs() < 1e-4,
        "feedforward keeps the offset: {e_ff}"
    );
    for law in [
        HorizontalLaw::Mpc,
        HorizontalLaw::LqrPreview,
        HorizontalLaw::Flatness2Dof,
    ] {
        let r = rest_from_offset(
            ControllerConfig {
                law,
                reference: rf_control::ReferenceMethod::Blended,
                ..ControllerConfig::paper()
            },
            offset,
        );
        let e = (r.y_K[k_end] - r.y_Kd[k_end]).abs();
        println!("{law:?}: |e_y| at 0.9 s = {e:e}");
        assert!(e < 0.1 * offset, "{law:?}: |e_y| at 0.9 s = {e}");
    }
}

#[test]
fn bad_peer_tuning_is_an_error_naming_the_field() {
    for (cfg, field) in [
        (config(|c| c.lqr.r = 0.0), "lqr.r"),
        (config(|c| c.lqr.kappa_points = 1), "lqr.kappa_points"),
        (config(|c| c.flatness.k_p = f64::NAN), "flatness.k_p"),
    ] {
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}
