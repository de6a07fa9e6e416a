//! The QP-MPC law on the seam: with no bound active it is the LQR with
//! preview (the same finite-horizon problem), with bounds that bind it
//! respects them, and in closed loop it tracks the paper scenario.

use rf_control::{
    simulate, Controller, ControllerConfig, HorizontalLaw, ReferenceMethod, Scheduling, SimResult,
    StateMeasurement,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Params;

/// The first move of the paper scenario, with its dwell before and after
/// (keeps the test short: every cycle is an interior-point solve).
fn first_move(ts: f64) -> rf_traj::Trajectory {
    let p = Params::lab_rig();
    let wps = rf_traj::paper_waypoints(p.l).unwrap();
    rf_traj::Plan::new(
        &wps[..2],
        &rf_traj::Limits::PAPER,
        &rf_traj::Dwell::Uniform(rf_traj::PAPER_DWELL),
    )
    .unwrap()
    .sample(ts)
    .unwrap()
}

fn on_design(cfg: ControllerConfig) -> SimResult {
    let p = Params::lab_rig();
    let traj = first_move(cfg.ts);
    let sim = rf_control::PlantSettings::default()
        .sim_config(None)
        .unwrap();
    simulate(&traj, &p, &cfg, &sim).unwrap()
}

fn law(law: HorizontalLaw, base: ControllerConfig) -> ControllerConfig {
    ControllerConfig { law, ..base }
}

/// Drives the design plant with `lead` and feeds the same measurement to
/// every controller of `others`; returns the commands (v_S) of each, the
/// QP diagnostics of the QP-MPC controllers and the lead's limited cycles.
fn same_measurements(
    lead: ControllerConfig,
    others: &[ControllerConfig],
) -> (Vec<Vec<f64>>, Vec<qp_mpc::QpInfo>, usize) {
    let p = Params::lab_rig();
    let traj = first_move(lead.ts);
    let mut ctrls: Vec<Controller> = std::iter::once(lead)
        .chain(others.iter().copied())
        .map(|c| Controller::new(p, c, &traj).unwrap())
        .collect();
    let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).unwrap();
    let mut out = vec![vec![]; ctrls.len()];
    let mut infos = vec![];
    let mut limited = 0;
    for k in 0..traj.len() {
        let m = StateMeasurement::from_plant(&plant.state());
        let mut lead_cmd = None;
        for (j, c) in ctrls.iter_mut().enumerate() {
            let cmd = c.cycle(k, &m).unwrap();
            out[j].push(cmd.v_S);
            infos.extend(cmd.qp);
            lead_cmd.get_or_insert(cmd);
        }
        let c = lead_cmd.unwrap();
        limited += usize::from(c.saturated);
        plant.step(c.v_S, c.v_K, lead.ts).unwrap();
    }
    (out, infos, limited)
}

#[test]
fn with_no_bound_active_it_is_the_lqr_with_preview() {
    // At a κ of the Riccati grid (0.4 of the 11-point grid) the LQR's
    // stationary gain and preview solve the same finite-horizon problem
    // exactly; between grid points the interpolated P is not a Riccati
    // fixed point and the two differ by the interpolation.
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    for reference in [ReferenceMethod::Paper, ReferenceMethod::Blended] {
        let base = ControllerConfig {
            v_S_max: 100.0, // far beyond the plan: no bound is active
            reference,
            ..ControllerConfig::robust()
        };
        let mut lqr = Controller::new(p, law(HorizontalLaw::LqrPreview, base), &traj).unwrap();
        let mut qp = Controller::new(p, law(HorizontalLaw::QpMpc, base), &traj).unwrap();
        for k in (0..traj.len()).step_by(97) {
            let x_d = lqr.reference().x_d[k];
            let s = (k as f64 * 0.37).sin();
            let m = StateMeasurement {
                y_S: x_d[0] + 2e-3 * s,
                v_1: x_d[1] - 3e-4 * s,
                y_S_dot: x_d[2] + 0.02 * s,
                v_1_dot: x_d[3] + 0.01,
                x_K: 0.4 * p.l,
                x_K_dot: 0.0,
            };
            let (a, b) = (lqr.cycle(k, &m).unwrap(), qp.cycle(k, &m).unwrap());
            let info = b.qp.unwrap();
            assert_eq!(info.active, 0);
            assert!(
                (a.v_S - b.v_S).abs() <= 1e-7 * (1.0 + a.v_S.abs()),
                "{reference:?} k = {k}: LQR {} vs QP {}",
                a.v_S,
                b.v_S
            );
        }
    }
}

