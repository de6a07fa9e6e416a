//! The realistic case of the comparison issue: the paper's controller on the
//! truth plant (N Ritz functions, rig sensors, delay), with the design
//! model's m22 as printed or from the energy. Prints one line per case.
//!
//! `cargo run --release -p rf-control --example realistic_case`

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
    println!("| N | cage term | mismatch | noise | delay | observer | max|e_y| motion [mm] | arrived [mm] | max|e_x| [mm] | max|u_y| [m/s] |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for modes in [1usize, 3] {
        for cage in [CageInertia::AsPrinted, CageInertia::FromEnergy] {
            for (mism, noise, delay, observer) in [
                (false, false, 0, ObserverKind::State),
                (false, true, 1, ObserverKind::FiniteDifference),
                (false, true, 1, ObserverKind::Kalman),
                (true, true, 1, ObserverKind::FiniteDifference),
                (true, true, 1, ObserverKind::Kalman),
            ] {
                let cfg = ControllerConfig {
                    observer,
                    cage_inertia: cage,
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
                println!("| {modes} | {cage:?} | {mism} | {noise} | {delay} | {observer:?} | {line} |");
            }
        }
    }
}
