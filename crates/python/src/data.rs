//! Datasets (the `.npz` layout of README.md) as dicts of numpy arrays, simulated datasets, and the
//! offline Monte Carlo validation — each through the same library call as the CLI's `simulate
//! dataset`, `validate`.

use std::path::PathBuf;

use activetouch_perception::validation::{
    run_validation, LikelihoodTable, ValidationConfig, ValidationMode, DEFAULT_MAX_TAPS,
};
use activetouch_perception::{Dataset, DatasetMetadata, HistogramModel as RustModel};
use activetouch_sim::{GenerateOptions, SensorKind, Split};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{chain, perception, value_error};
use crate::model::{dataset_from_parts, HistogramModel};

/// `json.loads(text)`.
pub fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| value_error(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A dataset as the dict of its `.npz` entries (metadata as a dict).
pub fn dataset_to_dict<'py>(py: Python<'py>, data: &Dataset) -> PyResult<Bound<'py, PyDict>> {
    let (n, s, d) = (data.len(), data.n_samples(), data.n_dims());
    let mut flat = Vec::with_capacity(n * s * d);
    for tap in data.taps() {
        flat.extend_from_slice(tap.values());
    }
    let labels = |v: &[usize]| PyArray1::from_vec(py, v.iter().map(|&x| x as i32).collect());
    let out = PyDict::new(py);
    out.set_item("taps", PyArray1::from_vec(py, flat).reshape([n, s, d])?)?;
    out.set_item("location_index", labels(data.location_index()))?;
    out.set_item("identity_index", labels(data.identity_index()))?;
    out.set_item(
        "locations_mm",
        PyArray1::from_slice(py, data.grid().locations_mm()),
    )?;
    out.set_item(
        "identities_deg",
        PyArray1::from_slice(py, data.grid().identities_deg()),
    )?;
    let metadata = serde_json::to_value(data.metadata()).map_err(|e| value_error(e.to_string()))?;
    out.set_item("metadata", json_to_py(py, &metadata)?)?;
    Ok(out)
}

/// A dataset from a path (`.npz`) or a dict with the `.npz` keys.
pub fn dataset_arg(obj: &Bound<'_, PyAny>) -> PyResult<Dataset> {
    if let Ok(dict) = obj.cast::<PyDict>() {
        let get = |key: &str| {
            dict.get_item(key)?
                .ok_or_else(|| value_error(format!("the dataset dict has no {key:?} entry")))
        };
        let taps = arrays::taps(&get("taps")?, "taps", None)?;
        if !taps.batch {
            return Err(value_error(
                "the dataset's taps must be [n_taps, n_samples, n_dims]",
            ));
        }
        let metadata = match dict.get_item("metadata")? {
            None => DatasetMetadata::default(),
            Some(m) => {
                let text: String = obj
                    .py()
                    .import("json")?
                    .call_method1("dumps", (m,))?
                    .extract()?;
                serde_json::from_str(&text)
                    .map_err(|e| value_error(format!("the dataset's metadata: {e}")))?
            }
        };
        return dataset_from_parts(
            taps.taps,
            arrays::labels(&get("location_index")?, "location_index")?,
            arrays::labels(&get("identity_index")?, "identity_index")?,
            arrays::grid(&get("locations_mm")?, &get("identities_deg")?)?,
            metadata,
        );
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        value_error("a dataset is a path to a .npz file or a dict with the .npz keys")
    })?;
    Dataset::load_npz(&path).map_err(perception)
}

/// A model from a `HistogramModel` or a path to a model file.
fn model_arg(obj: &Bound<'_, PyAny>) -> PyResult<RustModel> {
    if let Ok(m) = obj.cast::<HistogramModel>() {
        return Ok(m.get().inner.clone());
    }
    let path: PathBuf = obj
        .extract()
        .map_err(|_| value_error("model must be a HistogramModel or a path to a model file"))?;
    RustModel::load(&path).map_err(perception)
}

/// Loads a dataset `.npz` (README.md, "Datasets"; as numpy and MATLAB-via-scipy save it) as a dict:
/// taps float32 [n_taps, n_samples, n_dims], location_index and identity_index int32 [n_taps],
/// locations_mm [n_locations] and identities_deg [n_identities] float64, metadata a dict.
#[pyfunction]
pub fn load_dataset(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let data = py.detach(|| Dataset::load_npz(&path)).map_err(perception)?;
    dataset_to_dict(py, &data)
}

