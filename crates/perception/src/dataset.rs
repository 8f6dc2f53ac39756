//! Labelled tap datasets and their `.npz` file format (README.md, "Datasets").
//!
//! File layout (every entry loads with plain `numpy.load`):
//!
//! | entry            | dtype   | shape                           |
//! |------------------|---------|---------------------------------|
//! | `taps`           | float32 | `[n_taps, n_samples, n_dims]`   |
//! | `location_index` | int32   | `[n_taps]`                      |
//! | `identity_index` | int32   | `[n_taps]`                      |
//! | `locations_mm`   | float64 | `[n_locations]`                 |
//! | `identities_deg` | float64 | `[n_identities]`                |
//! | `metadata`       | unicode | `()` — a JSON object ([`DatasetMetadata`]); `json.loads(str(f["metadata"]))` |
//!
//! On load, `int64` label arrays, a `float64` `taps` array (converted to f32) and a `uint8`
//! (UTF-8 bytes) `metadata` entry are accepted as well, so files written by other tools load.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::npy::{read_npz, write_npz, NpyArray, NpyData};
use crate::{ClassGrid, PerceptionError, Tap};

/// Provenance of a dataset, stored as JSON in the `metadata` entry.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DatasetMetadata {
    /// e.g. `tactip-edge`, `icub-edge`, `tactip-roller`.
    pub sensor: String,
    /// Seed of the generator, when simulated.
    pub seed: Option<u64>,
    /// Units of the tap values, e.g. `px`, `mm`, `pressure`.
    pub units: String,
    /// What produced the file, e.g. `activetouch-sim 0.1.0`.
    pub generator: String,
    /// Anything else (split, noise levels, …).
    pub extra: serde_json::Value,
}

/// Taps with their (location, identity) class labels on a [`ClassGrid`].
///
/// Invariants (checked by [`Dataset::new`]): at least one tap; every tap has the same
/// `n_samples × n_dims`; values finite (guaranteed by [`Tap`]); labels inside the grid.
#[derive(Debug, Clone)]
pub struct Dataset {
    grid: ClassGrid,
    taps: Vec<Tap>,
    location_index: Vec<usize>,
    identity_index: Vec<usize>,
    metadata: DatasetMetadata,
    by_class: Vec<Vec<usize>>,
}

