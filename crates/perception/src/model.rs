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
//! Evaluation bins with the definition's own f64 operations (`(v − min_k) / range_k · n_bins`,
//! vectorised over a block of 64 dims, eight divides per instruction), so the bins are exactly
//! the defined ones (tested, including values where a multiply by `n_bins / range_k` would round
//! across an edge). Samples are counted per block of dims in a per-thread
//! table of one byte per (dim, bin) that stays in L1, reused with the other buffers, so a warm
//! single-tap call does not allocate.
//!
//! Every delta is rounded to a fixed-point grid, multiples of `2^−s` below 2²⁴ units (`s` the
//! largest that fits `max δ`; exact in f32), and stored as **f32** (sparse rows' classes as
//! u16); the f32 paths sum in f64. A delta is a function of its training count only, so the
//! table is stored a second time as the counts themselves, one byte per class for every
//! (dim, bin) column (when at most an eighth of the columns have a count of 128 or more; those
//! few are stored as three byte planes of their fixed-point deltas instead), and a third time,
//! two classes per byte, for the columns
//! whose counts are all below 16: the single-tap kernel reads those codes (a quarter or an
//! eighth of an f32 row, no per-column lookup, no sparse scatter), maps them to their
//! fixed-point deltas with in-register lookups and sums `count · q` exactly in integers
//! (AVX-512 VBMI + VNNI, 64 entries per instruction; a scalar loop elsewhere gives the same
//! integers), so results are identical on every CPU. With AVX-512 VBMI2 the tap's runs are
//! sorted by how their columns are coded (nibbles, bytes below 64, bytes below 128, uncoded)
//! while they are binned, 64 cells per compress instruction. The evaluated log-likelihoods are within
//! [`HistogramModel::tolerance`] (`max δ · 2⁻²⁴ + 1e-10`, below 1e-6 in practice) of the f64
//! definition (tested against a direct f64 evaluation).
//! [`HistogramModel::log_likelihood_batch_matmul`] forms the same sum as a matrix product (faer):
//! `counts [taps × used (dim, bin) columns] · δ [used columns × classes]`;
//! [`HistogramModel::log_likelihood_batch`] forms it as a sparse × dense product blocked over
//! taps, table rows and classes (cache-resident tiles), which is faster. All paths agree to within [`BATCH_TOLERANCE`] (they use the same
//! stored deltas; only the f64 summation order differs), and with the f64 numpy implementation
//! `scripts/numpy_likelihood.py` within the model's tolerance and `numpy.allclose` (tested).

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
/// Relative rounding error of a stored delta (f32, round to nearest: 2⁻²⁴); see
/// [`HistogramModel::tolerance`].
pub const DELTA_RELATIVE_ERROR: f64 = 1.0 / 16_777_216.0;

/// File magic of a saved [`HistogramModel`].
pub const MODEL_MAGIC: &[u8; 8] = b"ATHISTM\0";
/// Format version of the saved model; bump on any change of `ModelFile` layout.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// Taps per batch block of [`HistogramModel::log_likelihood_batch`] (the blocked f64 and the
/// matrix-product kernels: the table rows a block uses are gathered once per block).
const BATCH_BLOCK: usize = 256;

/// Taps per batch block of the byte-coded kernel, which evaluates each tap (or each
/// [`LINE_TAPS`]) on its own: blocks only share the work out between threads, and small ones
/// leave less idle time at the end of a batch.
const CODED_BATCH_BLOCK: usize = 64;

/// Taps evaluated together by [`HistogramModel::evaluate_by_line`].
const LINE_TAPS: usize = 16;

/// Largest one-line slice of a model's columns (64 bytes each) for which batches are
/// evaluated line by line (see [`HistogramModel::batches_by_line`]).
const LINE_SLICE_BYTES: usize = 256 * 1024;

/// Classes per block of the class-blocked batch table (8 f64 = one cache line).
const CLASS_BLOCK: usize = 8;

/// A (dim, bin) row is stored densely when more than `1 / DENSE_FRACTION` of the classes occupy
/// it.
const DENSE_FRACTION: usize = 4;

/// Counts a byte-coded column may hold (see `HistogramModel::dense_code`): a count is its own
/// code, looked up in a 128-entry table (two registers of the AVX-512 kernel; one when every
/// coded count is below 64).
const CODE_LUT: usize = 128;

/// Largest byte-code table (bytes) a model builds; larger models evaluate from the f32 rows.
const MAX_CODE_BYTES: usize = 1 << 28;

/// Table entries (classes × dims × bins) a model may have: its file is limited to 2³¹ bytes,
/// and row offsets are 32-bit.
const MAX_TABLE_ENTRIES: usize = 1 << 31;

/// How the single-tap kernel reads a column of a byte-coded model, by its largest count. The
/// values are the indices of the kernel's row lists ([`CodedRuns`]), which `fixed::sort_chunk`
/// compares the codes of a chunk against as bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum ColumnCode {
    /// Below 16: from `nibble_code`, one register per lookup plane.
    Nibble = 0,
    /// Below 64: from `dense_code`, one register per lookup plane.
    Narrow = 1,
    /// Below 128 ([`CODE_LUT`]): from `dense_code`, two registers per lookup plane.
    Wide = 2,
    /// Too large for a byte code: added from the byte planes of its deltas (`raw_planes`) by
    /// the kernel, from its f32 row by the scalar path.
    Uncoded = 3,
}

impl ColumnCode {
    fn of_max_count(max: u32) -> Self {
        match max {
            0..16 => Self::Nibble,
            16..64 => Self::Narrow,
            64..128 => Self::Wide,
            _ => Self::Uncoded,
        }
    }
}

/// Where class `c` (< 64) of a 64-class line is stored in its line of the code tables. The
/// kernel interleaves four rows into dwords (`fixed::interleave`), which brings byte
/// `16 l + 4 q + i` of each row to vector `q`, lane `l`, dword `i`; storing class
/// `16 q + 4 l + i` there puts each vector's 16 classes in order, so the last classes of a
/// model (a line only partly used) need only the line's first vectors. Its own inverse.
#[inline(always)]
fn code_pos(c: usize) -> usize {
    16 * ((c / 4) % 4) + 4 * (c / 16) + c % 4
}

/// [`Row::len`] of a dense row.
const DENSE: u32 = u32::MAX;
/// 64 bytes of byte-coded columns, aligned so that one load touches one cache line.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct CodeLine([u8; 64]);

/// The largest `s` with `round(max_delta · 2^s) < 2²⁴`: dense deltas are stored as multiples of
/// `2^−s` below 2²⁴ units, so their rounding error `2^−(s+1)` is at most `max_delta / (2²⁴ −
/// ½)`, the f32 bound of [`HistogramModel::tolerance`] up to a part in 10⁷.
fn fixed_shift(max_delta: f64) -> i32 {
    if max_delta.is_nan() || max_delta <= 0.0 {
        return 0;
    }
    let limit = f64::from(1u32 << 24);
    let mut s = ((limit - 0.5) / max_delta).log2().floor() as i32;
    s = s.clamp(-60, 60);
    while s > -60 && (max_delta * 2f64.powi(s)).round() >= limit {
        s -= 1;
    }
    while s < 60 && (max_delta * 2f64.powi(s + 1)).round() < limit {
        s += 1;
    }
    s
}

/// Which kernel [`HistogramModel::log_likelihood_batch`] uses (`Blocked` and `Matmul` only to
/// test and compare them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BatchKernel {
    /// Per tap when the columns are byte-coded, else `Blocked`.
    Auto,
    #[cfg_attr(not(test), allow(dead_code))]
    Blocked,
    Matmul,
}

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
    /// Deltas `ln(n_kc(b) + ε) − ln ε` of dense rows (every class, in class order), rounded to
    /// f32 (see [`HistogramModel::tolerance`]).
    dense: Vec<f32>,
    /// Classes and f32 deltas of sparse rows (only classes with `n_kc(b) > 0`); u16 classes, so
    /// a grid of more than 65536 classes stores every non-empty row densely.
    sparse_class: Vec<u16>,
    sparse_delta: Vec<f32>,
    /// Every (dim, bin) column again as its training counts `n_kc(b)`, one byte per class,
    /// padded to whole 64-class lines (column `k · n_bins + b` at lines `col · code_lines ..`;
    /// class `64 L + c` at byte [`code_pos`]`(c)` of line `L`, as in the nibble and plane
    /// tables), when the table is at most [`MAX_CODE_BYTES`] and at most an eighth of the columns have a
    /// count ≥ [`CODE_LUT`] (those stay zero here and are marked [`ColumnCode::Uncoded`] in `column_code`); empty
    /// otherwise. Every stored delta is a function of its count only, so
    /// [`HistogramModel::code_q`] recovers it exactly from a quarter of the bytes of an f32 row:
    /// the single-tap kernel reads these (see [`HistogramModel::evaluate_coded`]) and needs no
    /// per-column lookup.
    dense_code: Vec<CodeLine>,
    /// 64-byte lines per coded column.
    code_lines: usize,
    /// The columns whose counts are all below 16 again, two per byte (half the bytes the
    /// single-tap kernel reads for them): column `col` at lines `col · nibble_lines ..`; line
    /// `L`, byte `code_pos(j)` holds class `128 L + j` in its low nibble and class
    /// `128 L + 64 + j` in its high nibble (so its two nibble halves are lines `2 L` and `2 L + 1` of `dense_code`).
    /// Zero for the other columns; empty when `dense_code` is.
    nibble_code: Vec<CodeLine>,
    /// 64-byte lines per column of `nibble_code`.
    nibble_lines: usize,
    /// Per column of a coded model: how its counts are coded (empty when `dense_code` is).
    column_code: Vec<ColumnCode>,
    /// The uncoded columns' fixed-point deltas `q` (below 2²⁴) as three byte planes, one
    /// per class (`raw_planes[(3 s + p) · code_lines ..]`: byte `p` of the `s`-th uncoded
    /// column), so that the kernel adds them exactly with the byte-coded columns, without a
    /// lookup.
    raw_planes: Vec<CodeLine>,
    /// Per column: the first line of its planes in `raw_planes` (uncoded columns only).
    raw_first_line: Vec<u32>,
    /// `q(n) = round(δ(n) · 2^fixed_shift)` for `n < CODE_LUT` (`q(0)` = 0): the dense deltas
    /// are exactly `q · 2^−fixed_shift` (below 2²⁴, so also exact in f32).
    code_q: [u32; CODE_LUT],
    /// Byte `j` of `code_q`, per `j` (the in-register lookup tables of the AVX-512 kernel).
    code_planes: [[u8; CODE_LUT]; 3],
    /// `2^−fixed_shift`: the unit of the fixed-point dense deltas.
    fixed_unit: f64,
    /// The largest delta (of the f64 definition).
    max_delta: f64,
    /// The dense rows again (the same f32-rounded values, widened to f64), class-blocked for
    /// batches: `[class block][dense row][CLASS_BLOCK]` (last block zero-padded), built on the
    /// first batch call. One class block of every dense
    /// row is small enough to stay in L2 while a whole block of taps is evaluated against it.
    blocked: std::sync::OnceLock<Vec<Line>>,
    /// Per dim: `f64(min_k)` and `max_k − min_k` (+∞ for a constant dim, so that its values
    /// divide to 0: bin 0), for the vectorised bin definition of [`HistogramModel::tap_runs`]
    /// (two arrays, so a block of dims loads each with contiguous vector loads).
    /// When the dims fit one block of [`DIM_BLOCK`], both are tiled `rows_per_pass` times, so
    /// that many sample rows are binned in one vectorised pass.
    bin_lo: Vec<f64>,
    bin_range: Vec<f64>,
    rows_per_pass: usize,
    /// Cells per dim in the binning table: `n_bins` rounded up to whole 64-cell chunks.
    cell_stride: usize,
    /// Per value of a binning pass: where its dim's cells start (`dim in block · cell_stride`).
    cell_offset: Vec<u32>,
}

/// One class block of one dense row, in f64 (the batch kernel then needs no conversions): a cache
/// line (64-byte aligned, so one load touches one line).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Line([f64; CLASS_BLOCK]);

/// One table row: dense (`len` = [`DENSE`]; `start` = its index among the dense rows, whose
/// `n_classes` deltas are at `start · n_classes` in `dense`) or sparse (`len` entries at `start`
/// in `sparse_*`).
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    start: u32,
    len: u32,
}

