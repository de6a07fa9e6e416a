//! Bindings of rf-control: the closed-loop simulation.
//!
//! The Python side (`rackfeeder.simulation`) passes the controller and plant
//! settings as dicts of plain values; this file only converts them (unknown
//! keys are errors) and maps errors. The run itself releases the GIL.

use crate::errors::{value_error, SolverError};
use crate::model::PyParams;
use crate::traj::PyTrajectory;
use mpc_core::{ArmijoConfig, MpcConfig};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rf_control::{
    ControlError, ControllerConfig, Discretization, Disturbance, ObserverKind, PayloadChange,
    PlantKind, ReferenceMethod, Scheduling, SensorConfig, SimConfig, WarmStart,
};
use rf_model::truth::TruthConfig;
use rf_model::CageInertia;

/// Maps a controller error: configuration and input problems are
/// `ValueError`s, numerical failures `SolverError`s.
pub fn control_err(e: ControlError) -> PyErr {
    match e {
        ControlError::Model(m) => crate::errors::model_err(m),
        ControlError::Mpc(m) => crate::errors::mpc_err(m),
        ControlError::Trajectory(t) => value_error(t.to_string()),
        other @ (ControlError::NonFiniteMeasurement { .. }
        | ControlError::MeasuredKappaOutOfRange { .. }) => SolverError::new_err(other.to_string()),
        other => value_error(other.to_string()),
    }
}

/// Reads the dict's entries, rejecting keys that are not in `known`.
struct Fields<'a, 'py> {
    what: &'static str,
    d: &'a Bound<'py, PyDict>,
}

impl<'py> Fields<'_, 'py> {
    fn check_keys(&self, known: &[&str]) -> PyResult<()> {
        for k in self.d.keys() {
            let k: String = k.extract()?;
            if !known.contains(&k.as_str()) {
                return Err(value_error(format!(
                    "unknown {} setting {k:?}; expected one of {}",
                    self.what,
                    known.join(", ")
                )));
            }
        }
        Ok(())
    }

    fn get<T: for<'a> FromPyObject<'a, 'py>>(&self, key: &str) -> PyResult<Option<T>> {
        match self.d.get_item(key)? {
            None => Ok(None),
            Some(v) if v.is_none() => Ok(None),
            Some(v) => v.extract::<T>().map(Some).map_err(|_| {
                value_error(format!(
                    "{} setting {key} has an invalid value {v}",
                    self.what
                ))
            }),
        }
    }

    fn choice<T: Copy>(&self, key: &str, options: &[(&str, T)], default: T) -> PyResult<T> {
        let Some(s) = self.get::<String>(key)? else {
            return Ok(default);
        };
        options
            .iter()
            .find(|(name, _)| *name == s)
            .map(|(_, v)| *v)
            .ok_or_else(|| {
                let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                value_error(format!(
                    "{} setting {key} = {s:?}: expected one of {}",
                    self.what,
                    names.join(", ")
                ))
            })
    }
}

const CONTROLLER_KEYS: [&str; 18] = [
    "ts",
    "horizon",
    "mu",
    "eta",
    "armijo",
    "iterations",
    "u_min",
    "u_max",
    "penalty_weight",
    "mpc",
    "scheduling",
    "discretization",
    "warm_start",
    "reference",
    "K_R",
    "v_max",
    "observer",
    "cage_inertia",
];

