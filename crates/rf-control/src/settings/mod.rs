//! The user's settings: one serde type per concern with one `validate()`,
//! read unchanged by the daemon's TOML, the Python binding and Rust callers.
//!
//! - [`controller`]: [`ControllerConfig`] (horizon, μ, η, scheduling,
//!   observer, limits …) and its presets [`ControllerConfig::paper`],
//!   [`ControllerConfig::robust`].
//! - [`law`]: [`HorizontalLaw`] (MPC or a peer law) and the peers' tuning
//!   [`LqrTuning`], [`FlatnessTuning`].
//! - [`observer`]: [`ObserverKind`], [`KalmanTuning`].
//! - [`adaptation`]: [`AdaptationSettings`] (online estimate of the cage mass).
//! - [`drive_lag`]: [`DriveLagSettings`] (online estimate of the drive lags).
//! - [`shaping`]: [`ShaperKind`], [`ShaperKappa`] (input shaping of the plan).
//! - [`plant`]: [`PlantSettings`] (the simulated plant, sensors, delay,
//!   disturbance, payload) and the resolved [`SimConfig`].
//!
//! Every key is spelled as the Rust field; every choice as the snake_case
//! name of its variant ([`Choices::names`]). A table may start from a preset:
//! `preset = "paper" | "robust"`, then its other keys override
//! ([`controller_from_table`]).

pub mod adaptation;
pub mod controller;
pub mod drive_lag;
pub mod law;
pub mod observer;
pub mod plant;
pub mod shaping;

pub use adaptation::AdaptationSettings;
pub use controller::{
    ControllerConfig, Discretization, Preset, ReferenceMethod, Scheduling, WarmStart,
};
pub use drive_lag::DriveLagSettings;
pub use law::{FlatnessTuning, HorizontalLaw, LqrTuning};
pub use observer::{KalmanTuning, ObserverKind, MAX_DELAY};
pub use plant::{
    Disturbance, PayloadChange, PlantKind, PlantModel, PlantSettings, SensorConfig, SimConfig,
};
pub use shaping::{ShaperKappa, ShaperKind};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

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

/// `[("section.a", s.a), ("section.b", s.b), …]`: fields of the settings value
/// `s` with the dotted names the errors give, each name written once.
macro_rules! dotted {
    ($s:ident, $section:literal: $($f:ident),+ $(,)?) => {
        [$((concat!($section, ".", stringify!($f)), $s.$f)),+]
    };
}
pub(crate) use dotted;

/// The field → choice names of every enum-valued setting of
/// [`ControllerConfig`] and [`PlantSettings`] (for the surfaces' agreement
/// test and for documentation).
pub fn choice_names() -> Vec<(&'static str, Vec<String>)> {
    vec![
        ("controller.law", HorizontalLaw::names()),
        ("controller.bounds", mpc_core::BoundTreatment::names()),
        ("controller.scheduling", Scheduling::names()),
        ("controller.discretization", Discretization::names()),
        ("controller.warm_start", WarmStart::names()),
        ("controller.reference", ReferenceMethod::names()),
        ("controller.cage_inertia", rf_model::CageInertia::names()),
        ("controller.observer", ObserverKind::names()),
        ("controller.preset", Preset::names()),
        ("controller.shaper", ShaperKind::names()),
        ("controller.shaper_kappa", ShaperKappa::names()),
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

/// A table that does not fit a settings type: the dotted key (empty if
/// unknown) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableError {
    /// The key within the table, e.g. `reference` or `kalman.q_d`.
    pub key: String,
    /// What is wrong (serde's message: expected type, known keys or spellings).
    pub message: String,
}

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for TableError {}

/// Reads a settings type from a table; the error names the key.
pub fn from_table<T: DeserializeOwned>(t: &toml::Table) -> Result<T, TableError> {
    // Through the text form, whose error positions locate the key.
    let src = toml::to_string(t).map_err(|e| TableError {
        key: String::new(),
        message: e.to_string(),
    })?;
    toml::from_str(&src).map_err(|e| TableError {
        key: e.span().map_or_else(String::new, |s| key_at(&src, s.start)),
        message: e.message().trim_end().replace('\n', " "),
    })
}

/// The dotted key of the `key = value` line (under its `[table]` header)
/// at byte offset `at` of a document written by `toml::to_string`.
fn key_at(src: &str, at: usize) -> String {
    let before = &src[..at.min(src.len())];
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = src[start..].lines().next().unwrap_or("");
    let header = before[..start]
        .lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix('[')?.strip_suffix(']'))
        .map(str::trim);
    let key = line.split('=').next().unwrap_or("").trim();
    match (header, key) {
        (_, k) if k.starts_with('[') => k.trim_matches(['[', ']']).to_string(),
        (Some(h), k) => format!("{h}.{k}"),
        (None, k) => k.to_string(),
    }
}

/// A controller table: `preset` (default `"paper"`) as the base, the other
/// keys override it. Not yet validated.
pub fn controller_from_table(mut t: toml::Table) -> Result<ControllerConfig, TableError> {
    let preset = match t.remove("preset") {
        None => Preset::Paper,
        Some(v) => Preset::deserialize(v).map_err(|e: toml::de::Error| TableError {
            key: "preset".into(),
            message: e.message().to_string(),
        })?,
    };
    let mut base = match toml::Table::try_from(preset.config()) {
        Ok(b) => b,
        Err(e) => unreachable!("the settings serialise: {e}"),
    };
    merge(&mut base, t);
    from_table(&base)
}