impl Row {
    fn is_dense(self) -> bool {
        self.len == DENSE
    }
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
        let entries = data.grid().n_classes() as u128 * n_dims as u128 * config.n_bins as u128;
        if entries >= MAX_TABLE_ENTRIES as u128 {
            return Err(PerceptionError::InvalidArgument(format!(
                "a model of {} classes × {n_dims} dims × {} bins has {entries} table entries, more \
                 than the {MAX_TABLE_ENTRIES} a model file can hold; use fewer bins",
                data.grid().n_classes(),
                config.n_bins
            )));
        }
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
        let sparse_allowed = n_classes <= usize::from(u16::MAX) + 1;
        let delta = |n: u32| (f64::from(n) + config.epsilon).ln() - ln_eps;
        // δ increases with the count, so the largest delta is that of the largest count.
        let max_delta = delta(counts.iter().copied().max().unwrap_or(0));
        let shift = fixed_shift(max_delta);
        let (scale, fixed_unit) = (2f64.powi(shift), 2f64.powi(-shift));
        let quant = |n: u32| {
            if n > 0 {
                (delta(n) * scale).round() as u32
            } else {
                0
            }
        };
        let code_lines = n_classes.div_ceil(64);
        let n_columns = n_dims * n_bins;
        let column_max = |col: usize| {
            let (k, b) = (col / n_bins, col % n_bins);
            (0..n_classes)
                .map(|c| counts[(c * n_dims + k) * n_bins + b])
                .max()
                .unwrap_or(0)
        };
        let uncodable = (0..n_columns)
            .filter(|&col| column_max(col) as usize >= CODE_LUT)
            .count();
        let coded = n_columns
            .checked_mul(code_lines * 64)
            .is_some_and(|bytes| bytes <= MAX_CODE_BYTES)
            && uncodable * 8 <= n_columns;
        let nibble_lines = n_classes.div_ceil(128);
        let (mut dense_code, mut nibble_code, mut column_code) =
            (Vec::new(), Vec::new(), Vec::new());
        let (mut raw_planes, mut raw_first_line) = (Vec::new(), Vec::new());
        if coded {
            dense_code = vec![CodeLine([0; 64]); n_columns * code_lines];
            nibble_code = vec![CodeLine([0; 64]); n_columns * nibble_lines];
            column_code = Vec::with_capacity(n_columns);
            raw_planes = vec![CodeLine([0; 64]); uncodable * 3 * code_lines];
            raw_first_line = vec![u32::MAX; n_columns];
        }
        let mut n_raw = 0;
        let wide = |nnz: usize| nnz > 0 && (nnz * DENSE_FRACTION > n_classes || !sparse_allowed);
        for k in 0..n_dims {
            for b in 0..n_bins {
                let col = k * n_bins + b;
                for (c, n) in column.iter_mut().enumerate() {
                    *n = counts[(c * n_dims + k) * n_bins + b];
                }
                let nnz = column.iter().filter(|&&n| n > 0).count();
                let max = column.iter().copied().max().unwrap_or(0);
                if coded {
                    let code = ColumnCode::of_max_count(max);
                    column_code.push(code);
                    if code != ColumnCode::Uncoded {
                        let lines = &mut dense_code[col * code_lines..(col + 1) * code_lines];
                        for (c, &n) in column.iter().enumerate() {
                            lines[c / 64].0[code_pos(c % 64)] = n as u8;
                        }
                    }
                    if code == ColumnCode::Nibble {
                        let lines = &mut nibble_code[col * nibble_lines..(col + 1) * nibble_lines];
                        for (c, &n) in column.iter().enumerate() {
                            let (line, half, j) = (c / 128, (c / 64) % 2, c % 64);
                            lines[line].0[code_pos(j)] |= (n as u8) << (4 * half);
                        }
                    }
                    if code == ColumnCode::Uncoded {
                        let first = 3 * n_raw * code_lines;
                        raw_first_line[col] = first as u32;
                        let planes = &mut raw_planes[first..first + 3 * code_lines];
                        for (c, &n) in column.iter().enumerate() {
                            let q = quant(n);
                            for p in 0..3 {
                                let at = code_pos(c % 64);
                                planes[p * code_lines + c / 64].0[at] = (q >> (8 * p)) as u8;
                            }
                        }
                        n_raw += 1;
                    }
                }
                // Dense rows add with contiguous SIMD; sparse rows touch only occupied classes.
                // Both store the fixed-point deltas `q · 2^−s` (exact in f32).
                if wide(nnz) {
                    rows.push(Row {
                        start: (dense.len() / n_classes) as u32,
                        len: DENSE,
                    });
                    dense.extend(
                        column
                            .iter()
                            .map(|&n| (f64::from(quant(n)) * fixed_unit) as f32),
                    );
                } else {
                    rows.push(Row {
                        start: sparse_class.len() as u32,
                        len: nnz as u32,
                    });
                    for (c, &n) in column.iter().enumerate().filter(|(_, &n)| n > 0) {
                        sparse_class.push(c as u16);
                        sparse_delta.push((f64::from(quant(n)) * fixed_unit) as f32);
                    }
                }
            }
        }
        let rows_per_pass = if n_dims <= DIM_BLOCK {
            (PASS_VALUES / n_dims).max(1)
        } else {
            1
        };
        let cell_stride = n_bins.div_ceil(64) * 64;
        let pass_dims = if n_dims <= DIM_BLOCK {
            n_dims
        } else {
            DIM_BLOCK
        };
        let cell_offset = (0..pass_dims * rows_per_pass)
            .map(|i| ((i % pass_dims) * cell_stride) as u32)
            .collect();
        let bin_lo: Vec<f64> = mins.iter().map(|&lo| f64::from(lo)).collect();
        let bin_range: Vec<f64> = mins
            .iter()
            .zip(&maxs)
            .map(|(&lo, &hi)| {
                let range = f64::from(hi) - f64::from(lo);
                if range > 0.0 {
                    range
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        let mut code_q = [0u32; CODE_LUT];
        let mut code_planes = [[0u8; CODE_LUT]; 3];
        for (n, q) in code_q.iter_mut().enumerate() {
            *q = quant(n as u32);
            for (j, plane) in code_planes.iter_mut().enumerate() {
                plane[n] = (*q >> (8 * j)) as u8;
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
            dense_code,
            code_lines,
            nibble_code,
            nibble_lines,
            column_code,
            raw_planes,
            raw_first_line,
            code_q,
            code_planes,
            fixed_unit,
            max_delta,
            blocked: std::sync::OnceLock::new(),
            bin_lo: bin_lo.repeat(rows_per_pass),
            bin_range: bin_range.repeat(rows_per_pass),
            rows_per_pass,
            cell_stride,
            cell_offset,
        }
    }

    /// The coded tables as the AVX-512 kernel reads them.
    #[cfg(target_arch = "x86_64")]
    fn code_tables(&self) -> fixed::Tables<'_> {
        fixed::Tables {
            bytes: &self.dense_code,
            lines: self.code_lines,
            nibbles: &self.nibble_code,
            nibble_lines: self.nibble_lines,
            raw: &self.raw_planes,
        }
    }

    /// Whether column `col` of a byte-coded model is [`ColumnCode::Uncoded`].
    #[inline(always)]
    fn is_uncoded_column(&self, col: u32) -> bool {
        self.column_code[col as usize] == ColumnCode::Uncoded
    }

    #[cfg(test)]
    fn n_uncoded_columns(&self) -> usize {
        self.column_code
            .iter()
            .filter(|&&c| c == ColumnCode::Uncoded)
            .count()
    }

    fn n_dense_rows(&self) -> usize {
        self.dense.len() / self.grid.n_classes()
    }

    fn blocked_table(&self) -> &[Line] {
        self.blocked.get_or_init(|| {
            let (n_classes, n_dense) = (self.grid.n_classes(), self.n_dense_rows());
            let n_blocks = n_classes.div_ceil(CLASS_BLOCK);
            let mut t = vec![Line([0.0; CLASS_BLOCK]); n_blocks * n_dense];
            for (r, row) in self.dense.chunks_exact(n_classes).enumerate() {
                for (cb, seg) in row.chunks(CLASS_BLOCK).enumerate() {
                    for (d, &v) in t[cb * n_dense + r].0.iter_mut().zip(seg) {
                        *d = f64::from(v);
                    }
                }
            }
            t
        })
    }

    /// Adds `w ·` the deltas of column `col` into `out` (length `n_classes`).
    #[inline(always)]
    fn add_row(&self, out: &mut [f64], col: usize, w: f64) {
        let row = self.rows[col];
        if row.is_dense() {
            let start = row.start as usize * out.len();
            let vals = &self.dense[start..start + out.len()];
            out.iter_mut()
                .zip(vals)
                .for_each(|(o, &v)| *o += w * f64::from(v));
        } else {
            self.add_sparse_row(out, row, w);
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

    /// Bound on `|evaluated − exact|` of any log-likelihood this model returns, against the
    /// f64 evaluation of the written definition: `max δ · 2⁻²⁴` (sparse deltas are stored as
    /// f32, dense ones on the fixed-point grid `2^−s` with `round(max δ · 2^s) < 2²⁴`, which
    /// errs at most `max δ / (2²⁴ − ½)`; the mean of eq. 7 cannot err more than its worst term)
    /// plus `1e-10` for the f64 sums (and the part in 10⁷ by which the grid may exceed 2⁻²⁴).
    /// With ε = 0.01 and up to 10⁵ training samples per class (`max δ = ln((N + ε)/ε) ≤ 16.2`)
    /// this is below 1e-6, so `numpy.allclose` (rtol 1e-5) holds against an f64 implementation
    /// whenever `|loglik| > 0.1`, i.e. for any tap not almost certain in every dim; typical
    /// errors are far smaller (the roundings of different deltas have random signs).
    pub fn tolerance(&self) -> f64 {
        self.max_delta * DELTA_RELATIVE_ERROR + 1e-10
    }

    /// `log P_k(b|c)` for every class, in class order (within [`HistogramModel::tolerance`]).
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
        self.evaluate_into(tap, out);
        Ok(())
    }

    /// [`HistogramModel::log_likelihood_into`] after its checks.
    fn evaluate_into(&self, tap: &Tap, out: &mut [f64]) {
        let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
        SCRATCH.with(|scratch| {
            let mut scratch = scratch.borrow_mut();
            let scratch = &mut *scratch;
            #[cfg(target_arch = "x86_64")]
            if self.sorts_while_binning(tap) {
                let mut coded = std::mem::take(&mut scratch.sums.coded);
                self.tap_runs_sorted(tap, &mut scratch.bins, &mut coded);
                self.evaluate_coded(out, &coded, &mut scratch.sums, scale);
                scratch.sums.coded = coded;
                return;
            }
            self.tap_runs(tap, &mut scratch.bins);
            let runs = std::mem::take(&mut scratch.bins.runs);
            if self.dense_code.is_empty() {
                out.fill(0.0);
                self.accumulate_f32_rows(out, &runs);
                out.iter_mut()
                    .zip(&self.base)
                    .for_each(|(o, b)| *o = b + *o * scale);
            } else {
                self.evaluate_fixed(out, &runs, &mut scratch.sums, scale);
            }
            scratch.bins.runs = runs;
        });
    }

    /// Log-likelihoods of many taps, flat `n_taps × n_classes` (tap-major, class order), in
    /// parallel (rayon). When the model's columns are byte-coded (see the module docs) each tap
    /// is evaluated by the single-tap kernel, which is the faster one then, the next tap's values
    /// prefetched — or, for models with few columns (iCub, roller: one 64-byte line of every
    /// column fits in 256 KiB), 16 taps at a time line by line; both equal the single-tap
    /// result bit for bit. Otherwise in blocks of 256 taps: each block scatters its taps' sparse
    /// rows, then adds the dense rows tile by tile (256 rows × 8 classes of a class-blocked f64
    /// copy of the dense table, built on the first call, which stays in L1 while every tap of
    /// the block uses it) into register accumulators: the table streams from memory once per
    /// block instead of once per tap. Faster than the faer product
    /// ([`HistogramModel::log_likelihood_batch_matmul`]) on every paper setup, since it skips
    /// the zero counts. Equals [`HistogramModel::log_likelihood`] within [`BATCH_TOLERANCE`];
    /// deterministic (the block split does not depend on the thread count).
    pub fn log_likelihood_batch(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(taps, BatchKernel::Auto)
    }

    /// As [`HistogramModel::log_likelihood_batch`], always as a faer matrix product per block.
    pub fn log_likelihood_batch_matmul(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(taps, BatchKernel::Matmul)
    }

    fn batch(&self, taps: &[Tap], kernel: BatchKernel) -> Result<Vec<f64>, PerceptionError> {
        for (i, tap) in taps.iter().enumerate() {
            self.check_tap(tap)
                .map_err(|e| PerceptionError::InvalidTap(format!("tap {i}: {e}")))?;
        }
        let n_classes = self.grid.n_classes();
        let len = taps.len() * n_classes;
        let mut out = output_buffer(len);
        let coded = kernel == BatchKernel::Auto && !self.dense_code.is_empty();
        let block = if coded {
            CODED_BATCH_BLOCK
        } else {
            BATCH_BLOCK
        };
        let blocks = out.spare_capacity_mut()[..len]
            .par_chunks_mut(block * n_classes)
            .zip(taps.par_chunks(block));
        if coded {
            // The byte-coded kernel reads a quarter of the bytes of the f32 table and adds 64
            // entries per instruction: faster than the blocked f64 kernel, and equal to
            // `log_likelihood` by construction (its integer sums do not depend on order).
            // Blocks of taps, each tap's values prefetched while the one before it is evaluated.
            let by_line = self.batches_by_line();
            blocks.for_each(|(out_block, tap_block)| {
                if by_line {
                    let pieces = out_block.chunks_mut(LINE_TAPS * n_classes);
                    for (rows, taps) in pieces.zip(tap_block.chunks(LINE_TAPS)) {
                        self.evaluate_by_line(taps, zero_filled(rows));
                    }
                    return;
                }
                for (i, (row, tap)) in out_block
                    .chunks_exact_mut(n_classes)
                    .zip(tap_block)
                    .enumerate()
                {
                    if let Some(next) = tap_block.get(i + 1) {
                        prefetch_slice(next.values());
                    }
                    self.evaluate_into(tap, zero_filled(row));
                }
            });
        } else {
            blocks.for_each(|(out_block, tap_block)| {
                let force_matmul = kernel == BatchKernel::Matmul;
                self.batch_block(tap_block, zero_filled(out_block), force_matmul)
            });
        }
        // SAFETY: the blocks cover `out[..len]` and each was filled before it was evaluated.
        unsafe { out.set_len(len) };
        Ok(out)
    }

    /// Whether [`HistogramModel::log_likelihood_batch`] evaluates taps line by line
    /// ([`HistogramModel::evaluate_by_line`]): when one 64-class line of every column fits
    /// L2 with room to spare ([`LINE_SLICE_BYTES`]), so that the lines the taps of a block use
    /// stay there while each tap adds them (iCub, roller: about 20% faster than tap by tap);
    /// a model with many columns (TacTip) gains nothing from it.
    fn batches_by_line(&self) -> bool {
        self.column_code.len() * 64 <= LINE_SLICE_BYTES
    }

    /// The log-likelihoods of at most [`LINE_TAPS`] taps (`out`: one row per tap) from the
    /// byte-coded columns, line by line over all of them ([`fixed::dense_sums_by_line`]); tap
    /// by tap when a tap cannot be sorted while binning. Equal to
    /// [`HistogramModel::evaluate_into`] bit for bit.
    fn evaluate_by_line(&self, taps: &[Tap], out: &mut [f64]) {
        assert!(taps.len() <= LINE_TAPS);
        let n_classes = self.grid.n_classes();
        #[cfg(target_arch = "x86_64")]
        if taps.iter().all(|t| self.sorts_while_binning(t)) {
            SCRATCH.with(|scratch| {
                let mut scratch = scratch.borrow_mut();
                let Scratch { bins, by_line, .. } = &mut *scratch;
                // grown only, so a short last block keeps the others' buffers
                if by_line.len() < taps.len() {
                    by_line.resize_with(taps.len(), CodedRuns::default);
                }
                let runs = &mut by_line[..taps.len()];
                for (tap, r) in taps.iter().zip(runs.iter_mut()) {
                    self.tap_runs_sorted(tap, bins, r);
                }
                let tables = self.code_tables();
                let mut scales = [0.0; LINE_TAPS];
                for (scale, t) in scales.iter_mut().zip(taps) {
                    *scale = 1.0 / (t.n_samples() * t.n_dims()) as f64;
                }
                // SAFETY: every tap sorts while binning, so the CPU has the kernel and the
                // counts fit it; the kernel checks the rows against their tables.
                unsafe {
                    fixed::dense_sums_by_line(
                        &tables,
                        &self.code_planes,
                        runs,
                        out,
                        (&self.base, self.fixed_unit, &scales[..taps.len()]),
                    )
                };
            });
            return;
        }
        for (row, tap) in out.chunks_exact_mut(n_classes).zip(taps) {
            self.evaluate_into(tap, row);
        }
    }

    fn batch_block(&self, taps: &[Tap], out: &mut [f64], force_matmul: bool) {
        let n_classes = self.grid.n_classes();
        let nb = self.config.n_bins;
        // Compact the (dim, bin) columns used by this block.
        let mut column_of = vec![u32::MAX; self.n_dims * nb];
        let mut used: Vec<u32> = Vec::new();
        let mut tap_runs = Vec::with_capacity(taps.len());
        let mut scratch = BinScratch::default();
        for tap in taps {
            self.tap_runs(tap, &mut scratch);
            let runs = scratch.runs.clone();
            for &(col, _) in &runs {
                if column_of[col as usize] == u32::MAX {
                    column_of[col as usize] = used.len() as u32;
                    used.push(col);
                }
            }
            tap_runs.push(runs);
        }
        let n_used = used.len();
        if !force_matmul {
            self.batch_block_blocked(taps, &tap_runs, out);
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
    /// `out += w · deltas` of one sparse row.
    #[inline(always)]
    fn add_sparse_row(&self, out: &mut [f64], row: Row, w: f64) {
        let range = row.start as usize..row.start as usize + row.len as usize;
        for (&c, &v) in self.sparse_class[range.clone()]
            .iter()
            .zip(&self.sparse_delta[range])
        {
            out[usize::from(c)] += w * f64::from(v);
        }
    }

    /// `out += count · deltas[col]` for every run, from the f32 rows. Dispatches once to an
    /// AVX-512 or AVX2 build of the same code when the CPU has it (no FMA, and every class's sum
    /// is formed in the same order in every build, so the results are identical).
    fn accumulate_f32_rows(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                unsafe { self.accumulate_runs_avx512(out, runs) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.accumulate_runs_avx2(out, runs) };
                return;
            }
        }
        self.accumulate_runs_generic(out, runs);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn accumulate_runs_avx512(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        self.accumulate_runs_generic(out, runs);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn accumulate_runs_avx2(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        self.accumulate_runs_generic(out, runs);
    }

    /// Sparse rows are scattered as they come; dense rows are added four at a time
    /// (`out += (w0·r0 + w1·r1) + (w2·r2 + w3·r3)`, one pass over `out` per four rows), with the
    /// rows a few groups ahead prefetched: the runs are known up front and the rows are scattered
    /// over a table far larger than the caches.
    #[inline(always)]
    fn accumulate_runs_generic(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        let n = out.len();
        let mut dense: Vec<(usize, f64)> = Vec::with_capacity(runs.len());
        for &(col, count) in runs {
            let row = self.rows[col as usize];
            if row.is_dense() {
                dense.push((row.start as usize * n, f64::from(count)));
            } else if row.len > 0 {
                self.add_sparse_row(out, row, f64::from(count));
            }
        }
        let row = |offset: usize| &self.dense[offset..offset + n];
        let mut groups = dense.chunks_exact(4);
        let mut ahead = dense.get(4 * PREFETCH_GROUPS..).unwrap_or(&[]).iter();
        for g in groups.by_ref() {
            for _ in 0..4 {
                if let Some(&(offset, _)) = ahead.next() {
                    prefetch_row(row(offset));
                }
            }
            let (r0, r1, r2, r3) = (row(g[0].0), row(g[1].0), row(g[2].0), row(g[3].0));
            let (w0, w1, w2, w3) = (g[0].1, g[1].1, g[2].1, g[3].1);
            for ((((o, &a), &b), &c), &d) in out.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
                *o += (w0 * f64::from(a) + w1 * f64::from(b))
                    + (w2 * f64::from(c) + w3 * f64::from(d));
            }
        }
        for &(offset, w) in groups.remainder() {
            out.iter_mut()
                .zip(row(offset))
                .for_each(|(o, &v)| *o += w * f64::from(v));
        }
    }
}

impl HistogramModel {
    /// The log-likelihoods of a tap's runs from the byte-coded columns: the runs are sorted by
    /// how their columns are coded ([`HistogramModel::sort_runs`]) and handed to
    /// [`HistogramModel::evaluate_coded`] when the AVX-512 kernel can take them, else summed by
    /// the scalar loop (the same integers).
    fn evaluate_fixed(
        &self,
        out: &mut [f64],
        runs: &[(u32, u32)],
        sums: &mut SumScratch,
        scale: f64,
    ) {
        if kernel_fits(runs) && coded_kernel_available() {
            self.sort_runs(runs, &mut sums.coded);
            let coded = std::mem::take(&mut sums.coded);
            self.evaluate_coded(out, &coded, sums, scale);
            sums.coded = coded;
            return;
        }
        let SumScratch {
            coded_list,
            uncoded,
            total,
            ..
        } = sums;
        coded_list.clear();
        uncoded.clear();
        for &(col, count) in runs {
            if self.is_uncoded_column(col) {
                uncoded.push((col, count));
            } else {
                coded_list.push((col, count));
            }
        }
        out.fill(0.0);
        self.accumulate_f32_rows(out, uncoded);
        total.clear();
        total.resize(out.len(), 0);
        self.dense_sums_generic(coded_list, total);
        self.finish_fixed(out, total, !uncoded.is_empty(), scale);
    }

    /// The log-likelihoods from a tap's sorted runs: `Σ count · q` is formed exactly in integers
    /// by the AVX-512 kernel ([`fixed::dense_sums`]; the few uncoded columns through their
    /// byte planes), and one pass writes `base + Σ count · q · 2^−s · scale`. Integer sums do
    /// not depend on order, and the scalar path's f64 sums of the same multiples of `2^−s`
    /// are exact too, so every build and kernel gives the same result bit for bit.
    ///
    /// Only called when [`coded_kernel_available`] and the runs' counts fit the kernel.
    fn evaluate_coded(
        &self,
        out: &mut [f64],
        coded: &CodedRuns,
        sums: &mut SumScratch,
        scale: f64,
    ) {
        let SumScratch { total, partial, .. } = sums;
        // every entry is assigned by the kernel
        total.resize(out.len(), 0);
        #[cfg(target_arch = "x86_64")]
        {
            let tables = self.code_tables();
            // SAFETY: the caller checked that the CPU has the kernel and the counts fit it;
            // `dense_sums` checks that every row lies inside its table.
            unsafe { fixed::dense_sums(&tables, &self.code_planes, coded, total, partial) };
        }
        self.finish_coded(out, total, scale);
    }

    /// [`HistogramModel::finish_fixed`] without an f32 part, vectorised (the same bits). Only
    /// where the coded kernel runs ([`coded_kernel_available`]).
    fn finish_coded(&self, out: &mut [f64], total: &[u64], scale: f64) {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: the kernel's CPU has AVX-512 F/DQ (`fixed::available`); `total` has one
            // entry per class, as `out` and `base` do.
            unsafe { fixed::finish(out, total, &self.base, self.fixed_unit, scale) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.finish_fixed(out, total, false, scale);
    }

    /// `out = base + (out + total · 2^−s) · scale` (`out` ignored unless `has_f32_part`).
    fn finish_fixed(&self, out: &mut [f64], total: &[u64], has_f32_part: bool, scale: f64) {
        let unit = self.fixed_unit;
        let rows = out.iter_mut().zip(total.iter()).zip(&self.base);
        if has_f32_part {
            rows.for_each(|((o, &t), b)| *o = b + (*o + t as f64 * unit) * scale);
        } else {
            rows.for_each(|((o, &t), b)| *o = b + (t as f64 * unit) * scale);
        }
    }

    /// Sorts a tap's runs by how their columns are coded, into `coded` (counts ≤ 127: the
    /// caller checks). Branch-free in the code, whose sequence over a tap's runs is
    /// unpredictable: each row is written to all three lists and only its own list's length
    /// advances.
    fn sort_runs(&self, runs: &[(u32, u32)], coded: &mut CodedRuns) {
        coded.start(runs.len());
        let (lines, nibble_lines) = (self.code_lines, self.nibble_lines);
        let mut len = [0usize; 3];
        let [nibble_at, narrow_at, wide_at, ..] = &mut coded.at;
        let [nibble_w, narrow_w, wide_w, ..] = &mut coded.weight;
        for &(col, count) in runs {
            let code = self.column_code[col as usize];
            let w = u8::try_from(count).expect("counts are checked to fit a byte");
            // byte offsets in a coded table fit u32 (it is at most MAX_CODE_BYTES)
            let (at_byte, at_nibble) = (
                (64 * col as usize * lines) as u32,
                (64 * col as usize * nibble_lines) as u32,
            );
            (nibble_at[len[0]], nibble_w[len[0]]) = (at_nibble, w);
            (narrow_at[len[1]], narrow_w[len[1]]) = (at_byte, w);
            (wide_at[len[2]], wide_w[len[2]]) = (at_byte, w);
            len[0] += usize::from(code == ColumnCode::Nibble);
            len[1] += usize::from(code == ColumnCode::Narrow);
            len[2] += usize::from(code == ColumnCode::Wide);
            if code == ColumnCode::Uncoded {
                coded.uncoded.push((col, count));
            }
        }
        coded.len[..3].copy_from_slice(&len);
        coded.finish(&self.raw_first_line, self.code_lines);
    }

    /// `total[c] += Σ count · q(code of class c in column r)` over `(r, count)` of coded
    /// columns: the scalar loop, the reference of the AVX-512 kernel.
    fn dense_sums_generic(&self, coded: &[(u32, u32)], total: &mut [u64]) {
        for &(r, w) in coded {
            let start = r as usize * self.code_lines;
            let lines = &self.dense_code[start..start + self.code_lines];
            for (c, t) in total.iter_mut().enumerate() {
                let code = lines[c / 64].0[code_pos(c % 64)];
                *t += u64::from(w) * u64::from(self.code_q[usize::from(code) & (CODE_LUT - 1)]);
            }
        }
    }

    /// The default batch kernel for one block of taps: sparse rows are scattered into each tap's
    /// output; dense rows are summed one class block at a time, for every tap of the block, into
    /// register accumulators, from the class-blocked table whose block slice stays in L2 — each
    /// table byte is fetched from memory once per block of taps instead of once per tap.
    fn batch_block_blocked(&self, taps: &[Tap], tap_runs: &[Vec<(u32, u32)>], out: &mut [f64]) {
        let n_classes = self.grid.n_classes();
        let n_dense = self.n_dense_rows();
        let blocked = self.blocked_table();
        // Per tap: the dense rows seen once (added without a multiply), then the others.
        let mut dense_runs: Vec<DenseRuns> = Vec::with_capacity(taps.len());
        for (runs, row) in tap_runs.iter().zip(out.chunks_exact_mut(n_classes)) {
            row.fill(0.0);
            let mut d = DenseRuns::default();
            for &(col, count) in runs {
                let r = self.rows[col as usize];
                if r.is_dense() {
                    let dense_row = r.start;
                    if count == 1 {
                        d.ones.push(dense_row);
                    } else {
                        d.weighted.push((dense_row, f64::from(count)));
                    }
                } else if r.len > 0 {
                    self.add_sparse_row(row, r, f64::from(count));
                }
            }
            dense_runs.push(d);
        }
        add_blocked(blocked, n_dense, n_classes, &dense_runs, out);
        for (tap, row) in taps.iter().zip(out.chunks_exact_mut(n_classes)) {
            let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
            row.iter_mut()
                .zip(&self.base)
                .for_each(|(o, b)| *o = b + *o * scale);
        }
    }
}

/// `out[t] += Σ w · dense row` over each tap's dense runs, class block by class block (see
/// [`HistogramModel::batch_block_blocked`]); dispatched like [`HistogramModel::accumulate_f32_rows`].
fn add_blocked(
    blocked: &[Line],
    n_dense: usize,
    n_classes: usize,
    runs: &[DenseRuns],
    out: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { add_blocked_avx512(blocked, n_dense, n_classes, runs, out) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { add_blocked_avx2(blocked, n_dense, n_classes, runs, out) };
            return;
        }
    }
    add_blocked_generic(blocked, n_dense, n_classes, runs, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn add_blocked_avx512(
    blocked: &[Line],
    n_dense: usize,
    n_classes: usize,
    runs: &[DenseRuns],
    out: &mut [f64],
) {
    add_blocked_generic(blocked, n_dense, n_classes, runs, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_blocked_avx2(
    blocked: &[Line],
    n_dense: usize,
    n_classes: usize,
    runs: &[DenseRuns],
    out: &mut [f64],
) {
    add_blocked_generic(blocked, n_dense, n_classes, runs, out);
}

#[inline(always)]
fn add_blocked_generic(
    blocked: &[Line],
    n_dense: usize,
    n_classes: usize,
    runs: &[DenseRuns],
    out: &mut [f64],
) {
    const B: usize = CLASS_BLOCK;
    if n_dense == 0 {
        return;
    }
    // Row tiles × class blocks: the table tile (`ROW_TILE` lines of one class block) stays in L1
    // while every tap of the block adds its runs that fall inside the tile. Each tap's runs are
    // sorted by dense row (dims ascending, bins ascending), so its runs of a tile are one
    // contiguous range; the per-tap cursors `ones_at` / `weighted_at` mark where the current
    // tile starts. (Taps outside class blocks, with a whole row tile in L2, measured slower.)
    let (mut ones_at, mut weighted_at) = (vec![0usize; runs.len()], vec![0usize; runs.len()]);
    let (mut ones_end, mut weighted_end) = (vec![0usize; runs.len()], vec![0usize; runs.len()]);
    for tile_start in (0..n_dense).step_by(ROW_TILE) {
        let tile_end = (tile_start + ROW_TILE).min(n_dense) as u32;
        for (t, r) in runs.iter().enumerate() {
            ones_end[t] = ones_at[t] + r.ones[ones_at[t]..].partition_point(|&x| x < tile_end);
            weighted_end[t] = weighted_at[t]
                + r.weighted[weighted_at[t]..].partition_point(|&(x, _)| x < tile_end);
        }
        for (cb, slice) in blocked.chunks_exact(n_dense).enumerate() {
            let c0 = cb * B;
            let width = B.min(n_classes - c0);
            for (t, tap_runs) in runs.iter().enumerate() {
                // four accumulators hide the add latency
                let mut acc = [[0.0f64; B]; 4];
                let ones = &tap_runs.ones[ones_at[t]..ones_end[t]];
                let mut quads = ones.chunks_exact(4);
                for q in quads.by_ref() {
                    for (a, &r) in acc.iter_mut().zip(q) {
                        let x = &slice[r as usize].0;
                        for i in 0..B {
                            a[i] += x[i];
                        }
                    }
                }
                for &r in quads.remainder() {
                    let x = &slice[r as usize].0;
                    for i in 0..B {
                        acc[0][i] += x[i];
                    }
                }
                let weighted = &tap_runs.weighted[weighted_at[t]..weighted_end[t]];
                let mut quads = weighted.chunks_exact(4);
                for q in quads.by_ref() {
                    for (a, &(r, w)) in acc.iter_mut().zip(q) {
                        let x = &slice[r as usize].0;
                        for i in 0..B {
                            a[i] += w * x[i];
                        }
                    }
                }
                for &(r, w) in quads.remainder() {
                    let x = &slice[r as usize].0;
                    for i in 0..B {
                        acc[1][i] += w * x[i];
                    }
                }
                let o = &mut out[t * n_classes + c0..t * n_classes + c0 + width];
                if let Ok(o) = <&mut [f64; B]>::try_from(&mut *o) {
                    for i in 0..B {
                        o[i] += (acc[0][i] + acc[1][i]) + (acc[2][i] + acc[3][i]);
                    }
                } else {
                    for (i, o) in o.iter_mut().enumerate() {
                        *o += (acc[0][i] + acc[1][i]) + (acc[2][i] + acc[3][i]);
                    }
                }
            }
        }
        ones_at.copy_from_slice(&ones_end);
        weighted_at.copy_from_slice(&weighted_end);
    }
}

/// Dense rows per tile of [`add_blocked`] (256 lines = 16 KiB, half an L1 data cache).
const ROW_TILE: usize = 256;

/// One tap's dense runs for [`add_blocked`]: rows with count 1, and rows with their counts.
#[derive(Default)]
struct DenseRuns {
    ones: Vec<u32>,
    weighted: Vec<(u32, f64)>,
}

/// Dense-row groups (of four rows) prefetched ahead of the one being added.
const PREFETCH_GROUPS: usize = 2;
/// Leading cache lines of a row prefetched (the hardware prefetcher continues the stream).
const PREFETCH_LINES: usize = 4;

/// Asks the CPU to bring every cache line of `values` into L2 (a hint; no effect on results).
#[inline(always)]
fn prefetch_slice(values: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T1};
        let base = values.as_ptr().cast::<i8>();
        for offset in (0..std::mem::size_of_val(values)).step_by(64) {
            // SAFETY: prefetch never faults; the address is inside `values` anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T1>(base.add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = values;
}

/// Asks the CPU to bring the first cache lines of `row` towards L1 (a hint; no effect on
/// results).
#[inline(always)]
fn prefetch_row(row: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let bytes = std::mem::size_of_val(row).min(PREFETCH_LINES * 64);
        let base = row.as_ptr().cast::<i8>();
        for offset in (0..bytes).step_by(64) {
            // SAFETY: prefetch never faults; the address is inside `row` anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(base.add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = row;
}

/// A tap's coded runs as the AVX-512 kernel reads them: per list, the byte offset of each
/// row's first line in its table and its count, padded to whole groups of four (a pad repeats
/// the list's first row with count 0). Lists 0, 1, 2: the nibble, narrow and wide columns
/// ([`ColumnCode`]); lists 3, 4, 5: byte planes 0, 1, 2 of the uncoded columns (`raw_planes`),
/// made from `uncoded` (`(column, count)`) by [`CodedRuns::finish`]. The lists are longer than
/// `len` (slack for whole-vector stores).
#[derive(Default)]
struct CodedRuns {
    at: [Vec<u32>; 6],
    weight: [Vec<u8>; 6],
    len: [usize; 6],
    uncoded: Vec<(u32, u32)>,
}

impl CodedRuns {
    /// Empties the lists, with room for `n` rows in each and 64 entries of slack.
    fn start(&mut self, n: usize) {
        self.len = [0; 6];
        self.uncoded.clear();
        for (at, weight) in self.at.iter_mut().zip(&mut self.weight) {
            if at.len() < n + 64 {
                at.resize(n + 64, 0);
                weight.resize(n + 64, 0);
            }
        }
    }

    /// Adds the uncoded runs' plane rows (`raw_first_line`: per column, the first line of its
    /// planes, each `lines` long) and pads every list to whole groups of four.
    fn finish(&mut self, raw_first_line: &[u32], lines: usize) {
        for &(col, count) in &self.uncoded {
            let first = raw_first_line[col as usize] as usize;
            let w = u8::try_from(count).expect("counts are checked to fit a byte");
            for p in 0..3 {
                let len = self.len[3 + p];
                // byte offsets in a coded table fit u32 (it is at most MAX_CODE_BYTES)
                (self.at[3 + p][len], self.weight[3 + p][len]) =
                    ((64 * (first + p * lines)) as u32, w);
                self.len[3 + p] = len + 1;
            }
        }
        for ((at, weight), len) in self.at.iter_mut().zip(&mut self.weight).zip(&mut self.len) {
            while *len % 4 != 0 {
                (at[*len], weight[*len]) = (at[0], 0);
                *len += 1;
            }
        }
    }

    /// List `v`: the rows' byte offsets and counts.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    fn rows(&self, v: usize) -> (&[u32], &[u8]) {
        (&self.at[v][..self.len[v]], &self.weight[v][..self.len[v]])
    }
}

/// Whether this CPU has the AVX-512 byte-code kernel.
fn coded_kernel_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return fixed::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The AVX-512 kernel of [`HistogramModel::evaluate_coded`]. Per 64-class line and four coded
/// rows: the rows' counts (bytes, or one nibble half of a nibble line) are interleaved
/// (unpacks: one dword per class holding its four rows' counts), each byte is mapped to one
/// byte of its fixed-point delta by an in-register lookup (`vpermb` over 64 entries, or
/// `vpermt2b` over 128, one per delta byte), and `vpdpbusd` adds `Σ_rows count · byte` into
/// i32 lanes — 64 table entries per instruction, exact.
#[cfg(target_arch = "x86_64")]
mod fixed {
    use super::{CodeLine, CodedRuns, ColumnCode, CODE_LUT};
    use std::arch::x86_64::*;

    pub(super) fn available() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vbmi")
            && std::arch::is_x86_feature_detected!("avx512vnni")
    }

    /// Whether the CPU can also sort runs while binning ([`sort_chunk`]).
    pub(super) fn sorting_available() -> bool {
        available() && std::arch::is_x86_feature_detected!("avx512vbmi2")
    }

    /// The occupied cells of one 64-cell chunk of a dim (`occupied`: bit `j` set where
    /// `cells[j] > 0`; cell `j` is column `col0 + j`), sorted into `runs` by their columns'
    /// codes (`codes`, one per column) without a branch per cell: per code, a compare mask
    /// compresses the cells' indices and counts (VBMI2), the indices become the byte offsets
    /// of the rows (`(col0 + j) · row_bytes[v]`, 16 per instruction) and both are stored whole.
    ///
    /// # Safety
    /// The CPU must have what [`sorting_available`] checks; `cells` has 64 entries; `col0` is
    /// a column of `codes`; every list of `runs` has room for 64 more entries.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vbmi2")]
    pub(super) unsafe fn sort_chunk(
        runs: &mut CodedRuns,
        codes: &[ColumnCode],
        row_bytes: &[u32; 3],
        col0: u32,
        cells: &[u8],
        occupied: u64,
    ) {
        assert!(cells.len() == 64 && (col0 as usize) < codes.len());
        const IOTA: [u8; 64] = {
            let mut iota = [0u8; 64];
            let mut i = 0;
            while i < 64 {
                iota[i] = i as u8;
                i += 1;
            }
            iota
        };
        let start = col0 as usize;
        let valid = (codes.len() - start).min(64);
        let valid_mask = if valid == 64 {
            u64::MAX
        } else {
            (1u64 << valid) - 1
        };
        let occupied = occupied & valid_mask;
        // SAFETY: 64 cells; the masked load reads only the `valid` codes from `start`
        // (ColumnCode is one byte).
        let (counts, kinds, iota) = unsafe {
            (
                _mm512_loadu_si512(cells.as_ptr().cast()),
                _mm512_maskz_loadu_epi8(valid_mask, codes.as_ptr().add(start).cast()),
                _mm512_loadu_si512(IOTA.as_ptr().cast()),
            )
        };
        let base = _mm512_set1_epi32(col0 as i32);
        // list v holds the columns of code v (Nibble, Narrow, Wide are 0, 1, 2)
        for (v, &per_row) in row_bytes.iter().enumerate() {
            let m = occupied & _mm512_cmpeq_epi8_mask(kinds, _mm512_set1_epi8(v as i8));
            if m == 0 {
                continue;
            }
            let (n, len) = (m.count_ones() as usize, runs.len[v]);
            let (at, weight) = (&mut runs.at[v], &mut runs.weight[v]);
            assert!(len + 64 <= at.len() && len + 64 <= weight.len());
            let mut index = [0u8; 64];
            let per_row = _mm512_set1_epi32(per_row as i32);
            // SAFETY: 64 bytes into `weight` and `index`, 16 dwords per step into `at`, all
            // inside (asserted just above).
            unsafe {
                _mm512_storeu_si512(
                    weight.as_mut_ptr().add(len).cast(),
                    _mm512_maskz_compress_epi8(m, counts),
                );
                _mm512_storeu_si512(
                    index.as_mut_ptr().cast(),
                    _mm512_maskz_compress_epi8(m, iota),
                );
                for b in 0..n.div_ceil(16) {
                    let j =
                        _mm512_cvtepu8_epi32(_mm_loadu_si128(index.as_ptr().add(16 * b).cast()));
                    let first = _mm512_mullo_epi32(_mm512_add_epi32(base, j), per_row);
                    _mm512_storeu_si512(at.as_mut_ptr().add(len + 16 * b).cast(), first);
                }
            }
            runs.len[v] = len + n;
        }
        let uncoded_kind = _mm512_set1_epi8(ColumnCode::Uncoded as i8);
        let mut uncoded = occupied & _mm512_cmpeq_epi8_mask(kinds, uncoded_kind);
        while uncoded != 0 {
            let j = uncoded.trailing_zeros();
            uncoded &= uncoded - 1;
            runs.uncoded.push((col0 + j, u32::from(cells[j as usize])));
        }
    }

    /// Bit `j` set where `cells[j]` is not zero (64 cells).
    ///
    /// # Safety
    /// The CPU must have AVX-512BW.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw")]
    pub(super) unsafe fn occupied(cells: &[u8]) -> u64 {
        assert!(cells.len() == 64);
        // SAFETY: 64 bytes.
        let v = unsafe { _mm512_loadu_si512(cells.as_ptr().cast()) };
        _mm512_test_epi8_mask(v, v)
    }

    /// The two 64-byte halves of each plane's lookup table.
    type Luts = ([__m512i; 3], [__m512i; 3]);

    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    fn luts(planes: &[[u8; CODE_LUT]; 3]) -> Luts {
        // SAFETY: each plane is 128 bytes.
        (
            planes.map(|p| unsafe { _mm512_loadu_si512(p.as_ptr().cast()) }),
            planes.map(|p| unsafe { _mm512_loadu_si512(p[64..].as_ptr().cast()) }),
        )
    }

    /// Each plane's first 16 entries repeated four times: a nibble looked up with the bits
    /// above it still in place (any value in bits 4–5) finds its own entry, so nibble codes
    /// need no masking.
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    fn nibble_luts(planes: &[[u8; CODE_LUT]; 3]) -> Luts {
        // SAFETY: each plane has at least 16 bytes.
        let l =
            planes.map(|p| unsafe { _mm512_broadcast_i32x4(_mm_loadu_si128(p.as_ptr().cast())) });
        (l, l)
    }

    /// Asserts that every row of every list of `runs` lies inside its table, and that the
    /// nibble table has half as many lines per row (rounded up) as the byte tables.
    fn check_runs(tables: &Tables, runs: &CodedRuns) {
        let lines = tables.lines;
        assert!(tables.nibble_lines * 2 >= lines);
        check_rows(tables.nibbles, tables.nibble_lines, runs.rows(0).0);
        check_rows(tables.bytes, lines, runs.rows(1).0);
        check_rows(tables.bytes, lines, runs.rows(2).0);
        for p in 0..3 {
            check_rows(tables.raw, lines, runs.rows(3 + p).0);
        }
    }

    /// Asserts that every row of `at` (byte offsets of first lines) starts on a line and lies
    /// inside `code` (`lines` lines each).
    fn check_rows(code: &[CodeLine], lines: usize, at: &[u32]) {
        let (last, bits) = at
            .iter()
            .fold((0, 0), |(last, bits), &a| (last.max(a), bits | a));
        assert!(bits % 64 == 0);
        assert!(at.is_empty() || last as usize / 64 + lines <= code.len());
    }

    /// Four rows' 64 bytes as 64 dwords of four bytes, one per row (`vpdpbusd` then weights
    /// each row by its byte of the weight dword): vector `q`, 128-bit lane `l`, dword `i` holds
    /// byte `16 l + 4 q + i` of every row — 8 unpacks.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw")]
    fn interleave(r: [__m512i; 4]) -> [__m512i; 4] {
        let (lo01, hi01) = (
            _mm512_unpacklo_epi8(r[0], r[1]),
            _mm512_unpackhi_epi8(r[0], r[1]),
        );
        let (lo23, hi23) = (
            _mm512_unpacklo_epi8(r[2], r[3]),
            _mm512_unpackhi_epi8(r[2], r[3]),
        );
        [
            _mm512_unpacklo_epi16(lo01, lo23),
            _mm512_unpackhi_epi16(lo01, lo23),
            _mm512_unpacklo_epi16(hi01, hi23),
            _mm512_unpackhi_epi16(hi01, hi23),
        ]
    }

    /// How [`line_sums`] reads its rows' codes.
    const NIBBLE_LOW: u8 = 0;
    const NIBBLE_HIGH: u8 = 1;
    const NARROW: u8 = 2;
    const WIDE: u8 = 3;

    /// `Σ_rows count · byte p of q(code)` of one 64-class line over the groups of four rows
    /// (`at`, `weight`): `acc[p][q]` holds classes `16 q .. 16 q + 16` of the line, in order
    /// ([`super::code_pos`]), for the first `V` vectors `q` (the others stay zero: a line
    /// whose classes end before `16 V` needs no more). `MODE`: byte rows (`NARROW`, `WIDE`:
    /// codes below 64 or 128) or the low or high nibbles of nibble line `line / 2` (with the
    /// nibble lookup tables).
    ///
    /// # Safety
    /// As [`dense_sums`]; `line` is inside the rows, which were checked by [`check_rows`].
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn line_sums<const MODE: u8, const V: usize>(
        base: *const CodeLine,
        line: usize,
        (at, weight): (&[u32], &[u8]),
        (lut_lo, lut_hi): &Luts,
    ) -> [[__m512i; 4]; 3] {
        let zero = _mm512_setzero_si512();
        let mut acc = [[zero; 4]; 3];
        let stored = match MODE {
            NIBBLE_LOW | NIBBLE_HIGH => line / 2,
            _ => line,
        };
        // SAFETY: `stored` is a line of every checked row.
        let line_base = unsafe { base.add(stored).cast::<u8>() };
        for (g, w) in at.chunks_exact(4).zip(weight.chunks_exact(4)) {
            let wv = _mm512_set1_epi32(i32::from_le_bytes([w[0], w[1], w[2], w[3]]));
            // SAFETY: every checked row has its lines inside its table.
            let r: [__m512i; 4] = std::array::from_fn(|i| unsafe {
                let row = line_base.add(g[i] as usize);
                match MODE {
                    NIBBLE_HIGH => _mm512_srli_epi16::<4>(_mm512_load_si512(row.cast())),
                    _ => _mm512_load_si512(row.cast()),
                }
            });
            let y = interleave(r);
            for ((acc_p, lo), hi) in acc.iter_mut().zip(lut_lo).zip(lut_hi) {
                for (a, &yq) in acc_p.iter_mut().zip(&y).take(V) {
                    let q = if MODE == WIDE {
                        _mm512_permutex2var_epi8(*lo, yq, *hi)
                    } else {
                        _mm512_permutexvar_epi8(yq, *lo)
                    };
                    *a = _mm512_dpbusd_epi32(*a, q, wv);
                }
            }
        }
        acc
    }

    /// `Σ_rows count · byte` of one 64-class line of byte-plane rows (no lookup: the bytes are
    /// the plane itself), laid out as one plane of [`line_sums`].
    ///
    /// # Safety
    /// As [`line_sums`].
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn raw_line_sums<const V: usize>(
        base: *const CodeLine,
        line: usize,
        (at, weight): (&[u32], &[u8]),
    ) -> [__m512i; 4] {
        let mut acc = [_mm512_setzero_si512(); 4];
        // SAFETY: `line` is a line of every checked row.
        let line_base = unsafe { base.add(line).cast::<u8>() };
        for (g, w) in at.chunks_exact(4).zip(weight.chunks_exact(4)) {
            let wv = _mm512_set1_epi32(i32::from_le_bytes([w[0], w[1], w[2], w[3]]));
            // SAFETY: every checked row has its lines inside its table.
            let r: [__m512i; 4] = std::array::from_fn(|i| unsafe {
                _mm512_load_si512(line_base.add(g[i] as usize).cast())
            });
            let y = interleave(r);
            for (a, &yq) in acc.iter_mut().zip(&y).take(V) {
                *a = _mm512_dpbusd_epi32(*a, yq, wv);
            }
        }
        acc
    }

    /// Adds byte-plane rows of plane `p` into `partial` (its four lane sums per line).
    ///
    /// # Safety
    /// As [`add_chunks`].
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn add_raw(
        base: *const CodeLine,
        (lines, n): (usize, usize),
        rows: (&[u32], &[u8]),
        p: usize,
        partial: &mut [[i32; 16]],
    ) {
        for line in 0..lines {
            // SAFETY: the rows were checked; `line < lines`.
            let acc = unsafe { raw_line_sums_of(vectors(line, lines, n), base, line, rows) };
            let sums = &mut partial[12 * line + 4 * p..12 * line + 4 * p + 4];
            for (slot, a) in sums.iter_mut().zip(&acc) {
                // SAFETY: 16 i32 to and from a 16-element array.
                unsafe {
                    let s = _mm512_loadu_si512(slot.as_ptr().cast());
                    _mm512_storeu_si512(slot.as_mut_ptr().cast(), _mm512_add_epi32(s, *a));
                }
            }
        }
    }

    /// The vectors of [`line_sums`] that line `line` of `lines` needs for `n` classes: all four
    /// but on a last line that is only partly used.
    fn vectors(line: usize, lines: usize, n: usize) -> usize {
        if line + 1 < lines {
            4
        } else {
            (n - 64 * line).div_ceil(16).clamp(1, 4)
        }
    }

    /// [`line_sums`] with its vector count (1 to 4) chosen at run time.
    ///
    /// # Safety
    /// As [`line_sums`].
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn line_sums_of<const MODE: u8>(
        vectors: usize,
        base: *const CodeLine,
        line: usize,
        rows: (&[u32], &[u8]),
        luts: &Luts,
    ) -> [[__m512i; 4]; 3] {
        // SAFETY: as the caller promises.
        unsafe {
            match vectors {
                1 => line_sums::<MODE, 1>(base, line, rows, luts),
                2 => line_sums::<MODE, 2>(base, line, rows, luts),
                3 => line_sums::<MODE, 3>(base, line, rows, luts),
                _ => line_sums::<MODE, 4>(base, line, rows, luts),
            }
        }
    }

    /// [`raw_line_sums`] with its vector count (1 to 4) chosen at run time.
    ///
    /// # Safety
    /// As [`raw_line_sums`].
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn raw_line_sums_of(
        vectors: usize,
        base: *const CodeLine,
        line: usize,
        rows: (&[u32], &[u8]),
    ) -> [__m512i; 4] {
        // SAFETY: as the caller promises.
        unsafe {
            match vectors {
                1 => raw_line_sums::<1>(base, line, rows),
                2 => raw_line_sums::<2>(base, line, rows),
                3 => raw_line_sums::<3>(base, line, rows),
                _ => raw_line_sums::<4>(base, line, rows),
            }
        }
    }

    /// The 64 class sums `Σ count · q` of one line from its per-plane lane sums (`sums[4 p + q]`:
    /// plane `p`, vector `q` of [`line_sums`], classes `16 q .. 16 q + 16` in order, as
    /// [`super::code_pos`] stores them): `plane 0 + plane 1 · 2⁸ + plane 2 · 2¹⁶` in 64-bit lanes
    /// (the sums are non-negative).
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    fn line_totals(sums: &[[i32; 16]]) -> [u64; 64] {
        assert!(sums.len() >= 12);
        let mut totals = [0u64; 64];
        for q in 0..4 {
            // SAFETY: 16 i32 per array.
            let v: [__m512i; 3] = std::array::from_fn(|p| unsafe {
                _mm512_loadu_si512(sums[4 * p + q].as_ptr().cast())
            });
            let halves = |x: __m512i| {
                [
                    _mm512_cvtepi32_epi64(_mm512_castsi512_si256(x)),
                    _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64::<1>(x)),
                ]
            };
            let planes = v.map(halves);
            for h in 0..2 {
                let t = _mm512_add_epi64(
                    planes[0][h],
                    _mm512_add_epi64(
                        _mm512_slli_epi64::<8>(planes[1][h]),
                        _mm512_slli_epi64::<16>(planes[2][h]),
                    ),
                );
                // SAFETY: 8 u64 into the 64-entry array.
                unsafe { _mm512_storeu_si512(totals[16 * q + 8 * h..].as_mut_ptr().cast(), t) };
            }
        }
        totals
    }

    /// `out = base + (total · unit) · scale` per class, eight at a time — the same operations,
    /// so the same bits, as the scalar `HistogramModel::finish_fixed` (the totals are below
    /// 2⁵³, so converting them is exact).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F/DQ; the three slices have the same length.
    #[target_feature(enable = "avx512f,avx512dq")]
    pub(super) unsafe fn finish(
        out: &mut [f64],
        total: &[u64],
        base: &[f64],
        unit: f64,
        scale: f64,
    ) {
        assert!(total.len() == out.len() && base.len() == out.len());
        let (u, s) = (_mm512_set1_pd(unit), _mm512_set1_pd(scale));
        let mut chunks = out.chunks_exact_mut(8);
        let mut done = 0;
        for o in chunks.by_ref() {
            // SAFETY: 8 entries of each slice from `done`.
            unsafe {
                let t = _mm512_cvtepu64_pd(_mm512_loadu_si512(total[done..].as_ptr().cast()));
                let b = _mm512_loadu_pd(base[done..].as_ptr());
                let x = _mm512_add_pd(b, _mm512_mul_pd(_mm512_mul_pd(t, u), s));
                _mm512_storeu_pd(o.as_mut_ptr(), x);
            }
            done += 8;
        }
        for ((o, &t), &b) in chunks
            .into_remainder()
            .iter_mut()
            .zip(&total[done..])
            .zip(&base[done..])
        {
            *o = b + (t as f64 * unit) * scale;
        }
    }

    /// The byte-coded table and its nibble-coded copy, with their lines per column, and the
    /// uncoded columns' byte planes (`lines` per plane).
    pub(super) struct Tables<'a> {
        pub(super) bytes: &'a [CodeLine],
        pub(super) lines: usize,
        pub(super) nibbles: &'a [CodeLine],
        pub(super) nibble_lines: usize,
        pub(super) raw: &'a [CodeLine],
    }

    /// Adds the rows (`at`, `weight`; all of one `MODE`: `NIBBLE_LOW` for nibble rows, `NARROW`
    /// or `WIDE`) into `partial` (12 lane sums per 64-class line).
    ///
    /// The rows are taken [`CHUNK`] at a time (they fit L2 together): line by line within a
    /// chunk (12 register accumulators per line, added to `partial` at the end of the line),
    /// while the next chunk's rows are prefetched into L2 — the rows are scattered over a table
    /// larger than L2, and this keeps many loads in flight.
    ///
    /// # Safety
    /// As [`dense_sums`]; the rows were checked against the table at `base`, whose rows have
    /// `lines` 64-class lines (in half as many nibble lines for the nibble mode).
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn add_chunks<const MODE: u8>(
        base: *const CodeLine,
        (lines, n): (usize, usize),
        (at, weight): (&[u32], &[u8]),
        luts: &Luts,
        partial: &mut [[i32; 16]],
    ) {
        let chunk_at = |start: usize| {
            let range = start.min(at.len())..(start + CHUNK).min(at.len());
            (&at[range.clone()], &weight[range])
        };
        let nibbles = MODE == NIBBLE_LOW;
        for start in (0..at.len()).step_by(CHUNK) {
            let (chunk, next) = (chunk_at(start), chunk_at(start + CHUNK));
            for line in 0..lines {
                if !nibbles || line % 2 == 0 {
                    let stored = if nibbles { line / 2 } else { line };
                    // SAFETY: prefetch never faults; the addresses are inside the table.
                    let line_base = unsafe { base.add(stored).cast::<i8>() };
                    for &a in next.0 {
                        // SAFETY: as above.
                        unsafe { _mm_prefetch::<_MM_HINT_T1>(line_base.add(a as usize)) };
                    }
                }
                // SAFETY: the rows were checked; `line < lines`.
                let v = vectors(line, lines, n);
                let acc = unsafe {
                    match (nibbles, line % 2) {
                        (true, 0) => line_sums_of::<NIBBLE_LOW>(v, base, line, chunk, luts),
                        (true, _) => line_sums_of::<NIBBLE_HIGH>(v, base, line, chunk, luts),
                        (false, _) => line_sums_of::<MODE>(v, base, line, chunk, luts),
                    }
                };
                let sums = &mut partial[12 * line..12 * (line + 1)];
                for (slot, a) in sums.iter_mut().zip(acc.iter().flatten()) {
                    // SAFETY: 16 i32 to and from a 16-element array.
                    unsafe {
                        let s = _mm512_loadu_si512(slot.as_ptr().cast());
                        _mm512_storeu_si512(slot.as_mut_ptr().cast(), _mm512_add_epi32(s, *a));
                    }
                }
            }
        }
    }

    /// `total[c] = Σ count · q(code of class c)` over every row of `runs` (nibble, narrow and
    /// wide rows, and the uncoded columns' plane rows).
    ///
    /// # Safety
    /// The CPU must have what [`available`] checks; every count must be ≤ 127 and
    /// `255 · Σ counts < 2³¹`; `total.len() ≤ 64 · lines`. Rows outside their table panic.
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    pub(super) unsafe fn dense_sums(
        tables: &Tables,
        planes: &[[u8; CODE_LUT]; 3],
        runs: &CodedRuns,
        total: &mut [u64],
        partial: &mut Vec<[i32; 16]>,
    ) {
        let (n, lines) = (total.len(), tables.lines);
        assert!(n <= 64 * lines);
        check_runs(tables, runs);
        partial.clear();
        partial.resize(12 * lines, [0; 16]);
        let (byte_luts, nibble_luts) = (luts(planes), nibble_luts(planes));
        let (bytes, nibbles) = (tables.bytes.as_ptr(), tables.nibbles.as_ptr());
        let (nibble_rows, narrow_rows, wide_rows) = (runs.rows(0), runs.rows(1), runs.rows(2));
        // SAFETY: the rows were checked against their tables just above.
        unsafe {
            let shape = (lines, n);
            add_chunks::<NIBBLE_LOW>(nibbles, shape, nibble_rows, &nibble_luts, partial);
            add_chunks::<NARROW>(bytes, shape, narrow_rows, &byte_luts, partial);
            add_chunks::<WIDE>(bytes, shape, wide_rows, &byte_luts, partial);
            for p in 0..3 {
                add_raw(tables.raw.as_ptr(), shape, runs.rows(3 + p), p, partial);
            }
        }
        for (line, sums) in partial.chunks_exact(12).enumerate() {
            let totals = line_totals(sums);
            let classes = (64 * line..n.min(64 * (line + 1))).zip(totals);
            for (class, t) in classes {
                total[class] = t;
            }
        }
    }

    /// The log-likelihoods of several taps at once, line by line (`out`: one row of
    /// `base.len()` classes per tap of `runs`; `finish`: `base`, the fixed-point unit and per
    /// tap its scale, as [`finish`] takes them), from the class sums [`dense_sums`] gives:
    /// each line of every row the taps use is read from memory once per call, not once per
    /// tap — for models with few rows per tap and many classes, whose taps' rows, all lines
    /// together, overflow L2. Each line's sums are finished as soon as they are made.
    ///
    /// # Safety
    /// As [`dense_sums`], for every tap.
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vnni")]
    pub(super) unsafe fn dense_sums_by_line(
        tables: &Tables,
        planes: &[[u8; CODE_LUT]; 3],
        runs: &[CodedRuns],
        out: &mut [f64],
        (base, unit, scales): (&[f64], f64, &[f64]),
    ) {
        let (lines, n) = (tables.lines, base.len());
        assert!(n <= 64 * lines && out.len() == runs.len() * n && scales.len() == runs.len());
        for r in runs {
            check_runs(tables, r);
        }
        let luts = (luts(planes), nibble_luts(planes));
        for line in 0..lines {
            let rows = out.chunks_exact_mut(n).zip(scales);
            for (r, (row, &scale)) in runs.iter().zip(rows) {
                let sums = &mut [[0i32; 16]; 12];
                // One dispatch per tap and line, so that each variant inlines its six row loops
                // with `V` fixed (a per-loop dispatch, as `line_sums_of` does for the tap-by-tap
                // path, was measured to leave the plane loops out of line here).
                // SAFETY: the rows were checked against their tables just above.
                unsafe {
                    match vectors(line, lines, n) {
                        1 => tap_line_sums::<1>(tables, &luts, r, line, sums),
                        2 => tap_line_sums::<2>(tables, &luts, r, line, sums),
                        3 => tap_line_sums::<3>(tables, &luts, r, line, sums),
                        _ => tap_line_sums::<4>(tables, &luts, r, line, sums),
                    }
                };
                let classes = 64 * line..n.min(64 * (line + 1));
                let totals = line_totals(sums);
                // SAFETY: the CPU has AVX-512 F/DQ; the three slices have the line's length.
                unsafe {
                    finish(
                        &mut row[classes.clone()],
                        &totals[..classes.len()],
                        &base[classes],
                        unit,
                        scale,
                    )
                };
            }
        }
    }

    /// One tap's lane sums on one line (`sums`, as [`line_totals`] reads them) from all its
    /// rows, with the first `V` vectors of each ([`line_sums`]).
    ///
    /// # Safety
    /// As [`dense_sums`]; the tap's rows were checked against `tables`; `line < tables.lines`.
    #[inline]
    #[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
    unsafe fn tap_line_sums<const V: usize>(
        tables: &Tables,
        (byte_luts, nibble_luts): &(Luts, Luts),
        r: &CodedRuns,
        line: usize,
        sums: &mut [[i32; 16]; 12],
    ) {
        let (bytes, nibbles, raw) = (
            tables.bytes.as_ptr(),
            tables.nibbles.as_ptr(),
            tables.raw.as_ptr(),
        );
        // SAFETY: as the caller promises.
        let (parts, planes_raw) = unsafe {
            let parts = [
                if line.is_multiple_of(2) {
                    line_sums::<NIBBLE_LOW, V>(nibbles, line, r.rows(0), nibble_luts)
                } else {
                    line_sums::<NIBBLE_HIGH, V>(nibbles, line, r.rows(0), nibble_luts)
                },
                line_sums::<NARROW, V>(bytes, line, r.rows(1), byte_luts),
                line_sums::<WIDE, V>(bytes, line, r.rows(2), byte_luts),
            ];
            let planes_raw = [
                raw_line_sums::<V>(raw, line, r.rows(3)),
                raw_line_sums::<V>(raw, line, r.rows(4)),
                raw_line_sums::<V>(raw, line, r.rows(5)),
            ];
            (parts, planes_raw)
        };
        for (p, slots) in sums.chunks_exact_mut(4).enumerate() {
            for (q, slot) in slots.iter_mut().enumerate() {
                let v = _mm512_add_epi32(
                    _mm512_add_epi32(parts[0][p][q], parts[1][p][q]),
                    _mm512_add_epi32(parts[2][p][q], planes_raw[p][q]),
                );
                // SAFETY: 16 i32 into a 16-element array.
                unsafe { _mm512_storeu_si512(slot.as_mut_ptr().cast(), v) };
            }
        }
    }

    /// Rows per chunk of [`add_chunks`].
    const CHUNK: usize = 64;
}

/// An empty vector with room for `len` values. A large buffer (≥ 4 MiB) is asked to be backed
/// by transparent huge pages on Linux, as numpy does for its arrays: a batch output of tens of
/// MB otherwise costs one page fault per 4 KiB when it is first written, a sizeable part of a
/// batch evaluation. Nothing is written here, so the pages are faulted in by the parallel
/// workers that fill them ([`zero_filled`]), not by a serial fill before they start.
fn output_buffer(len: usize) -> Vec<f64> {
    let v: Vec<f64> = Vec::with_capacity(len);
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 1 << 21;
        let bytes = len.saturating_mul(std::mem::size_of::<f64>());
        if bytes >= 4 << 20 {
            let p = v.as_ptr() as usize;
            let (start, end) = ((p + HUGE - 1) & !(HUGE - 1), (p + bytes) & !(HUGE - 1));
            if end > start {
                // SAFETY: the range lies inside the allocation just made; madvise only advises
                // the kernel (a failure leaves ordinary pages, so its result is not needed).
                unsafe {
                    libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE)
                };
            }
        }
    }
    v
}

/// `piece` filled with zeros, as initialised values: filled just before it is evaluated, so it
/// is in cache when the evaluation writes it.
fn zero_filled(piece: &mut [std::mem::MaybeUninit<f64>]) -> &mut [f64] {
    for x in piece.iter_mut() {
        x.write(0.0);
    }
    // SAFETY: every element was just initialised, and `MaybeUninit<f64>` has the layout of f64.
    unsafe { &mut *(piece as *mut [std::mem::MaybeUninit<f64>] as *mut [f64]) }
}

/// Whether `(row, count)` runs fit the AVX-512 kernel: counts in its signed-byte weights, and
/// the sums in its i32 lanes.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn kernel_fits(runs: &[(u32, u32)]) -> bool {
    let weight_sum: u64 = runs.iter().map(|&(_, w)| u64::from(w)).sum();
    runs.iter().all(|&(_, w)| w <= 127) && weight_sum * 255 < i32::MAX as u64
}

/// Reused per-thread buffers of the single-tap path (no allocation per tap once warm).
#[derive(Default)]
struct Scratch {
    bins: BinScratch,
    sums: SumScratch,
    /// Per tap of [`HistogramModel::evaluate_by_line`]: its sorted runs.
    by_line: Vec<CodedRuns>,
}

/// Buffers of [`HistogramModel::tap_runs`]; the cell tables are all zero between calls.
#[derive(Default)]
struct BinScratch {
    /// Per (dim, bin) cell of the current block of dims: samples of the tap in it — one byte
    /// while a tap has at most 255 samples, four bytes for longer taps.
    cells: Vec<u8>,
    wide_cells: Vec<u32>,
    /// Per value of one binning pass: its cell in the block's table.
    pass_cells: Vec<u32>,
    /// The result: `(column, count)`.
    runs: Vec<(u32, u32)>,
}

/// A per-column sample counter of [`HistogramModel::count_runs`].
trait CellCount: Copy + Default + PartialEq + From<u8> + Into<u32> + std::ops::AddAssign {
    /// Bit `j` set where `chunk[j]` is not zero (`chunk` has 64 cells).
    fn occupied(chunk: &[Self]) -> u64;
}

impl CellCount for u8 {
    /// Eight cells per word: the top bit of each byte of `((w & 0x7f…) + 0x7f…) | w` is set
    /// exactly where the byte is not zero; a multiply gathers the eight top bits.
    #[inline(always)]
    fn occupied(chunk: &[u8]) -> u64 {
        const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
        const GATHER: u64 = 0x0102_0408_1020_4080;
        chunk
            .chunks_exact(8)
            .enumerate()
            .fold(0u64, |mask, (i, word)| {
                let w = u64::from_le_bytes(word.try_into().expect("8 bytes"));
                let tops = (((w & LOW7) + LOW7) | w) & !LOW7;
                mask | (((tops >> 7).wrapping_mul(GATHER) >> 56) << (8 * i))
            })
    }
}

impl CellCount for u32 {
    #[inline(always)]
    fn occupied(chunk: &[u32]) -> u64 {
        chunk
            .iter()
            .enumerate()
            .fold(0u64, |mask, (j, &n)| mask | (u64::from(n != 0) << j))
    }
}

/// Buffers of [`HistogramModel::evaluate_fixed`] and [`HistogramModel::evaluate_coded`].
#[derive(Default)]
struct SumScratch {
    coded: CodedRuns,
    coded_list: Vec<(u32, u32)>,
    uncoded: Vec<(u32, u32)>,
    total: Vec<u64>,
    /// The kernel's per-line lane sums.
    partial: Vec<[i32; 16]>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

impl HistogramModel {
    /// The tap's distinct (dim, bin) columns (`k * n_bins + b`) with their counts, dims
    /// ascending, bins ascending within a dim, into `scratch.runs` — exactly the bins of
    /// [`HistogramModel::bin`], by the same f64 operations vectorised over a block of dims.
    /// Samples are counted in a per-cell table (no sort)
    /// whose occupied cells are read back 64 at a time and cleared (see `count_runs`).
    fn tap_runs(&self, tap: &Tap, scratch: &mut BinScratch) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
            {
                // SAFETY: the CPU supports AVX-512F/DQ (checked just above).
                unsafe { self.tap_runs_avx512(tap, scratch) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.tap_runs_avx2(tap, scratch) };
                return;
            }
        }
        self.tap_runs_generic(tap, scratch);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn tap_runs_avx512(&self, tap: &Tap, scratch: &mut BinScratch) {
        self.tap_runs_generic(tap, scratch);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn tap_runs_avx2(&self, tap: &Tap, scratch: &mut BinScratch) {
        self.tap_runs_generic(tap, scratch);
    }

    #[inline(always)]
    fn tap_runs_generic(&self, tap: &Tap, scratch: &mut BinScratch) {
        let BinScratch {
            cells,
            wide_cells,
            pass_cells,
            runs,
        } = scratch;
        let mut sink = PlainRuns(std::mem::take(runs));
        sink.0.clear();
        if tap.n_samples() <= usize::from(u8::MAX) {
            self.count_runs(tap, cells, pass_cells, &mut sink);
        } else {
            self.count_runs(tap, wide_cells, pass_cells, &mut sink);
        }
        *runs = sink.0;
    }

    /// Whether [`HistogramModel::tap_runs_sorted`] can take `tap`: a coded model on a CPU with
    /// the kernel and the sorting instructions, and counts that fit the kernel (at most 127
    /// samples, and `255 · samples · dims < 2³¹`).
    fn sorts_while_binning(&self, tap: &Tap) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            !self.dense_code.is_empty()
                && tap.n_samples() <= 127
                && 255 * (tap.n_samples() as u64) * (tap.n_dims() as u64) < i32::MAX as u64
                && fixed::sorting_available()
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = tap;
            false
        }
    }

    /// The tap's runs as [`HistogramModel::tap_runs`] finds them, sorted by their columns'
    /// codes into `coded` as they are found — the same lists as
    /// [`HistogramModel::sort_runs`] of the runs. Only when
    /// [`HistogramModel::sorts_while_binning`] holds.
    #[cfg(target_arch = "x86_64")]
    fn tap_runs_sorted(&self, tap: &Tap, scratch: &mut BinScratch, coded: &mut CodedRuns) {
        assert!(self.sorts_while_binning(tap));
        // SAFETY: the CPU has the features (checked by `sorts_while_binning`).
        unsafe { self.tap_runs_sorted_avx512(tap, scratch, coded) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vbmi2")]
    unsafe fn tap_runs_sorted_avx512(
        &self,
        tap: &Tap,
        scratch: &mut BinScratch,
        coded: &mut CodedRuns,
    ) {
        coded.start(tap.n_dims() * tap.n_samples().min(self.config.n_bins));
        let row_bytes =
            [self.nibble_lines, self.code_lines, self.code_lines].map(|l| 64 * l as u32);
        let mut sink = SortedRuns {
            runs: coded,
            codes: &self.column_code,
            row_bytes,
        };
        self.count_runs(tap, &mut scratch.cells, &mut scratch.pass_cells, &mut sink);
        coded.finish(&self.raw_first_line, self.code_lines);
    }

    /// Dims are binned a block of [`DIM_BLOCK`] at a time over all samples, so the block's
    /// cell table (`DIM_BLOCK` × bins rounded up to 64) stays in L1; a dim's occupied bins are
    /// then found 64 cells at a time (a mask of the non-zero cells) and their cells cleared.
    #[inline(always)]
    fn count_runs<C: CellCount, S: RunSink<C>>(
        &self,
        tap: &Tap,
        cells: &mut Vec<C>,
        pass_cells: &mut Vec<u32>,
        sink: &mut S,
    ) {
        let (n_d, nb) = (tap.n_dims(), self.config.n_bins);
        let stride = self.cell_stride;
        if cells.len() < DIM_BLOCK * stride {
            cells.resize(DIM_BLOCK * stride, C::default());
        }
        let top = (nb - 1) as i64;
        let nbf = nb as f64;
        // The blocks read the tap in strides of a sample row; one sequential pass of prefetches
        // brings all of it towards L2 first (a tap that just arrived is there already).
        prefetch_slice(tap.values());
        // When a whole sample row fits a block, `rows_per_pass` rows are binned per pass over
        // the plan (tiled to that length): short rows vectorise poorly one at a time.
        let rows_per_pass = if n_d <= DIM_BLOCK {
            self.rows_per_pass
        } else {
            1
        };
        for block in (0..n_d).step_by(DIM_BLOCK) {
            let width = DIM_BLOCK.min(n_d - block);
            let pass = width * rows_per_pass;
            let plan = if rows_per_pass > 1 {
                0..pass
            } else {
                block..block + width
            };
            let (all_lows, all_ranges) = (&self.bin_lo[plan.clone()], &self.bin_range[plan]);
            let all_offsets = &self.cell_offset[..pass];
            let cells = &mut cells[..width * stride];
            let values = tap.values();
            let passes = (0..values.len()).step_by(n_d * rows_per_pass).map(|start| {
                if rows_per_pass > 1 {
                    &values[start..(start + pass).min(values.len())]
                } else {
                    &values[start + block..start + block + width]
                }
            });
            for row in passes {
                let len = row.len();
                let (lows, ranges) = (&all_lows[..len], &all_ranges[..len]);
                let offsets = &all_offsets[..len];
                pass_cells.resize(len, 0);
                // Each value's cell: its dim's offset + its bin, computed exactly as the
                // definition (`Binner::bin`) does, eight values per vector divide.
                for ((((cell, &v), &lo), &range), &offset) in pass_cells
                    .iter_mut()
                    .zip(row)
                    .zip(lows)
                    .zip(ranges)
                    .zip(offsets)
                {
                    let x = (f64::from(v) - lo) / range * nbf;
                    // max gives 0 for NaN, as the definition's `x >= 0` test does
                    let xm = x.max(0.0).min(nbf);
                    // SAFETY: `xm` is finite and in [0, n_bins].
                    let i = unsafe { xm.to_int_unchecked::<i64>() };
                    *cell = offset + i.min(top) as u32;
                }
                for &cell in pass_cells.iter() {
                    cells[cell as usize] += C::from(1);
                }
            }
            for (i, dim_cells) in cells.chunks_exact_mut(stride).enumerate() {
                let col0 = (block + i) * nb;
                for (chunk_index, chunk) in dim_cells.chunks_exact_mut(64).enumerate() {
                    let occupied = sink.occupied(chunk);
                    if occupied == 0 {
                        continue;
                    }
                    sink.chunk((col0 + chunk_index * 64) as u32, chunk, occupied);
                    chunk.fill(C::default());
                }
            }
        }
    }
}

/// Where [`HistogramModel::count_runs`] puts the occupied cells of each 64-cell chunk.
trait RunSink<C: CellCount> {
    /// `chunk[j]` (set in `occupied`) counts the samples of column `col0 + j`.
    fn chunk(&mut self, col0: u32, chunk: &[C], occupied: u64);

    /// Bit `j` set where `chunk[j]` is not zero (`chunk` has 64 cells).
    #[inline(always)]
    fn occupied(&self, chunk: &[C]) -> u64 {
        C::occupied(chunk)
    }
}

/// Runs `(column, count)` in column order, into a vector owned while binning (its length
/// stays in a register while pushing).
struct PlainRuns(Vec<(u32, u32)>);

impl<C: CellCount> RunSink<C> for PlainRuns {
    #[inline(always)]
    fn chunk(&mut self, col0: u32, chunk: &[C], mut occupied: u64) {
        self.0.reserve(occupied.count_ones() as usize);
        while occupied != 0 {
            let j = occupied.trailing_zeros();
            occupied &= occupied - 1;
            self.0.push((col0 + j, chunk[j as usize].into()));
        }
    }
}

/// Runs sorted by their columns' codes while binning ([`fixed::sort_chunk`]); only made when
/// the CPU has it ([`HistogramModel::tap_runs_sorted`]).
#[cfg(target_arch = "x86_64")]
struct SortedRuns<'a> {
    runs: &'a mut CodedRuns,
    codes: &'a [ColumnCode],
    /// Bytes per row of each list's table.
    row_bytes: [u32; 3],
}

#[cfg(target_arch = "x86_64")]
impl RunSink<u8> for SortedRuns<'_> {
    #[inline(always)]
    fn chunk(&mut self, col0: u32, chunk: &[u8], occupied: u64) {
        // SAFETY: a `SortedRuns` exists only where `fixed::sorting_available()` holds, its
        // lists were started with room for every run of the tap (plus the slack), and
        // `count_runs` passes whole 64-cell chunks of real columns.
        unsafe {
            fixed::sort_chunk(
                self.runs,
                self.codes,
                &self.row_bytes,
                col0,
                chunk,
                occupied,
            )
        };
    }

    #[inline(always)]
    fn occupied(&self, chunk: &[u8]) -> u64 {
        // SAFETY: as above (the CPU has AVX-512BW).
        unsafe { fixed::occupied(chunk) }
    }
}

/// Dims binned together by [`HistogramModel::count_runs`] (their cells: 8 KiB of bytes for
/// 100 bins).
const DIM_BLOCK: usize = 64;

/// Values per binning pass when whole sample rows are binned together.
const PASS_VALUES: usize = 128;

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
        let x = (f64::from(v) - lo) / range * self.n_bins as f64;
        // floor, then clamp to [0, n_bins − 1]: for x ≥ 0 truncation is the floor (and `as`
        // saturates); without SSE4.1 `f64::floor` would be a libm call per value.
        if x >= 0.0 {
            (x as usize).min(self.n_bins - 1)
        } else {
            0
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
        // δ is stored as f32: within the documented bound (here ln(2.5/0.5) · 2⁻²⁴ + 1e-10)
        let tol = m.tolerance();
        assert!(tol < 1e-7, "{tol}");
        assert!(
            (ll[0] - want0).abs() <= tol && (ll[1] - want1).abs() <= tol,
            "{ll:?}"
        );
    }

