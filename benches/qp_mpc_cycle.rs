//! The QP-MPC law next to our MPC step, in Rust, at M = 25 / 50 / 100:
//! `Controller::cycle` (law + vertical channel (16)) on the robust
//! preset's model and reference, the state measured (the estimator is
//! timed apart in `peer_cycle`), with the carriage limit lowered to
//! 1.5 m/s so that bounds bind in the paper scenario's moves.
//!
//! Rows: `mpc` (the penalty (40)-(41) at the limit), `mpc_active_set`
//! (hard bounds by active-set passes) and `qp_mpc` (Clarabel).
//!
//! 1. Criterion, one cycle at sample 500 (in the first move's
//!    acceleration, bounds binding for the QP).
//! 2. Every cycle of one closed-loop run on the design plant timed one by
//!    one: median, p99 and worst (the worst includes preemption on a
//!    shared machine), and the ratio of the medians to the MPC's.
//!
//! `cargo bench -p rf-benches --bench qp_mpc_cycle -- --measurement-time 2 --warm-up-time 1`

use criterion::Criterion;
use mpc_core::BoundTreatment;
use rf_benches::closed_loop::{bench_cycle, measure, paper};
use rf_control::{Controller, ControllerConfig, HorizontalLaw, ObserverKind};
use rf_model::plant::{DesignPlant, Plant};
use std::hint::black_box;
use std::time::{Duration, Instant};

const HORIZONS: [usize; 3] = [25, 50, 100];
const V_MAX: f64 = 1.5;
const ROWS: [&str; 3] = ["mpc", "mpc_active_set", "qp_mpc"];

fn config(row: &str, horizon: usize) -> ControllerConfig {
    let base = ControllerConfig {
        horizon,
        v_S_max: V_MAX,
        u_min: Some(-V_MAX),
        u_max: Some(V_MAX),
        observer: ObserverKind::State,
        ..ControllerConfig::robust()
    };
    match row {
        "mpc" => base,
        "mpc_active_set" => ControllerConfig {
            bounds: BoundTreatment::ActiveSet,
            ..base
        },
        _ => ControllerConfig {
            law: HorizontalLaw::QpMpc,
            u_min: None,
            u_max: None,
            ..base
        },
    }
}

fn criterion_rows(c: &mut Criterion) {
    let k = 500;
    for m in HORIZONS {
        let mut g = c.benchmark_group(format!("qp_vs_mpc_M{m}"));
        for row in ROWS {
            bench_cycle(&mut g, row, config(row, m), k);
        }
        g.finish();
    }
}

/// Every cycle of a closed-loop run, timed one by one, sorted; the cycles
/// at the bound; the QP's interior-point iterations per cycle (sorted) and
/// the solves that stopped at the iteration cap.
fn closed_loop_times(cfg: ControllerConfig) -> (Vec<Duration>, usize, Vec<u32>, usize) {
    let (p, traj) = paper();
    let mut ctrl = Controller::new(p, cfg, &traj).expect("controller");
    let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).expect("plant");
    let mut t = Vec::with_capacity(traj.len());
    let mut bound = 0;
    let (mut iters, mut capped) = (vec![], 0);
    for k in 0..traj.len() {
        let s = measure(&plant);
        let t0 = Instant::now();
        let c = black_box(ctrl.cycle(k, &s).expect("cycle"));
        t.push(t0.elapsed());
        bound += usize::from(c.v_S.abs() >= V_MAX - 1e-9);
        if let Some(q) = c.qp {
            iters.push(q.iterations);
            capped += usize::from(q.status == qp_mpc::QpStatus::MaxIterations);
        }
        plant.step(c.v_S, c.v_K, cfg.ts).expect("plant");
    }
    t.sort();
    iters.sort();
    (t, bound, iters, capped)
}

fn distribution_table() {
    println!(
        "\nclosed loop, paper scenario, design plant, |v_S| <= {V_MAX} m/s, every cycle timed"
    );
    println!(
        "{:<18} {:>5} {:>12} {:>12} {:>12} {:>10} {:>9} {:>16}",
        "row", "M", "median [us]", "p99 [us]", "worst [us]", "x mpc", "at bound", "QP iter med/max"
    );
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    for m in HORIZONS {
        let mut mpc_median = None;
        for row in ROWS {
            let (t, bound, iters, capped) = closed_loop_times(config(row, m));
            let n = t.len();
            let med = us(t[n / 2]);
            let base = *mpc_median.get_or_insert(med);
            let it = match (iters.get(iters.len() / 2), iters.last()) {
                (Some(a), Some(b)) => format!("{a}/{b} ({capped} capped)"),
                _ => "-".into(),
            };
            println!(
                "{:<18} {:>5} {:>12.2} {:>12.2} {:>12.2} {:>10.1} {:>9} {:>16}",
                row,
                m,
                med,
                us(t[n * 99 / 100]),
                us(t[n - 1]),
                med / base,
                bound,
                it
            );
        }
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    criterion_rows(&mut c);
    c.final_summary();
    distribution_table();
}
