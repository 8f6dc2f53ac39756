//! numpy arrays ⇄ the perception crate's taps, labels and grids.
//!
//! Taps are read from float32 or float64 arrays in any memory order. To evaluate, a
//! C-contiguous float32 array is borrowed as it is ([`TapArray`]: numpy's buffer is read in
//! place, no value copied); any other layout or float64 is converted once into one buffer. To
//! train or build a dataset, the values are copied into owned [`Tap`]s in the same single pass. Nothing else is accepted: an integer or object array is
//! a `ValueError` naming its dtype, so a silently truncated or rescaled tap cannot happen.

use activetouch_perception::{ClassGrid, Tap, TapBatch};
use numpy::ndarray::{ArrayViewD, Axis};
use numpy::{
    dtype, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{perception, value_error};

/// Taps read from an array: one tap (`[n_samples, n_dims]`) or a batch (`[n, n_samples, n_dims]`).
pub struct TapInput {
    pub taps: Vec<Tap>,
    /// `true` for a 3-d batch (the result keeps the leading axis).
    pub batch: bool,
}

/// A `ValueError` unless `obj` is a numpy array; returns it untyped.
fn ndarray<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
    name: &str,
) -> PyResult<&'a Bound<'py, PyUntypedArray>> {
    obj.cast::<PyUntypedArray>().map_err(|_| {
        value_error(format!(
            "{name} must be a numpy array (float32 or float64), got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "an unknown type".into())
        ))
    })
}

fn taps_from_view<T: Copy + Into<f64>>(
    view: ArrayViewD<'_, T>,
    contiguous: Option<&[T]>,
    convert: impl Fn(T) -> f32,
) -> PyResult<Vec<Tap>> {
    let shape = view.shape().to_vec();
    let (n, n_samples, n_dims) = match shape.len() {
        2 => (1, shape[0], shape[1]),
        _ => (shape[0], shape[1], shape[2]),
    };
    let per_tap = n_samples * n_dims;
    let mut taps = Vec::with_capacity(n);
    let make = |i: usize, values: Vec<f32>| {
        Tap::new(n_samples, n_dims, values).map_err(|e| {
            if shape.len() == 3 {
                value_error(format!("taps[{i}]: {}", crate::errors::chain(&e)))
            } else {
                perception(e)
            }
        })
    };
    match contiguous {
        Some(slice) => {
            for i in 0..n {
                let values = slice[i * per_tap..(i + 1) * per_tap]
                    .iter()
                    .map(|&v| convert(v))
                    .collect();
                taps.push(make(i, values)?);
            }
        }
        None => {
            let view3 = if shape.len() == 2 {
                view.insert_axis(Axis(0))
            } else {
                view
            };
            for (i, tap) in view3.axis_iter(Axis(0)).enumerate() {
                let values = tap.iter().map(|&v| convert(v)).collect();
                taps.push(make(i, values)?);
            }
        }
    }
    Ok(taps)
}

/// The shape checks of [`taps`] and [`tap_array`]: 2 or 3 axes, none empty, the last of
/// `n_dims` when given. Returns `(n_taps, n_samples, n_dims)`.
fn checked_shape(
    array: &Bound<'_, PyUntypedArray>,
    name: &str,
    n_dims: Option<usize>,
) -> PyResult<(usize, usize, usize)> {
    let shape = array.shape().to_vec();
    if !(shape.len() == 2 || shape.len() == 3) {
        return Err(value_error(format!(
            "{name} must be one tap [n_samples, n_dims] or a batch [n_taps, n_samples, n_dims], \
             got an array of shape {shape:?}"
        )));
    }
    if shape.contains(&0) {
        return Err(value_error(format!(
            "{name} has shape {shape:?}: every axis needs at least one entry"
        )));
    }
    if let Some(expected) = n_dims {
        let got = shape[shape.len() - 1];
        if got != expected {
            return Err(value_error(format!(
                "{name} has {got} dims (last axis of shape {shape:?}), the model was trained on {expected}"
            )));
        }
    }
    Ok(match shape.len() {
        2 => (1, shape[0], shape[1]),
        _ => (shape[0], shape[1], shape[2]),
    })
}

/// Reads taps from a float32/float64 array of 2 (one tap) or 3 (a batch) dimensions; when
/// `n_dims` is given the last axis must have that length.
pub fn taps(obj: &Bound<'_, PyAny>, name: &str, n_dims: Option<usize>) -> PyResult<TapInput> {
    let py = obj.py();
    let array = ndarray(obj, name)?;
    checked_shape(array, name, n_dims)?;
    let batch = array.shape().len() == 3;
    let c_order = array.is_c_contiguous();
    let taps = if array.dtype().is_equiv_to(&dtype::<f32>(py)) {
        let a = array.cast::<PyArrayDyn<f32>>()?.readonly();
        let slice = if c_order { a.as_slice().ok() } else { None };
        taps_from_view(a.as_array(), slice, |v| v)?
    } else if array.dtype().is_equiv_to(&dtype::<f64>(py)) {
        let a = array.cast::<PyArrayDyn<f64>>()?.readonly();
        let slice = if c_order { a.as_slice().ok() } else { None };
        taps_from_view(a.as_array(), slice, |v| v as f32)?
    } else {
        return Err(value_error(format!(
            "{name} must be a float32 or float64 array, got dtype {}",
            array.dtype()
        )));
    };
    Ok(TapInput { taps, batch })
}

