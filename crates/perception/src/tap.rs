use crate::PerceptionError;

/// One tactile contact: `n_samples × n_dims` values, row-major (sample `j`, dimension `k` at
/// `j * n_dims + k`). Dimensions are pin x/y displacements (pixels or mm) for a TacTip, taxel
/// pressures for the iCub fingertip.
///
/// Invariant: `values.len() == n_samples * n_dims`, both at least 1, every value finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Tap {
    n_samples: usize,
    n_dims: usize,
    values: Vec<f32>,
}

impl Tap {
    /// Validates shape and finiteness.
    pub fn new(n_samples: usize, n_dims: usize, values: Vec<f32>) -> Result<Self, PerceptionError> {
        if n_samples == 0 || n_dims == 0 {
            return Err(PerceptionError::InvalidTap(format!(
                "a tap needs at least one sample and one dimension, got {n_samples} × {n_dims}"
            )));
        }
        if values.len() != n_samples * n_dims {
            return Err(PerceptionError::InvalidTap(format!(
                "{} values do not fill {n_samples} samples × {n_dims} dims",
                values.len()
            )));
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(PerceptionError::InvalidTap(format!(
                "value {} at sample {}, dim {} is not finite",
                values[index],
                index / n_dims,
                index % n_dims
            )));
        }
        Ok(Self {
            n_samples,
            n_dims,
            values,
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

    pub fn into_values(self) -> Vec<f32> {
        self.values
    }
}