    /// The written definition evaluated directly in f64 from the counts: mean over samples and
    /// dims of `ln((n_kc(b) + ε) / Σ_b n_kc(b))`.
    fn reference_loglik(m: &HistogramModel, tap: &Tap) -> Vec<f64> {
        (0..m.n_classes())
            .map(|c| {
                let mut sum = 0.0;
                for row in tap.values().chunks_exact(tap.n_dims()) {
                    for (k, &v) in row.iter().enumerate() {
                        let counts = m.counts(c, k);
                        let total: u32 = counts.iter().sum();
                        let n = f64::from(counts[m.bin(k, v)]);
                        sum += ((n + m.epsilon()) / f64::from(total)).ln();
                    }
                }
                sum / (tap.n_samples() * tap.n_dims()) as f64
            })
            .collect()
    }

    #[test]
    fn compact_tables_stay_within_the_documented_tolerance() {
        use crate::synthetic::{synthetic_contact_dataset, synthetic_dataset, SyntheticSpec};
        // few classes (dense rows) and many (sparse rows); contact-like and noisy data
        for (grid, contact) in [
            (
                ClassGrid::regular(0.0, 1.0, 4, 0.0, 90.0, 4).unwrap(),
                false,
            ),
            (
                ClassGrid::regular(0.0, 1.0, 12, 0.0, 20.0, 18).unwrap(),
                true,
            ),
        ] {
            let spec = |seed, noise| SyntheticSpec {
                n_samples: 12,
                n_dims: 9,
                taps_per_class: 3,
                noise,
                seed,
            };
            let make = |seed, noise| {
                if contact {
                    synthetic_contact_dataset(&grid, &spec(seed, noise)).unwrap()
                } else {
                    synthetic_dataset(&grid, &spec(seed, noise)).unwrap()
                }
            };
            let m = HistogramModel::train(&make(1, 0.2), &HistogramConfig::default()).unwrap();
            assert!(m.tolerance() < 1e-6, "{}", m.tolerance());
            let test = make(2, 0.4);
            let batch = m.log_likelihood_batch(test.taps()).unwrap();
            let mut worst: f64 = 0.0;
            for (i, tap) in test.taps().iter().enumerate() {
                let want = reference_loglik(&m, tap);
                let got = m.log_likelihood(tap).unwrap();
                for c in 0..m.n_classes() {
                    assert!((got[c] - batch[i * m.n_classes() + c]).abs() <= BATCH_TOLERANCE);
                    worst = worst.max((got[c] - want[c]).abs());
                    // numpy.allclose with its default tolerances
                    assert!((got[c] - want[c]).abs() <= 1e-8 + 1e-5 * want[c].abs());
                }
            }
            assert!(worst <= m.tolerance(), "{worst} > {}", m.tolerance());
            assert!(worst > 0.0, "f32 tables should differ from f64 somewhere");
        }
    }

