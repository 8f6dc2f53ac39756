use crate::PerceptionError;
use std::sync::Arc;

/// One tactile contact: `n_samples × n_dims` values, row-major (sample `j`, dimension `k` at
/// `j * n_dims + k`). Dimensions are pin x/y displacements (pixels or mm) for a TacTip, taxel
/// pressures for the iCub fingertip.
///
/// Invariant: `values.len() == n_samples * n_dims`, both at least 1, every value finite.
///
/// The values are shared (cloning a tap does not copy them), so a recorder can keep every tap
/// of a run while the loop goes on with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Tap {
    n_samples: usize,
    n_dims: usize,
    values: Arc<Vec<f32>>,
}

impl Tap {
    /// Validates shape and finiteness.
    pub fn new(n_samples: usize, n_dims: usize, values: Vec<f32>) -> Result<Self, PerceptionError> {
        check_values(1, n_samples, n_dims, &values)?;
        Ok(Self {
            n_samples,
            n_dims,
            values: Arc::new(values),
        })
    }

    /// Builds a tap from one row per sample; every row must have the same length.
    pub fn from_rows(rows: &[Vec<f32>]) -> Result<Self, PerceptionError> {
        let n_dims = rows.first().map_or(0, Vec::len);
        if let Some(j) = rows.iter().position(|r| r.len() != n_dims) {
            return Err(PerceptionError::InvalidTap(format!(
                "sample {j} has {} dims, sample 0 has {n_dims}",
                rows[j].len()
            )));
        }
        Self::new(rows.len(), n_dims, rows.concat())
    }

    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// All values, row-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The `n_dims` values of sample `j`.
    pub fn sample(&self, j: usize) -> &[f32] {
        &self.values[j * self.n_dims..(j + 1) * self.n_dims]
    }

    /// The values, copied only if another clone of the tap still shares them.
    pub fn into_values(self) -> Vec<f32> {
        Arc::try_unwrap(self.values).unwrap_or_else(|shared| shared.as_ref().clone())
    }

    /// The values as a shared handle, without copying them.
    pub fn shared_values(&self) -> Arc<Vec<f32>> {
        Arc::clone(&self.values)
    }

    /// The tap as a borrowed view (what the evaluations read).
    pub fn view(&self) -> TapView<'_> {
        TapView {
            n_samples: self.n_samples,
            n_dims: self.n_dims,
            values: self.values.as_slice(),
        }
    }
}

/// Checks a shape and that every value is finite; the error names the first bad value by tap,
/// sample and dim. The finiteness test has no early exit per value, so it vectorises, and
/// large inputs are checked in parallel pieces.
fn check_values(
    n_taps: usize,
    n_samples: usize,
    n_dims: usize,
    values: &[f32],
) -> Result<(), PerceptionError> {
    if n_samples == 0 || n_dims == 0 {
        return Err(PerceptionError::InvalidTap(format!(
            "a tap needs at least one sample and one dimension, got {n_samples} × {n_dims}"
        )));
    }
    let expected = n_taps
        .checked_mul(n_samples)
        .and_then(|n| n.checked_mul(n_dims));
    if expected != Some(values.len()) {
        return Err(PerceptionError::InvalidTap(if n_taps == 1 {
            format!(
                "{} values do not fill {n_samples} samples × {n_dims} dims",
                values.len()
            )
        } else {
            format!(
                "{} values do not fill {n_taps} taps × {n_samples} samples × {n_dims} dims",
                values.len()
            )
        }));
    }
    const PIECE: usize = 1 << 16;
    let finite = |piece: &[f32]| piece.iter().fold(true, |ok, v| ok & v.is_finite());
    let all_finite = if values.len() > 4 * PIECE {
        use rayon::prelude::*;
        values.par_chunks(PIECE).all(finite)
    } else {
        finite(values)
    };
    if !all_finite {
        let index = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
        let (tap, within) = (index / (n_samples * n_dims), index % (n_samples * n_dims));
        let at = if n_taps == 1 {
            String::new()
        } else {
            format!("tap {tap}, ")
        };
        return Err(PerceptionError::InvalidTap(format!(
            "value {} at {at}sample {}, dim {} is not finite",
            values[index],
            within / n_dims,
            within % n_dims
        )));
    }
    Ok(())
}

/// One tap's values borrowed from elsewhere (a numpy buffer, a slice of a [`TapBatch`]): what
/// every evaluation reads. The same invariant as [`Tap`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapView<'a> {
    n_samples: usize,
    n_dims: usize,
    values: &'a [f32],
}

impl<'a> TapView<'a> {
    /// Validates shape and finiteness, as [`Tap::new`] does.
    pub fn new(
        n_samples: usize,
        n_dims: usize,
        values: &'a [f32],
    ) -> Result<Self, PerceptionError> {
        check_values(1, n_samples, n_dims, values)?;
        Ok(Self {
            n_samples,
            n_dims,
            values,
        })
    }

    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// All values, row-major.
    pub fn values(&self) -> &'a [f32] {
        self.values
    }

    /// An owned copy.
    pub fn to_tap(&self) -> Tap {
        Tap {
            n_samples: self.n_samples,
            n_dims: self.n_dims,
            values: Arc::new(self.values.to_vec()),
        }
    }
}

impl<'a> From<&'a Tap> for TapView<'a> {
    fn from(tap: &'a Tap) -> Self {
        tap.view()
    }
}

/// Taps of one shape stored back to back, `[n_taps][n_samples][n_dims]` row-major, borrowed
/// (a numpy array's buffer, say) and checked once: a batch evaluated without copying a value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapBatch<'a> {
    n_taps: usize,
    n_samples: usize,
    n_dims: usize,
    values: &'a [f32],
}

impl<'a> TapBatch<'a> {
    /// Validates the shape (`values` fills `n_taps × n_samples × n_dims`, the last two at
    /// least 1) and that every value is finite; the error names the first bad value by tap,
    /// sample and dim.
    pub fn new(
        n_taps: usize,
        n_samples: usize,
        n_dims: usize,
        values: &'a [f32],
    ) -> Result<Self, PerceptionError> {
        check_values(n_taps, n_samples, n_dims, values)?;
        Ok(Self {
            n_taps,
            n_samples,
            n_dims,
            values,
        })
    }

    pub fn len(&self) -> usize {
        self.n_taps
    }

    pub fn is_empty(&self) -> bool {
        self.n_taps == 0
    }

    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// Tap `i` (panics when `i ≥ len`).
    pub fn get(&self, i: usize) -> TapView<'a> {
        let per_tap = self.n_samples * self.n_dims;
        TapView {
            n_samples: self.n_samples,
            n_dims: self.n_dims,
            values: &self.values[i * per_tap..(i + 1) * per_tap],
        }
    }

    /// The taps `range` (panics outside `0..=len`).
    pub fn slice(&self, range: std::ops::Range<usize>) -> TapBatch<'a> {
        let per_tap = self.n_samples * self.n_dims;
        TapBatch {
            n_taps: range.len(),
            values: &self.values[range.start * per_tap..range.end * per_tap],
            ..*self
        }
    }
}
