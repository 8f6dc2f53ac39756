//! `activetouch.HistogramModel`: the histogram likelihood model (manipulation paper eq. 3,
//! exploration paper eq. 7) of `activetouch-perception`, trained, saved and loaded exactly as
//! the CLI's `train` and `likelihood` do.

use std::path::PathBuf;

use activetouch_perception::{Dataset, DatasetMetadata, HistogramConfig, Tap, DEFAULT_EPSILON};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::{perception, value_error};

/// A trained histogram likelihood model over a grid of location × identity classes.
///
/// `log_likelihood(taps)` gives, per tap, the mean over samples and dims of
/// `log P(bin | class)` (exploration paper eq. 7) for every class, as float64 arrays shaped
/// `[n_locations, n_identities]` (one tap) or `[n, n_locations, n_identities]` (a batch).
/// Model files are the CLI's (`activetouch train --out model.bin`).
#[pyclass(module = "activetouch", name = "HistogramModel", frozen)]
pub struct HistogramModel {
    pub inner: activetouch_perception::HistogramModel,
}

impl HistogramModel {
    /// The log-likelihoods of `taps` (read by [`arrays::tap_array`]: numpy's buffer itself
    /// when it is C-contiguous float32) as a numpy array; the checks and the evaluation run
    /// with the GIL released.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        taps: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let input = arrays::tap_array(taps, "taps", Some(self.inner.n_dims()))?;
        let model = &self.inner;
        let (n_loc, n_id) = (model.grid().n_locations(), model.grid().n_identities());
        let (values, shape, batch) = (input.values(), input.shape, input.batch);
        let values = py
            .detach(|| {
                let taps = arrays::TapArray::checked(values, shape)?;
                if batch {
                    model.log_likelihood_batch_view(taps)
                } else {
                    model.log_likelihood_view(taps.get(0))
                }
            })
            .map_err(perception)?;
        let flat = PyArray1::from_vec(py, values);
        Ok(if batch {
            flat.reshape([shape.0, n_loc, n_id])?.into_any()
        } else {
            flat.reshape([n_loc, n_id])?.into_any()
        })
    }
}

