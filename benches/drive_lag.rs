//! The drive-lag estimate's cost: one `ControlLoop::cycle` in the middle of
//! a move with the estimator off and on (robust preset, modal Kalman
//! observer, rig-sensor frames), and one model update with new lags between
//! moves (the reference recomputed, the modal observer's 51 grid models
//! rediscretised), compared in one run.
//!
//! `cargo bench -p rf-benches --bench drive_lag -- --measurement-time 3`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use rf_benches::closed_loop::{loop_at_sample, paper};
use rf_control::drive_lag::DriveLagSettings;
use rf_control::{ControlLoop, ControllerConfig, Input};
use std::hint::black_box;

/// The loop after `k` cycles of the paper scenario on the design plant
/// (the plant's m_K nominal), and the frame of cycle `k`.
fn at_sample(cfg: ControllerConfig, k: usize) -> (ControlLoop, Input) {
    loop_at_sample(cfg, paper().0.m_K, k)
}

fn cycle(c: &mut Criterion) {
    let mut g = c.benchmark_group("drive_lag_cycle");
    let k = 500; // 0.5 s into the first move
    for (name, enabled) in [("robust_off", false), ("robust_on", true)] {
        let cfg = ControllerConfig {
            drive_lag: DriveLagSettings {
                enabled,
                ..DriveLagSettings::default()
            },
            ..ControllerConfig::robust()
        };
        let (mut lp, input) = at_sample(cfg, k);
        // The same cycle again and again: the estimate settles, the work stays.
        g.bench_function(name, |b| b.iter(|| black_box(lp.cycle(k, &input))));
    }
    g.finish();
}

fn update(c: &mut Criterion) {
    let mut g = c.benchmark_group("drive_lag_update");
    g.sample_size(20);
    let (lp, _) = at_sample(ControllerConfig::robust(), 10);
    let p = *lp.controller().params();
    let (a, b) = (
        p.with("T_1y", 1.1 * p.T_1y)
            .and_then(|q| q.with("T_1x", 0.9 * q.T_1x)),
        p.with("m_K", 1.5 * p.m_K),
    );
    let (lags, payload) = (a.expect("params"), b.expect("params"));
    // New lags against a new m_K: the update itself (one horizon of the
    // reference; the modal observer's grid points are rebuilt as later
    // cycles reach them). A fresh loop each time, so that the values are new to it.
    let fresh = || lp.clone();
    for (name, q) in [("new_lags", lags), ("new_m_K", payload)] {
        let apply = |lp: &mut ControlLoop| lp.set_params(black_box(q));
        g.bench_function(name, |bch| {
            bch.iter_batched_ref(fresh, apply, BatchSize::LargeInput)
        });
    }
    g.finish();
}

criterion_group!(benches, cycle, update);
criterion_main!(benches);
