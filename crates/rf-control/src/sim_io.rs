//! The plant side of a simulated closed loop, shared by
//! [`simulate`](crate::simulate) and the daemon's sim backend so that both
//! run the same code (and so agree bit for bit).
//!
//! Per sample k, [`SimIo::read`] applies a payload change that is due, reads
//! the plant's true state and samples the sensor chain of
//! `rf_model::sensors` (the full state for [`ObserverKind::State`], the
//! rig's sensors otherwise) through its delay line; the caller's control
//! cycle turns the [`Input`] into commands; [`SimIo::write`] holds them over
//! t_s while the plant integrates. What runs between the two is the
//! caller's: `simulate` calls [`ControlLoop::cycle`](crate::ControlLoop::cycle)
//! (after the Fig. 8 switch-on time), the daemon its engine (state machine,
//! plausibility checks, safety budgets, controlled stop) around the same
//! cycle. Nothing here allocates after construction.

use crate::control_loop::Input;
use crate::controller::StateMeasurement;
use crate::error::ControlError;
use crate::settings::ObserverKind;
use crate::settings::{PayloadChange, PlantKind, SimConfig};
use rf_model::plant::{DesignPlant, Plant, PlantState};
use rf_model::sensors::{ChannelNoise, SensorInput, Sensors, StateSensors};
use rf_model::truth::{DeflectionShape, TruthPlant};
use rf_model::{ModelError, Params};
use rf_traj::Trajectory;

/// The plant of [`SimConfig::plant`]: the design model or the truth plant.
#[derive(Debug, Clone)]
pub enum SimModel {
    /// The design model, [`DesignPlant`].
    Design(DesignPlant),
    /// The truth plant, [`TruthPlant`].
    Truth(Box<TruthPlant>),
}

impl SimModel {
    /// The plant of `sim` with its parameters (`params` unless
    /// `sim.plant_params`), at rest at carriage position `y0` and cage
    /// height `x0`, deflected by `sim.disturbance` if any.
    pub fn new(params: &Params, sim: &SimConfig, y0: f64, x0: f64) -> Result<Self, ModelError> {
        let pp = sim.plant_params.unwrap_or(*params);
        Ok(match sim.plant {
            PlantKind::Design => {
                let mut plant = DesignPlant::new(pp, y0, x0, sim.substeps)?;
                if let Some(d) = sim.disturbance {
                    // A static tip deflection with the cage at its planned place.
                    let c2 = rf_model::matrices::ritz_at_cage(x0 / pp.l);
                    plant.set_state(&[y0 - c2 * d.v_1, d.v_1, 0.0, 0.0, x0, 0.0])?;
                }
                SimModel::Design(plant)
            }
            PlantKind::Truth(cfg) => {
                let mut plant = TruthPlant::new(pp, cfg, y0, x0)?;
                if let Some(d) = sim.disturbance {
                    plant.set_tip_deflection(d.v_1, DeflectionShape::StaticTipLoad)?;
                }
                SimModel::Truth(Box::new(plant))
            }
        })
    }

    /// What the strain gauge reads: the truth plant's foot strain as an
    /// equivalent tip deflection, the design plant's v_1 \[m\].
    pub fn gauge(&self) -> f64 {
        match self {
            SimModel::Design(p) => p.state().v_1,
            SimModel::Truth(p) => p.gauge_deflection(),
        }
    }
}

impl Plant for SimModel {
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
        match self {
            SimModel::Design(p) => p.step(v_S, v_K, dt),
            SimModel::Truth(p) => p.step(v_S, v_K, dt),
        }
    }
    fn state(&self) -> PlantState {
        match self {
            SimModel::Design(p) => p.state(),
            SimModel::Truth(p) => p.state(),
        }
    }
    fn length(&self) -> f64 {
        match self {
            SimModel::Design(p) => p.length(),
            SimModel::Truth(p) => p.length(),
        }
    }
    fn set_payload(&mut self, m_K: f64) -> Result<(), ModelError> {
        match self {
            SimModel::Design(p) => p.set_payload(m_K),
            SimModel::Truth(p) => p.set_payload(m_K),
        }
    }
}

/// The six channels of the full-state path from its settings.
fn state_channels(cfg: &crate::settings::SensorConfig) -> [ChannelNoise; 6] {
    std::array::from_fn(|i| ChannelNoise {
        sigma: cfg.sigma[i],
        quantum: cfg.quantum[i],
    })
}