/// A 1-d array of non-negative integer class labels (any integer dtype).
pub fn labels(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<usize>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let array = np.call_method1("asarray", (obj,))?;
    let untyped = ndarray(&array, name)?;
    let kind = untyped.dtype().kind();
    if !(kind == b'i' || kind == b'u') {
        return Err(value_error(format!(
            "{name} must hold integer class indices, got dtype {}",
            untyped.dtype()
        )));
    }
    if untyped.ndim() != 1 {
        return Err(value_error(format!(
            "{name} must be 1-d, got shape {:?}",
            untyped.shape()
        )));
    }
    let as_i64 = array.call_method1("astype", ("int64",))?;
    let a = as_i64.cast::<PyArrayDyn<i64>>()?.readonly();
    a.as_array()
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            usize::try_from(v).map_err(|_| value_error(format!("{name}[{i}] = {v} is negative")))
        })
        .collect()
}

/// A 1-d array (or sequence) of finite numbers, as f64.
pub fn floats(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let array = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| value_error(format!("{name} must be numbers: {e}")))?;
    let untyped = ndarray(&array, name)?;
    if untyped.ndim() != 1 {
        return Err(value_error(format!(
            "{name} must be 1-d, got shape {:?}",
            untyped.shape()
        )));
    }
    let a = array.cast::<PyArrayDyn<f64>>()?.readonly();
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!("{name}[{i}] = {} is not finite", v[i])));
    }
    Ok(v)
}

/// The class grid of `locations_mm × identities_deg`.
pub fn grid(
    locations_mm: &Bound<'_, PyAny>,
    identities_deg: &Bound<'_, PyAny>,
) -> PyResult<ClassGrid> {
    ClassGrid::new(
        floats(locations_mm, "locations_mm")?,
        floats(identities_deg, "identities_deg")?,
    )
    .map_err(perception)
}

/// The values of taps to evaluate: numpy's own buffer (C-contiguous float32) or one converted copy.
enum TapValues<'py> {
    Borrowed(PyReadonlyArrayDyn<'py, f32>),
    Converted(Vec<f32>),
}

/// An array of one tap or a batch, read for evaluation ([`tap_array`]).
pub struct TapArray<'py> {
    values: TapValues<'py>,
    /// `(n_taps, n_samples, n_dims)`; one tap is a batch of 1.
    pub shape: (usize, usize, usize),
    /// `true` for a 3-d batch (the result keeps the leading axis).
    pub batch: bool,
}

impl TapArray<'_> {
    /// All values, tap by tap, row-major.
    pub fn values(&self) -> &[f32] {
        match &self.values {
            // a C-contiguous array (checked when it was read)
            TapValues::Borrowed(a) => a.as_slice().expect("C-contiguous"),
            TapValues::Converted(v) => v,
        }
    }

    /// The taps as a checked batch over [`TapArray::values`] (every value finite: the error
    /// names the first one that is not, by tap, sample and dim). Runs without the GIL.
    pub fn checked<'a>(
        values: &'a [f32],
        shape: (usize, usize, usize),
    ) -> Result<TapBatch<'a>, activetouch_perception::PerceptionError> {
        TapBatch::new(shape.0, shape.1, shape.2, values)
    }
}

/// Reads taps to evaluate from a float32/float64 array of 2 (one tap) or 3 (a batch)
/// dimensions, with the same checks and messages as [`taps`]; a C-contiguous float32 array is
/// borrowed, not copied. Finiteness is checked by [`TapArray::checked`].
pub fn tap_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    n_dims: Option<usize>,
) -> PyResult<TapArray<'py>> {
    let py = obj.py();
    let array = ndarray(obj, name)?;
    let shape = checked_shape(array, name, n_dims)?;
    let batch = array.shape().len() == 3;
    // `as_slice` also takes a Fortran-ordered array, whose memory order is not the taps'
    let c_order = array.is_c_contiguous();
    let values = if array.dtype().is_equiv_to(&dtype::<f32>(py)) {
        let a = array.cast::<PyArrayDyn<f32>>()?.readonly();
        if c_order && a.as_slice().is_ok() {
            TapValues::Borrowed(a)
        } else {
            TapValues::Converted(a.as_array().iter().copied().collect())
        }
    } else if array.dtype().is_equiv_to(&dtype::<f64>(py)) {
        let a = array.cast::<PyArrayDyn<f64>>()?.readonly();
        TapValues::Converted(a.as_array().iter().map(|&v| v as f32).collect())
    } else {
        return Err(value_error(format!(
            "{name} must be a float32 or float64 array, got dtype {}",
            array.dtype()
        )));
    };
    Ok(TapArray {
        values,
        shape,
        batch,
    })
}
