//! The user's settings: one serde type per concern with one `validate()`,
//! read unchanged by the daemon's TOML, the Python binding and Rust callers.
//!
//! - [`controller`]: [`ControllerConfig`] (horizon, μ, η, scheduling,
//!   observer, limits …) and its presets [`ControllerConfig::paper`],
//!   [`ControllerConfig::robust`].
//! - [`observer`]: [`ObserverKind`], [`KalmanTuning`].
//! - [`plant`]: [`PlantSettings`] (the simulated plant, sensors, delay,
//!   disturbance, payload) and the resolved [`SimConfig`].
//!
//! Every key is spelled as the Rust field; every choice as the snake_case
//! name of its variant ([`Choices::names`]). A table may start from a preset:
//! `preset = "paper" | "robust"`, then its other keys override
//! ([`controller_from_table`]).

pub mod controller;
pub mod observer;
pub mod plant;

pub use controller::{
    ControllerConfig, Discretization, Preset, ReferenceMethod, Scheduling, WarmStart,
};
pub use observer::{KalmanTuning, ObserverKind, MAX_DELAY};
pub use plant::{
    Disturbance, PayloadChange, PlantKind, PlantModel, PlantSettings, SensorConfig, SimConfig,
};

use serde::{Deserialize, Deserializer, Serialize};

/// An enum of settings choices: every variant, for listing its spellings.
pub trait Choices: Sized + Copy + Serialize + 'static {
    /// Every variant, in declaration order.
    const ALL: &'static [Self];

    /// The spelling of each variant (its serde name).
    fn names() -> Vec<String> {
        Self::ALL
            .iter()
            .map(|v| match toml::Value::try_from(v) {
                Ok(toml::Value::String(s)) => s,
                other => unreachable!("a unit variant serialises to a string, got {other:?}"),
            })
            .collect()
    }
}

/// Implements [`Choices`]; fails to compile if a variant is left out.
macro_rules! choices {
    ($t:ty: $($v:ident),+ $(,)?) => {
        impl $crate::settings::Choices for $t {
            const ALL: &'static [Self] = &[$(<$t>::$v),+];
        }
        const _: fn($t) = |x| match x {
            $(<$t>::$v => ()),+
        };
    };
}
pub(crate) use choices;

/// The field → choice names of every enum-valued setting of
/// [`ControllerConfig`] and [`PlantSettings`] (for the surfaces' agreement
/// test and for documentation).
pub fn choice_names() -> Vec<(&'static str, Vec<String>)> {
    vec![
        ("controller.scheduling", Scheduling::names()),
        ("controller.discretization", Discretization::names()),
        ("controller.warm_start", WarmStart::names()),
        ("controller.reference", ReferenceMethod::names()),
        ("controller.cage_inertia", rf_model::CageInertia::names()),
        ("controller.observer", ObserverKind::names()),
        ("controller.preset", Preset::names()),
        ("plant.kind", PlantModel::names()),
    ]
}

/// Merges `over` into `base`, key by key, tables recursively.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// A controller table: `preset` (default `"paper"`) as the base, the other
/// keys override it. Not yet validated.
pub fn controller_from_table(mut t: toml::Table) -> Result<ControllerConfig, toml::de::Error> {
    let preset = match t.remove("preset") {
        None => Preset::Paper,
        Some(v) => Preset::deserialize(v).map_err(|e| prefixed("preset", e))?,
    };
    let mut base = match toml::Table::try_from(preset.config()) {
        Ok(b) => b,
        Err(e) => unreachable!("the settings serialise: {e}"),
    };
    merge(&mut base, t);
    ControllerConfig::deserialize(base)
}

fn prefixed(key: &str, e: toml::de::Error) -> toml::de::Error {
    <toml::de::Error as serde::de::Error>::custom(format!("{key}: {}", e.message()))
}

/// For `#[serde(deserialize_with)]`: a controller table with an optional `preset`.
pub fn deserialize_controller<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<ControllerConfig, D::Error> {
    let t = toml::Table::deserialize(d)?;
    controller_from_table(t).map_err(|e| serde::de::Error::custom(e.message()))
}
