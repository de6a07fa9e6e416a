#![allow(non_snake_case)]

//! Input shaping of the plan on the design model: the shaper tuned to the
//! model's first mode at the move's κ leaves the beam at rest; the
//! controller's reference is the shaped carriage plan; the run and its
//! metrics follow the shaped plan.

use rf_control::reference::Reference;
use rf_control::settings::{ShaperKappa, ShaperKind};
use rf_control::shaping::{move_shaper, shape_trajectory};
use rf_control::{simulate, ControlError, ControllerConfig, HorizontalLaw, SimConfig};
use rf_model::{CageInertia, DesignModel, Params};
use rf_traj::{plan_moves, Dwell, Limits, Plan, Trajectory};

fn cfg(shaper: ShaperKind) -> ControllerConfig {
    ControllerConfig {
        shaper,
        cage_inertia: CageInertia::FromEnergy,
        ..ControllerConfig::default()
    }
}

/// The continuous design model at fixed κ driven by the drive-lag
/// feedforward v_S(t) = ẏ(t) + T_1y ÿ(t) of `plan`'s y from rest, RK4 with
/// step `h` until `t_end`: the first mode's amplitude √(v_1² + (v̇_1/ω)²) there.
fn beam_residual(plan: &Plan, p: &Params, kappa: f64, t_end: f64, h: f64) -> f64 {
    let m = DesignModel::new(*p, CageInertia::FromEnergy)
        .state_space(kappa)
        .unwrap();
    let (f, _) = DesignModel::new(*p, CageInertia::FromEnergy)
        .first_mode(kappa)
        .unwrap();
    let w = 2.0 * std::f64::consts::PI * f;
    let u = |t: f64| {
        let y = plan.eval_y(t);
        y[1] + p.T_1y * y[2]
    };
    let rhs = |t: f64, x: &nalgebra::Vector4<f64>| m.a * x + m.b * u(t);
    let n = (t_end / h).round() as usize;
    let h = t_end / n as f64;
    let mut x = nalgebra::Vector4::new(plan.eval_y(0.0)[0], 0.0, 0.0, 0.0);
    for i in 0..n {
        let t = i as f64 * h;
        let k1 = rhs(t, &x);
        let k2 = rhs(t + h / 2.0, &(x + k1 * (h / 2.0)));
        let k3 = rhs(t + h / 2.0, &(x + k2 * (h / 2.0)));
        let k4 = rhs(t + h, &(x + k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x[1].hypot(x[3] / w)
}

#[test]
fn zv_and_zvd_on_the_design_mode_leave_no_residual_vibration() {
    let p = Params::lab_rig();
    for x_K in [0.3, 1.2, 1.7] {
        let plan = Plan::new(
            &[[0.0, x_K], [1.5, x_K]],
            &Limits::PAPER,
            &Dwell::Uniform(0.5),
        )
        .unwrap();
        let kappa = x_K / p.l;
        for kind in [ShaperKind::Zv, ShaperKind::Zvd] {
            let sh = move_shaper(&plan.moves()[0], &p, &cfg(kind))
                .unwrap()
                .unwrap();
            let shaped = plan.shaped(&[Some(sh)]).unwrap();
            let t_end = shaped.duration();
            let bare = beam_residual(&plan, &p, kappa, t_end, 2e-5);
            let left = beam_residual(&shaped, &p, kappa, t_end, 2e-5);
            assert!(bare > 1e-5, "x_K={x_K}: unshaped residual {bare} m");
            assert!(
                left < 1e-7 * bare,
                "x_K={x_K} {kind:?}: {left} m of {bare} m"
            );
        }
    }
}

#[test]
fn the_shaper_kappa_picks_the_moves_start_mean_or_end() {
    let p = Params::lab_rig();
    let plan = Plan::new(
        &[[0.0, 0.45], [1.5, 1.53]],
        &Limits::PAPER,
        &Dwell::Uniform(1.0),
    )
    .unwrap();
    let m = &plan.moves()[0];
    let model = DesignModel::new(p, CageInertia::FromEnergy);
    for (at, kappa) in [
        (ShaperKappa::Start, 0.45 / p.l),
        (ShaperKappa::Mean, 0.5 * (0.45 / p.l + 1.53 / p.l)),
        (ShaperKappa::End, 1.53 / p.l),
    ] {
        let c = ControllerConfig {
            shaper_kappa: at,
            ..cfg(ShaperKind::Zvd)
        };
        let (f, zeta) = model.first_mode(kappa).unwrap();
        let sh = move_shaper(m, &p, &c).unwrap().unwrap();
        assert_eq!(sh, rf_traj::Shaper::zvd(f, zeta).unwrap(), "{at:?}");
    }
}

fn one_move() -> Trajectory {
    plan_moves(&[[0.0, 0.9], [1.5, 0.9]], &Limits::PAPER, 1.0, 0.003).unwrap()
}

#[test]
fn the_reference_of_a_shaped_plan_is_the_carriages() {
    let p = Params::lab_rig();
    let c = cfg(ShaperKind::Zvd);
    let traj = one_move();
    let shaped = shape_trajectory(&traj, &p, &c).unwrap().into_owned();
    assert!(shaped.len() > traj.len());
    let r = Reference::new(&shaped, &p, &c).unwrap();
    for k in 0..shaped.len() {
        let y = shaped.y[k];
        assert_eq!(r.u_d[k], y[1] + p.T_1y * y[2]);
        assert_eq!(r.x_d[k], nalgebra::Vector4::new(y[0], 0.0, y[1], 0.0));
    }
    // An unshaped plan with a shaper setting is refused, naming the field.
    match Reference::new(&traj, &p, &c) {
        Err(ControlError::InvalidConfig { field, .. }) => assert_eq!(field, "shaper"),
        other => panic!("expected the shaper error, got {other:?}"),
    }
    // Without a shaper nothing changes.
    let same = shape_trajectory(&traj, &p, &cfg(ShaperKind::None)).unwrap();
    assert!(matches!(same, std::borrow::Cow::Borrowed(_)));
}

#[test]
fn a_shaped_run_follows_and_is_scored_against_its_own_plan() {
    let p = Params::lab_rig();
    let traj = one_move();
    let ff = |shaper| ControllerConfig {
        law: HorizontalLaw::FeedforwardOnly,
        shaper,
        ..ControllerConfig::default()
    };
    let sim = SimConfig::default();
    let shaped = simulate(&traj, &p, &ff(ShaperKind::Zvd), &sim).unwrap();
    let plan = shape_trajectory(&traj, &p, &ff(ShaperKind::Zvd))
        .unwrap()
        .into_owned();
    assert_eq!(shaped.t.len(), plan.len());
    for k in 0..plan.len() {
        assert_eq!(shaped.y_Kd[k], plan.y[k][0]);
    }
    let (m0, m1) = (&traj.moves()[0], &plan.moves()[0]);
    let mv = shaped.moves[0];
    assert_eq!(mv.duration, m1.duration());
    assert_eq!(mv.added_time, m1.added_time());
    assert!((mv.duration - mv.added_time - m0.duration()).abs() < 1e-12);
    // The design plant (its own mode, m22 as printed) is left nearly at rest
    // by the shaper tuned to it and the drive-lag feedforward alone; the
    // same feedforward on the unshaped plan leaves it ringing.
    let rigid_unshaped = {
        let c = ff(ShaperKind::Zvd);
        let unshaped = plan_moves(&[[0.0, 0.9], [1.5, 0.9]], &Limits::PAPER, 1.0, 0.003).unwrap();
        // The same carriage reference without its shaper: a one-impulse shaper.
        let one = unshaped
            .plan
            .as_ref()
            .unwrap()
            .shaped(&[Some(rf_traj::Shaper::new(&[(1.0, 0.0)]).unwrap())])
            .unwrap()
            .sample(0.003)
            .unwrap();
        simulate(&one, &p, &c, &sim).unwrap()
    };
    let (v_shaped, v_bare) = (
        shaped.moves[0].residual_v_1,
        rigid_unshaped.moves[0].residual_v_1,
    );
    assert!(v_bare > 1e-4, "{v_bare}");
    assert!(v_shaped < 2e-2 * v_bare, "{v_shaped} of {v_bare}");
}
