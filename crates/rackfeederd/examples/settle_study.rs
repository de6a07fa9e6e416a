//! How close to its target the TCP is 0.5 s after an order's arrival on the
//! truth plant with the rig's sensors, for a few controller settings.
//!
//! `cargo run -p rackfeederd --example settle_study -- [SEED] [N]`
//!
//! Each setting is a set of daemon config sections on top of the truth plant
//! (three Ritz functions, noisy rig sensors, one sample of delay). For `N`
//! random orders (drawn as in crates/rackfeederd/tests/orders.rs: short
//! moves, payload 0..m_K) from seed `SEED`, each move from rest is run in
//! `rf_control::simulate` with a 1 s dwell, and |e_y| = |y_Kd − y_K| is taken
//! 0.5 s after arrival (the acceptance's figure) and as the max over
//! 0.5 … 1.0 s after arrival. Prints per setting: the median and worst
//! |e_y| at 0.5 s, the worst over the window, the orders within 0.05 mm,
//! and the worst max |e_y| in the move.

use rackfeederd::orders::segment::simulate_from_rest;
use rackfeederd::DaemonConfig;
use rand::SeedableRng;
use rand_distr::{Distribution, Uniform};
use std::path::Path;

/// The plant of the acceptance test's realistic case.
const TRUTH: &str =
    "[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\nseed = 7\n";

/// The controller of the tests' MODAL_TRUTH case.
const MODAL: &str =
    "observer = \"kalman_modal\"\ncage_inertia = \"energy\"\nhorizon = 50\neta = 0.2\n";

const SETTINGS: [(&str, &str); 10] = [
    ("tests' MODAL_TRUTH: modal Kalman, energy, M=50, eta=0.2", MODAL),
    (
        "MODAL_TRUTH, eta = 0.5",
        "observer = \"kalman_modal\"\ncage_inertia = \"energy\"\nhorizon = 50\neta = 0.5\n",
    ),
    (
        "MODAL_TRUTH, mu = 1e-5",
        "observer = \"kalman_modal\"\ncage_inertia = \"energy\"\nhorizon = 50\neta = 0.2\nmu = 1e-5\n",
    ),
    ("robust preset", "preset = \"robust\"\n"),
    (
        "robust, q_higher_modes = 1000",
        "preset = \"robust\"\nkalman.q_higher_modes = 1000.0\n",
    ),
    (
        "robust, q_higher_modes = 50",
        "preset = \"robust\"\nkalman.q_higher_modes = 50.0\n",
    ),
    (
        "robust, q_v_1_ddot = 100",
        "preset = \"robust\"\nkalman.q_v_1_ddot = 100.0\n",
    ),
    (
        "robust, r_v_1 = 5e-6",
        "preset = \"robust\"\nkalman.r_v_1 = 5e-6\n",
    ),
    ("robust, eta = 1", "preset = \"robust\"\neta = 1.0\n"),
    (
        "oracle: robust with the true state measured",
        "preset = \"robust\"\nobserver = \"state\"\n",
    ),
];

fn quantile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(21, |s| s.parse().expect("SEED"));
    let n: usize = args.get(2).map_or(20, |s| s.parse().expect("N"));
    // The orders: as the test's random_order, chained from (0.5, 0.6).
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut u = |a: f64, b: f64| Uniform::new_inclusive(a, b).unwrap().sample(&mut rng);
    let mut at = [0.5, 0.6];
    let mut orders = Vec::new();
    for _ in 0..n {
        let to = [
            (at[0] + u(-0.3, 0.3)).clamp(0.0, 2.0),
            (at[1] + u(-0.25, 0.25)).clamp(0.2, 1.6),
        ];
        orders.push((at, to, u(0.0, 1.0)));
        at = to;
    }
    println!("seed {seed}, {n} orders; |e_y| [mm] 0.5 s after arrival");
    println!(
        "{:<56} {:>8} {:>8} {:>10} {:>9} {:>10}",
        "setting", "median", "worst", "worst .5-1s", "<=0.05mm", "move max"
    );
    for (name, ctrl) in SETTINGS {
        let toml = format!("[controller]\n{ctrl}{TRUTH}");
        let cfg = DaemonConfig::from_toml_str(&toml, Path::new(".")).unwrap();
        let p = cfg.prepare().unwrap();
        let (mut at_half, mut window, mut moving) = (Vec::new(), Vec::new(), Vec::new());
        for &(from, to, frac) in &orders {
            let kg = p.params.m_K * frac;
            let (r, arrival) =
                simulate_from_rest(&p, &p.sim, from, to, kg, 1.0).expect("the simulation");
            let half = arrival + (0.5 / p.ctrl.ts).round() as usize;
            let e = |k: usize| (r.y_K[k] - r.y_Kd[k]).abs();
            at_half.push(e(half));
            window.push((half..r.y_K.len()).map(e).fold(0.0, f64::max));
            moving.push((0..arrival).map(e).fold(0.0, f64::max));
        }
        let within = at_half.iter().filter(|e| **e <= 0.05e-3).count();
        println!(
            "{:<56} {:>8.4} {:>8.4} {:>10.4} {:>6}/{:<3} {:>10.4}",
            name,
            1e3 * quantile(at_half.clone(), 0.5),
            1e3 * quantile(at_half, 1.0),
            1e3 * quantile(window, 1.0),
            within,
            n,
            1e3 * quantile(moving, 1.0),
        );
    }
}
