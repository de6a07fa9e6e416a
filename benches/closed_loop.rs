//! Closed-loop benchmarks: the controller's per-cycle compute time (one
//! `Controller::cycle` in the middle of a move, frozen and planned
//! scheduling, MPC off) and the throughput of a whole closed-loop
//! simulation of the paper scenario (samples per second = 4129 samples
//! divided by the time per run), and the truth plant N = 1, 3, 6 in closed
//! loop, the default plant and the original integrator side by side.
//!
//! `cargo bench -p rf-benches --bench closed_loop`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rf_benches::closed_loop::{bench_cycle, modal_kalman, paper, truth_plant, truth_sim};
use rf_control::{
    simulate, simulate_with_plant, ControllerConfig, HorizontalLaw, Scheduling, SimConfig,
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

criterion_group!(benches, cycle, simulation, truth_plants);
criterion_main!(benches);
