//! Closed-loop benchmarks: the controller's per-cycle compute time (one
//! `Controller::cycle` in the middle of a move, frozen and planned
//! scheduling, MPC off) and the throughput of a whole closed-loop
//! simulation of the paper scenario (samples per second = 4129 samples
//! divided by the time per run), and the truth plant N = 1, 3, 6 in closed
//! loop, the default plant and the original integrator side by side.
//!
//! The control loop (estimator, controller, online adaptation) of row 3d
//! with and without adaptation, including the cycle that applies an estimate.
//!
//! `cargo bench -p rf-benches --bench closed_loop`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rf_benches::closed_loop::{
    bench_cycle, loop_at_sample, modal_kalman, paper, truth_plant, truth_sim,
};
use rf_control::control_loop::ADAPTATION_SETTLE;
use rf_control::{
    simulate, simulate_with_plant, AdaptationSettings, ControllerConfig, HorizontalLaw, Scheduling,
    SimConfig,
};
use rf_model::truth::Integrator;
use std::hint::black_box;

fn cycle(c: &mut Criterion) {
    let mut g = c.benchmark_group("control_cycle");
    // Sample 500: 0.5 s into the first move (t = 1.5 s).
    let k = 500;
    for (name, cfg) in [
        ("mpc_frozen_M35", ControllerConfig::default()),
        (
            "mpc_planned_M35",
            ControllerConfig {
                scheduling: Scheduling::Planned,
                ..ControllerConfig::default()
            },
        ),
        (
            "feedforward_only",
            ControllerConfig {
                law: HorizontalLaw::FeedforwardOnly,
                ..ControllerConfig::default()
            },
        ),
    ] {
        bench_cycle(&mut g, name, cfg, k);
    }
    g.finish();
}

/// The control loop of row 3d (the `robust` preset: modal Kalman observer,
/// M = 50) with and without the online adaptation, on a plant with a 1.5 x
/// cage: a cycle in the middle of the first move (the estimator's update
/// only), the cycle that closes the first move's window and applies its
/// estimate (`set_params`: one horizon of the reference recomputed, the
/// rest lazily) and the cycle after it (the modal observer's two grid
/// points around κ rebuilt, one more reference sample); the same with E
/// estimated as well.
fn adaptive_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("control_loop");
    let robust = ControllerConfig::robust();
    let adaptive = ControllerConfig {
        adaptation: AdaptationSettings {
            enabled: true,
            ..AdaptationSettings::default()
        },
        ..robust
    };
    // E estimated too, applied also during the move (the lab rig's choice of
    // benches/adaptation_choice.py).
    let joint = ControllerConfig {
        adaptation: AdaptationSettings {
            in_motion: 2,
            stiffness: true,
            max_kappa: 0.85,
            ..adaptive.adaptation
        },
        ..adaptive
    };
    let (p, traj) = paper();
    let m_k = 1.5 * p.m_K;
    let close =
        ((traj.moves()[0].t_end + ADAPTATION_SETTLE) / rf_model::TS_DEFAULT).ceil() as usize;
    for (name, cfg, k) in [
        ("robust_k500", robust, 500),
        ("robust_adaptive_k500", adaptive, 500),
        ("robust_adaptive_window_close", adaptive, close),
        ("robust_adaptive_after_close", adaptive, close + 1),
        ("robust_joint_k500", joint, 500),
        ("robust_joint_window_close", joint, close),
        ("robust_joint_after_close", joint, close + 1),
    ] {
        let (ctrl, m) = loop_at_sample(cfg, m_k, k);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |ctrl| black_box(ctrl.cycle(black_box(k), black_box(&m)).expect("cycle")),
                BatchSize::SmallInput,
            )
        });
    }
    // The window-close cycle does apply a new model.
    let (mut ctrl, m) = loop_at_sample(adaptive, m_k, close);
    ctrl.cycle(close, &m).expect("cycle");
    assert!(
        ctrl.controller().params().m_K > p.m_K,
        "the estimate is applied"
    );
    g.finish();
}

fn simulation(c: &mut Criterion) {
    let (p, traj) = paper();
    let mut g = c.benchmark_group("closed_loop_simulation");
    g.sample_size(20);
    g.throughput(Throughput::Elements(traj.len() as u64));
    for (name, cfg, sim) in [
        (
            "design_plant_mpc",
            ControllerConfig::default(),
            SimConfig::default(),
        ),
        ("truth_plant_N3_modal_kalman", modal_kalman(), truth_sim(3)),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(simulate(&traj, &p, &cfg, &sim).expect("simulate")))
        });
    }
    g.finish();
}

/// The truth plant N = 1, 3, 6 in closed loop (modal Kalman, rig noise,
/// one-sample delay): the default plant (`coefficients`: stages from the
/// polynomial coefficients, RK4 with the stability guard's sub-steps for
/// N = 1, 3, the Rosenbrock-W method ROS34PW2 for N = 6) and, side by side,
/// the original integrator (`quadrature`: quadrature at every stage, RK4
/// with max(10, guard) sub-steps per 3 ms); for N = 6 also the coefficients
/// with RK4 (`coefficients_rk4`: 48 sub-steps, the stiff mode's guard).
fn truth_plants(c: &mut Criterion) {
    let (p, traj) = paper();
    let cfg = modal_kalman();
    let mut g = c.benchmark_group("closed_loop_truth_plant");
    g.sample_size(10);
    g.throughput(Throughput::Elements(traj.len() as u64));
    for modes in [1, 3, 6] {
        let sim = truth_sim(modes);
        let mut variants = vec![
            ("coefficients", truth_plant(modes, false)),
            ("quadrature", truth_plant(modes, true)),
        ];
        if modes == 6 {
            let mut rk4 = truth_plant(modes, false);
            rk4.set_integrator(Some(Integrator::Rk4));
            variants.push(("coefficients_rk4", rk4));
        }
        for (evaluation, plant) in variants {
            g.bench_function(format!("N{modes}_{evaluation}"), |b| {
                b.iter_batched_ref(
                    || plant.clone(),
                    |plant| {
                        black_box(
                            simulate_with_plant(&traj, &p, &cfg, &sim, plant).expect("simulate"),
                        )
                    },
                    BatchSize::LargeInput,
                )
            });
        }
    }
    g.finish();
}

criterion_group!(benches, cycle, adaptive_loop, simulation, truth_plants);
criterion_main!(benches);
