//! Test 7: zero heap allocations across 10 000 steps (counting global allocator).

mod common;

use alloc_counter::{count_allocations, CountingAlloc};
use common::*;
use mpc_core::{shift, LtvModel, MpcConfig, MpcError, TerminalMpc};
use nalgebra::{Vector2, Vector4};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const STEPS: usize = 10_000;

fn configs() -> [MpcConfig; 4] {
    let base = MpcConfig::default();
    let [soft, hard] = armijo_in_box(base, 2, 0.5);
    [
        base,
        MpcConfig {
            u_min: Some(-0.5),
            u_max: Some(0.5),
            penalty_weight: 5.0,
            ..base
        },
        soft,
        hard,
    ]
}

/// Runs `step(k)` for k in 0..STEPS inside the counted region; asserts that
/// every step succeeds and that none allocates.
fn assert_steps_allocate_nothing(
    cfg: &MpcConfig,
    mut step: impl FnMut(usize) -> Result<(), MpcError>,
) {
    let (result, n) = count_allocations(|| (0..STEPS).try_for_each(&mut step));
    result.unwrap();
    assert_eq!(n, 0, "{n} allocations in {STEPS} steps with {cfg:?}");
}

#[test]
fn lti_and_lpv_steps_allocate_nothing() {
    let m = 100;
    for cfg in configs() {
        // Everything is allocated here, outside the counted region.
        let (a, b) = two_mass(0.5, 0.003);
        let mut model = LtvModel::<4>::time_invariant(m, &a, &b).unwrap();
        let mut mpc = TerminalMpc::<4>::new(m, cfg).unwrap();
        let mut u = vec![0.0; m];
        let mut v = vec![0.0; m];
        let x_d = Vector4::new(0.1, 0.0, 0.0, 0.0);
        let mut x = Vector4::zeros();
        assert_steps_allocate_nothing(&cfg, |k| {
            // Alternate LTI (set_all) and LPV (set_stage every stage).
            let kappa = (k % 100) as f64 / 100.0;
            if k % 2 == 0 {
                let (a, b) = two_mass(kappa, 0.003);
                model.set_all(&a, &b);
            } else {
                for i in 0..m {
                    let (a, b) = two_mass((kappa + i as f64 / m as f64).min(1.0), 0.003);
                    model.set_stage(i, &a, &b)?;
                }
            }
            mpc.step(&model, &x, &u, &x_d, &mut v)?;
            x = a * x + b * v[0];
            u.copy_from_slice(&v);
            shift(&mut u, 0.0);
            Ok(())
        });
    }
}

#[test]
fn nonlinear_steps_allocate_nothing() {
    let m = 40;
    for cfg in configs() {
        let model = Pendulum::new(m);
        let mut mpc = TerminalMpc::<2>::new(m, cfg).unwrap();
        let mut u = vec![0.0; m];
        let x_d = Vector2::new(std::f64::consts::PI, 0.0);
        let mut x = Vector2::zeros();
        assert_steps_allocate_nothing(&cfg, |_| {
            mpc.step_in_place(&model, &x, &mut u, &x_d)?;
            x = mpc_core::PredictionModel::predict(&model, 0, &x, u[0]);
            shift(&mut u, 0.0);
            Ok(())
        });
    }
}

/// The counter works in this binary (so the zeros above mean something).
#[test]
fn the_counter_counts() {
    let (_, n) = count_allocations(|| TerminalMpc::<4>::new(10, MpcConfig::default()).unwrap());
    assert!(n >= 5, "{n}");
}
