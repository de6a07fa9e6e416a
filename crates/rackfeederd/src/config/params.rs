//! `[params]` and `[plant_params]`: a params file as the base (else the lab
//! rig), inline keys override single values.

use super::error::{err, ConfigError};
use super::resolve;
use rf_model::{Params, PARAM_NAMES};
use std::path::Path;

/// Parameters from a `[params]`-like table under `section`: `file` (a
/// params TOML, complete) as the base, else the lab rig; then inline keys
/// override single values. A file that does not parse is reported by its
/// path and the position, without its contents.
pub fn params_in(section: &str, t: &toml::Table, base_dir: &Path) -> Result<Params, ConfigError> {
    let mut base = Params::lab_rig();
    if let Some(f) = t.get("file") {
        let key = format!("{section}.file");
        let Some(fs) = f.as_str() else {
            return err(&key, f, "must be a path string");
        };
        let path = resolve(base_dir, Path::new(fs));
        let s = std::fs::read_to_string(&path).map_err(|e| ConfigError::read(&key, &path, &e))?;
        base = toml::from_str::<Params>(&s).map_err(|e| ConfigError::parse(&path, &s, &e))?;
    }
    let mut arr = base.to_array();
    for (key, value) in t {
        if key == "file" {
            continue;
        }
        let Some(i) = PARAM_NAMES.iter().position(|n| n == key) else {
            return err(
                &format!("{section}.{key}"),
                value,
                &format!("unknown parameter (expected file or one of {PARAM_NAMES:?})"),
            );
        };
        arr[i] = match value {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return err(&format!("{section}.{key}"), other, "must be a number"),
        };
    }
    Params::from_array(arr).map_err(|e| match e {
        rf_model::ModelError::InvalidParameter { name, value, .. } => {
            ConfigError::invalid(format!("{section}.{name}"), value, e.to_string())
        }
        other => ConfigError::invalid(section, "", other.to_string()),
    })
}

/// [`params_in`] for `[params]`.
pub fn params_from_table(t: &toml::Table, base_dir: &Path) -> Result<Params, ConfigError> {
    params_in("params", t, base_dir)
}