    /// A model trained on synthetic taps over `n_classes` locations and a test set of one tap
    /// per class (`n_samples × n_dims` taps, `noise` wide, `n_bins` bins, ε).
    fn synthetic_model(
        n_classes: usize,
        (n_samples, n_dims, noise): (usize, usize, f64),
        (n_bins, epsilon): (usize, f64),
        taps_per_class: usize,
    ) -> (HistogramModel, Dataset) {
        use crate::synthetic::{synthetic_dataset, SyntheticSpec};
        let grid = ClassGrid::locations_only((0..n_classes).map(|c| c as f64).collect()).unwrap();
        let spec = |seed, taps_per_class| SyntheticSpec {
            n_samples,
            n_dims,
            taps_per_class,
            noise,
            seed,
        };
        let cfg = HistogramConfig { n_bins, epsilon };
        let train = synthetic_dataset(&grid, &spec(1, taps_per_class)).unwrap();
        let m = HistogramModel::train(&train, &cfg).unwrap();
        (m, synthetic_dataset(&grid, &spec(2, 1)).unwrap())
    }

    #[test]
    fn batch_tiles_padding_and_blocks_agree_with_single_taps() {
        // 599 classes (a padded last class block), 40 dims × 20 bins with wide noise: several row
        // tiles of dense rows plus sparse rows; 599 taps: three tap blocks
        let (m, test) = synthetic_model(599, (8, 40, 0.6), (20, 0.01), 4);
        assert!(m.n_dense_rows() > 2 * ROW_TILE, "{}", m.n_dense_rows());
        assert!(!m.sparse_class.is_empty());
        assert!(!m.dense_code.is_empty());
        let auto = m.log_likelihood_batch(test.taps()).unwrap();
        let batch = m.batch(test.taps(), BatchKernel::Blocked).unwrap();
        let matmul = m.log_likelihood_batch_matmul(test.taps()).unwrap();
        // every output entry is written (the output starts uninitialised), by every kernel
        for out in [&auto, &batch, &matmul] {
            assert_eq!(out.len(), test.len() * m.n_classes());
            assert!(out.iter().all(|v| v.is_finite()));
        }
        for kernel in [BatchKernel::Auto, BatchKernel::Blocked, BatchKernel::Matmul] {
            assert!(m.batch(&[], kernel).unwrap().is_empty());
        }
        for (i, tap) in test.taps().iter().enumerate().step_by(7) {
            let single = m.log_likelihood(tap).unwrap();
            let want = reference_loglik(&m, tap);
            assert_eq!(single, auto[i * m.n_classes()..(i + 1) * m.n_classes()]);
            for c in 0..m.n_classes() {
                let (b, p) = (batch[i * m.n_classes() + c], matmul[i * m.n_classes() + c]);
                assert!(
                    (single[c] - b).abs() <= BATCH_TOLERANCE,
                    "{} vs {b}",
                    single[c]
                );
                assert!(
                    (single[c] - p).abs() <= BATCH_TOLERANCE,
                    "{} vs {p}",
                    single[c]
                );
                assert!((single[c] - want[c]).abs() <= m.tolerance());
            }
        }
    }

