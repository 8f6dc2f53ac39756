//! The histogram measurement model (manipulation paper eqs. 2–3, exploration paper eq. 7,
//! angle/position paper eqs. 1–2), defined exactly so that other tools can reproduce it:
//!
//! * per data dimension `k`, the range `[min_k, max_k]` of all training values (all taps, all
//!   samples, all classes);
//! * `n_bins` equal bins (default 100); bin index
//!   `b = floor((v − min_k) / (max_k − min_k) · n_bins)` clamped to `[0, n_bins − 1]`, computed in
//!   f64 from the f32 values (a constant dimension, `max_k == min_k`, maps every value to bin 0);
//! * per class `c`: `P_k(b|c) = (n_kc(b) + ε) / Σ_b n_kc(b)` (eq. 3; the denominator is the
//!   class's sample count `n_taps_c · n_samples`, as the paper writes it, without `n_bins · ε`);
//! * the log-likelihood of a tap is the mean over its samples `j` and dims `k` of
//!   `log P_k(b_k(j)|c)` (eq. 7).
//!
//! Default `ε` = [`DEFAULT_EPSILON`] = 0.01 counts: "ε ≪ 1" (eq. 3), so an empty bin is about 100×
//! less likely than a bin seen once in training, while a single out-of-distribution pin still
//! costs a bounded `log(ε / n)` instead of vetoing the class.
//!
//! Evaluation writes `log P_k(b|c) = base_c + δ_kc(b)` with `base_c = ln ε − ln Σ_b n_kc(b)` (an
//! empty bin) and `δ_kc(b) = ln(n_kc(b) + ε) − ln ε`, zero for empty bins. The δ table is laid out
//! `[dim][bin][class]`: a (dim, bin) row over classes is stored densely (contiguous, SIMD) when
//! more than a quarter of the classes occupy that bin, else sparsely (only the occupied classes)
//! — tactile data are sparse: a bin far from a pin's rest value is seen by few classes. A tap's
//! samples are binned and, per dim, repeated bins are counted, so each distinct (dim, bin) row is
//! added once, weighted by its count: `loglik_c = base_c + Σ count · δ / (n_samples · n_dims)`.
//! [`HistogramModel::log_likelihood_batch_matmul`] forms the same sum as a matrix product (faer):
//! `counts [taps × used (dim, bin) columns] · δ [used columns × classes]`;
//! [`HistogramModel::log_likelihood_batch`] uses it for blocks whose count matrix is dense and the
//! sparse kernel otherwise. All paths agree to within [`BATCH_TOLERANCE`] (only the f64 summation
//! order differs), and with `scripts/numpy_likelihood.py` to 1e-9 (tested).

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{ClassGrid, Dataset, PerceptionError, Tap};

/// Default regularising count ε of eq. 3 (see the module docs for the reasoning).
pub const DEFAULT_EPSILON: f64 = 0.01;
/// Default number of bins (the papers use 100).
pub const DEFAULT_N_BINS: usize = 100;
/// Maximum absolute difference between single-tap and batch log-likelihoods.
pub const BATCH_TOLERANCE: f64 = 1e-9;

/// File magic of a saved [`HistogramModel`].
pub const MODEL_MAGIC: &[u8; 8] = b"ATHISTM\0";
/// Format version of the saved model; bump on any change of [`ModelFile`] layout.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// Taps per batch block of [`HistogramModel::log_likelihood_batch`].
const BATCH_BLOCK: usize = 256;

/// Training settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistogramConfig {
    pub n_bins: usize,
    pub epsilon: f64,
}

impl Default for HistogramConfig {
    fn default() -> Self {
        Self {
            n_bins: DEFAULT_N_BINS,
            epsilon: DEFAULT_EPSILON,
        }
    }
}

/// What is stored on disk (after the magic and version): the counts, from which the tables are
/// rebuilt exactly.
#[derive(Serialize, Deserialize)]
struct ModelFile {
    grid: ClassGrid,
    n_bins: u32,
    epsilon: f64,
    n_dims: u32,
    n_samples: u32,
    mins: Vec<f32>,
    maxs: Vec<f32>,
    taps_per_class: Vec<u32>,
    /// `[class][dim][bin]`.
    counts: Vec<u32>,
}