/// Writes a dataset dict (the keys `load_dataset` returns) as a `.npz` the CLI reads.
#[pyfunction]
pub fn save_dataset(path: PathBuf, dataset: &Bound<'_, PyAny>) -> PyResult<()> {
    dataset_arg(dataset)?.save_npz(&path).map_err(perception)
}

/// Generates a simulated dataset of a paper setup, as `activetouch simulate dataset` does:
/// sensor "tactip-edge" | "icub-edge" | "tactip-roller", split "train" | "test" (independent
/// noise). `repeats`, `angles`, `location_stride` and `samples` shrink it (paper values by
/// default). Returns the dict `load_dataset` returns.
#[pyfunction]
#[pyo3(signature = (sensor, split, seed=0, *, repeats=None, angles=None, location_stride=1, samples=None))]
#[allow(clippy::too_many_arguments)] // the Python signature: the CLI's flags as keywords
pub fn simulate_dataset<'py>(
    py: Python<'py>,
    sensor: &str,
    split: &str,
    seed: u64,
    repeats: Option<usize>,
    angles: Option<usize>,
    location_stride: usize,
    samples: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind: SensorKind = sensor
        .parse()
        .map_err(|e: activetouch_sim::SimError| value_error(chain(&e)))?;
    let split: Split = split
        .parse()
        .map_err(|e: activetouch_sim::SimError| value_error(chain(&e)))?;
    let options = GenerateOptions {
        repeats,
        n_angles: angles,
        location_stride,
        n_samples: samples,
        ..GenerateOptions::new(seed, split)
    };
    let data = py
        .detach(|| activetouch_sim::generate(kind, &options))
        .map_err(|e| value_error(chain(&e)))?;
    dataset_to_dict(py, &data)
}

/// Offline Monte Carlo validation (angle/position paper §III-B/C), the CLI's `validate`: mode
/// "passive" (sensor fixed) or "active" (fixation: move by target − x_MAP, shifting the belief);
/// `thresholds` in (0, 1]; `iterations` trials per threshold. The same numbers as the CLI for the
/// same model, data and seed. Returns the CLI's JSON as a dict (`results`: one entry per
/// threshold with mean angle error, position error, reaction time and their deviations).
#[pyfunction]
#[pyo3(signature = (model, dataset, mode, thresholds, iterations=10_000, seed=0, *, target_location_mm=None, max_taps=DEFAULT_MAX_TAPS))]
#[allow(clippy::too_many_arguments)]
pub fn validate<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    dataset: &Bound<'py, PyAny>,
    mode: &str,
    thresholds: Vec<f64>,
    iterations: usize,
    seed: u64,
    target_location_mm: Option<f64>,
    max_taps: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let mode = match mode {
        "passive" => ValidationMode::Passive,
        "active" => ValidationMode::Active,
        other => {
            return Err(value_error(format!(
                "mode {other:?}: expected \"passive\" or \"active\""
            )))
        }
    };
    if thresholds.is_empty() {
        return Err(value_error("thresholds must name at least one threshold"));
    }
    if let Some(t) = thresholds.iter().find(|t| !(**t > 0.0 && **t <= 1.0)) {
        return Err(value_error(format!("thresholds: {t} is outside (0, 1]")));
    }
    if iterations == 0 {
        return Err(value_error("iterations must be at least 1"));
    }
    if max_taps == 0 {
        return Err(value_error("max_taps must be at least 1"));
    }
    if let Some(x) = target_location_mm {
        if !x.is_finite() {
            return Err(value_error("target_location_mm must be a finite number"));
        }
    }
    let model = model_arg(model)?;
    let data = dataset_arg(dataset)?;
    if data.n_dims() != model.n_dims() {
        return Err(value_error(format!(
            "the dataset's taps have {} dims but the model was trained on {}",
            data.n_dims(),
            model.n_dims()
        )));
    }
    if data.grid() != model.grid() {
        return Err(value_error(format!(
            "the dataset's class grid ({} locations × {} identities) differs from the model's ({} × {})",
            data.grid().n_locations(),
            data.grid().n_identities(),
            model.grid().n_locations(),
            model.grid().n_identities()
        )));
    }
    let mut config = ValidationConfig::new(mode, thresholds, iterations, seed);
    config.target_location_mm = target_location_mm;
    config.max_taps = max_taps;
    let result = py
        .detach(|| {
            let table = LikelihoodTable::from_model(&model, &data)?;
            run_validation(&table, &config)
        })
        .map_err(perception)?;
    let value = serde_json::to_value(&result).map_err(|e| value_error(e.to_string()))?;
    json_to_py(py, &value)
}
