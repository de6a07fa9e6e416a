//! Evaluating the model allocates nothing (counting global allocator).

use alloc_counter::{count_allocations, CountingAlloc};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Discretization::{Euler, Zoh};
use rf_model::{DesignModel, Params};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn model_evaluation_allocates_nothing() {
    let p = Params::lab_rig();
    let mut plant = DesignPlant::new(p, 0.0, 0.9, 4).unwrap();
    let (acc, n) = count_allocations(|| {
        let mut acc = 0.0;
        for i in 0..1000 {
            let kappa = i as f64 / 999.0;
            let (m, _, k) = DesignModel::paper(p).mass_damping_stiffness(kappa).unwrap();
            let s = DesignModel::paper(p).state_space(kappa).unwrap();
            let (ad, bd) = Euler.apply(&s.a, &s.b, 0.003).unwrap();
            let (az, bz) = Zoh.apply(&s.a, &s.b, 0.003).unwrap();
            let tf = DesignModel::paper(p).transfer_function(kappa).unwrap();
            let kv = DesignModel::paper(p).feedforward_gains(kappa).unwrap();
            let d = DesignModel::paper(p)
                .desired_state(kappa, &[0.1, 1.0, 2.0, 3.0, 4.0, 5.0])
                .unwrap();
            let _ = p.validate();
            plant.step(0.1, 0.0, 0.003).unwrap();
            acc += m[(1, 1)]
                + k[(1, 1)]
                + ad[(3, 1)]
                + bd[3]
                + az[(3, 1)]
                + bz[3]
                + tf.num[0]
                + kv[3]
                + d.x_d[1];
        }
        acc + plant.state().y_K
    });
    assert!(acc.is_finite());
    assert_eq!(n, 0, "model evaluation allocated {n} times");
}

#[test]
fn truth_plant_stepping_allocates_nothing() {
    use rf_model::truth::{TruthConfig, TruthPlant, MAX_MODES};
    let p = Params::lab_rig();
    for modes in 1..=MAX_MODES {
        let cfg = TruthConfig {
            modes,
            ..TruthConfig::default()
        };
        let mut plant = TruthPlant::new(p, cfg, 0.0, 0.3).unwrap();
        plant.step(0.5, 0.2, 0.003).unwrap();
        let (acc, n) = count_allocations(|| {
            let mut acc = 0.0;
            for i in 0..200 {
                let v_cage = if i < 100 { 1.0 } else { -1.0 };
                plant.step(1.0, v_cage, 0.003).unwrap();
                acc += plant.state().y_K + plant.gauge_deflection() + plant.energy();
            }
            acc
        });
        assert!(acc.is_finite());
        assert_eq!(n, 0, "N = {modes}: stepping allocated {n} times");
    }
}
