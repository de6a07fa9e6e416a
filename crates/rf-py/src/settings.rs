//! The settings schema across the binding, through serde: a Python dict (the
//! `asdict` of `rackfeeder.ControllerConfig` / `PlantConfig`) becomes a TOML
//! table and is read by the same `Deserialize` as the daemon's config file;
//! the defaults, presets and choice spellings go the other way, so the Python
//! dataclasses take them from Rust instead of repeating them.

use crate::errors::value_error;
use crate::model::PyParams;
use crate::traj::PyTrajectory;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rackfeederd::config::{ConfigError, DaemonConfig, TrajSource};
use rf_control::settings::{choice_names, controller_from_table, from_table};
use rf_control::{ControllerConfig, PlantSettings, Preset};
use rf_model::SensorConfig;
use serde::Serialize;
use std::path::PathBuf;

/// A Python value as a TOML value; `None` (in a dict: the key) is left out.
fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Option<toml::Value>> {
    if v.is_none() {
        return Ok(None);
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(b.is_true())));
    }
    if v.cast::<PyInt>().is_ok() {
        let i: i64 = v
            .extract()
            .map_err(|_| value_error(format!("setting {key} = {v}: integer out of range")))?;
        return Ok(Some(toml::Value::Integer(i)));
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(Some(toml::Value::Float(f.value())));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Some(toml::Value::String(s.to_str()?.to_owned())));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(Some(toml::Value::Table(to_table(key, d)?)));
    }
    let items: Vec<Bound<'_, PyAny>> = if let Ok(l) = v.cast::<PyList>() {
        l.iter().collect()
    } else if let Ok(t) = v.cast::<PyTuple>() {
        t.iter().collect()
    } else {
        return Err(value_error(format!(
            "setting {key} = {v}: expected a number, bool, string, list or dict"
        )));
    };
    let mut arr = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let k = format!("{key}[{i}]");
        arr.push(to_toml(&k, item)?.ok_or_else(|| value_error(format!("setting {k} is None")))?);
    }
    Ok(Some(toml::Value::Array(arr)))
}

fn to_table(section: &str, d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k
            .extract()
            .map_err(|_| value_error(format!("{section}: setting names must be strings")))?;
        let key = if section.is_empty() {
            k.clone()
        } else {
            format!("{section}.{k}")
        };
        if let Some(v) = to_toml(&key, &v)? {
            t.insert(k, v);
        }
    }
    Ok(t)
}

