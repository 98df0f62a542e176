//! The native part of the `phyxel` Python package: thin wrappers over the
//! library's model, the session every front end drives (phyxel-session),
//! the renderer and the upstream scenes. The Python side
//! (`python/phyxel/__init__.py`) shapes NumPy input and documents the API;
//! docs/python.md is the user's reference.

mod guarded;
mod model;
mod simulation;
mod upstream;
mod video;
mod volume;

use pyo3::prelude::*;

pyo3::create_exception!(
    phyxel,
    Diverged,
    pyo3::exceptions::PyRuntimeError,
    "A height became non-finite: the model is unstable for what it was given. \
     `step`, `i`, `j` and `value` say where; the state stays at the last finite step."
);

/// The built-in presets' names: the coats, then the volumes.
#[pyfunction]
fn presets() -> Vec<String> {
    let p = &phyxel::model::presets::BUILT_IN;
    p.iter().chain(phyxel::model::presets::VOLUMES).map(|(n, _)| n.to_string()).collect()
}

/// The built-in upstream scenes' names.
#[pyfunction]
fn scenes() -> Vec<String> {
    phyxel_upstream::scenes::names().iter().map(|n| n.to_string()).collect()
}

/// The live parameters (`Simulation.set`), with their units.
#[pyfunction]
fn live_parameters() -> Vec<(String, String)> {
    phyxel::model::params::LIVE_PARAMS.iter().map(|p| (p.name.to_string(), p.doc.to_string())).collect()
}

#[pymodule]
fn _phyxel(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Diverged", m.py().get_type::<Diverged>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(scenes, m)?)?;
    m.add_function(wrap_pyfunction!(live_parameters, m)?)?;
    m.add_class::<model::Model>()?;
    m.add_class::<simulation::NativeSimulation>()?;
    m.add_class::<volume::NativeVolume>()?;
    m.add_class::<upstream::Scene>()?;
    m.add_class::<video::Video>()?;
    Ok(())
}

/// Any error as a `ValueError` with the CLI's text (the chain joined by ": ").
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(e.to_string())
}

pub(crate) fn anyhow_error(e: anyhow::Error) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(format!("{e:#}"))
}
