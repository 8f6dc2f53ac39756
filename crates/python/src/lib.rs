//! Python bindings of activetouch: the extension module `activetouch._activetouch`, which the
//! pure-Python package `activetouch` (in `python/activetouch/`) re-exports.
//!
//! Thin over the library crates, with the same functions the CLI calls, so a number computed
//! from Python equals the CLI's for the same files and seed:
//! * [`arrays`] — numpy arrays ⇄ taps, labels and grids (checked, with errors naming the argument);
//! * [`model`] — `HistogramModel` (train / save / load / `log_likelihood`, GIL released);
//! * [`belief`] — `Belief` (priors, recursive Bayes, marginals, MAP, decisions, shifts);
//! * [`data`] — `load_dataset`, `simulate_dataset`, `validate`;
//! * [`follow`] — `follow` on the simulated world or a real ABB controller (the one place that
//!   brings a rig up);
//! * [`gym_env`] — the Rust-side stepper of the Gymnasium environment `activetouch/EdgeFollow-v0`.
//!
//! Errors become Python exceptions carrying the Rust message ([`errors`]): `ValueError` for bad
//! arrays and arguments, `OSError` for files, `RuntimeError` for devices and runs.

pub mod arrays;
pub mod belief;
pub mod data;
pub mod errors;
pub mod follow;
pub mod gym_env;
pub mod model;

use pyo3::prelude::*;

/// The extension module; `import activetouch` loads it.
#[pymodule]
fn _activetouch(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEFAULT_EPSILON", activetouch_perception::DEFAULT_EPSILON)?;
    m.add("DEFAULT_N_BINS", activetouch_perception::DEFAULT_N_BINS)?;
    m.add_class::<model::HistogramModel>()?;
    m.add_class::<belief::Belief>()?;
    m.add_class::<gym_env::EdgeFollowSim>()?;
    m.add_function(wrap_pyfunction!(data::load_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(data::save_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(data::simulate_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(data::validate, m)?)?;
    m.add_function(wrap_pyfunction!(follow::follow, m)?)?;
    m.add_function(wrap_pyfunction!(gym_env::default_edge_model, m)?)?;
    m.add_function(wrap_pyfunction!(model::rust_likelihood_seconds, m)?)?;
    Ok(())
}
