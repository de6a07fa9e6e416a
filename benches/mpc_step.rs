//! Per-step latency of the terminal-error MPC (mpc-core), n = 4,
//! M ∈ {25, 50, 100, 200}, LTI / LPV, with and without penalty and Armijo,
//! and LTI with hard bounds (active set) at M ∈ {25, 100}.
//!
//! Only the step is timed: the model update (one `set_all` for LTI, M
//! `set_stage` for LPV, new matrices every step) runs between the timed calls.
//! Each call is timed with `Instant` (its overhead is printed). The benchmark
//! id carries the flop count; a summary table (median, GFLOP/s) is printed at
//! the end.
//!
//! `cargo bench -p rf-benches --bench mpc_step` (filter: `-- lti_plain/M100`).

use std::cell::RefCell;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rf_benches::mpc::{flops, timer_overhead, Case, Fixture};

/// (case, flops, trials (active-set passes with hard bounds), per-iteration sample means in seconds).
type Row = (String, u64, u32, Vec<f64>);

thread_local! {
    static SUMMARY: RefCell<Vec<Row>> = const { RefCell::new(Vec::new()) };
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("mpc_step");
    group
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1200))
        .sample_size(50);
    let cases = Case::all(&[25, 50, 100, 200])
        .into_iter()
        .chain([Case::active_set(25), Case::active_set(100)]);
    for case in cases {
        let mut fx = Fixture::new(case);
        let info = fx.step();
        let trials = if case.hard {
            info.bound_passes
        } else {
            info.trials
        };
        let f = flops(case, trials, fx.violations);
        let id = BenchmarkId::new(case.name(), format!("M{}_{}flop", case.m, f));
        let mut samples = vec![];
        group.bench_function(id, |bch| {
            bch.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    total += fx.timed_step().0;
                }
                samples.push(total.as_secs_f64() / iters as f64);
                total
            })
        });
        SUMMARY.with(|s| {
            s.borrow_mut()
                .push((format!("{}/M{}", case.name(), case.m), f, trials, samples))
        });
    }
    group.finish();

    let overhead = timer_overhead();
    eprintln!();
    eprintln!(
        "mpc_step summary (n = 4; per-call timing incl. ~{} ns Instant overhead)",
        overhead.as_nanos()
    );
    eprintln!(
        "{:<28} {:>8} {:>7} {:>12} {:>9}",
        "case", "flop", "trials", "median [ns]", "GFLOP/s"
    );
    SUMMARY.with(|s| {
        for (name, f, trials, samples) in s.borrow_mut().iter_mut() {
            // Samples of the warm-up and the measurement; the median is robust to both.
            samples.sort_by(|a, b| a.total_cmp(b));
            let med = samples.get(samples.len() / 2).copied().unwrap_or(f64::NAN);
            eprintln!(
                "{:<28} {:>8} {:>7} {:>12.0} {:>9.2}",
                name,
                f,
                trials,
                med * 1e9,
                *f as f64 / med * 1e-9
            );
        }
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
