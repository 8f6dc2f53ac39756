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
//! Evaluation bins a block of 64 dims at a time by a vectorised multiply,
//! `(v − min_k) · (n_bins / range_k)`, which differs from the definition's
//! `(v − min_k) / range_k · n_bins` by at most four roundings; a pass with a value that close to
//! an interior bin edge is binned again by the definition's own f64 operations, so the bins
//! are exactly the defined ones (tested, including values where the multiply rounds across an
//! edge). Samples are counted per block of dims in a per-thread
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
//! (AVX-512 VBMI + VNNI, 64 entries per instruction; AVX2 `vpshufb` + `vpmaddubsw` for the
//! nibble-coded columns; a scalar loop gives the same integers), so results are identical on
//! every CPU and at every SIMD level. With AVX-512 VBMI2 the tap's runs are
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
//!
//! The model is its definition (grid, binning, counts, `base`, the file format of `file`)
//! plus an evaluation *plan* (`plan`): every table above, built from the counts for one SIMD
//! level of `arch` (AVX-512, AVX2, portable, scalar; chosen once per process, see
//! [`crate::simd`]). A model file holds only the definition; [`HistogramModel::with_level`]
//! rebuilds the plan for another level, and every level returns the same bits.

use serde::{Deserialize, Serialize};

use crate::{ClassGrid, Dataset, PerceptionError, Tap, TapView};

pub(crate) mod arch;
mod batch;
mod binning;
mod evaluate;
mod file;
mod plan;
#[cfg(test)]
mod tests;

use arch::{Kernel, Level};
use binning::Binner;
use evaluate::SCRATCH;
use plan::{Definition, Plan};

/// Bytes per table entry a model can need at most while it is built: the u32 count, an f32
/// delta, a byte code and half a nibble code (all columns coded and dense).
const MAX_BYTES_PER_ENTRY: u64 = 4 + 4 + 1 + 1;

/// Refuses a model whose tables could need more memory than the machine has available (an
/// allocation failure would abort the process instead of reporting the cause).
fn check_memory(entries: u64, available: Option<u64>) -> Result<(), PerceptionError> {
    let need = entries.saturating_mul(MAX_BYTES_PER_ENTRY);
    match available {
        Some(available) if need > available => {
            let gb = |b: u64| b as f64 / 1e9;
            Err(PerceptionError::InvalidArgument(format!(
                "a model of {entries} table entries (classes × dims × bins) can need {:.1} GB \
                 while it is built, and this machine has {:.1} GB available; use fewer bins",
                gb(need),
                gb(available)
            )))
        }
        _ => Ok(()),
    }
}

