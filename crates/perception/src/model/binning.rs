//! Binning a tap exactly as the definition does, and counting its samples per (dim, bin)
//! column into runs — plain, or sorted by how the columns are coded while binning.

use super::arch::portable::PlaneTable;
#[cfg(target_arch = "x86_64")]
use super::arch::{avx512::Avx512Sort, Kernel};
#[cfg(target_arch = "x86_64")]
use super::evaluate::CodedRuns;
use super::evaluate::{prefetch_slice, TapPairs};
#[cfg(target_arch = "x86_64")]
use super::ColumnCode;
use super::HistogramModel;
use crate::TapView;

/// Buffers of [`HistogramModel::tap_runs`]; the cell tables are all zero between calls.
#[derive(Default)]
pub(super) struct BinScratch {
    /// Per (dim, bin) cell of the current block of dims: samples of the tap in it — one byte
    /// while a tap has at most 255 samples, four bytes for longer taps.
    pub(super) cells: Vec<u8>,
    pub(super) wide_cells: Vec<u32>,
    /// Per value of one binning pass: its cell in the block's table.
    pub(super) pass_cells: Vec<u32>,
    /// The result: `(column, count)`.
    pub(super) runs: Vec<(u32, u32)>,
}

/// A per-column sample counter of [`HistogramModel::count_runs`].
pub(super) trait CellCount:
    Copy + Default + PartialEq + From<u8> + Into<u32> + std::ops::AddAssign
{
    /// Bit `j` set where `chunk[j]` is not zero (`chunk` has 64 cells).
    fn occupied(chunk: &[Self]) -> u64;

    /// The cells as bytes, for one-byte cells.
    fn as_bytes(chunk: &[Self]) -> Option<&[u8]>;
}

impl CellCount for u8 {
    #[inline(always)]
    fn as_bytes(chunk: &[u8]) -> Option<&[u8]> {
        Some(chunk)
    }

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
    fn as_bytes(_: &[u32]) -> Option<&[u8]> {
        None
    }

    #[inline(always)]
    fn occupied(chunk: &[u32]) -> u64 {
        chunk
            .iter()
            .enumerate()
            .fold(0u64, |mask, (j, &n)| mask | (u64::from(n != 0) << j))
    }
}

impl HistogramModel {
    /// The tap's distinct (dim, bin) columns (`k * n_bins + b`) with their counts, dims
    /// ascending, bins ascending within a dim, into `scratch.runs` — exactly the bins of
    /// [`HistogramModel::bin`], by the same f64 operations vectorised over a block of dims.
    /// Samples are counted in a per-cell table (no sort)
    /// whose occupied cells are read back 64 at a time and cleared (see `count_runs`).
    pub(super) fn tap_runs(&self, tap: TapView<'_>, scratch: &mut BinScratch) {
        self.plan.kernel.vectorize(
            #[inline(always)]
            || self.tap_runs_generic(tap, scratch),
        );
    }

    #[inline(always)]
    pub(super) fn tap_runs_generic(&self, tap: TapView<'_>, scratch: &mut BinScratch) {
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
    pub(super) fn sorts_while_binning(&self, tap: TapView<'_>) -> bool {
        self.sorter(tap).is_some()
    }

    /// The sorting witness, when [`HistogramModel::sorts_while_binning`] holds.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn sorter(&self, tap: TapView<'_>) -> Option<Avx512Sort> {
        let Kernel::Avx512(t) = self.plan.kernel else {
            return None;
        };
        let fits = !self.plan.dense_code.is_empty()
            && tap.n_samples() <= 127
            && 255 * (tap.n_samples() as u64) * (tap.n_dims() as u64) < i32::MAX as u64;
        fits.then(|| t.sorter()).flatten()
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn sorter(&self, _tap: TapView<'_>) -> Option<std::convert::Infallible> {
        None
    }

    /// The tap's runs as [`HistogramModel::tap_runs`] finds them, sorted by their columns'
    /// codes into `coded` as they are found — the same lists as
    /// [`HistogramModel::sort_runs`] of the runs. Only when
    /// [`HistogramModel::sorts_while_binning`] holds.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn tap_runs_sorted(
        &self,
        tap: TapView<'_>,
        scratch: &mut BinScratch,
        coded: &mut CodedRuns,
    ) {
        let sorter = self
            .sorter(tap)
            .expect("only called where the runs can be sorted while binning");
        coded.start(tap.n_dims() * tap.n_samples().min(self.config.n_bins));
        let row_bytes = [
            self.plan.nibble_lines,
            self.plan.code_lines,
            self.plan.code_lines,
        ]
        .map(|l| 64 * l as u32);
        let mut sink = SortedRuns {
            sorter,
            runs: coded,
            codes: &self.plan.column_code,
            row_bytes,
        };
        sorter.vectorize(
            #[inline(always)]
            || self.count_runs(tap, &mut scratch.cells, &mut scratch.pass_cells, &mut sink),
        );
        coded.finish(&self.plan.raw_first_line);
    }