#[test]
fn binding_bounds_are_respected_and_change_the_plan_not_only_the_first_input() {
    // The paper scenario's moves peak near 2.0 m/s on the carriage: 1.5 m/s binds.
    let v_max = 1.5;
    let base = ControllerConfig {
        v_S_max: v_max,
        // The state measured: with a Kalman observer the loop subtracts the
        // estimated input disturbance after the law, and clamps that sum.
        observer: rf_control::ObserverKind::State,
        ..ControllerConfig::robust()
    };
    let qp = law(HorizontalLaw::QpMpc, base);
    let (u, infos, limited) = same_measurements(qp, &[law(HorizontalLaw::LqrPreview, base)]);
    assert!(u[0].iter().all(|v| v.abs() <= v_max));
    // The QP never asks for more than the limit: no command of it is limited.
    assert_eq!(limited, 0);
    let bound_cycles = infos.iter().filter(|i| i.active > 0).count();
    assert!(bound_cycles > 100, "bounds bind in {bound_cycles} cycles");
    // The clipped LQR and the QP differ where bounds bind: the QP plans
    // around the limit over its horizon.
    let differ = u[0]
        .iter()
        .zip(&u[1])
        .filter(|(a, b)| (*a - *b).abs() > 1e-3)
        .count();
    assert!(differ > 10, "{differ} cycles differ by > 1 mm/s");
    let r = on_design(qp);
    assert!(
        r.metrics.max_abs_u_y <= v_max && r.saturated == 0,
        "{}",
        r.saturated
    );
}

#[test]
fn planned_kappa_tracks_better_than_frozen_on_the_design_plant() {
    // (Tracking against the feedforward alone: law_seam.rs, with the other peers.)
    let frozen = law(HorizontalLaw::QpMpc, ControllerConfig::paper());
    let planned = ControllerConfig {
        scheduling: Scheduling::Planned,
        ..frozen
    };
    let (f, p) = (on_design(frozen).metrics, on_design(planned).metrics);
    println!("frozen {f:?}\nplanned {p:?}");
    assert!(
        p.max_abs_e_y_motion < 0.8 * f.max_abs_e_y_motion,
        "{p:?} vs {f:?}"
    );
    assert!(p.max_abs_u_y <= planned.v_S_max && f.max_abs_u_y <= frozen.v_S_max);
}

#[test]
fn runs_and_clones_are_bit_identical() {
    let cfg = ControllerConfig {
        v_S_max: 2.0,
        ..law(HorizontalLaw::QpMpc, ControllerConfig::robust())
    };
    let a = on_design(cfg);
    let b = on_design(cfg);
    assert_eq!(a.u_y, b.u_y);
    // A cloned controller (a new solver set up the same way) continues
    // with the same commands.
    let p = Params::lab_rig();
    let traj = first_move(cfg.ts);
    let mut c1 = Controller::new(p, cfg, &traj).unwrap();
    let m = StateMeasurement {
        x_K: traj.x[0][0],
        y_S: 0.01,
        ..StateMeasurement::default()
    };
    c1.cycle(0, &m).unwrap();
    let mut c2 = c1.clone();
    for k in 1..5 {
        assert_eq!(
            c1.cycle(k, &m).unwrap().v_S.to_bits(),
            c2.cycle(k, &m).unwrap().v_S.to_bits()
        );
    }
}

#[test]
fn bad_solver_settings_are_an_error_naming_the_field() {
    for (s, field) in [
        (
            qp_mpc::QpSettings {
                max_iter: 0,
                ..Default::default()
            },
            "qp_mpc.max_iter",
        ),
        (
            qp_mpc::QpSettings {
                tol_gap_rel: f64::NAN,
                ..Default::default()
            },
            "qp_mpc.tol_gap_rel",
        ),
    ] {
        let cfg = ControllerConfig {
            qp_mpc: s,
            ..ControllerConfig::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}