/// Which sensors the controller is fed by.
#[derive(Debug, Clone)]
enum Chain {
    /// The full state (observer "state").
    State(StateSensors),
    /// The rig's sensors (the other observers).
    Rig(Sensors),
}

/// One sample of the plant side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The plant's true state when the sample was taken.
    pub truth: PlantState,
    /// What the sensors deliver now (noisy, quantised, delayed).
    pub input: Input,
    /// The controller's new parameters if a scheduled payload change
    /// happened at this sample (the caller swaps them in).
    pub rescheduled: Option<Params>,
}

/// A payload change at a waypoint of a trajectory: when, and the
/// controller's parameters after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadSchedule {
    change: PayloadChange,
    /// The time the plan reaches the waypoint \[s\].
    t: f64,
    /// The controller's design parameters with the new m_K.
    params: Params,
}

impl PayloadSchedule {
    /// The payload change of `sim` (if any) on `traj` for a controller with
    /// design parameters `params`; checks the waypoint and the new m_K.
    pub fn new(
        params: &Params,
        sim: &SimConfig,
        traj: &Trajectory,
    ) -> Result<Option<Self>, ControlError> {
        let Some(change) = sim.payload else {
            return Ok(None);
        };
        let moves = traj.moves();
        if change.waypoint == 0 || change.waypoint > moves.len() {
            return Err(ControlError::InvalidConfig {
                field: "payload.waypoint",
                value: change.waypoint as f64,
                rule: "between 1 and the number of moves",
            });
        }
        Ok(Some(PayloadSchedule {
            change,
            t: moves[change.waypoint - 1].t_end,
            params: params.with("m_K", change.m_K)?,
        }))
    }
}

/// Sensor chain, payload schedule and sample-and-hold around a plant `P`
/// (owned by the caller). Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct SimIo<P> {
    chain: Chain,
    gauge: fn(&P) -> f64,
    payload: Option<PayloadSchedule>,
    ts: f64,
}

impl<P: Plant> SimIo<P> {
    /// The sensors, delay and seed of `sim` for a controller with observer
    /// `observer`, sampled every `ts`. `gauge` is what the strain gauge
    /// reads on the plant; the rig's delay line starts filled with a sample
    /// of `plant` taken at time `t0`.
    pub fn new(
        plant: &P,
        gauge: fn(&P) -> f64,
        observer: ObserverKind,
        sim: &SimConfig,
        t0: f64,
        ts: f64,
    ) -> Result<Self, ControlError> {
        let chain = if observer == ObserverKind::State {
            sim.sensors.validate()?;
            Chain::State(StateSensors::new(
                state_channels(&sim.sensors),
                sim.delay_steps,
                sim.seed,
            ))
        } else {
            let first = SensorInput::new(&plant.state(), gauge(plant));
            Chain::Rig(Sensors::new(sim.rig_sensor_config(), &first, t0)?)
        };
        Ok(SimIo {
            chain,
            gauge,
            payload: None,
            ts,
        })
    }

    /// With a payload change (applied by [`SimIo::read`] when it is due).
    pub fn with_payload(mut self, payload: Option<PayloadSchedule>) -> Self {
        self.payload = payload;
        self
    }

    /// Whether the sensors measure the full state (observer "state").
    pub fn full_state(&self) -> bool {
        matches!(self.chain, Chain::State(_))
    }

    /// The sample at time `t`: applies the payload change when `t` reaches
    /// its waypoint, then reads the true state and samples the sensors.
    /// Allocation-free.
    pub fn read(&mut self, plant: &mut P, t: f64) -> Result<Sample, ControlError> {
        let mut rescheduled = None;
        if let Some(pc) = self.payload {
            if t >= pc.t {
                plant.set_payload(pc.change.m_K)?;
                if pc.change.scheduled {
                    rescheduled = Some(pc.params);
                }
                self.payload = None;
            }
        }
        let truth = plant.state();
        let input = match &mut self.chain {
            Chain::State(s) => Input::State(StateMeasurement::from_array(s.sample(&truth))),
            Chain::Rig(rig) => {
                let m = rig.sample(&SensorInput::new(&truth, (self.gauge)(plant)), t);
                Input::Sensors(m)
            }
        };
        Ok(Sample {
            truth,
            input,
            rescheduled,
        })
    }

    /// Holds (v_S, v_K) \[m/s\] over t_s while the plant integrates (on
    /// error the plant is as it was).
    pub fn write(&self, plant: &mut P, v_S: f64, v_K: f64) -> Result<(), ModelError> {
        plant.step(v_S, v_K, self.ts)
    }
}