    /// Dims are binned a block of [`DIM_BLOCK`] at a time over all samples, so the block's
    /// cell table (`DIM_BLOCK` × bins rounded up to 64) stays in L1; a dim's occupied bins are
    /// then found 64 cells at a time (a mask of the non-zero cells) and their cells cleared.
    #[inline(always)]
    pub(super) fn count_runs<C: CellCount, S: RunSink<C>>(
        &self,
        tap: TapView<'_>,
        cells: &mut Vec<C>,
        pass_cells: &mut Vec<u32>,
        sink: &mut S,
    ) {
        let (n_d, nb) = (tap.n_dims(), self.config.n_bins);
        let stride = self.plan.cell_stride;
        if cells.len() < DIM_BLOCK * stride {
            cells.resize(DIM_BLOCK * stride, C::default());
        }
        // models have at most 65535 bins (checked when trained or loaded), so every bin and
        // every clamped x converts to i32
        assert!(nb <= i32::MAX as usize, "at most 2³¹ − 1 bins");
        let top = (nb - 1) as i32;
        let nbf = nb as f64;
        // 2⁶ times the multiply's largest error for any x ≤ n_bins
        let near = nbf * 2f64.powi(-45);
        // The blocks read the tap in strides of a sample row; one sequential pass of prefetches
        // brings all of it towards L2 first (a tap that just arrived is there already).
        prefetch_slice(tap.values());
        // When a whole sample row fits a block, `rows_per_pass` rows are binned per pass over
        // the plan (tiled to that length): short rows vectorise poorly one at a time.
        let rows_per_pass = if n_d <= DIM_BLOCK {
            self.plan.rows_per_pass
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
            let (all_lows, all_ranges, all_scales) = (
                &self.plan.bin_lo[plan.clone()],
                &self.plan.bin_range[plan.clone()],
                &self.plan.bin_scale[plan],
            );
            let all_offsets = &self.plan.cell_offset[..pass];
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
                let (scales, offsets) = (&all_scales[..len], &all_offsets[..len]);
                pass_cells.resize(len, 0);
                // Each value's cell: its dim's offset + its bin. First by a multiply with
                // `n_bins / range`, which differs from the definition's divide by at most four
                // roundings (relative 2⁻⁵¹); that can only change the bin of an x within
                // `near` of an interior bin edge, and then the pass is binned again exactly.
                let mut unsure = false;
                for ((((cell, &v), &lo), &scale), &offset) in pass_cells
                    .iter_mut()
                    .zip(row)
                    .zip(lows)
                    .zip(scales)
                    .zip(offsets)
                {
                    let x = (f64::from(v) - lo) * scale;
                    // max gives 0 for NaN, as the definition's `x >= 0` test does
                    let xm = x.max(0.0).min(nbf);
                    // SAFETY: `xm` is finite and in [0, n_bins], and n_bins < 2³¹.
                    let i = unsafe { xm.to_int_unchecked::<i32>() };
                    let frac = xm - f64::from(i);
                    let interior = xm > 0.5 && xm < nbf - 0.5;
                    unsure |= interior && frac.min(1.0 - frac) < near;
                    *cell = offset + i.min(top) as u32;
                }
                if unsure || !self.plan.fast_binning {
                    // exactly as the definition (`Binner::bin`) does, four or eight values per
                    // vector divide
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
                        // SAFETY: `xm` is finite and in [0, n_bins], and n_bins < 2³¹ (checked
                        // above): an i32 conversion, which AVX2 has as a vector instruction.
                        let i = unsafe { xm.to_int_unchecked::<i32>() };
                        *cell = offset + i.min(top) as u32;
                    }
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

impl HistogramModel {
    /// The tap's runs as [`HistogramModel::tap_runs`] finds them, split for the plane kernels
    /// while binning (nibble-coded columns to `pairs.nibbles`, the others as plane-table
    /// entries to `pairs.planes`) and paired — what [`HistogramModel::prepare_planes`] makes
    /// of the runs, without the runs. `false` when they do not fit the kernels (the caller
    /// then takes the general path). Only for a plan with a plane table.
    pub(super) fn tap_pairs(
        &self,
        tap: TapView<'_>,
        bins: &mut BinScratch,
        pairs: &mut TapPairs,
    ) -> bool {
        self.plan.kernel.vectorize(
            #[inline(always)]
            || {
                let has_nibbles = self.has_nibble_table();
                #[cfg(target_arch = "x86_64")]
                let avx2 = match self.plan.kernel {
                    super::arch::Kernel::Avx2(t) => Some(t),
                    _ => None,
                };
                #[cfg(not(target_arch = "x86_64"))]
                let avx2 = None;
                let [planes, nibbles] = &mut pairs.split;
                let most = tap.n_dims() * tap.n_samples().min(self.config.n_bins);
                planes.resize(most, (0, 0));
                nibbles.resize(most, (0, 0));
                let mut sink = SplitRuns {
                    table: &self.plan.planes,
                    has_nibbles,
                    avx2,
                    planes,
                    nibbles,
                    n_planes: 0,
                    n_nibbles: 0,
                    unheld: false,
                };
                let BinScratch {
                    cells,
                    wide_cells,
                    pass_cells,
                    ..
                } = bins;
                if tap.n_samples() <= usize::from(u8::MAX) {
                    self.count_runs(tap, cells, pass_cells, &mut sink);
                } else {
                    self.count_runs(tap, wide_cells, pass_cells, &mut sink);
                }
                let (n_planes, n_nibbles, unheld) = (sink.n_planes, sink.n_nibbles, sink.unheld);
                planes.truncate(n_planes);
                nibbles.truncate(n_nibbles);
                !unheld && self.pair_split(pairs)
            },
        )
    }
}

/// Runs split for the plane kernels as they are found (see [`HistogramModel::tap_pairs`]).
/// Without branches (which column goes where is unpredictable): each run is written to both
/// lists and only one list's length advances.
struct SplitRuns<'a> {
    table: &'a PlaneTable,
    /// Whether a column the plane table does not hold is nibble-coded (else it cannot be
    /// added: `unheld`).
    has_nibbles: bool,
    #[cfg(target_arch = "x86_64")]
    avx2: Option<super::arch::avx2::Avx2>,
    #[cfg(not(target_arch = "x86_64"))]
    avx2: Option<std::convert::Infallible>,
    /// Room for every run of the tap.
    planes: &'a mut [(u32, u32)],
    nibbles: &'a mut [(u32, u32)],
    n_planes: usize,
    n_nibbles: usize,
    unheld: bool,
}

impl<C: CellCount> RunSink<C> for SplitRuns<'_> {
    #[inline(always)]
    fn chunk(&mut self, col0: u32, chunk: &[C], mut occupied: u64) {
        while occupied != 0 {
            let j = occupied.trailing_zeros();
            occupied &= occupied - 1;
            let (col, count) = (col0 + j, chunk[j as usize].into());
            let entry = self.table.entry(col);
            let nibble = entry.is_none();
            self.unheld |= nibble && !self.has_nibbles;
            // the plane kernel reads the table's entries, not the model's columns
            self.planes[self.n_planes] = (entry.unwrap_or(0), count);
            self.nibbles[self.n_nibbles] = (col, count);
            self.n_planes += usize::from(!nibble);
            self.n_nibbles += usize::from(nibble);
        }
    }

    #[inline(always)]
    fn occupied(&self, chunk: &[C]) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if let (Some(t), Some(bytes)) = (self.avx2, C::as_bytes(chunk)) {
            return t.occupied(bytes);
        }
        C::occupied(chunk)
    }
}

