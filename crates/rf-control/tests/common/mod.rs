//! Fixtures shared by the integration tests (each test binary uses a part).
#![allow(dead_code)]

use rf_control::ControllerConfig;

/// The default value changed by `edit`: one settings variant per line of a test table.
pub fn edited<T: Default>(edit: impl FnOnce(&mut T)) -> T {
    let mut value = T::default();
    edit(&mut value);
    value
}

/// The default controller settings changed by `edit`.
pub fn config(edit: impl FnOnce(&mut ControllerConfig)) -> ControllerConfig {
    edited(edit)
}
