//! A loop of MPC steps for profiling (`perf record`), n = 4:
//! `cargo run --release -p mpc-core --example profile_step -- [lti|lpv] [M] [steps]`.

use std::time::Instant;

use mpc_core::{LtvModel, MpcConfig, TerminalMpc};
use nalgebra::{Matrix4, Vector4};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let lpv = args.get(1).is_some_and(|a| a == "lpv");
    let m: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(100);
    let steps: usize = args
        .get(3)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let ts = 0.003;
    #[rustfmt::skip]
    let ac = Matrix4::new(
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, -20.0, 0.0,
        0.0, -300.0, 15.0, -0.7,
    );
    let a = Matrix4::identity() + ac * ts;
    let b = Vector4::new(0.0, 0.0, 20.0, -15.0) * ts;
    let mut model = LtvModel::<4>::time_invariant(m, &a, &b).expect("model");
    if lpv {
        for i in 0..m {
            let s = 1.0 + 1e-3 * i as f64;
            model.set_stage(i, &(a * s), &b).expect("stage");
        }
    }
    let mut mpc = TerminalMpc::<4>::new(m, MpcConfig::default()).expect("mpc");
    let u = vec![0.0; m];
    let mut v = vec![0.0; m];
    let x0 = Vector4::new(0.0, 0.001, 0.2, -0.1);
    let x_d = Vector4::new(0.01, 0.0, 0.0, 0.0);
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..steps {
        let info = mpc
            .step(&model, std::hint::black_box(&x0), &u, &x_d, &mut v)
            .expect("step");
        acc += info.cost_after;
    }
    let dt = t.elapsed().as_secs_f64() / steps as f64;
    println!(
        "{} M = {m}: {:.1} ns per step ({acc:e})",
        if lpv { "lpv" } else { "lti" },
        dt * 1e9
    );
}