    #[test]
    fn fixed_point_dense_kernel_is_exact_and_matches_the_scalar_sums() {
        // 150 classes: two full 64-class lines and a padded one (three nibble lines, two of
        // them half full); 80 training samples per class and dim in 16 bins: counts below
        // and above 16
        let (m, test) = synthetic_model(150, (20, 30, 0.5), (16, 0.01), 4);
        assert!(!m.dense_code.is_empty() && m.n_dense_rows() > 8);
        assert_eq!(m.n_uncoded_columns(), 0);
        let used = check_coded_rows_and_sums(&m, &test);
        assert!(
            used[0] > 0 && used[1] > 0,
            "nibble and narrow runs: {used:?}"
        );
    }

    #[test]
    fn partly_used_last_lines_need_only_their_first_vectors() {
        // the last 64-class line holding 64, 48, 36, 20 and 1 classes: the kernel adds 4, 3, 3,
        // 2 and 1 of its vectors there, and still equals the scalar sums
        for n_classes in [128, 112, 100, 84, 65] {
            let (m, test) = synthetic_model(n_classes, (20, 30, 0.5), (16, 0.01), 2);
            assert!(!m.dense_code.is_empty());
            let used = check_coded_rows_and_sums(&m, &test);
            assert!(used[0] + used[1] > 0, "{n_classes} classes: {used:?}");
        }
    }