/// The trained histogram likelihood model (see the module docs for the exact definition).
#[derive(Debug, Clone)]
pub struct HistogramModel {
    grid: ClassGrid,
    config: HistogramConfig,
    n_dims: usize,
    n_samples: usize,
    mins: Vec<f32>,
    maxs: Vec<f32>,
    taps_per_class: Vec<u32>,
    counts: Vec<u32>,
    /// `ln ε − ln Σ_b n_kc(b)` per class: `log P_k(b|c)` of an empty bin.
    base: Vec<f64>,
    /// Per (dim, bin) column `k * n_bins + b`: where its deltas live.
    rows: Vec<Row>,
    /// Deltas `ln(n_kc(b) + ε) − ln ε` of dense rows (every class, in class order).
    dense: Vec<f64>,
    /// Classes and deltas of sparse rows (only classes with `n_kc(b) > 0`).
    sparse_class: Vec<u32>,
    sparse_delta: Vec<f64>,
}

/// One table row: dense (`n_classes` deltas at `offset` in `dense`) or sparse (`len` entries at
/// `offset` in `sparse_*`).
#[derive(Debug, Clone, Copy)]
struct Row {
    offset: usize,
    len: u32,
    is_dense: bool,
}

impl HistogramModel {
    /// Trains on every tap of `data`. Errors: zero bins, ε not finite or ≤ 0, or a class with no
    /// training taps (named).
    pub fn train(data: &Dataset, config: &HistogramConfig) -> Result<Self, PerceptionError> {
        if config.n_bins == 0 || config.n_bins > u16::MAX as usize {
            return Err(PerceptionError::InvalidArgument(format!(
                "n_bins must be between 1 and {}, got {}",
                u16::MAX,
                config.n_bins
            )));
        }
        if !(config.epsilon.is_finite() && config.epsilon > 0.0) {
            return Err(PerceptionError::InvalidArgument(format!(
                "epsilon must be a positive finite count, got {}",
                config.epsilon
            )));
        }
        data.require_every_class("training")?;
        let (n_dims, n_samples) = (data.n_dims(), data.n_samples());
        let mut mins = vec![f32::INFINITY; n_dims];
        let mut maxs = vec![f32::NEG_INFINITY; n_dims];
        for tap in data.taps() {
            for row in tap.values().chunks_exact(n_dims) {
                for k in 0..n_dims {
                    mins[k] = mins[k].min(row[k]);
                    maxs[k] = maxs[k].max(row[k]);
                }
            }
        }
        let grid = data.grid().clone();
        let n_bins = config.n_bins;
        let mut counts = vec![0u32; grid.n_classes() * n_dims * n_bins];
        let mut taps_per_class = vec![0u32; grid.n_classes()];
        let binner = Binner::new(&mins, &maxs, n_bins);
        for (i, tap) in data.taps().iter().enumerate() {
            let c = data.class_of(i);
            taps_per_class[c] += 1;
            let base = c * n_dims * n_bins;
            for row in tap.values().chunks_exact(n_dims) {
                for (k, &v) in row.iter().enumerate() {
                    counts[base + k * n_bins + binner.bin(k, v)] += 1;
                }
            }
        }
        Ok(Self::from_parts(
            grid,
            *config,
            n_dims,
            n_samples,
            mins,
            maxs,
            taps_per_class,
            counts,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn from_parts(
        grid: ClassGrid,
        config: HistogramConfig,
        n_dims: usize,
        n_samples: usize,
        mins: Vec<f32>,
        maxs: Vec<f32>,
        taps_per_class: Vec<u32>,
        counts: Vec<u32>,
    ) -> Self {
        let (n_classes, n_bins) = (grid.n_classes(), config.n_bins);
        let ln_eps = config.epsilon.ln();
        let base = taps_per_class
            .iter()
            .map(|&t| ln_eps - (f64::from(t) * n_samples as f64).ln())
            .collect();
        let (mut rows, mut dense, mut sparse_class, mut sparse_delta) = (
            Vec::with_capacity(n_dims * n_bins),
            Vec::new(),
            Vec::new(),
            Vec::new(),
        );
        let mut column = vec![0u32; n_classes];
        for k in 0..n_dims {
            for b in 0..n_bins {
                for (c, n) in column.iter_mut().enumerate() {
                    *n = counts[(c * n_dims + k) * n_bins + b];
                }
                let nnz = column.iter().filter(|&&n| n > 0).count();
                let delta = |n: u32| (f64::from(n) + config.epsilon).ln() - ln_eps;
                // Dense rows add with contiguous SIMD; sparse rows touch only occupied classes.
                if nnz * 4 > n_classes {
                    rows.push(Row {
                        offset: dense.len(),
                        len: n_classes as u32,
                        is_dense: true,
                    });
                    dense.extend(column.iter().map(|&n| if n > 0 { delta(n) } else { 0.0 }));
                } else {
                    rows.push(Row {
                        offset: sparse_class.len(),
                        len: nnz as u32,
                        is_dense: false,
                    });
                    for (c, &n) in column.iter().enumerate().filter(|(_, &n)| n > 0) {
                        sparse_class.push(c as u32);
                        sparse_delta.push(delta(n));
                    }
                }
            }
        }
        Self {
            grid,
            config,
            n_dims,
            n_samples,
            mins,
            maxs,
            taps_per_class,
            counts,
            base,
            rows,
            dense,
            sparse_class,
            sparse_delta,
        }
    }

    /// Adds `w ·` the deltas of column `col` into `out` (length `n_classes`).
    #[inline(always)]
    fn add_row(&self, out: &mut [f64], col: usize, w: f64) {
        let row = self.rows[col];
        if row.is_dense {
            let vals = &self.dense[row.offset..row.offset + out.len()];
            if w == 1.0 {
                out.iter_mut().zip(vals).for_each(|(o, &v)| *o += v);
            } else {
                out.iter_mut().zip(vals).for_each(|(o, &v)| *o += w * v);
            }
        } else {
            let range = row.offset..row.offset + row.len as usize;
            for (&c, &v) in self.sparse_class[range.clone()]
                .iter()
                .zip(&self.sparse_delta[range])
            {
                out[c as usize] += w * v;
            }
        }
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn config(&self) -> &HistogramConfig {
        &self.config
    }

    pub fn n_bins(&self) -> usize {
        self.config.n_bins
    }

    pub fn epsilon(&self) -> f64 {
        self.config.epsilon
    }

    pub fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// Samples per tap of the training data (test taps may differ: eq. 7 is a mean).
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    pub fn n_classes(&self) -> usize {
        self.grid.n_classes()
    }

    /// Per-dimension training minimum and maximum.
    pub fn ranges(&self) -> (&[f32], &[f32]) {
        (&self.mins, &self.maxs)
    }

    /// Training counts `n_kc(b)` of class `c`, dim `k`: a slice of `n_bins`.
    pub fn counts(&self, class: usize, dim: usize) -> &[u32] {
        let nb = self.config.n_bins;
        let start = (class * self.n_dims + dim) * nb;
        &self.counts[start..start + nb]
    }

    /// `log P_k(b|c)` for every class, in class order.
    pub fn log_probability_row(&self, dim: usize, bin: usize) -> Vec<f64> {
        let mut row = vec![0.0; self.grid.n_classes()];
        self.add_row(&mut row, dim * self.config.n_bins + bin, 1.0);
        row.iter_mut().zip(&self.base).for_each(|(r, b)| *r += b);
        row
    }

    /// The bin of value `v` in dimension `dim`, as defined in the module docs.
    pub fn bin(&self, dim: usize, v: f32) -> usize {
        Binner::new(&self.mins, &self.maxs, self.config.n_bins).bin(dim, v)
    }

    fn check_tap(&self, tap: &Tap) -> Result<(), PerceptionError> {
        if tap.n_dims() != self.n_dims {
            return Err(PerceptionError::InvalidTap(format!(
                "tap has {} dims, the model was trained on {}",
                tap.n_dims(),
                self.n_dims
            )));
        }
        Ok(())
    }

    /// Log-likelihood of every class for one tap (eq. 7), in class order.
    pub fn log_likelihood(&self, tap: &Tap) -> Result<Vec<f64>, PerceptionError> {
        let mut out = vec![0.0; self.grid.n_classes()];
        self.log_likelihood_into(tap, &mut out)?;
        Ok(out)
    }

    /// As [`HistogramModel::log_likelihood`], into `out` (length `n_classes`).
    pub fn log_likelihood_into(&self, tap: &Tap, out: &mut [f64]) -> Result<(), PerceptionError> {
        self.check_tap(tap)?;
        let n_classes = self.grid.n_classes();
        if out.len() != n_classes {
            return Err(PerceptionError::InvalidArgument(format!(
                "output has {} entries, the model has {n_classes} classes",
                out.len()
            )));
        }
        out.fill(0.0);
        let nb = self.config.n_bins;
        let binner = Binner::new(&self.mins, &self.maxs, nb);
        let mut runs = Vec::new();
        binner.bin_runs(tap, &mut runs);
        self.accumulate_runs(out, &runs);
        let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
        out.iter_mut()
            .zip(&self.base)
            .for_each(|(o, b)| *o = b + *o * scale);
        Ok(())
    }

    /// Log-likelihoods of many taps, flat `n_taps × n_classes` (tap-major, class order), in
    /// blocks of taps processed in parallel (rayon). Each block is evaluated as the matrix product
    /// `counts · δ` (faer, see [`HistogramModel::log_likelihood_batch_matmul`]) when its count
    /// matrix is dense enough (≥ 1/4 of the entries non-zero, e.g. few dims such as the iCub's
    /// 12 taxels), else tap by tap with the sparse kernel of [`HistogramModel::log_likelihood`],
    /// which does far fewer operations on sparse data such as TacTip taps. Deterministic: the
    /// block split and the choice do not depend on the thread count.
    pub fn log_likelihood_batch(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(taps, false)
    }

    /// As [`HistogramModel::log_likelihood_batch`], always as a faer matrix product per block.
    pub fn log_likelihood_batch_matmul(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(taps, true)
    }

    fn batch(&self, taps: &[Tap], force_matmul: bool) -> Result<Vec<f64>, PerceptionError> {
        for (i, tap) in taps.iter().enumerate() {
            self.check_tap(tap)
                .map_err(|e| PerceptionError::InvalidTap(format!("tap {i}: {e}")))?;
        }
        let n_classes = self.grid.n_classes();
        let mut out = vec![0.0; taps.len() * n_classes];
        out.par_chunks_mut(BATCH_BLOCK * n_classes)
            .zip(taps.par_chunks(BATCH_BLOCK))
            .for_each(|(out_block, tap_block)| {
                self.batch_block(tap_block, out_block, force_matmul)
            });
        Ok(out)
    }

    fn batch_block(&self, taps: &[Tap], out: &mut [f64], force_matmul: bool) {
        let n_classes = self.grid.n_classes();
        let nb = self.config.n_bins;
        let binner = Binner::new(&self.mins, &self.maxs, nb);
        // Compact the (dim, bin) columns used by this block.
        let mut column_of = vec![u32::MAX; self.n_dims * nb];
        let mut used: Vec<u32> = Vec::new();
        let mut tap_runs = Vec::with_capacity(taps.len());
        for tap in taps {
            let mut runs = Vec::new();
            binner.bin_runs(tap, &mut runs);
            for &(col, _) in &runs {
                if column_of[col as usize] == u32::MAX {
                    column_of[col as usize] = used.len() as u32;
                    used.push(col);
                }
            }
            tap_runs.push(runs);
        }
        let n_used = used.len();
        let n_runs: usize = tap_runs.iter().map(Vec::len).sum();
        if !force_matmul && n_runs * 4 < taps.len() * n_used {
            for ((tap, runs), row) in taps
                .iter()
                .zip(&tap_runs)
                .zip(out.chunks_exact_mut(n_classes))
            {
                row.fill(0.0);
                self.accumulate_runs(row, runs);
                let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
                row.iter_mut()
                    .zip(&self.base)
                    .for_each(|(o, b)| *o = b + *o * scale);
            }
            return;
        }
        let mut lhs = faer::Mat::<f64>::zeros(taps.len(), n_used);
        for (t, runs) in tap_runs.iter().enumerate() {
            let scale = 1.0 / (taps[t].n_samples() * taps[t].n_dims()) as f64;
            for &(col, count) in runs {
                lhs[(t, column_of[col as usize] as usize)] = f64::from(count) * scale;
            }
        }
        let mut rhs = vec![0.0; n_used * n_classes];
        for (u, &col) in used.iter().enumerate() {
            self.add_row(
                &mut rhs[u * n_classes..(u + 1) * n_classes],
                col as usize,
                1.0,
            );
        }
        let rhs = faer::MatRef::from_row_major_slice(&rhs, n_used, n_classes);
        for row in out.chunks_exact_mut(n_classes) {
            row.copy_from_slice(&self.base);
        }
        let dst = faer::MatMut::from_row_major_slice_mut(out, taps.len(), n_classes);
        // out = base + counts/(S·D) · deltas
        faer::linalg::matmul::matmul(
            dst,
            faer::Accum::Add,
            lhs.as_ref(),
            rhs,
            1.0,
            faer::Par::Seq,
        );
    }

    /// Serialises as magic + format version (u32 LE) + bincode 2 (standard config) payload.
    pub fn to_bytes(&self) -> Result<Vec<u8>, PerceptionError> {
        let file = ModelFile {
            grid: self.grid.clone(),
            n_bins: self.config.n_bins as u32,
            epsilon: self.config.epsilon,
            n_dims: self.n_dims as u32,
            n_samples: self.n_samples as u32,
            mins: self.mins.clone(),
            maxs: self.maxs.clone(),
            taps_per_class: self.taps_per_class.clone(),
            counts: self.counts.clone(),
        };
        let payload = bincode::serde::encode_to_vec(&file, bincode::config::standard())
            .map_err(|e| PerceptionError::InvalidModel(format!("encoding failed: {e}")))?;
        let mut out = Vec::with_capacity(12 + payload.len());
        out.extend_from_slice(MODEL_MAGIC);
        out.extend_from_slice(&MODEL_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&payload);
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
        Ok(Self::from_parts(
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
        ))
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PerceptionError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_bytes()?).map_err(|source| PerceptionError::Io {
            path: path.display().to_string(),
            source,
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

impl HistogramModel {
    /// `out += count · deltas[col]` for every run. Dispatches once to an AVX2 build of the same
    /// code when the CPU has it (no FMA, so the results are identical).
    fn accumulate_runs(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.accumulate_runs_avx2(out, runs) };
                return;
            }
        }
        self.accumulate_runs_generic(out, runs);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn accumulate_runs_avx2(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        self.accumulate_runs_generic(out, runs);
    }

    #[inline(always)]
    fn accumulate_runs_generic(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        for &(col, count) in runs {
            self.add_row(out, col as usize, f64::from(count));
        }
    }
}

/// Bin arithmetic shared by training and evaluation.
struct Binner<'a> {
    mins: &'a [f32],
    maxs: &'a [f32],
    n_bins: usize,
}

impl<'a> Binner<'a> {
    fn new(mins: &'a [f32], maxs: &'a [f32], n_bins: usize) -> Self {
        Self { mins, maxs, n_bins }
    }

    #[inline]
    fn bin(&self, k: usize, v: f32) -> usize {
        let (lo, hi) = (f64::from(self.mins[k]), f64::from(self.maxs[k]));
        let range = hi - lo;
        if range <= 0.0 {
            return 0;
        }
        let x = ((f64::from(v) - lo) / range * self.n_bins as f64).floor();
        if x <= 0.0 {
            0
        } else if x >= (self.n_bins - 1) as f64 {
            self.n_bins - 1
        } else {
            x as usize
        }
    }

    /// The tap's distinct (dim, bin) columns (`k * n_bins + b`) with their counts, dims
    /// ascending, bins ascending within a dim.
    fn bin_runs(&self, tap: &Tap, runs: &mut Vec<(u32, u32)>) {
        let (n_s, n_d) = (tap.n_samples(), tap.n_dims());
        let mut bins = vec![0u16; n_s * n_d];
        for (j, row) in tap.values().chunks_exact(n_d).enumerate() {
            for (k, &v) in row.iter().enumerate() {
                bins[k * n_s + j] = self.bin(k, v) as u16;
            }
        }
        runs.clear();
        for (k, dim_bins) in bins.chunks_exact_mut(n_s).enumerate() {
            dim_bins.sort_unstable();
            let base = (k * self.n_bins) as u32;
            let mut i = 0;
            while i < n_s {
                let b = dim_bins[i];
                let mut n = 1;
                while i + n < n_s && dim_bins[i + n] == b {
                    n += 1;
                }
                runs.push((base + u32::from(b), n as u32));
                i += n;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DatasetMetadata;

    /// 2 locations × 1 identity, 1 dim, 2 samples per tap; hand-computable.
    fn tiny() -> Dataset {
        let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
        let taps = vec![
            Tap::new(2, 1, vec![0.0, 0.1]).unwrap(),
            Tap::new(2, 1, vec![1.0, 0.95]).unwrap(),
        ];
        Dataset::new(
            grid,
            taps,
            vec![0, 1],
            vec![0, 0],
            DatasetMetadata::default(),
        )
        .unwrap()
    }

    #[test]
    fn matches_the_written_definition() {
        let cfg = HistogramConfig {
            n_bins: 10,
            epsilon: 0.5,
        };
        let m = HistogramModel::train(&tiny(), &cfg).unwrap();
        assert_eq!(m.bin(0, 0.0), 0);
        assert_eq!(m.bin(0, 0.1), 1);
        assert_eq!(m.bin(0, 1.0), 9); // the maximum clamps to the last bin
        assert_eq!(m.bin(0, -5.0), 0);
        assert_eq!(m.counts(0, 0)[0], 1);
        assert_eq!(m.counts(0, 0)[1], 1);
        assert_eq!(m.counts(1, 0)[9], 2);
        // tap [0.0, 0.95]: class 0 → bins 0 (count 1) and 9 (count 0); class 1 → 0 and 2
        let ll = m
            .log_likelihood(&Tap::new(2, 1, vec![0.0, 0.95]).unwrap())
            .unwrap();
        let want0 = (((1.0f64 + 0.5) / 2.0).ln() + (0.5f64 / 2.0).ln()) / 2.0;
        let want1 = ((0.5f64 / 2.0).ln() + (2.5f64 / 2.0).ln()) / 2.0;
        assert!(
            (ll[0] - want0).abs() < 1e-12 && (ll[1] - want1).abs() < 1e-12,
            "{ll:?}"
        );
    }

    #[test]
    fn bytes_round_trip_and_refusals() {
        let m = HistogramModel::train(&tiny(), &HistogramConfig::default()).unwrap();
        let bytes = m.to_bytes().unwrap();
        let back = HistogramModel::from_bytes(&bytes).unwrap();
        assert_eq!(back.base, m.base);
        assert_eq!(back.dense, m.dense);
        assert_eq!(back.sparse_delta, m.sparse_delta);
        let e = HistogramModel::from_bytes(&bytes[..bytes.len() - 5])
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
        let e = HistogramModel::from_bytes(b"PK\x03\x04 not a model")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad magic"), "{e}");
        let mut old = bytes.clone();
        old[8] = 0;
        let e = HistogramModel::from_bytes(&old).unwrap_err().to_string();
        assert!(e.contains("format version 0"), "{e}");
    }

    #[test]
    fn zero_bins_and_empty_class_are_errors() {
        let cfg = HistogramConfig {
            n_bins: 0,
            epsilon: 0.01,
        };
        assert!(HistogramModel::train(&tiny(), &cfg).is_err());
        let grid = ClassGrid::locations_only(vec![0.0, 1.0, 2.0]).unwrap();
        let d = Dataset::new(
            grid,
            tiny().taps().to_vec(),
            vec![0, 2],
            vec![0, 0],
            DatasetMetadata::default(),
        )
        .unwrap();
        let e = HistogramModel::train(&d, &HistogramConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("class 1 (location 1 = 1 mm"), "{e}");
    }
}