pub fn controller_config(d: &Bound<'_, PyDict>) -> PyResult<ControllerConfig> {
    let f = Fields {
        what: "controller",
        d,
    };
    f.check_keys(&CONTROLLER_KEYS)?;
    let def = ControllerConfig::default();
    let horizon: usize = f.get::<i64>("horizon")?.map_or(Ok(def.horizon), |h| {
        usize::try_from(h)
            .map_err(|_| value_error(format!("controller setting horizon = {h} must be >= 1")))
    })?;
    let iterations = f
        .get::<i64>("iterations")?
        .map_or(Ok(def.mpc.iterations), |i| {
            u32::try_from(i).map_err(|_| {
                value_error(format!("controller setting iterations = {i} must be >= 1"))
            })
        })?;
    let (v_s_max, v_k_max) = f
        .get::<(f64, f64)>("v_max")?
        .unwrap_or((def.v_S_max, def.v_K_max));
    let cfg = ControllerConfig {
        ts: f.get("ts")?.unwrap_or(def.ts),
        horizon,
        mpc: MpcConfig {
            mu: f.get("mu")?.unwrap_or(def.mpc.mu),
            eta: f.get("eta")?.unwrap_or(def.mpc.eta),
            armijo: if f.get::<bool>("armijo")?.unwrap_or(false) {
                Some(ArmijoConfig::default())
            } else {
                None
            },
            iterations,
            u_min: f.get("u_min")?,
            u_max: f.get("u_max")?,
            penalty_weight: f.get("penalty_weight")?.unwrap_or(def.mpc.penalty_weight),
            ..def.mpc
        },
        mpc_enabled: f.get("mpc")?.unwrap_or(true),
        scheduling: f.choice(
            "scheduling",
            &[
                ("frozen", Scheduling::Frozen),
                ("planned", Scheduling::Planned),
            ],
            def.scheduling,
        )?,
        discretization: f.choice(
            "discretization",
            &[
                ("euler", Discretization::Euler),
                ("zoh", Discretization::Zoh),
            ],
            def.discretization,
        )?,
        warm_start: f.choice(
            "warm_start",
            &[
                ("reference", WarmStart::Reference),
                ("shift", WarmStart::Shift),
            ],
            def.warm_start,
        )?,
        reference: f.choice(
            "reference",
            &[
                ("paper", ReferenceMethod::Paper),
                ("inverse", ReferenceMethod::Inverse),
                ("anchored", ReferenceMethod::Anchored),
                ("blended", ReferenceMethod::Blended),
            ],
            def.reference,
        )?,
        cage_inertia: f.choice(
            "cage_inertia",
            &[
                ("paper", CageInertia::AsPrinted),
                ("energy", CageInertia::FromEnergy),
            ],
            def.cage_inertia,
        )?,
        observer: f.choice(
            "observer",
            &[
                ("state", ObserverKind::State),
                ("none", ObserverKind::FiniteDifference),
                ("kalman", ObserverKind::Kalman),
                ("kalman_modal", ObserverKind::ModalKalman),
            ],
            def.observer,
        )?,
        kalman: def.kalman,
        K_R: f.get("K_R")?.unwrap_or(def.K_R),
        v_S_max: v_s_max,
        v_K_max: v_k_max,
    };
    cfg.validate().map_err(control_err)?;
    Ok(cfg)
}

const PLANT_KEYS: [&str; 11] = [
    "kind",
    "modes",
    "substeps",
    "noise",
    "delay_steps",
    "disturbance_v_1",
    "disturbance_t_on",
    "sigma",
    "payload_waypoint",
    "payload_m_K",
    "payload_scheduled",
];