/// A TOML value as a Python object (TOML keeps infinities).
fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    use toml::Value as T;
    Ok(match v {
        T::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        T::Integer(i) => PyInt::new(py, *i).into_any(),
        T::Float(f) => PyFloat::new(py, *f).into_any(),
        T::String(s) => PyString::new(py, s).into_any(),
        T::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        T::Array(a) => {
            let items = a
                .iter()
                .map(|x| toml_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        T::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Settings as a dict of all their fields: the values through TOML, the
/// field names (also of the options that are `None`, which TOML leaves out)
/// from serde's JSON form.
fn settings_to_py<'py>(py: Python<'py>, v: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let bad = |e: String| value_error(format!("settings do not serialise: {e}"));
    let names = serde_json::to_value(v).map_err(|e| bad(e.to_string()))?;
    let values = toml::Value::try_from(v).map_err(|e| bad(e.to_string()))?;
    let (serde_json::Value::Object(names), toml::Value::Table(values)) = (names, values) else {
        return Err(bad("not a struct".into()));
    };
    let d = PyDict::new(py);
    for name in names.keys() {
        match values.get(name) {
            Some(x) => d.set_item(name, toml_to_py(py, x)?)?,
            None => d.set_item(name, py.None())?,
        }
    }
    Ok(d.into_any())
}

fn config_err(e: ConfigError) -> PyErr {
    value_error(e.to_string())
}

/// A daemon config file read as the daemon reads it: `params`,
/// `plant_params`, `trajectory`, `controller` and `plant` (dicts of the
/// dataclass fields) of the run its sim backend would make. The daemon-only
/// sections are checked by the daemon, not here. With `text`, that is the
/// file's content as the caller read it (e.g. a sweep file without its
/// `[sweep]` section).
#[pyfunction]
#[pyo3(signature = (path, text=None))]
fn _load_run_config<'py>(
    py: Python<'py>,
    path: PathBuf,
    text: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = match text {
        Some(s) => DaemonConfig::from_toml_str_at(s, &path),
        None => DaemonConfig::load(&path),
    }
    .map_err(config_err)?;
    if cfg.trajectory.source == TrajSource::Commands {
        return Err(value_error(format!(
            "{}: trajectory.source = \"commands\" plays open-loop commands, which only \
             rackfeederd does; rackfeeder simulate needs paper, waypoints or csv",
            path.display()
        )));
    }
    let params = cfg.params().map_err(config_err)?;
    let plant_params = cfg.plant_params().map_err(config_err)?;
    let (ctrl, plant) = cfg.run_settings().map_err(config_err)?;
    let traj = cfg.trajectory(&params, None).map_err(config_err)?;
    let out = PyDict::new(py);
    out.set_item("params", PyParams { inner: params })?;
    out.set_item("plant_params", plant_params.map(|inner| PyParams { inner }))?;
    out.set_item("trajectory", PyTrajectory::new(traj))?;
    out.set_item("controller", settings_to_py(py, &ctrl)?)?;
    out.set_item("plant", settings_to_py(py, &plant)?)?;
    Ok(out)
}

/// The controller settings from the dict of `rackfeeder.ControllerConfig`
/// (or any table with an optional `preset`), validated.
pub fn controller_config(d: &Bound<'_, PyDict>) -> PyResult<ControllerConfig> {
    let cfg = controller_from_table(to_table("", d)?)
        .map_err(|e| value_error(format!("controller setting {e}")))?;
    cfg.validate().map_err(crate::control::control_err)?;
    Ok(cfg)
}

/// The plant settings from the dict of `rackfeeder.PlantConfig`, validated.
pub fn plant_settings(d: &Bound<'_, PyDict>) -> PyResult<PlantSettings> {
    let s: PlantSettings =
        from_table(&to_table("", d)?).map_err(|e| value_error(format!("plant setting {e}")))?;
    s.validate().map_err(crate::control::control_err)?;
    Ok(s)
}

/// A settings object as a dict: a dict as it is, a dataclass through
/// `dataclasses.asdict`.
fn as_dict<'py>(what: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(d.clone());
    }
    let py = obj.py();
    let dc = py.import("dataclasses")?;
    if dc.call_method1("is_dataclass", (obj,))?.is_truthy()? {
        return Ok(dc.call_method1("asdict", (obj,))?.cast_into::<PyDict>()?);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "{what} must be a rackfeeder.SensorConfig or a dict, got {}",
        obj.get_type().name()?
    )))
}

/// The rig's sensor settings of `rf.Plant` (`None`: the rig's defaults), validated.
pub fn sensor_config(obj: Option<&Bound<'_, PyAny>>) -> PyResult<SensorConfig> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(SensorConfig::default());
    };
    let d = as_dict("sensors", obj)?;
    let s: SensorConfig =
        from_table(&to_table("", &d)?).map_err(|e| value_error(format!("sensor setting {e}")))?;
    s.validate().map_err(crate::errors::model_err)?;
    Ok(s)
}

/// The settings of a preset (`"paper"` or `"robust"`) as a dict of
/// `rackfeeder.ControllerConfig` fields.
#[pyfunction]
fn _controller_preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let preset: Preset = serde::Deserialize::deserialize(toml::Value::String(name.into()))
        .map_err(|e: toml::de::Error| value_error(format!("preset: {}", e.message())))?;
    settings_to_py(py, &preset.config())
}

/// The schema: `{"controller": defaults, "kalman"/"lqr"/"flatness"/"qp_mpc"/"adaptation"/"drive_lag": defaults, "plant":
/// defaults, "sensors": defaults, "choices": {"controller.observer": [...], ...}}`.
#[pyfunction]
fn _settings_schema(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let c = ControllerConfig::default();
    out.set_item("controller", settings_to_py(py, &c)?)?;
    out.set_item("kalman", settings_to_py(py, &c.kalman)?)?;
    out.set_item("lqr", settings_to_py(py, &c.lqr)?)?;
    out.set_item("flatness", settings_to_py(py, &c.flatness)?)?;
    out.set_item("qp_mpc", settings_to_py(py, &c.qp_mpc)?)?;
    out.set_item("adaptation", settings_to_py(py, &c.adaptation)?)?;
    out.set_item("drive_lag", settings_to_py(py, &c.drive_lag)?)?;
    out.set_item("plant", settings_to_py(py, &PlantSettings::default())?)?;
    out.set_item("sensors", settings_to_py(py, &SensorConfig::default())?)?;
    let choices = PyDict::new(py);
    for (field, names) in choice_names() {
        choices.set_item(field, names)?;
    }
    out.set_item("choices", choices)?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_controller_preset, m)?)?;
    m.add_function(wrap_pyfunction!(_settings_schema, m)?)?;
    m.add_function(wrap_pyfunction!(_load_run_config, m)?)?;
    Ok(())
}
