//! The realistic case of the comparison issue: the paper's controller on the
//! truth plant (N Ritz functions, rig sensors, delay), with the design
//! model's m22 as printed or from the energy. Prints one line per case.
//!
//! `cargo run --release -p rf-control --example realistic_case`

use mpc_core::MpcConfig;
use rf_control::{simulate, ControllerConfig, ObserverKind, PlantKind, SimConfig};
use rf_model::truth::TruthConfig;
use rf_model::{CageInertia, Params};

fn main() {
    let p = Params::lab_rig();
    let mismatch = Params {
        m_K: p.m_K * 1.25,
        T_1y: p.T_1y * 1.1,
        E: p.E * 0.95,
        T_1x: p.T_1x * 1.1,
        ..p
    };
    let traj = rf_traj::paper_scenario(p.l, 0.003).expect("paper scenario");
    println!("| N | cage term | mismatch | noise | delay | observer | M, eta | max|e_y| motion [mm] | arrived [mm] | max|e_x| [mm] | max|u_y| [m/s] |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for modes in [1usize, 3] {
        for cage in [CageInertia::AsPrinted, CageInertia::FromEnergy] {
            for (mism, noise, delay, observer, horizon, eta) in [
                (false, false, 0, ObserverKind::State, 35, 1.0),
                (false, true, 1, ObserverKind::FiniteDifference, 35, 1.0),
                (false, true, 1, ObserverKind::Kalman, 35, 1.0),
                (true, true, 1, ObserverKind::FiniteDifference, 35, 1.0),
                (true, true, 1, ObserverKind::Kalman, 35, 1.0),
                (false, true, 1, ObserverKind::ModalKalman, 35, 1.0),
                (true, true, 1, ObserverKind::ModalKalman, 35, 1.0),
                (true, false, 0, ObserverKind::State, 35, 0.5),
                (true, true, 1, ObserverKind::ModalKalman, 50, 0.2),
            ] {
                let cfg = ControllerConfig {
                    observer,
                    cage_inertia: cage,
                    horizon,
                    mpc: MpcConfig {
                        mu: 1e-9,
                        eta,
                        ..MpcConfig::default()
                    },
                    ..ControllerConfig::default()
                };
                let sim = SimConfig {
                    plant: PlantKind::Truth(TruthConfig {
                        modes,
                        ..TruthConfig::default()
                    }),
                    plant_params: mism.then_some(mismatch),
                    rig_noise: noise,
                    delay_steps: delay,
                    ..SimConfig::default()
                };
                let line = match simulate(&traj, &p, &cfg, &sim) {
                    Ok(r) => {
                        let m = r.metrics;
                        format!(
                            "{:.3} | {:.4} | {:.3} | {:.2}",
                            m.max_abs_e_y_motion * 1e3,
                            m.max_abs_e_y_arrived * 1e3,
                            m.max_abs_e_x * 1e3,
                            m.max_abs_u_y
                        )
                    }
                    Err(e) => format!("error: {e} | | |"),
                };
                println!(
                    "| {modes} | {cage:?} | {mism} | {noise} | {delay} | {observer:?} | {horizon}, {eta} | {line} |"
                );
            }
        }
    }
}
