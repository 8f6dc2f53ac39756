//! `activetouch.Belief`: the joint posterior over location × identity classes with the
//! operations of biomimetic active touch (exploration paper eqs. 1–6, 9; angle/position paper
//! eqs. 5–7; manipulation paper eqs. 6 and 10), wrapping `activetouch_perception::Belief`.

use activetouch_perception::{ClassGrid, Prior, ShiftFill};
use numpy::{PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{perception, value_error};
use crate::model::HistogramModel;

/// A belief P(location, identity | taps) over a class grid; always finite and summing to 1.
///
/// Build it with `Belief.uniform(...)`, `Belief.visual_gaussian(...)` (exploration paper eq. 9)
/// or from a model's grid (`Belief.uniform(model)`); `update(loglik)` applies recursive Bayes
/// (exploration eqs. 1–2) with a log-likelihood from `HistogramModel.log_likelihood`;
/// `temper(alpha)` is the power-law prior of the last posterior (manipulation eq. 6).
#[pyclass(module = "activetouch", name = "Belief")]
#[derive(Clone)]
pub struct Belief {
    grid: ClassGrid,
    inner: activetouch_perception::Belief,
}

/// The grid of either a model or explicit `locations_mm`, `identities_deg`.
fn grid_of(
    grid_or_model: &Bound<'_, PyAny>,
    identities_deg: Option<&Bound<'_, PyAny>>,
) -> PyResult<ClassGrid> {
    if let Ok(model) = grid_or_model.cast::<HistogramModel>() {
        if identities_deg.is_some() {
            return Err(value_error(
                "give either a HistogramModel or locations_mm and identities_deg, not both",
            ));
        }
        return Ok(model.get().inner.grid().clone());
    }
    let Some(identities) = identities_deg else {
        return Err(value_error(
            "give a HistogramModel, or locations_mm and identities_deg",
        ));
    };
    arrays::grid(grid_or_model, identities)
}

fn parse_fill(fill: &str) -> PyResult<ShiftFill> {
    match fill {
        "uniform" => Ok(ShiftFill::Uniform),
        "replicate" => Ok(ShiftFill::Replicate),
        "uniform-location" => Ok(ShiftFill::UniformLocation),
        other => Err(value_error(format!(
            "fill {other:?}: expected \"uniform\" (exploration eq. 6), \"replicate\" \
             (manipulation eq. 10) or \"uniform-location\""
        ))),
    }
}

#[pymethods]
impl Belief {
    /// The uniform belief 1/N over the grid of a model, or of `locations_mm` × `identities_deg`.
    #[staticmethod]
    #[pyo3(signature = (model_or_locations_mm, identities_deg=None))]
    fn uniform(
        model_or_locations_mm: &Bound<'_, PyAny>,
        identities_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let grid = grid_of(model_or_locations_mm, identities_deg)?;
        let inner = activetouch_perception::Belief::uniform(&grid);
        Ok(Self { grid, inner })
    }

    /// The visual Gaussian prior (exploration paper eq. 9) centred at (`location_mm`,
    /// `angle_deg`) with precision `sigma` (> 0; small = trust vision).
    #[staticmethod]
    #[pyo3(signature = (model_or_locations_mm, identities_deg=None, *, location_mm, angle_deg, sigma))]
    fn visual_gaussian(
        model_or_locations_mm: &Bound<'_, PyAny>,
        identities_deg: Option<&Bound<'_, PyAny>>,
        location_mm: f64,
        angle_deg: f64,
        sigma: f64,
    ) -> PyResult<Self> {
        let grid = grid_of(model_or_locations_mm, identities_deg)?;
        let inner = Prior::VisualGaussian {
            location_mm,
            angle_deg,
            sigma,
        }
        .belief(&grid)
        .map_err(perception)?;
        Ok(Self { grid, inner })
    }

    /// The power-law prior of a previous posterior, P ∝ P_prev^alpha (manipulation paper eq. 6):
    /// alpha = 1 keeps it (recursive Bayes), alpha = 0 is uniform (maximum likelihood).
    #[staticmethod]
    fn power_law(previous: &Belief, alpha: f64) -> PyResult<Self> {
        let mut b = previous.clone();
        b.inner.temper(alpha).map_err(perception)?;
        Ok(b)
    }

    /// Tempers this belief in place by the power law P ← P^alpha (manipulation paper eq. 6).
    fn temper(&mut self, alpha: f64) -> PyResult<()> {
        self.inner.temper(alpha).map_err(perception)
    }

    /// Recursive Bayes (exploration eqs. 1–2) with one tap's log-likelihood, float64 shaped
    /// [n_locations, n_identities] (or flat in class order). An update that every class with
    /// mass finds impossible leaves the belief unchanged.
    fn update(&mut self, loglik: &Bound<'_, PyAny>) -> PyResult<()> {
        let array = loglik.cast::<PyUntypedArray>().map_err(|_| {
            value_error("loglik must be a numpy float64 array [n_locations, n_identities]")
        })?;
        let (n_loc, n_id) = (self.grid.n_locations(), self.grid.n_identities());
        let shape = array.shape().to_vec();
        if !(shape == [n_loc, n_id] || shape == [n_loc * n_id]) {
            return Err(value_error(format!(
                "loglik has shape {shape:?}; this belief needs [{n_loc}, {n_id}] \
                 (n_locations, n_identities) or [{}]",
                n_loc * n_id
            )));
        }
        let values: Vec<f64> = if array.dtype().is_equiv_to(&numpy::dtype::<f64>(loglik.py())) {
            let a = array.cast::<numpy::PyArrayDyn<f64>>()?.readonly();
            a.as_array().iter().copied().collect()
        } else {
            return Err(value_error(format!(
                "loglik must be a float64 array, got dtype {}",
                array.dtype()
            )));
        };
        self.inner.update(&values).map_err(perception)
    }

    /// Probabilities, float64 [n_locations, n_identities].
    #[getter]
    fn probabilities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_slice(py, self.inner.probabilities())
            .reshape([self.grid.n_locations(), self.grid.n_identities()])?
            .into_any())
    }

    /// P(location), float64 [n_locations] (angle/position eq. 5).
    fn location_marginal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.location_marginal())
    }

    /// P(identity), float64 [n_identities] (angle/position eq. 6).
    fn identity_marginal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.identity_marginal())
    }

    /// The MAP class as (location_index, identity_index).
    fn map(&self) -> (usize, usize) {
        self.inner.map()
    }

    /// The intermediate location estimate (exploration eq. 4): the location marginal's MAP.
    fn location_estimate(&self) -> usize {
        self.inner.location_estimate()
    }

    /// The identity marginal's MAP.
    fn identity_estimate(&self) -> usize {
        self.inner.identity_estimate()
    }

    /// The threshold decision (exploration eq. 3, angle/position eq. 7): None until the largest
    /// identity marginal exceeds `threshold`, then a dict with location and identity (indices,
    /// mm and degrees) and the probability that crossed.
    fn decided<'py>(
        &self,
        py: Python<'py>,
        threshold: f64,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        if !(threshold > 0.0 && threshold <= 1.0) {
            return Err(value_error(format!(
                "threshold must be in (0, 1], got {threshold}"
            )));
        }
        let Some(d) = self.inner.decide(threshold) else {
            return Ok(None);
        };
        let out = PyDict::new(py);
        out.set_item("location", d.location)?;
        out.set_item("identity", d.identity)?;
        out.set_item("location_mm", self.grid.locations_mm()[d.location])?;
        out.set_item("identity_deg", self.grid.identities_deg()[d.identity])?;
        out.set_item("probability", d.probability)?;
        Ok(Some(out))
    }

    /// Moves the belief with the sensor by `delta` location classes (exploration eq. 6,
    /// manipulation eq. 10); `fill` says how entering classes are filled ("uniform",
    /// "replicate" or "uniform-location"). Returns the probability mass that left the range.
    #[pyo3(signature = (delta, fill="uniform"))]
    fn shift(&mut self, delta: i64, fill: &str) -> PyResult<f64> {
        let fill = parse_fill(fill)?;
        Ok(self.inner.shift_locations(delta, fill))
    }

    /// A copy of this belief.
    fn copy(&self) -> Self {
        self.clone()
    }

    #[getter]
    fn n_locations(&self) -> usize {
        self.grid.n_locations()
    }
    #[getter]
    fn n_identities(&self) -> usize {
        self.grid.n_identities()
    }
    #[getter]
    fn locations_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.grid.locations_mm())
    }
    #[getter]
    fn identities_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.grid.identities_deg())
    }

    fn __repr__(&self) -> String {
        let (l, i) = self.inner.map();
        format!(
            "Belief({} locations × {} identities, MAP ({} mm, {} deg))",
            self.grid.n_locations(),
            self.grid.n_identities(),
            self.grid.locations_mm()[l],
            self.grid.identities_deg()[i]
        )
    }
}
