//! Closed-loop benchmarks: the controller's per-cycle compute time (one
//! `Controller::cycle` in the middle of a move, frozen and planned
//! scheduling, MPC off) and the throughput of a whole closed-loop
//! simulation of the paper scenario (samples per second = 4129 samples
//! divided by the time per run).
//!
//! `cargo bench -p rf-benches --bench closed_loop`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rf_benches::closed_loop::{at_sample, measure, paper};
use rf_control::{
    simulate, ControllerConfig, HorizontalLaw, ObserverKind, PlantKind, Scheduling, SimConfig,
};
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
        let (ctrl, plant, _) = at_sample(cfg, k);
        let m = measure(&plant);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |ctrl| black_box(ctrl.cycle(black_box(k), black_box(&m)).expect("cycle")),
                BatchSize::SmallInput,
            )
        });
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
        (
            "truth_plant_N3_modal_kalman",
            ControllerConfig {
                observer: ObserverKind::KalmanModal,
                cage_inertia: rf_model::CageInertia::FromEnergy,
                ..ControllerConfig::default()
            },
            SimConfig {
                plant: PlantKind::Truth(rf_model::truth::TruthConfig::default()),
                rig_noise: true,
                delay_steps: 1,
                ..SimConfig::default()
            },
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| black_box(simulate(&traj, &p, &cfg, &sim).expect("simulate")))
        });
    }
    g.finish();
}

criterion_group!(benches, cycle, simulation);
criterion_main!(benches);
