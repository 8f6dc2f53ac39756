//! Saving and loading a [`HistogramModel`]: magic, format version, bincode 2 payload of the
//! training counts (the tables are rebuilt from them exactly).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{HistogramConfig, HistogramModel, MODEL_FORMAT_VERSION, MODEL_MAGIC};
use crate::{ClassGrid, PerceptionError};

/// What is stored on disk (after the magic and version): the counts, from which the tables are
/// rebuilt exactly.
#[derive(Serialize, Deserialize)]
pub(super) struct ModelFile {
    pub(super) grid: ClassGrid,
    pub(super) n_bins: u32,
    pub(super) epsilon: f64,
    pub(super) n_dims: u32,
    pub(super) n_samples: u32,
    pub(super) mins: Vec<f32>,
    pub(super) maxs: Vec<f32>,
    pub(super) taps_per_class: Vec<u32>,
    /// `[class][dim][bin]`.
    pub(super) counts: Vec<u32>,
}

/// [`ModelFile`] borrowed from a model: the same fields in the same order, so the same bytes,
/// without copying the counts (gigabytes for a large grid) to save them.
#[derive(Serialize)]
struct ModelFileRef<'a> {
    grid: &'a ClassGrid,
    n_bins: u32,
    epsilon: f64,
    n_dims: u32,
    n_samples: u32,
    mins: &'a [f32],
    maxs: &'a [f32],
    taps_per_class: &'a [u32],
    counts: &'a [u32],
}

impl HistogramModel {
    fn file_ref(&self) -> ModelFileRef<'_> {
        ModelFileRef {
            grid: &self.grid,
            n_bins: self.config.n_bins as u32,
            epsilon: self.config.epsilon,
            n_dims: self.n_dims as u32,
            n_samples: self.n_samples as u32,
            mins: &self.mins,
            maxs: &self.maxs,
            taps_per_class: &self.taps_per_class,
            counts: &self.counts,
        }
    }

    /// Writes magic + format version (u32 LE) + bincode 2 (standard config) payload to `out`.
    fn write_to(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        out.write_all(MODEL_MAGIC)?;
        out.write_all(&MODEL_FORMAT_VERSION.to_le_bytes())?;
        bincode::serde::encode_into_std_write(self.file_ref(), out, bincode::config::standard())
            .map_err(|e| match e {
                bincode::error::EncodeError::Io { inner, .. } => inner,
                other => std::io::Error::other(format!("encoding the model: {other}")),
            })?;
        Ok(())
    }

    /// Serialises as magic + format version (u32 LE) + bincode 2 (standard config) payload.
    pub fn to_bytes(&self) -> Result<Vec<u8>, PerceptionError> {
        let mut out = Vec::with_capacity(64 + 4 * self.counts.len());
        self.write_to(&mut out)
            .map_err(|e| PerceptionError::InvalidModel(e.to_string()))?;
        Ok(out)
    }

    /// Parses bytes written by [`HistogramModel::to_bytes`]; refuses other files, other format
    /// versions, truncated or inconsistent payloads with a message.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PerceptionError> {
        let bad = |m: String| PerceptionError::InvalidModel(m);
        if bytes.len() < 8 || &bytes[..8] != MODEL_MAGIC {
            return Err(bad(
                "not an activetouch histogram model (bad magic); train one with `activetouch train`"
                    .into(),
            ));
        }
        if bytes.len() < 12 {
            return Err(bad("truncated: the format version is missing".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != MODEL_FORMAT_VERSION {
            return Err(bad(format!(
                "model format version {version} is not supported (this build reads version \
                 {MODEL_FORMAT_VERSION}); retrain the model"
            )));
        }
        let config = bincode::config::standard().with_limit::<{ 1 << 31 }>();
        let (file, used): (ModelFile, usize) =
            bincode::serde::decode_from_slice(&bytes[12..], config)
                .map_err(|e| bad(format!("truncated or corrupt model payload: {e}")))?;
        if used != bytes.len() - 12 {
            return Err(bad(format!(
                "{} unexpected trailing bytes after the model",
                bytes.len() - 12 - used
            )));
        }
        let grid = ClassGrid::new(
            file.grid.locations_mm().to_vec(),
            file.grid.identities_deg().to_vec(),
        )
        .map_err(|e| bad(format!("stored grid: {e}")))?;
        let (n_dims, n_bins, n_classes) =
            (file.n_dims as usize, file.n_bins as usize, grid.n_classes());
        let consistent = n_dims > 0
            && n_bins > 0
            && n_bins <= u16::MAX as usize
            && file.n_samples > 0
            && file.epsilon.is_finite()
            && file.epsilon > 0.0
            && file.mins.len() == n_dims
            && file.maxs.len() == n_dims
            && file
                .mins
                .iter()
                .zip(&file.maxs)
                .all(|(a, b)| a.is_finite() && b.is_finite() && a <= b)
            && file.taps_per_class.len() == n_classes
            && file.taps_per_class.iter().all(|&n| n > 0)
            && Some(file.counts.len())
                == n_classes
                    .checked_mul(n_dims)
                    .and_then(|x| x.checked_mul(n_bins));
        if !consistent {
            return Err(bad(
                "inconsistent model payload (sizes or values do not agree)".into(),
            ));
        }
        // the tables built from the counts are several times their size
        super::check_memory(file.counts.len() as u64, super::available_memory_bytes())
            .map_err(|e| bad(e.to_string()))?;
        Self::from_parts(
            grid,
            HistogramConfig {
                n_bins,
                epsilon: file.epsilon,
            },
            n_dims,
            file.n_samples as usize,
            file.mins,
            file.maxs,
            file.taps_per_class,
            file.counts,
        )
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PerceptionError> {
        let path = path.as_ref();
        // streamed into the file: no second copy of the tables in memory
        crate::atomic::write_with(path, |out| self.write_to(out)).map_err(|source| {
            PerceptionError::Io {
                path: path.display().to_string(),
                source,
            }
        })
    }

    pub fn load(path: impl AsRef<Path>) -> Result<Self, PerceptionError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| PerceptionError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_bytes(&bytes).map_err(|e| PerceptionError::File {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    }
}