    /// The stored deltas of every coded column (dense and sparse rows alike) are exactly
    /// `q · 2^−s` of its codes, within the tolerance of the definition; the kernel's integer
    /// sums equal the scalar loop's and the f64 sums of the stored deltas; the nibble table
    /// holds the same counts; the runs are sorted by code the same way while binning as after.
    ///
    /// Returns how many runs of the checked taps were nibble, narrow, wide and uncoded.
    fn check_coded_rows_and_sums(m: &HistogramModel, test: &Dataset) -> [usize; 4] {
        let n_classes = m.n_classes();
        let eps = m.epsilon();
        let stored = |col: usize| {
            let mut row = vec![0.0; n_classes];
            m.add_row(&mut row, col, 1.0);
            row
        };
        for col in 0..m.rows.len() {
            if m.is_uncoded_column(col as u32) {
                continue;
            }
            for (c, v) in stored(col).into_iter().enumerate() {
                let n = m.dense_code[col * m.code_lines + c / 64].0[code_pos(c % 64)];
                assert_eq!(v, f64::from(m.code_q[usize::from(n)]) * m.fixed_unit);
                let exact = if n > 0 {
                    (f64::from(n) + eps).ln() - eps.ln()
                } else {
                    0.0
                };
                assert!((v - exact).abs() <= m.tolerance());
            }
        }
        for col in 0..m.rows.len() {
            if m.column_code[col] == ColumnCode::Uncoded {
                // its byte planes hold the fixed-point deltas of its f32 row
                let first = m.raw_first_line[col] as usize;
                for (c, v) in stored(col).into_iter().enumerate() {
                    let q: u32 = (0..3)
                        .map(|p| {
                            let line = first + p * m.code_lines + c / 64;
                            let byte = m.raw_planes[line].0[code_pos(c % 64)];
                            u32::from(byte) << (8 * p)
                        })
                        .sum();
                    assert_eq!(f64::from(q) * m.fixed_unit, v);
                }
            }
            if m.column_code[col] == ColumnCode::Nibble {
                for c in 0..n_classes {
                    let at = code_pos(c % 64);
                    let byte = m.nibble_code[col * m.nibble_lines + c / 128].0[at];
                    let nibble = (byte >> (4 * ((c / 64) % 2))) & 15;
                    assert_eq!(nibble, m.dense_code[col * m.code_lines + c / 64].0[at]);
                }
            }
        }
        let mut scratch = BinScratch::default();
        let (mut sorted, mut while_binning) = (CodedRuns::default(), CodedRuns::default());
        let mut partial = Vec::new();
        let mut used = [0usize; 4];
        for tap in test.taps().iter().step_by(11) {
            m.tap_runs(tap, &mut scratch);
            let runs = &scratch.runs.clone();
            let coded: Vec<(u32, u32)> = runs
                .iter()
                .filter(|&&(col, _)| !m.is_uncoded_column(col))
                .copied()
                .collect();
            let uncoded: Vec<(u32, u32)> = runs
                .iter()
                .filter(|&&(col, _)| m.is_uncoded_column(col))
                .copied()
                .collect();
            if runs.iter().any(|&(_, w)| w > 127) {
                continue;
            }
            m.sort_runs(runs, &mut sorted);
            assert_eq!(sorted.uncoded, uncoded);
            used[3] += uncoded.len();
            // each list holds its code's runs in run order, then pads of count 0
            for (v, code) in [ColumnCode::Nibble, ColumnCode::Narrow, ColumnCode::Wide]
                .into_iter()
                .enumerate()
            {
                let lines = if v == 0 { m.nibble_lines } else { m.code_lines };
                let want: Vec<(u32, u8)> = runs
                    .iter()
                    .filter(|&&(col, _)| m.column_code[col as usize] == code)
                    .map(|&(col, w)| ((64 * col as usize * lines) as u32, w as u8))
                    .collect();
                let (at, weight) = sorted.rows(v);
                assert_eq!(at.len(), want.len().div_ceil(4) * 4);
                let got: Vec<(u32, u8)> = at.iter().copied().zip(weight.iter().copied()).collect();
                assert_eq!(&got[..want.len()], &want[..]);
                assert!(got[want.len()..]
                    .iter()
                    .all(|&(a, w)| a == got[0].0 && w == 0));
                used[v] += want.len();
            }
            #[cfg(target_arch = "x86_64")]
            if m.sorts_while_binning(tap) {
                m.tap_runs_sorted(tap, &mut scratch, &mut while_binning);
                for v in 0..3 {
                    assert_eq!(while_binning.rows(v), sorted.rows(v));
                }
                assert_eq!(while_binning.uncoded, sorted.uncoded);
            }
            let mut scalar = vec![0u64; n_classes];
            m.dense_sums_generic(&coded, &mut scalar);
            let mut f64_sum = vec![0.0; n_classes];
            for &(col, w) in &coded {
                m.add_row(&mut f64_sum, col as usize, f64::from(w));
            }
            // the kernel adds the uncoded columns too: their stored deltas are whole units
            let mut with_uncoded = scalar.clone();
            for &(col, w) in &uncoded {
                for (t, v) in with_uncoded.iter_mut().zip(stored(col as usize)) {
                    *t += u64::from(w) * (v / m.fixed_unit) as u64;
                }
            }
            for (&t, &f) in scalar.iter().zip(&f64_sum) {
                assert!((t as f64 * m.fixed_unit - f).abs() <= 1e-9 * f.abs().max(1.0));
            }
            #[cfg(target_arch = "x86_64")]
            if fixed::available() {
                let tables = m.code_tables();
                let mut fast = vec![0u64; n_classes];
                // SAFETY: the CPU has the kernel; the counts are at most 127 (checked above)
                // and their sum is the tap's sample count, far below 2³¹ / 255.
                unsafe {
                    fixed::dense_sums(&tables, &m.code_planes, &sorted, &mut fast, &mut partial)
                };
                assert_eq!(fast, with_uncoded);
            }
            // the kernel path (uncoded columns through their planes) and the scalar path
            // (uncoded columns from f32 rows, summed in f64) agree bit for bit
            let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
            let mut via_kernel = vec![0.0; n_classes];
            m.evaluate_fixed(&mut via_kernel, runs, &mut SumScratch::default(), scale);
            let mut via_f32 = vec![0.0; n_classes];
            m.accumulate_f32_rows(&mut via_f32, &uncoded);
            m.finish_fixed(&mut via_f32, &scalar, !uncoded.is_empty(), scale);
            assert_eq!(via_kernel, via_f32);
        }
        // several taps line by line: the same bits as one by one
        let taps: Vec<Tap> = test
            .taps()
            .iter()
            .step_by(7)
            .take(LINE_TAPS + 3)
            .cloned()
            .collect();
        let mut by_line = vec![0.0; taps.len() * n_classes];
        for (rows, chunk) in by_line
            .chunks_mut(LINE_TAPS * n_classes)
            .zip(taps.chunks(LINE_TAPS))
        {
            m.evaluate_by_line(chunk, rows);
        }
        for (tap, row) in taps.iter().zip(by_line.chunks_exact(n_classes)) {
            assert_eq!(m.log_likelihood(tap).unwrap(), row);
        }
        used
    }