/// Where [`HistogramModel::count_runs`] puts the occupied cells of each 64-cell chunk.
pub(super) trait RunSink<C: CellCount> {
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
pub(super) struct PlainRuns(pub(super) Vec<(u32, u32)>);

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

/// Runs sorted by their columns' codes while binning (the AVX-512 level's `sort_chunk`); only made when
/// the CPU has it ([`HistogramModel::tap_runs_sorted`]).
#[cfg(target_arch = "x86_64")]
pub(super) struct SortedRuns<'a> {
    pub(super) sorter: Avx512Sort,
    pub(super) runs: &'a mut CodedRuns,
    pub(super) codes: &'a [ColumnCode],
    /// Bytes per row of each list's table.
    pub(super) row_bytes: [u32; 3],
}

#[cfg(target_arch = "x86_64")]
impl RunSink<u8> for SortedRuns<'_> {
    #[inline(always)]
    fn chunk(&mut self, col0: u32, chunk: &[u8], occupied: u64) {
        // the lists were started with room for every run of the tap (plus the slack), and
        // `count_runs` passes whole 64-cell chunks of real columns
        self.sorter.sort_chunk(
            self.runs,
            self.codes,
            &self.row_bytes,
            col0,
            chunk,
            occupied,
        );
    }

    #[inline(always)]
    fn occupied(&self, chunk: &[u8]) -> u64 {
        self.sorter.occupied(chunk)
    }
}

/// Dims binned together by [`HistogramModel::count_runs`] (their cells: 8 KiB of bytes for
/// 100 bins).
pub(super) const DIM_BLOCK: usize = 64;

/// Values per binning pass when whole sample rows are binned together.
pub(super) const PASS_VALUES: usize = 128;

/// Bin arithmetic shared by training and evaluation.
pub(super) struct Binner<'a> {
    pub(super) mins: &'a [f32],
    pub(super) maxs: &'a [f32],
    pub(super) n_bins: usize,
}

impl<'a> Binner<'a> {
    pub(super) fn new(mins: &'a [f32], maxs: &'a [f32], n_bins: usize) -> Self {
        Self { mins, maxs, n_bins }
    }

    #[inline]
    pub(super) fn bin(&self, k: usize, v: f32) -> usize {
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
