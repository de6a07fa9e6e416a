//! Thin PyO3 bindings of rackfeeder: conversion and error mapping only.
//!
//! The extension is the private module `rackfeeder._rackfeeder`; the public
//! Python API lives in `python/rackfeeder/`. Every area of the Rust core has
//! one file here with a `register` function; no physics or control logic is
//! written in this crate.

use pyo3::prelude::*;

mod control;
mod convert;
mod errors;
mod model;
mod mpc;
mod plant;
mod result;
mod settings;
mod traj;

#[pymodule]
fn _rackfeeder(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    model::register(m)?;
    mpc::register(m)?;
    traj::register(m)?;
    control::register(m)?;
    plant::register(m)?;
    result::register(m)?;
    settings::register(m)?;
    Ok(())
}
