//! The `sim` backend: the design plant or the truth plant stepped in
//! lockstep inside the daemon through `rf_control::SimIo`, the plant side
//! that `rf_control::simulate` runs (sensor chain of `rf_model::sensors`,
//! delay line, sample and hold), so a run reproduces `simulate` bit for bit
//! by construction.
//!
//! Per cycle: [`SimPlant::read`] reads the plant's true state → the sensor
//! chain → the controller's input; the engine runs the control cycle; then
//! [`SimPlant::write`] holds (v_S, v_K) over t_s while the plant integrates.
//! The sensors are the full state with observer "state", the rig's (y_S,
//! x_K and the strain gauge) with the other observers.

use crate::cycle::{flags, Reading};
use rf_control::{ObserverKind, SensorConfig, SimIo, SimModel};
use rf_model::plant::{Plant, PlantState};
use rf_model::Params;

/// The simulated plant with its sensors and measurement delay.
pub struct SimPlant {
    plant: SimModel,
    io: SimIo<SimModel>,
    taken: usize,
    t0: f64,
    ts: f64,
    pending_error: bool,
    errors: u64,
    /// The plant's own cage mass m_K without payload \[kg\].
    m_K0: f64,
}

impl SimPlant {
    /// The design plant at rest at carriage position `y0` and cage height
    /// `x0`, measured in full (observer "state") through `sensors` with a
    /// delay of `delay_steps` samples.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        params: Params,
        y0: f64,
        x0: f64,
        substeps: usize,
        sensors: SensorConfig,
        delay_steps: usize,
        seed: u64,
        ts: f64,
    ) -> Result<Self, String> {
        let sim = rf_control::SimConfig {
            substeps,
            sensors,
            delay_steps,
            seed,
            ..rf_control::SimConfig::default()
        };
        Self::from_sim_config(&params, &sim, ObserverKind::State, y0, x0, 0.0, ts)
    }

    /// The plant, sensors and delay of `sim` (as `rf_control::simulate`
    /// builds them for the controller parameters `params` and `observer`),
    /// at rest at (`y0`, `x0`) at time `t0`.
    pub fn from_sim_config(
        params: &Params,
        sim: &rf_control::SimConfig,
        observer: ObserverKind,
        y0: f64,
        x0: f64,
        t0: f64,
        ts: f64,
    ) -> Result<Self, String> {
        let plant = SimModel::new(params, sim, y0, x0).map_err(|e| e.to_string())?;
        let m_K0 = sim.plant_params.unwrap_or(*params).m_K;
        let io = SimIo::new(&plant, SimModel::gauge, observer, sim, t0, ts)
            .map_err(|e| e.to_string())?;
        Ok(SimPlant {
            plant,
            io,
            taken: 0,
            t0,
            ts,
            pending_error: false,
            errors: 0,
            m_K0,
        })
    }

    /// The plant, sensors and delay of a prepared config's `[plant]` at rest
    /// at the trajectory's start, as the sim backend and the
    /// plant-simulator peer serve it.
    pub fn of_config(p: &crate::config::Prepared) -> Result<Self, String> {
        let (y0, x0) = (p.traj.y_at_index(0)[0], p.traj.x_at_index(0)[0]);
        Self::from_sim_config(
            &p.params,
            &p.sim,
            p.ctrl.observer,
            y0,
            x0,
            p.traj.t[0],
            p.ctrl.ts,
        )
    }

    /// The plant's true state.
    pub fn state(&self) -> PlantState {
        self.plant.state()
    }

    /// Whether the sensors measure the full state (observer "state").
    pub fn full_state(&self) -> bool {
        self.io.full_state()
    }

    /// The cage now carries `payload_kg` \[kg\] on top of the plant's own
    /// m_K (a rejected value leaves the plant as it was and is reported by
    /// the next read). Allocation-free.
    pub fn set_payload(&mut self, payload_kg: f64) {
        if self.plant.set_payload(self.m_K0 + payload_kg).is_err() {
            self.pending_error = true;
            self.errors += 1;
        }
    }

    /// Plant step errors so far.
    pub fn errors(&self) -> u64 {
        self.errors
    }

    /// The true state now as \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\].
    pub fn truth(&self) -> [f64; 6] {
        let s = self.plant.state();
        [s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]
    }

    /// The noise-free sensor values now in the layout of a UDP sensor frame
    /// (the full state, or the rig's y_S, gauge and x_K with NaN velocities).
    pub fn ideal_frame_values(&self) -> [f64; 6] {
        if self.full_state() {
            self.truth()
        } else {
            let s = self.plant.state();
            [
                s.y_S,
                self.plant.gauge(),
                f64::NAN,
                f64::NAN,
                s.x_K,
                f64::NAN,
            ]
        }
    }

    /// Samples the sensors and returns the delayed measurement. Allocation-free.
    pub fn read(&mut self) -> Reading {
        let t = self.t0 + self.taken as f64 * self.ts;
        self.taken += 1;
        let mut fl = 0;
        if self.pending_error {
            fl |= flags::BACKEND;
            self.pending_error = false;
        }
        // Without a payload change reading cannot fail.
        let (meas, s) = match self.io.read(&mut self.plant, t) {
            Ok(sample) => (Some(sample.input), sample.truth),
            Err(_) => {
                fl |= flags::BACKEND;
                (None, self.plant.state())
            }
        };
        Reading {
            meas,
            actual: [s.y_S, s.v_1, s.y_K, s.x_K],
            flags: fl,
        }
    }

    /// Holds the commands over t_s (a failed step leaves the plant as it
    /// was and is reported by the next read).
    #[allow(non_snake_case)]
    pub fn write(&mut self, v_S: f64, v_K: f64) {
        if self.io.write(&mut self.plant, v_S, v_K).is_err() {
            self.pending_error = true;
            self.errors += 1;
        }
    }
}