/// `MemAvailable` of `/proc/meminfo` in bytes (Linux); `None` where it cannot be read.
pub(crate) fn available_memory_bytes() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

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
/// values are the indices of the kernel's row lists ([`CodedRuns`](evaluate::CodedRuns)), which `fixed::sort_chunk`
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
    /// The largest delta (of the f64 definition).
    max_delta: f64,
    /// How this model is evaluated at its level: the tables the level's kernels read, all
    /// built from `counts` (see [`plan::Plan`]).
    plan: Plan,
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
        check_memory(entries as u64, available_memory_bytes())?;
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
        Self::from_parts(
            grid,
            *config,
            n_dims,
            n_samples,
            mins,
            maxs,
            taps_per_class,
            counts,
        )
    }

    /// The model of these training counts, evaluated at the process's level
    /// ([`crate::simd::current`]).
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
    ) -> Result<Self, PerceptionError> {
        let kernel = arch::current()?.kernel()?;
        let ln_eps = config.epsilon.ln();
        let base = taps_per_class
            .iter()
            .map(|&t| ln_eps - (f64::from(t) * n_samples as f64).ln())
            .collect();
        let delta = |n: u32| (f64::from(n) + config.epsilon).ln() - ln_eps;
        // δ increases with the count, so the largest delta is that of the largest count.
        let max_delta = delta(counts.iter().copied().max().unwrap_or(0));
        let plan = Plan::build(
            &Definition {
                n_classes: grid.n_classes(),
                n_bins: config.n_bins,
                epsilon: config.epsilon,
                n_dims,
                mins: &mins,
                maxs: &maxs,
                counts: &counts,
                max_delta,
            },
            kernel,
        );
        Ok(Self {
            grid,
            config,
            n_dims,
            n_samples,
            mins,
            maxs,
            taps_per_class,
            counts,
            base,
            max_delta,
            plan,
        })
    }

    /// The definition's parts a [`Plan`] is built from.
    fn definition(&self) -> Definition<'_> {
        Definition {
            n_classes: self.grid.n_classes(),
            n_bins: self.config.n_bins,
            epsilon: self.config.epsilon,
            n_dims: self.n_dims,
            mins: &self.mins,
            maxs: &self.maxs,
            counts: &self.counts,
            max_delta: self.max_delta,
        }
    }

    /// The level this model is evaluated at.
    pub fn level(&self) -> Level {
        self.plan.kernel.level()
    }

    /// This model evaluated at `level` (the same numbers, bit for bit, at every level; the
    /// evaluation tables are rebuilt for it). Errors: a level this CPU lacks (named).
    pub fn with_level(mut self, level: Level) -> Result<Self, PerceptionError> {
        let kernel = level.kernel()?;
        if kernel.level() != self.level() {
            self.plan = Plan::build(&self.definition(), kernel);
        }
        Ok(self)
    }

    /// The coded tables as the AVX-512 kernel reads them.
    #[cfg(target_arch = "x86_64")]
    fn code_tables(&self) -> arch::avx512::Tables<'_> {
        arch::avx512::Tables {
            bytes: &self.plan.dense_code,
            lines: self.plan.code_lines,
            nibbles: &self.plan.nibble_code,
            nibble_lines: self.plan.nibble_lines,
            raw: &self.plan.raw_planes,
        }
    }

    /// Whether column `col` of a byte-coded model is [`ColumnCode::Uncoded`].
    #[inline(always)]
    fn is_uncoded_column(&self, col: u32) -> bool {
        self.plan.column_code[col as usize] == ColumnCode::Uncoded
    }

    #[cfg(test)]
    fn n_uncoded_columns(&self) -> usize {
        self.plan
            .column_code
            .iter()
            .filter(|&&c| c == ColumnCode::Uncoded)
            .count()
    }

    fn n_dense_rows(&self) -> usize {
        self.plan.dense.len() / self.grid.n_classes()
    }

    fn blocked_table(&self) -> &[Line] {
        self.plan.blocked.get_or_init(|| {
            let (n_classes, n_dense) = (self.grid.n_classes(), self.n_dense_rows());
            let n_blocks = n_classes.div_ceil(CLASS_BLOCK);
            let mut t = vec![Line([0.0; CLASS_BLOCK]); n_blocks * n_dense];
            for (r, row) in self.plan.dense.chunks_exact(n_classes).enumerate() {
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
        let row = self.plan.rows[col];
        if row.is_dense() {
            let start = row.start as usize * out.len();
            let vals = &self.plan.dense[start..start + out.len()];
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

    fn check_tap(&self, tap: TapView<'_>) -> Result<(), PerceptionError> {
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
        self.log_likelihood_view(tap.view())
    }

    /// As [`HistogramModel::log_likelihood`], of a tap borrowed from elsewhere.
    pub fn log_likelihood_view(&self, tap: TapView<'_>) -> Result<Vec<f64>, PerceptionError> {
        let mut out = vec![0.0; self.grid.n_classes()];
        self.log_likelihood_view_into(tap, &mut out)?;
        Ok(out)
    }

    /// As [`HistogramModel::log_likelihood`], into `out` (length `n_classes`).
    pub fn log_likelihood_into(&self, tap: &Tap, out: &mut [f64]) -> Result<(), PerceptionError> {
        self.log_likelihood_view_into(tap.view(), out)
    }

    /// As [`HistogramModel::log_likelihood_view`], into `out` (length `n_classes`).
    pub fn log_likelihood_view_into(
        &self,
        tap: TapView<'_>,
        out: &mut [f64],
    ) -> Result<(), PerceptionError> {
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

    /// [`HistogramModel::log_likelihood_into`] after its checks, at the plan's level.
    fn evaluate_into(&self, tap: TapView<'_>, out: &mut [f64]) {
        let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
        SCRATCH.with(|scratch| {
            let mut scratch = scratch.borrow_mut();
            let scratch = &mut *scratch;
            #[cfg(target_arch = "x86_64")]
            if let Kernel::Avx512(t) = self.plan.kernel {
                if self.sorts_while_binning(tap) {
                    let mut coded = std::mem::take(&mut scratch.sums.coded);
                    self.tap_runs_sorted(tap, &mut scratch.bins, &mut coded);
                    self.evaluate_coded(t, out, &coded, &mut scratch.sums, scale);
                    scratch.sums.coded = coded;
                    return;
                }
            }
            if self.uses_planes() {
                let sums = &mut scratch.sums;
                sums.paired
                    .resize_with(sums.paired.len().max(1), Default::default);
                if self.tap_pairs(tap, &mut scratch.bins, &mut sums.paired[0]) {
                    // SAFETY: `MaybeUninit<f64>` has the layout of f64, and the evaluation
                    // only writes initialised values, so `out` stays initialised.
                    let slots =
                        unsafe { &mut *(out as *mut [f64] as *mut [std::mem::MaybeUninit<f64>]) };
                    self.evaluate_planes(&sums.paired[..1], &[scale], slots, &mut sums.wide);
                    return;
                }
            }
            self.tap_runs(tap, &mut scratch.bins);
            let runs = std::mem::take(&mut scratch.bins.runs);
            match self.plan.kernel {
                Kernel::Portable if !self.plan.dense_q.is_empty() => {
                    self.evaluate_q(out, &runs, &mut scratch.sums, scale)
                }
                _ if self.plan.dense_code.is_empty() => self.evaluate_f32(out, &runs, scale),
                Kernel::Portable => self.evaluate_f32(out, &runs, scale),
                _ => self.evaluate_fixed(out, &runs, &mut scratch.sums, scale),
            }
            scratch.bins.runs = runs;
        });
    }

    /// The log-likelihoods of a tap's runs from the f32 rows alone (summed in f64: exactly
    /// the integer sums times the fixed-point unit, so the same bits as the integer paths).
    fn evaluate_f32(&self, out: &mut [f64], runs: &[(u32, u32)], scale: f64) {
        out.fill(0.0);
        self.accumulate_f32_rows(out, runs);
        out.iter_mut()
            .zip(&self.base)
            .for_each(|(o, b)| *o = b + *o * scale);
    }
}
