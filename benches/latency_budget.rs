//! Latency-budget check of the MPC step for CI (runs in a few seconds):
//!
//! ```text
//! cargo bench -p rf-benches --bench latency_budget
//! ```
//!
//! For n = 4 and M ∈ {100, 200}, every combination of LTI/LPV, penalty and
//! Armijo, it times 2 000 steps one by one (model update untimed) and fails
//! (exit code 1) only on a gross regression: a median or 99th-percentile step
//! slower than 10 % of the 3 ms sampling period (300 µs). The maximum is
//! printed but not checked (a preempted step on a shared machine is not a
//! regression of the code).

use std::time::Duration;

use rf_benches::mpc::{Case, Fixture};

const BUDGET: Duration = Duration::from_micros(300);
const STEPS: usize = 2_000;

fn main() {
    // `cargo bench` passes `--bench`; a filter is not supported (nothing to filter).
    let mut failed = false;
    println!(
        "{:<24} {:>12} {:>12} {:>12}   budget {} us",
        "case",
        "median [us]",
        "p99 [us]",
        "max [us]",
        BUDGET.as_micros()
    );
    for case in Case::all(&[100, 200]) {
        let mut fx = Fixture::new(case);
        for _ in 0..200 {
            fx.timed_step();
        }
        let mut t: Vec<Duration> = (0..STEPS).map(|_| fx.timed_step().0).collect();
        t.sort();
        let (med, p99, max) = (t[STEPS / 2], t[STEPS * 99 / 100], t[STEPS - 1]);
        let ok = med <= BUDGET && p99 <= BUDGET;
        failed |= !ok;
        println!(
            "{:<24} {:>12.3} {:>12.3} {:>12.3}   {}",
            format!("{}/M{}", case.name(), case.m),
            med.as_secs_f64() * 1e6,
            p99.as_secs_f64() * 1e6,
            max.as_secs_f64() * 1e6,
            if ok { "ok" } else { "OVER BUDGET" }
        );
    }
    if failed {
        eprintln!("latency budget exceeded: an MPC step is slower than 10 % of t_s = 3 ms");
        std::process::exit(1);
    }
    println!("latency budget: all MPC steps within 300 us (10 % of 3 ms)");
}
