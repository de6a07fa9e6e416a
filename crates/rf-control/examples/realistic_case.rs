//! The realistic case of the comparison issue: the paper's controller on the
//! truth plant (N Ritz functions, rig sensors, delay), with the design
//! model's m22 as printed or from the energy (first table), then controller 3's
//! terminal target and tuning on the realistic case (second table), and two
//! tunings over the corners of a mismatch box (third table).
//!
//! `cargo run --release -p rf-control --example realistic_case`
#![allow(non_snake_case)] // factors named after the paper's symbols (m_K, E, T_1y)

use rf_control::{simulate, ControllerConfig, ObserverKind, PlantKind, ReferenceMethod, SimConfig};
use rf_model::truth::TruthConfig;
use rf_model::{CageInertia, Params, RawParams};

fn main() {
    let p = Params::lab_rig();
    let mismatch = Params::try_from(RawParams {
        m_K: p.m_K * 1.25,
        T_1y: p.T_1y * 1.1,
        E: p.E * 0.95,
        T_1x: p.T_1x * 1.1,
        ..p.raw()
    })
    .expect("valid mismatch");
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
                (false, true, 1, ObserverKind::KalmanModal, 35, 1.0),
                (true, true, 1, ObserverKind::KalmanModal, 35, 1.0),
                (true, false, 0, ObserverKind::State, 35, 0.5),
                (true, true, 1, ObserverKind::KalmanModal, 50, 0.2),
            ] {
                let cfg = ControllerConfig {
                    observer,
                    cage_inertia: cage,
                    horizon,
                    mu: 1e-9,
                    eta,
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
                let line = cells(simulate(&traj, &p, &cfg, &sim), false);
                println!(
                    "| {modes} | {cage:?} | {mism} | {noise} | {delay} | {observer:?} | {horizon}, {eta} | {line} |"
                );
            }
        }
    }

    // Controller 3 on the realistic case (N = 3, mismatch, noise, delay 1,
    // modal Kalman, energy model): the terminal target and the tuning.
    println!();
    println!("| design params | reference | M, eta, mu | seed | max|e_y| motion [mm] | rest [mm] | arrived [mm] | max|e_x| [mm] | max|u_y| [m/s] |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (design, label) in [(p, "lab_rig"), (mismatch, "identified (= plant)")] {
        for (reference, horizon, eta, mu) in [
            (ReferenceMethod::Paper, 35, 1.0, 1e-9),
            (ReferenceMethod::Paper, 36, 0.15, 1e-7),
            (ReferenceMethod::Blended, 36, 0.15, 1e-7),
            (ReferenceMethod::Blended, 45, 0.3, 1e-7),
            (ReferenceMethod::Blended, 50, 0.5, 1e-9),
        ] {
            for seed in [0u64, 1, 2] {
                let cfg = modal(reference, horizon, eta, mu);
                let sim = realistic(mismatch, seed);
                let line = cells(simulate(&traj, &design, &cfg, &sim), true);
                println!(
                    "| {label} | {reference:?} | {horizon}, {eta}, {mu:e} | {seed} | {line} |"
                );
            }
        }
    }

    // Controller 3's tuning and a robust one over the corners of a mismatch
    // box around lab_rig (m_K ±25 %, E ±5 %, T_1y ±10 %, T_1x +10 %).
    println!();
    println!("| tuning | m_K | E | T_1y | max|e_y| motion [mm] | rest [mm] | arrived [mm] | max|e_x| [mm] | max|u_y| [m/s] |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (label, horizon, eta, mu) in [
        ("controller 3: M=36, eta=0.15, mu=1e-7", 36, 0.15, 1e-7),
        ("robust: M=50, eta=0.5, mu=1e-5", 50, 0.5, 1e-5),
    ] {
        let cfg = modal(ReferenceMethod::Blended, horizon, eta, mu);
        for f_m_K in [0.75, 1.0, 1.25] {
            for f_E in [0.95, 1.0, 1.05] {
                for f_T_1y in [0.9, 1.1] {
                    let plant = Params::try_from(RawParams {
                        m_K: p.m_K * f_m_K,
                        E: p.E * f_E,
                        T_1y: p.T_1y * f_T_1y,
                        T_1x: p.T_1x * 1.1,
                        ..p.raw()
                    })
                    .expect("valid plant");
                    let line = cells(simulate(&traj, &p, &cfg, &realistic(plant, 0)), true);
                    println!("| {label} | {f_m_K} | {f_E} | {f_T_1y} | {line} |");
                }
            }
        }
    }
}

/// The table cells of one run: motion, (rest,) arrived, e_x, |u_y|.
fn cells(r: Result<rf_control::SimResult, rf_control::ControlError>, rest: bool) -> String {
    match r {
        Ok(r) => {
            let m = r.metrics;
            let rest = if rest {
                format!("{:.4} | ", m.max_abs_e_y_rest * 1e3)
            } else {
                String::new()
            };
            format!(
                "{:.3} | {rest}{:.4} | {:.3} | {:.2}",
                m.max_abs_e_y_motion * 1e3,
                m.max_abs_e_y_arrived * 1e3,
                m.max_abs_e_x * 1e3,
                m.max_abs_u_y
            )
        }
        Err(e) => format!("error: {e} | | |"),
    }
}

/// The realistic case's simulation: truth plant N = 3 with `plant`, rig noise, one sample
/// of delay.
fn realistic(plant: Params, seed: u64) -> SimConfig {
    SimConfig {
        plant: PlantKind::Truth(TruthConfig {
            modes: 3,
            ..TruthConfig::default()
        }),
        plant_params: Some(plant),
        rig_noise: true,
        delay_steps: 1,
        seed,
        ..SimConfig::default()
    }
}

/// Controller 3's structure: modal Kalman observer, energy-consistent design model.
fn modal(reference: ReferenceMethod, horizon: usize, eta: f64, mu: f64) -> ControllerConfig {
    ControllerConfig {
        observer: ObserverKind::KalmanModal,
        cage_inertia: CageInertia::FromEnergy,
        reference,
        horizon,
        mu,
        eta,
        ..ControllerConfig::default()
    }
}
