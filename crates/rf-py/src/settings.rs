//! The settings schema across the binding, through serde: a Python dict (the
//! `asdict` of `rackfeeder.ControllerConfig` / `PlantConfig`) becomes a TOML
//! table and is read by the same `Deserialize` as the daemon's config file;
//! the defaults, presets and choice spellings go the other way, so the Python
//! dataclasses take them from Rust instead of repeating them.

use crate::errors::value_error;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rf_control::settings::{choice_names, controller_from_table, from_table};
use rf_control::{ControllerConfig, PlantSettings, Preset};
use serde::Serialize;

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

/// A serialisable value as a Python object (via JSON values: null → None).
fn to_py<'py>(py: Python<'py>, v: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let j = serde_json::to_value(v).map_err(|e| value_error(e.to_string()))?;
    json_to_py(py, &j)
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => py.None().into_bound(py),
        J::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        J::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => PyInt::new(py, i).into_any(),
            (None, Some(f)) => PyFloat::new(py, f).into_any(),
            _ => unreachable!("serde_json numbers are i64, u64 or f64"),
        },
        J::String(s) => PyString::new(py, s).into_any(),
        J::Array(a) => {
            let items = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        J::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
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

/// The settings of a preset (`"paper"` or `"robust"`) as a dict of
/// `rackfeeder.ControllerConfig` fields.
#[pyfunction]
fn _controller_preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let preset: Preset = serde::Deserialize::deserialize(toml::Value::String(name.into()))
        .map_err(|e: toml::de::Error| value_error(format!("preset: {}", e.message())))?;
    to_py(py, &preset.config())
}

/// The schema: `{"controller": defaults, "kalman": defaults, "plant":
/// defaults, "choices": {"controller.observer": [...], ...}}`.
#[pyfunction]
fn _settings_schema(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let c = ControllerConfig::default();
    out.set_item("controller", to_py(py, &c)?)?;
    out.set_item("kalman", to_py(py, &c.kalman)?)?;
    out.set_item("plant", to_py(py, &PlantSettings::default())?)?;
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
    Ok(())
}