#[pymethods]
impl HistogramModel {
    /// Trains a model (manipulation paper eq. 3) from labelled taps.
    ///
    /// taps: float32/float64 [n_taps, n_samples, n_dims]; location_index, identity_index:
    /// integer [n_taps]; locations_mm [n_locations], identities_deg [n_identities]: the class
    /// grid; bins: equal bins per dim; epsilon: the regularising count added to every bin.
    /// The same model as `activetouch train` on a .npz holding these arrays.
    #[staticmethod]
    #[pyo3(signature = (taps, location_index, identity_index, locations_mm, identities_deg, bins=100, epsilon=DEFAULT_EPSILON))]
    #[allow(clippy::too_many_arguments)] // the Python signature: the .npz entries and the CLI's flags
    fn train(
        py: Python<'_>,
        taps: &Bound<'_, PyAny>,
        location_index: &Bound<'_, PyAny>,
        identity_index: &Bound<'_, PyAny>,
        locations_mm: &Bound<'_, PyAny>,
        identities_deg: &Bound<'_, PyAny>,
        bins: usize,
        epsilon: f64,
    ) -> PyResult<Self> {
        if bins == 0 {
            return Err(value_error("bins must be at least 1"));
        }
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(value_error(format!(
                "epsilon must be a positive number, got {epsilon}"
            )));
        }
        let input = arrays::taps(taps, "taps", None)?;
        if !input.batch {
            return Err(value_error(
                "taps must be a batch [n_taps, n_samples, n_dims] to train on",
            ));
        }
        let data = dataset_from_parts(
            input.taps,
            arrays::labels(location_index, "location_index")?,
            arrays::labels(identity_index, "identity_index")?,
            arrays::grid(locations_mm, identities_deg)?,
            DatasetMetadata::default(),
        )?;
        let config = HistogramConfig {
            n_bins: bins,
            epsilon,
        };
        let inner = py
            .detach(|| activetouch_perception::HistogramModel::train(&data, &config))
            .map_err(perception)?;
        Ok(Self { inner })
    }

    /// Loads a model file written by `save` or by `activetouch train`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let inner = activetouch_perception::HistogramModel::load(&path).map_err(perception)?;
        Ok(Self { inner })
    }

    /// Writes the model (the CLI's versioned format; atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(perception)
    }

    /// Log-likelihoods, float64: one tap [n_samples, n_dims] → [n_locations, n_identities];
    /// a batch [n, n_samples, n_dims] → [n, n_locations, n_identities]. Taps are float32 or
    /// float64 in C or Fortran order; the GIL is released while Rust evaluates.
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        taps: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.evaluate(py, taps)
    }

    /// Number of dims of a tap (the last axis).
    #[getter]
    fn n_dims(&self) -> usize {
        self.inner.n_dims()
    }
    /// Samples per tap in the training data.
    #[getter]
    fn n_samples(&self) -> usize {
        self.inner.n_samples()
    }
    #[getter]
    fn n_bins(&self) -> usize {
        self.inner.n_bins()
    }
    #[getter]
    fn epsilon(&self) -> f64 {
        self.inner.epsilon()
    }
    #[getter]
    fn n_locations(&self) -> usize {
        self.inner.grid().n_locations()
    }
    #[getter]
    fn n_identities(&self) -> usize {
        self.inner.grid().n_identities()
    }
    /// The grid's location classes, mm.
    #[getter]
    fn locations_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.grid().locations_mm())
    }
    /// The grid's identity (angle) classes, degrees.
    #[getter]
    fn identities_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.grid().identities_deg())
    }

    fn __repr__(&self) -> String {
        format!(
            "HistogramModel({} locations × {} identities, {} dims, {} bins, epsilon {})",
            self.inner.grid().n_locations(),
            self.inner.grid().n_identities(),
            self.inner.n_dims(),
            self.inner.n_bins(),
            self.inner.epsilon()
        )
    }
}

/// A validated dataset from its parts.
pub fn dataset_from_parts(
    taps: Vec<Tap>,
    location_index: Vec<usize>,
    identity_index: Vec<usize>,
    grid: activetouch_perception::ClassGrid,
    metadata: DatasetMetadata,
) -> PyResult<Dataset> {
    Dataset::new(grid, taps, location_index, identity_index, metadata).map_err(perception)
}

/// For the overhead benchmark: seconds the Rust call alone takes for `repeats` single-tap
/// evaluations of `tap` (a tap built once, outside the timing) — `(single, batch_per_tap)`
/// where the batch figure evaluates `batch` as one call.
#[pyfunction]
#[pyo3(signature = (model, tap, batch, repeats))]
pub fn rust_likelihood_seconds(
    py: Python<'_>,
    model: &HistogramModel,
    tap: &Bound<'_, PyAny>,
    batch: &Bound<'_, PyAny>,
    repeats: usize,
) -> PyResult<(f64, f64)> {
    let one = arrays::taps(tap, "tap", Some(model.inner.n_dims()))?;
    let many = arrays::taps(batch, "batch", Some(model.inner.n_dims()))?;
    if one.batch || !many.batch || repeats == 0 {
        return Err(value_error(
            "give one tap [n_samples, n_dims], a batch [n, n_samples, n_dims] and repeats ≥ 1",
        ));
    }
    let m = &model.inner;
    py.detach(|| {
        let start = std::time::Instant::now();
        for _ in 0..repeats {
            let out = m.log_likelihood(std::hint::black_box(&one.taps[0]))?;
            std::hint::black_box(&out);
        }
        let single = start.elapsed().as_secs_f64() / repeats as f64;
        let start = std::time::Instant::now();
        let v = m.log_likelihood_batch(&many.taps)?;
        std::hint::black_box(&v);
        let batch = start.elapsed().as_secs_f64() / many.taps.len() as f64;
        Ok::<_, activetouch_perception::PerceptionError>((single, batch))
    })
    .map_err(perception)
}
