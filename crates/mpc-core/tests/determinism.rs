//! Test 8: determinism — the same inputs give bit-identical outputs, across
//! instances and across repeated calls on one instance.

mod common;

use common::*;
use mpc_core::{shift, ArmijoConfig, BoundTreatment, LtvModel, MpcConfig, StepInfo, TerminalMpc};
use nalgebra::{Vector2, Vector4};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn info_bits(i: &StepInfo) -> [u64; 8] {
    [
        i.cost_before.to_bits(),
        i.cost_after.to_bits(),
        i.eta.to_bits(),
        i.residual_norm.to_bits(),
        i.terminal_error_norm.to_bits(),
        i.penalty.to_bits(),
        i.delta_u_norm.to_bits(),
        u64::from(i.trials) << 32 | u64::from(i.iterations),
    ]
}

/// A closed-loop run of 500 samples, LPV with penalty and Armijo; returns
/// every v and every info, as bits.
fn run_lpv(cfg: MpcConfig) -> (Vec<Vec<u64>>, Vec<[u64; 8]>) {
    let m = 60;
    let mut model = LtvModel::<4>::new(m).unwrap();
    let mut mpc = TerminalMpc::<4>::new(m, cfg).unwrap();
    let mut u = vec![0.0; m];
    let mut v = vec![0.0; m];
    let mut x = Vector4::zeros();
    let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
    let (mut vs, mut infos) = (vec![], vec![]);
    for k in 0..500 {
        for i in 0..m {
            let (a, b) = two_mass(((k + i) % 97) as f64 / 96.0, 0.005);
            model.set_stage(i, &a, &b).unwrap();
        }
        let info = mpc.step(&model, &x, &u, &x_d, &mut v).unwrap();
        let (a, b) = two_mass((k % 97) as f64 / 96.0, 0.005);
        x = a * x + b * v[0];
        u.copy_from_slice(&v);
        shift(&mut u, 0.0);
        vs.push(bits(&v));
        infos.push(info_bits(&info));
    }
    (vs, infos)
}

#[test]
fn two_lpv_runs_are_bit_identical() {
    let cfg = MpcConfig {
        armijo: Some(ArmijoConfig::default()),
        iterations: 2,
        u_min: Some(-1.0),
        u_max: Some(1.0),
        penalty_weight: 3.0,
        ..MpcConfig::default()
    };
    let first = run_lpv(cfg);
    let second = run_lpv(cfg);
    assert!(first == second, "runs differ");
    let hard = MpcConfig {
        bounds: BoundTreatment::ActiveSet,
        ..cfg
    };
    assert!(
        run_lpv(hard) == run_lpv(hard),
        "runs with hard bounds differ"
    );
}

#[test]
fn repeated_calls_on_one_instance_are_bit_identical() {
    let m = 40;
    let model = Pendulum::new(m);
    let cfg = MpcConfig {
        armijo: Some(ArmijoConfig::default()),
        iterations: 3,
        u_min: Some(-3.0),
        u_max: Some(3.0),
        ..MpcConfig::default()
    };
    let mut mpc = TerminalMpc::<2>::new(m, cfg).unwrap();
    let x0 = Vector2::new(0.1, 0.0);
    let x_d = Vector2::new(2.5, 0.0);
    let u: Vec<f64> = (0..m).map(|i| (i as f64 * 0.1).sin()).collect();
    let mut v1 = vec![0.0; m];
    let mut v2 = vec![0.0; m];
    let i1 = mpc.step(&model, &x0, &u, &x_d, &mut v1).unwrap();
    // Dirty the workspace with an unrelated step in between.
    mpc.step(&model, &Vector2::new(-1.0, 2.0), &v1.clone(), &x_d, &mut v2)
        .unwrap();
    let i2 = mpc.step(&model, &x0, &u, &x_d, &mut v2).unwrap();
    assert_eq!(bits(&v1), bits(&v2));
    assert_eq!(info_bits(&i1), info_bits(&i2));
}

/// The AVX2 copy of the step (used where the CPU has it) and the portable
/// copy give bit-identical results: same IEEE operations, no FMA.
#[test]
fn simd_and_portable_paths_are_bit_identical() {
    let m = 100;
    let [soft, hard] = armijo_in_box(MpcConfig::default(), 3, 0.2);
    let cfgs = [MpcConfig::default(), soft, hard];
    for cfg in cfgs {
        for lpv in [false, true] {
            let mut model = LtvModel::<4>::new(m).unwrap();
            for i in 0..m {
                let (a, b) = two_mass(i as f64 / m as f64, 0.003);
                if lpv {
                    model.set_stage(i, &a, &b).unwrap();
                } else if i == 0 {
                    model.set_all(&a, &b);
                }
            }
            let x0 = Vector4::new(0.01, 0.0, 0.3, -0.1);
            let x_d = Vector4::new(0.02, 0.0, 0.0, 0.0);
            let u: Vec<f64> = (0..m).map(|i| 0.3 * (i as f64 * 0.05).sin()).collect();
            let mut fast = TerminalMpc::<4>::new(m, cfg).unwrap();
            let mut portable = TerminalMpc::<4>::new(m, cfg).unwrap();
            portable.set_simd(false);
            let (mut v1, mut v2) = (vec![0.0; m], vec![0.0; m]);
            let i1 = fast.step(&model, &x0, &u, &x_d, &mut v1).unwrap();
            let i2 = portable.step(&model, &x0, &u, &x_d, &mut v2).unwrap();
            assert_eq!(bits(&v1), bits(&v2), "lpv = {lpv}, {cfg:?}");
            assert_eq!(info_bits(&i1), info_bits(&i2));
        }
        let pend = Pendulum::new(40);
        let mut fast = TerminalMpc::<2>::new(40, cfg).unwrap();
        let mut portable = TerminalMpc::<2>::new(40, cfg).unwrap();
        portable.set_simd(false);
        let (mut v1, mut v2) = (vec![0.0; 40], vec![0.0; 40]);
        let x_d = Vector2::new(2.0, 0.0);
        fast.step(&pend, &Vector2::zeros(), &[0.1; 40], &x_d, &mut v1)
            .unwrap();
        portable
            .step(&pend, &Vector2::zeros(), &[0.1; 40], &x_d, &mut v2)
            .unwrap();
        assert_eq!(bits(&v1), bits(&v2));
    }
}