    /// Counts from 64 to 127 are coded with the two-register lookup; a column with a larger
    /// count is added from its byte planes (kernel) or its f32 row (scalar path, taken here by
    /// the taps' counts above 127), with the same result as the definition.
    #[test]
    fn wide_codes_and_uncoded_columns_match_the_definition() {
        // 150 samples per tap and narrow noise: training counts above 127 in some bins
        let (m, test) = synthetic_model(130, (150, 6, 0.05), (12, 1e-9), 1);
        let max_coded = m
            .dense_code
            .iter()
            .flat_map(|l| l.0.iter())
            .copied()
            .max()
            .unwrap();
        assert!(
            max_coded >= 64 && m.column_code.contains(&ColumnCode::Wide),
            "{max_coded}"
        );
        assert!(m.n_uncoded_columns() > 0 && !m.dense_code.is_empty());
        let used = check_coded_rows_and_sums(&m, &test);
        assert!(
            used[2] > 0 && used[3] > 0,
            "wide and uncoded runs: {used:?}"
        );
        // the taps have 150 samples: weights above 127 take the scalar path, same integers
        for tap in test.taps().iter().step_by(17) {
            let got = m.log_likelihood(tap).unwrap();
            let want = reference_loglik(&m, tap);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= m.tolerance(), "{g} vs {w}");
            }
        }
    }

    /// Values on and next to every bin edge (and far outside the range): the fast binning
    /// of `tap_runs` gives exactly the bins of the definition.
    #[test]
    fn fast_binning_is_exact_at_bin_edges() {
        let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
        let (lo, hi) = ([-0.37f32, 0.1, 3.0, -1e-3], [2.71f32, 0.3, 3.0, 7e4]);
        let train = Dataset::new(
            grid,
            vec![
                Tap::new(1, 4, lo.to_vec()).unwrap(),
                Tap::new(1, 4, hi.to_vec()).unwrap(),
            ],
            vec![0, 1],
            vec![0, 0],
            DatasetMetadata::default(),
        )
        .unwrap();
        for n_bins in [7, 100, 1000] {
            let config = HistogramConfig {
                n_bins,
                ..HistogramConfig::default()
            };
            let m = HistogramModel::train(&train, &config).unwrap();
            let mut values = Vec::new();
            for e in 0..=n_bins + 1 {
                let row: Vec<f32> = (0..4)
                    .map(|k| {
                        let (l, h) = (f64::from(lo[k]), f64::from(hi[k]));
                        (l + (h - l) * e as f64 / n_bins as f64) as f32
                    })
                    .collect();
                for step in [-2i32, -1, 0, 1, 2] {
                    for &v in &row {
                        let bits = v.to_bits() as i32;
                        let moved = if v >= 0.0 { bits + step } else { bits - step };
                        values.push(f32::from_bits(moved as u32));
                    }
                }
            }
            values.extend([f32::MAX, f32::MIN, -1e30, 1e30]);
            values.extend([0.0, -0.0, f32::MIN_POSITIVE, -f32::MIN_POSITIVE]);
            // taps of at most 200 samples (longer taps count in the four-byte cell table)
            for chunk in values.chunks(4 * 200) {
                let tap = Tap::new(chunk.len() / 4, 4, chunk.to_vec()).unwrap();
                let mut want = std::collections::BTreeMap::new();
                for row in tap.values().chunks_exact(4) {
                    for (k, &v) in row.iter().enumerate() {
                        *want
                            .entry((k * n_bins + m.bin(k, v)) as u32)
                            .or_insert(0u32) += 1;
                    }
                }
                let mut scratch = BinScratch::default();
                m.tap_runs(&tap, &mut scratch);
                assert_eq!(scratch.runs, want.into_iter().collect::<Vec<_>>());
                // the portable build of the same code (what CPUs without AVX2 run) agrees
                let dispatched = scratch.runs.clone();
                m.tap_runs_generic(&tap, &mut scratch);
                assert_eq!(scratch.runs, dispatched);
            }
            // a long tap (the four-byte cell table) counts every sample
            let long = Tap::new(values.len() / 4, 4, values.clone()).unwrap();
            let mut scratch = BinScratch::default();
            m.tap_runs(&long, &mut scratch);
            let total: u32 = scratch.runs.iter().map(|&(_, n)| n).sum();
            assert_eq!(total as usize, values.len());
        }
        // Ranges and values (found by search) where a multiply by `n_bins / range` would round
        // across the edge: x is 57.99999999999999 by the definition and 58 by the multiply.
        let lo = [-4.475_570_7f32, -4.882_157, 3.881_877, -4.6722];
        let hi = [-0.345_266_82f32, 1.094_761_5, 5.384_190_6, 2.999_120_2];
        let v = [-2.079_994_4f32, 0.616_608, 4.032_108_3, -0.222_834_35];
        let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
        let train = Dataset::new(
            grid,
            vec![
                Tap::new(1, 4, lo.to_vec()).unwrap(),
                Tap::new(1, 4, hi.to_vec()).unwrap(),
            ],
            vec![0, 1],
            vec![0, 0],
            DatasetMetadata::default(),
        )
        .unwrap();
        let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
        let mut scratch = BinScratch::default();
        m.tap_runs(&Tap::new(1, 4, v.to_vec()).unwrap(), &mut scratch);
        let want: Vec<(u32, u32)> = (0..4)
            .map(|k| ((k * 100 + m.bin(k, v[k])) as u32, 1))
            .collect();
        assert_eq!(scratch.runs, want);
        assert_eq!(want[0].0, 57);
    }

    #[test]
    fn tap_runs_count_the_defined_bins() {
        // dim 1 is constant in training (bin 0 always); test values reach outside the range
        let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
        let train = Dataset::new(
            grid,
            vec![
                Tap::new(2, 3, vec![0.0, 5.0, -1.0, 1.0, 5.0, 1.0]).unwrap(),
                Tap::new(2, 3, vec![0.3, 5.0, 0.0, 0.7, 5.0, 0.5]).unwrap(),
            ],
            vec![0, 1],
            vec![0, 0],
            DatasetMetadata::default(),
        )
        .unwrap();
        let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
        let values: Vec<f32> = (0..40 * 3).map(|i| (i as f32 * 0.37).sin() * 1.6).collect();
        let tap = Tap::new(40, 3, values).unwrap();
        // the four-byte cell table of long taps, forced on a short one
        let mut sink = PlainRuns(Vec::new());
        m.count_runs::<u32, _>(&tap, &mut Vec::new(), &mut Vec::new(), &mut sink);
        let runs = sink.0;
        let mut want = std::collections::BTreeMap::new();
        for row in tap.values().chunks_exact(3) {
            for (k, &v) in row.iter().enumerate() {
                *want
                    .entry((k * m.n_bins() + m.bin(k, v)) as u32)
                    .or_insert(0u32) += 1;
            }
        }
        let want: Vec<_> = want.into_iter().collect();
        assert_eq!(runs, want);
        let mut scratch = BinScratch::default();
        m.tap_runs(&tap, &mut scratch);
        assert_eq!(scratch.runs, want);
        assert!(runs.iter().any(|&(c, _)| c == 0) && runs.iter().any(|&(c, _)| c == 99));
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