fn sim_config(
    d: &Bound<'_, PyDict>,
    plant_params: Option<rf_model::Params>,
    seed: u64,
) -> PyResult<SimConfig> {
    let f = Fields { what: "plant", d };
    f.check_keys(&PLANT_KEYS)?;
    let def = SimConfig::default();
    let mut sensors = if f.get::<bool>("noise")?.unwrap_or(false) {
        SensorConfig::RIG
    } else {
        SensorConfig::IDEAL
    };
    if let Some(sigma) = f.get::<[f64; 6]>("sigma")? {
        sensors.sigma = sigma;
    }
    let disturbance = match (
        f.get::<f64>("disturbance_v_1")?,
        f.get::<f64>("disturbance_t_on")?,
    ) {
        (Some(v_1), t_on) => Some(Disturbance {
            v_1,
            t_on: t_on.unwrap_or(0.0),
        }),
        (None, Some(_)) => {
            return Err(value_error(
                "plant setting disturbance_t_on needs disturbance_v_1",
            ))
        }
        (None, None) => None,
    };
    let substeps = f.get::<i64>("substeps")?.unwrap_or(def.substeps as i64);
    let delay = f.get::<i64>("delay_steps")?.unwrap_or(0);
    let plant = match f.get::<String>("kind")?.as_deref() {
        None | Some("design") => PlantKind::Design,
        Some("truth") => {
            let modes = f.get::<i64>("modes")?.unwrap_or(3);
            PlantKind::Truth(TruthConfig {
                modes: usize::try_from(modes).map_err(|_| {
                    value_error(format!("plant setting modes = {modes} must be 1..=6"))
                })?,
                substeps: usize::try_from(substeps.max(10)).unwrap_or(10),
                ..TruthConfig::default()
            })
        }
        Some(other) => {
            return Err(value_error(format!(
                "plant setting kind = {other:?}: expected \"design\" or \"truth\""
            )))
        }
    };
    let payload = match f.get::<i64>("payload_waypoint")? {
        None => None,
        Some(w) => Some(PayloadChange {
            waypoint: usize::try_from(w).map_err(|_| {
                value_error(format!("plant setting payload_waypoint = {w} must be >= 1"))
            })?,
            m_K: f
                .get::<f64>("payload_m_K")?
                .ok_or_else(|| value_error("plant setting payload_waypoint needs payload_m_K"))?,
            scheduled: f.get::<bool>("payload_scheduled")?.unwrap_or(true),
        }),
    };
    let rig_noise = f.get::<bool>("noise")?.unwrap_or(false);
    Ok(SimConfig {
        plant,
        rig_noise,
        payload,
        plant_params,
        substeps: usize::try_from(substeps).map_err(|_| {
            value_error(format!("plant setting substeps = {substeps} must be >= 1"))
        })?,
        sensors,
        delay_steps: usize::try_from(delay).map_err(|_| {
            value_error(format!("plant setting delay_steps = {delay} must be >= 0"))
        })?,
        disturbance,
        seed,
    })
}

/// Runs one closed-loop simulation; returns a dict of numpy arrays plus
/// `metrics` (dict) and `saturated` (int).
#[pyfunction]
#[pyo3(signature = (traj, params, plant_params, controller, plant, seed = 0))]
fn _simulate<'py>(
    py: Python<'py>,
    traj: &Bound<'py, PyTrajectory>,
    params: &PyParams,
    plant_params: Option<PyParams>,
    controller: &Bound<'py, PyDict>,
    plant: &Bound<'py, PyDict>,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let ctrl = controller_config(controller)?;
    let sim = sim_config(plant, plant_params.map(|p| p.inner), seed)?;
    let p = params.inner;
    let t = traj.get();
    let r = py
        .detach(|| rf_control::simulate(&t.inner, &p, &ctrl, &sim))
        .map_err(control_err)?;
    let out = PyDict::new(py);
    for (name, v) in [
        ("t", &r.t),
        ("y_K", &r.y_K),
        ("y_Kd", &r.y_Kd),
        ("x_K", &r.x_K),
        ("x_Kd", &r.x_Kd),
        ("y_S", &r.y_S),
        ("v_1", &r.v_1),
        ("v_1d", &r.v_1d),
        ("y_K_dot", &r.y_K_dot),
        ("x_K_dot", &r.x_K_dot),
        ("u_y", &r.u_y),
        ("u_x", &r.u_x),
        ("u_d", &r.u_d),
    ] {
        out.set_item(name, PyArray1::from_slice(py, v))?;
    }
    let ns: Vec<f64> = r.cycle_ns.iter().map(|&n| n as f64 * 1e-9).collect();
    out.set_item("cycle_time", PyArray1::from_vec(py, ns))?;
    out.set_item("saturated", r.saturated)?;
    let m = PyDict::new(py);
    for (k, v) in r.metrics.entries() {
        m.set_item(k, v)?;
    }
    out.set_item("metrics", m)?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_simulate, m)?)?;
    Ok(())
}