impl Dataset {
    pub fn new(
        grid: ClassGrid,
        taps: Vec<Tap>,
        location_index: Vec<usize>,
        identity_index: Vec<usize>,
        metadata: DatasetMetadata,
    ) -> Result<Self, PerceptionError> {
        let bad = |m: String| Err(PerceptionError::InvalidDataset(m));
        if taps.is_empty() {
            return bad("the dataset has no taps".into());
        }
        if location_index.len() != taps.len() || identity_index.len() != taps.len() {
            return bad(format!(
                "{} taps but {} location labels and {} identity labels",
                taps.len(),
                location_index.len(),
                identity_index.len()
            ));
        }
        let (n_samples, n_dims) = (taps[0].n_samples(), taps[0].n_dims());
        if let Some(i) = taps
            .iter()
            .position(|t| t.n_samples() != n_samples || t.n_dims() != n_dims)
        {
            return bad(format!(
                "tap {i} has {} samples × {} dims, tap 0 has {n_samples} × {n_dims}",
                taps[i].n_samples(),
                taps[i].n_dims()
            ));
        }
        if let Some(i) = location_index.iter().position(|&l| l >= grid.n_locations()) {
            return bad(format!(
                "tap {i} has location_index {} outside the grid's {} locations",
                location_index[i],
                grid.n_locations()
            ));
        }
        if let Some(i) = identity_index
            .iter()
            .position(|&d| d >= grid.n_identities())
        {
            return bad(format!(
                "tap {i} has identity_index {} outside the grid's {} identities",
                identity_index[i],
                grid.n_identities()
            ));
        }
        let mut by_class = vec![Vec::new(); grid.n_classes()];
        for (i, (&l, &d)) in location_index.iter().zip(&identity_index).enumerate() {
            by_class[grid.class_index(l, d)].push(i);
        }
        Ok(Self {
            grid,
            taps,
            location_index,
            identity_index,
            metadata,
            by_class,
        })
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn taps(&self) -> &[Tap] {
        &self.taps
    }

    pub fn len(&self) -> usize {
        self.taps.len()
    }

    /// Always false (a dataset has at least one tap); present for API symmetry.
    pub fn is_empty(&self) -> bool {
        self.taps.is_empty()
    }

    pub fn n_samples(&self) -> usize {
        self.taps[0].n_samples()
    }

    pub fn n_dims(&self) -> usize {
        self.taps[0].n_dims()
    }

    /// `(location, identity)` of tap `i`.
    pub fn label(&self, i: usize) -> (usize, usize) {
        (self.location_index[i], self.identity_index[i])
    }

    /// Class index (grid order) of tap `i`.
    pub fn class_of(&self, i: usize) -> usize {
        self.grid
            .class_index(self.location_index[i], self.identity_index[i])
    }

    pub fn location_index(&self) -> &[usize] {
        &self.location_index
    }

    pub fn identity_index(&self) -> &[usize] {
        &self.identity_index
    }

    /// Indices of the taps labelled with class `(location, identity)`, in file order.
    pub fn indices_of_class(&self, location: usize, identity: usize) -> &[usize] {
        &self.by_class[self.grid.class_index(location, identity)]
    }

    /// Tap indices per class, in class order.
    pub fn indices_by_class(&self) -> &[Vec<usize>] {
        &self.by_class
    }

    pub fn metadata(&self) -> &DatasetMetadata {
        &self.metadata
    }

    /// Errors naming the first class (location mm, identity deg) that has no taps.
    pub fn require_every_class(&self, role: &str) -> Result<(), PerceptionError> {
        match self.by_class.iter().position(Vec::is_empty) {
            None => Ok(()),
            Some(c) => {
                let (l, d) = self.grid.class_labels(c);
                Err(PerceptionError::InvalidDataset(format!(
                    "class {c} (location {l} = {} mm, identity {d} = {} deg) has no {role} taps",
                    self.grid.locations_mm()[l],
                    self.grid.identities_deg()[d]
                )))
            }
        }
    }

    /// Writes the `.npz` file described in the module docs.
    pub fn save_npz(&self, path: impl AsRef<Path>) -> Result<(), PerceptionError> {
        let path = path.as_ref();
        let mut taps = Vec::with_capacity(self.len() * self.n_samples() * self.n_dims());
        for t in &self.taps {
            taps.extend_from_slice(t.values());
        }
        let labels = |v: &[usize]| NpyData::I32(v.iter().map(|&x| x as i32).collect());
        let metadata = serde_json::to_string(&self.metadata).map_err(|e| {
            PerceptionError::InvalidDataset(format!("metadata cannot be written as JSON: {e}"))
        })?;
        let n = self.len();
        write_npz(
            path,
            &[
                (
                    "taps",
                    NpyArray::new(vec![n, self.n_samples(), self.n_dims()], NpyData::F32(taps)),
                ),
                (
                    "location_index",
                    NpyArray::new(vec![n], labels(&self.location_index)),
                ),
                (
                    "identity_index",
                    NpyArray::new(vec![n], labels(&self.identity_index)),
                ),
                (
                    "locations_mm",
                    NpyArray::new(
                        vec![self.grid.n_locations()],
                        NpyData::F64(self.grid.locations_mm().to_vec()),
                    ),
                ),
                (
                    "identities_deg",
                    NpyArray::new(
                        vec![self.grid.n_identities()],
                        NpyData::F64(self.grid.identities_deg().to_vec()),
                    ),
                ),
                ("metadata", NpyArray::new(vec![], NpyData::Str(metadata))),
            ],
        )
    }

    /// Reads and validates a dataset `.npz`; every error names the file and the entry.
    pub fn load_npz(path: impl AsRef<Path>) -> Result<Self, PerceptionError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let err = |reason: String| PerceptionError::File {
            path: name.clone(),
            reason,
        };
        let mut arrays = read_npz(path)?;
        let mut take = |key: &str| {
            arrays
                .remove(key)
                .ok_or_else(|| err(format!("missing entry '{key}' (is this a dataset file?)")))
        };
        let taps = take("taps")?;
        let location_index = take("location_index")?;
        let identity_index = take("identity_index")?;
        let locations_mm = take("locations_mm")?;
        let identities_deg = take("identities_deg")?;
        let metadata = arrays.remove("metadata");

        if taps.shape.len() != 3 {
            return Err(err(format!(
                "'taps' must have shape [n_taps, n_samples, n_dims], got {:?}",
                taps.shape
            )));
        }
        let (n_taps, n_samples, n_dims) = (taps.shape[0], taps.shape[1], taps.shape[2]);
        // Sensor readings are often integers (the iCub's 8-bit counts): integer taps are taken
        // as they are where float32 holds them exactly.
        const F32_EXACT: i64 = 1 << 24;
        let exact = |x: i64| -> Result<f32, PerceptionError> {
            if x.abs() <= F32_EXACT {
                Ok(x as f32)
            } else {
                Err(err(format!(
                    "'taps' value {x} does not fit float32 exactly (|v| ≤ 2^24); save the taps \
                     as float32"
                )))
            }
        };
        let values: Vec<f32> = match taps.data {
            NpyData::F32(v) => v,
            NpyData::F64(v) => v.into_iter().map(|x| x as f32).collect(),
            NpyData::U8(v) => v.into_iter().map(f32::from).collect(),
            NpyData::I32(v) => v
                .into_iter()
                .map(|x| exact(i64::from(x)))
                .collect::<Result<_, _>>()?,
            NpyData::I64(v) => v.into_iter().map(exact).collect::<Result<_, _>>()?,
            NpyData::Str(_) => {
                return Err(err(format!(
                    "'taps' must be float32, got {}",
                    taps.dtype_name()
                )))
            }
        };
        let labels = |a: NpyArray, key: &str| -> Result<Vec<usize>, PerceptionError> {
            if a.shape != [n_taps] {
                return Err(err(format!(
                    "'{key}' must have shape [{n_taps}] (one label per tap), got {:?}",
                    a.shape
                )));
            }
            let raw: Vec<i64> = match a.data {
                NpyData::I32(v) => v.into_iter().map(i64::from).collect(),
                NpyData::I64(v) => v,
                NpyData::U8(v) => v.into_iter().map(i64::from).collect(),
                _ => {
                    return Err(err(format!(
                        "'{key}' must be an integer array (int32), got {}",
                        a.dtype_name()
                    )))
                }
            };
            raw.iter()
                .enumerate()
                .map(|(i, &x)| {
                    usize::try_from(x).map_err(|_| err(format!("'{key}'[{i}] = {x} is negative")))
                })
                .collect()
        };
        let location_index = labels(location_index, "location_index")?;
        let identity_index = labels(identity_index, "identity_index")?;
        let axis = |a: NpyArray, key: &str| -> Result<Vec<f64>, PerceptionError> {
            match (a.shape.len(), a.data) {
                (1, NpyData::F64(v)) => Ok(v),
                (1, NpyData::F32(v)) => Ok(v.into_iter().map(f64::from).collect()),
                (_, data) => Err(err(format!(
                    "'{key}' must be a 1-d float64 array, got shape {:?} of {}",
                    a.shape,
                    NpyArray::new(vec![], data).dtype_name()
                ))),
            }
        };
        let grid = ClassGrid::new(
            axis(locations_mm, "locations_mm")?,
            axis(identities_deg, "identities_deg")?,
        )
        .map_err(|e| err(e.to_string()))?;
        let metadata = match metadata.map(|m| m.data) {
            None => DatasetMetadata::default(),
            Some(NpyData::Str(s)) => parse_metadata(&s).map_err(&err)?,
            Some(NpyData::U8(bytes)) => {
                let s = String::from_utf8(bytes)
                    .map_err(|_| err("'metadata' bytes are not UTF-8".into()))?;
                parse_metadata(&s).map_err(&err)?
            }
            Some(_) => return Err(err("'metadata' must be a unicode string".into())),
        };
        let stride = n_samples * n_dims;
        let mut tap_list = Vec::with_capacity(n_taps);
        for i in 0..n_taps {
            let tap = Tap::new(
                n_samples,
                n_dims,
                values[i * stride..(i + 1) * stride].to_vec(),
            )
            .map_err(|e| err(format!("tap {i}: {e}")))?;
            tap_list.push(tap);
        }
        Dataset::new(grid, tap_list, location_index, identity_index, metadata)
            .map_err(|e| err(e.to_string()))
    }
}

fn parse_metadata(s: &str) -> Result<DatasetMetadata, String> {
    serde_json::from_str(s).map_err(|e| format!("'metadata' is not valid JSON metadata: {e}"))
}
