//! Rust errors → Python exceptions, keeping the Rust message (and its causes).

use activetouch_experiments::ExperimentError;
use activetouch_perception::PerceptionError;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// The message of an error with its chain of causes, as the CLI prints it.
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let s_text = s.to_string();
        if !text.contains(&s_text) {
            text.push_str(": ");
            text.push_str(&s_text);
        }
        source = s.source();
    }
    text
}

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Perception errors: files → `OSError`, everything else (bad taps, grids, datasets, models,
/// arguments) → `ValueError`.
pub fn perception(e: PerceptionError) -> PyErr {
    match &e {
        PerceptionError::File { .. } | PerceptionError::Io { .. } => PyOSError::new_err(chain(&e)),
        _ => PyValueError::new_err(chain(&e)),
    }
}

/// Experiment-layer errors: files → `OSError`, bad input → `ValueError`, a device or control
/// failure during a run → `RuntimeError`.
pub fn experiment(e: ExperimentError) -> PyErr {
    match e {
        ExperimentError::Perception(p) => perception(p),
        ExperimentError::Io { .. } => PyOSError::new_err(chain(&e)),
        ExperimentError::Sim(_) | ExperimentError::Geometry(_) => PyValueError::new_err(chain(&e)),
        _ => PyRuntimeError::new_err(chain(&e)),
    }
}

/// Any other error from a run (devices, control) → `RuntimeError`.
pub fn runtime(e: &dyn std::error::Error) -> PyErr {
    PyRuntimeError::new_err(chain(e))
}
