//! Batch evaluation: many taps in parallel (rayon), per tap or line by line with the
//! byte-coded kernel, or as class-blocked f64 sums / a faer matrix product per block of taps.

use rayon::prelude::*;

use super::arch::portable::{add_blocked_generic, DenseRuns, Q_STRETCH_BYTES};
use super::arch::Kernel;
use super::binning::BinScratch;
use super::evaluate::prefetch_slice;
#[cfg(target_arch = "x86_64")]
use super::evaluate::CodedRuns;
use super::evaluate::{Scratch, SCRATCH};
use super::HistogramModel;
use crate::{PerceptionError, Tap, TapBatch, TapView};

/// Taps per batch block of [`HistogramModel::log_likelihood_batch`] (the blocked f64 and the
/// matrix-product kernels: the table rows a block uses are gathered once per block).
pub(super) const BATCH_BLOCK: usize = 256;

/// Taps per batch block of the byte-coded kernel, which evaluates each tap (or each
/// [`LINE_TAPS`]) on its own: blocks only share the work out between threads, and small ones
/// leave less idle time at the end of a batch.
pub(super) const CODED_BATCH_BLOCK: usize = 64;

/// Taps evaluated together by [`HistogramModel::evaluate_by_line_uninit`].
pub(super) const LINE_TAPS: usize = 16;

/// Taps prepared together for the plane kernels of the AVX2 level (see
/// [`HistogramModel::evaluate_planes_uninit`]): a whole block.
pub(super) const PLANE_TAPS: usize = CODED_BATCH_BLOCK;

/// Bytes of u32 lanes (one per class) that the taps of one [`HistogramModel::evaluate_q_block`]
/// keep beside its stretch of the table: the more taps share a walk of the table, the fewer
/// times each row comes from memory (simulated TacTip batch, AMD EPYC Zen 5, 2 threads: 64 /
/// 128 / 256 taps per walk ≈ 104 / 97 / 94 µs per tap, the last with blocks unevenly shared).
const Q_LANE_BYTES: usize = 256 * 1024;

/// Taps per walk of the dense table for `n_classes` classes: [`Q_LANE_BYTES`] of lanes, 16 to
/// 128 taps.
pub(super) fn q_taps(n_classes: usize) -> usize {
    (Q_LANE_BYTES / (4 * n_classes.max(1))).clamp(16, 128)
}

/// Largest one-line slice of a model's columns (64 bytes each) for which batches are
/// evaluated line by line (see [`HistogramModel::batches_by_line`]).
pub(super) const LINE_SLICE_BYTES: usize = 256 * 1024;

/// The taps of a batch: owned [`Tap`]s, or taps stored back to back ([`TapBatch`]).
#[derive(Debug, Clone, Copy)]
pub(super) enum Taps<'a> {
    Owned(&'a [Tap]),
    Flat(TapBatch<'a>),
}

impl<'a> Taps<'a> {
    pub(super) fn len(&self) -> usize {
        match self {
            Taps::Owned(t) => t.len(),
            Taps::Flat(b) => b.len(),
        }
    }

    /// Tap `i` (panics when `i ≥ len`).
    pub(super) fn get(&self, i: usize) -> TapView<'a> {
        match self {
            Taps::Owned(t) => t[i].view(),
            Taps::Flat(b) => b.get(i),
        }
    }

    /// The taps `range` (panics outside `0..=len`).
    pub(super) fn slice(&self, range: std::ops::Range<usize>) -> Taps<'a> {
        match self {
            Taps::Owned(t) => Taps::Owned(&t[range]),
            Taps::Flat(b) => Taps::Flat(b.slice(range)),
        }
    }

    pub(super) fn iter(&self) -> impl Iterator<Item = TapView<'a>> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    /// Consecutive pieces of at most `size` taps (`size` ≥ 1).
    pub(super) fn chunks(&self, size: usize) -> impl Iterator<Item = Taps<'a>> + '_ {
        (0..self.len())
            .step_by(size)
            .map(move |start| self.slice(start..(start + size).min(self.len())))
    }
}

impl<'a> From<&'a [Tap]> for Taps<'a> {
    fn from(taps: &'a [Tap]) -> Self {
        Taps::Owned(taps)
    }
}

/// Which kernel [`HistogramModel::log_likelihood_batch`] uses (`Blocked` and `Matmul` only to
/// test and compare them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum BatchKernel {
    /// Per tap when the columns are byte-coded, else `Blocked`.
    Auto,
    #[cfg_attr(not(test), allow(dead_code))]
    Blocked,
    Matmul,
}

impl HistogramModel {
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
    /// the zero counts. Equals [`HistogramModel::log_likelihood`] within [`BATCH_TOLERANCE`](super::BATCH_TOLERANCE);
    /// deterministic (the block split does not depend on the thread count).
    pub fn log_likelihood_batch(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(Taps::Owned(taps), BatchKernel::Auto)
    }

    /// As [`HistogramModel::log_likelihood_batch`], of taps stored back to back and borrowed
    /// (a numpy array's buffer): no value is copied. The same numbers, bit for bit.
    pub fn log_likelihood_batch_view(
        &self,
        taps: TapBatch<'_>,
    ) -> Result<Vec<f64>, PerceptionError> {
        self.batch(Taps::Flat(taps), BatchKernel::Auto)
    }

    /// As [`HistogramModel::log_likelihood_batch`], always as a faer matrix product per block.
    pub fn log_likelihood_batch_matmul(&self, taps: &[Tap]) -> Result<Vec<f64>, PerceptionError> {
        self.batch(Taps::Owned(taps), BatchKernel::Matmul)
    }

    /// As [`HistogramModel::log_likelihood_batch`], into `out` (`n_taps × n_classes`, every
    /// entry overwritten): for evaluating batch after batch without a fresh output each time —
    /// a new output of tens of MB costs the kernel's zero fill of every page as it is first
    /// written. The same numbers, bit for bit. Errors: `out` of the wrong length (named), or a
    /// tap that does not fit the model.
    pub fn log_likelihood_batch_into(
        &self,
        taps: &[Tap],
        out: &mut [f64],
    ) -> Result<(), PerceptionError> {
        let len = taps.len() * self.grid.n_classes();
        if out.len() != len {
            return Err(PerceptionError::InvalidArgument(format!(
                "the output has {} entries; {} taps × {} classes need {len}",
                out.len(),
                taps.len(),
                self.grid.n_classes()
            )));
        }
        let taps = Taps::Owned(taps);
        self.check_taps(taps)?;
        // SAFETY: `MaybeUninit<f64>` has the layout of f64, and the evaluation only ever
        // writes initialised values into it, so `out` stays initialised.
        let slots = unsafe { &mut *(out as *mut [f64] as *mut [std::mem::MaybeUninit<f64>]) };
        self.batch_into(taps, slots, BatchKernel::Auto);
        Ok(())
    }

    fn check_taps(&self, taps: Taps<'_>) -> Result<(), PerceptionError> {
        if let Taps::Flat(b) = taps {
            // one shape for all
            return match b.is_empty() {
                true => Ok(()),
                false => self.check_tap(b.get(0)),
            };
        }
        for (i, tap) in taps.iter().enumerate() {
            self.check_tap(tap)
                .map_err(|e| PerceptionError::InvalidTap(format!("tap {i}: {e}")))?;
        }
        Ok(())
    }

    pub(super) fn batch(
        &self,
        taps: Taps<'_>,
        kernel: BatchKernel,
    ) -> Result<Vec<f64>, PerceptionError> {
        self.check_taps(taps)?;
        let len = taps.len() * self.grid.n_classes();
        let mut out = output_buffer(len);
        self.batch_into(taps, &mut out.spare_capacity_mut()[..len], kernel);
        // SAFETY: `batch_into` initialised every entry of `out[..len]` (the blocks cover it,
        // each written whole by the line-by-line kernel or zero-filled before it is evaluated).
        unsafe { out.set_len(len) };
        Ok(out)
    }

    /// Evaluates checked `taps` into `out` (`n_taps × n_classes`), initialising every entry:
    /// the line-by-line kernel writes every entry of its piece; the other paths fill their
    /// piece with zeros just before evaluating it.
    fn batch_into(
        &self,
        taps: Taps<'_>,
        out: &mut [std::mem::MaybeUninit<f64>],
        kernel: BatchKernel,
    ) {
        let n_classes = self.grid.n_classes();
        assert_eq!(out.len(), taps.len() * n_classes);
        if kernel == BatchKernel::Auto && self.uses_planes() {
            // The plane kernels (AVX2): blocks of taps share the work out between threads.
            let block = CODED_BATCH_BLOCK;
            let blocks = out
                .par_chunks_mut(block * n_classes)
                .enumerate()
                .map(|(i, piece)| {
                    let start = i * block;
                    (piece, taps.slice(start..(start + block).min(taps.len())))
                });
            blocks.for_each(|(out_block, tap_block)| {
                let pieces = out_block.chunks_mut(PLANE_TAPS * n_classes);
                for (rows, taps) in pieces.zip(tap_block.chunks(PLANE_TAPS)) {
                    self.evaluate_planes_uninit(taps, rows);
                }
            });
            return;
        }
        if kernel == BatchKernel::Auto && self.batches_q_by_stretch() {
            // The portable integer kernel (faster per tap than the class-blocked f64 table on
            // every paper setup): blocks of taps, each walking the dense table once.
            let block = q_taps(n_classes);
            out.par_chunks_mut(block * n_classes)
                .enumerate()
                .for_each(|(i, piece)| {
                    let start = i * block;
                    let taps = taps.slice(start..(start + block).min(taps.len()));
                    self.evaluate_q_block(taps, zero_filled(piece), Q_STRETCH_BYTES);
                });
            return;
        }
        // Per tap with the level's single-tap kernel.
        let coded = kernel == BatchKernel::Auto
            && (!self.plan.dense_code.is_empty() || !self.plan.dense_q.is_empty());
        let block = if coded {
            CODED_BATCH_BLOCK
        } else {
            BATCH_BLOCK
        };
        let blocks = out
            .par_chunks_mut(block * n_classes)
            .enumerate()
            .map(|(i, piece)| {
                let start = i * block;
                (piece, taps.slice(start..(start + block).min(taps.len())))
            });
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
                        self.evaluate_by_line_uninit(taps, rows);
                    }
                    return;
                }
                for (i, (row, tap)) in out_block
                    .chunks_exact_mut(n_classes)
                    .zip(tap_block.iter())
                    .enumerate()
                {
                    if i + 1 < tap_block.len() {
                        prefetch_slice(tap_block.get(i + 1).values());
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
    }

    /// Whether the batch takes the portable integer kernel a block of taps at a time
    /// ([`HistogramModel::evaluate_q_block`]): the portable level with a dense `q` table.
    pub(super) fn batches_q_by_stretch(&self) -> bool {
        matches!(self.plan.kernel, Kernel::Portable) && !self.plan.dense_q.is_empty()
    }

    /// Whether [`HistogramModel::log_likelihood_batch`] evaluates taps line by line
    /// ([`HistogramModel::evaluate_by_line_uninit`]): when one 64-class line of every column fits
    /// L2 with room to spare ([`LINE_SLICE_BYTES`]), so that the lines the taps of a block use
    /// stay there while each tap adds them (iCub, roller: about 20% faster than tap by tap);
    /// a model with many columns (TacTip) gains nothing from it.
    pub(super) fn batches_by_line(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        let avx512 = matches!(self.plan.kernel, Kernel::Avx512(_));
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        avx512 && self.plan.column_code.len() * 64 <= LINE_SLICE_BYTES
    }

    /// [`HistogramModel::evaluate_by_line_uninit`] into an initialised `out` (for tests).
    #[cfg(test)]
    pub(super) fn evaluate_by_line(&self, taps: Taps<'_>, out: &mut [f64]) {
        // SAFETY: `MaybeUninit<f64>` has the layout of f64, and the evaluation only writes
        // initialised values, so `out` stays initialised.
        let slots = unsafe { &mut *(out as *mut [f64] as *mut [std::mem::MaybeUninit<f64>]) };
        self.evaluate_by_line_uninit(taps, slots);
    }

    /// The log-likelihoods of at most [`LINE_TAPS`] taps (`out`: one row per tap) from the
    /// byte-coded columns, line by line over all of them (the AVX-512 level's `dense_sums_by_line`); tap
    /// by tap when a tap cannot be sorted while binning. Equal to
    /// [`HistogramModel::evaluate_into`] bit for bit. `out` may start uninitialised; every
    /// entry is initialised: the kernel writes each one, so there is no zero fill before it.
    pub(super) fn evaluate_by_line_uninit(
        &self,
        taps: Taps<'_>,
        out: &mut [std::mem::MaybeUninit<f64>],
    ) {
        assert!(taps.len() <= LINE_TAPS);
        let n_classes = self.grid.n_classes();
        #[cfg(target_arch = "x86_64")]
        if let (Kernel::Avx512(t), true) = (
            self.plan.kernel,
            taps.iter().all(|t| self.sorts_while_binning(t)),
        ) {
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
                for (scale, t) in scales.iter_mut().zip(taps.iter()) {
                    *scale = 1.0 / (t.n_samples() * t.n_dims()) as f64;
                }
                // the kernel checks the counts and the rows against their tables
                t.dense_sums_by_line(
                    &tables,
                    &self.plan.code_planes,
                    runs,
                    out,
                    (&self.base, self.plan.fixed_unit, &scales[..taps.len()]),
                );
            });
            return;
        }
        for (row, tap) in out.chunks_exact_mut(n_classes).zip(taps.iter()) {
            self.evaluate_into(tap, zero_filled(row));
        }
    }

    /// The log-likelihoods of at most [`PLANE_TAPS`] taps (`out`: one row per tap, possibly
    /// uninitialised; every entry is written) by the plane kernels
    /// ([`HistogramModel::evaluate_planes`]); by the general path when a tap's runs do not fit
    /// them. Equal to [`HistogramModel::evaluate_into`] bit for bit.
    pub(super) fn evaluate_planes_uninit(
        &self,
        taps: Taps<'_>,
        out: &mut [std::mem::MaybeUninit<f64>],
    ) {
        assert!(taps.len() <= PLANE_TAPS);
        let n_classes = self.grid.n_classes();
        let done = SCRATCH.with(|scratch| {
            let mut scratch = scratch.borrow_mut();
            let Scratch { bins, sums, .. } = &mut *scratch;
            // grown only, so a short last group keeps the others' buffers
            if sums.paired.len() < taps.len() {
                sums.paired.resize_with(taps.len(), Default::default);
            }
            let mut scales = [0.0; PLANE_TAPS];
            for ((tap, paired), scale) in taps.iter().zip(&mut sums.paired).zip(&mut scales) {
                if !self.tap_pairs(tap, bins, paired) {
                    return false;
                }
                *scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
            }
            let (paired, scales) = (&sums.paired[..taps.len()], &scales[..taps.len()]);
            self.evaluate_planes(paired, scales, out, &mut sums.wide);
            true
        });
        if !done {
            for (row, tap) in out.chunks_exact_mut(n_classes).zip(taps.iter()) {
                self.evaluate_into(tap, zero_filled(row));
            }
        }
    }

    pub(super) fn batch_block(&self, taps: Taps<'_>, out: &mut [f64], force_matmul: bool) {
        let n_classes = self.grid.n_classes();
        let nb = self.config.n_bins;
        // Compact the (dim, bin) columns used by this block.
        let mut column_of = vec![u32::MAX; self.n_dims * nb];
        let mut used: Vec<u32> = Vec::new();
        let mut tap_runs = Vec::with_capacity(taps.len());
        let mut scratch = BinScratch::default();
        for tap in taps.iter() {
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
            let scale = 1.0 / (taps.get(t).n_samples() * taps.get(t).n_dims()) as f64;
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

    /// The default batch kernel for one block of taps: sparse rows are scattered into each tap's
    /// output; dense rows are summed one class block at a time, for every tap of the block, into
    /// register accumulators, from the class-blocked table whose block slice stays in L2 — each
    /// table byte is fetched from memory once per block of taps instead of once per tap.
    pub(super) fn batch_block_blocked(
        &self,
        taps: Taps<'_>,
        tap_runs: &[Vec<(u32, u32)>],
        out: &mut [f64],
    ) {
        let n_classes = self.grid.n_classes();
        let n_dense = self.n_dense_rows();
        let blocked = self.blocked_table();
        // Per tap: the dense rows seen once (added without a multiply), then the others.
        let mut dense_runs: Vec<DenseRuns> = Vec::with_capacity(taps.len());
        for (runs, row) in tap_runs.iter().zip(out.chunks_exact_mut(n_classes)) {
            row.fill(0.0);
            let mut d = DenseRuns::default();
            for &(col, count) in runs {
                let r = self.plan.rows[col as usize];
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
        self.plan.kernel.vectorize(
            #[inline(always)]
            || add_blocked_generic(blocked, n_dense, n_classes, &dense_runs, out),
        );
        for (tap, row) in taps.iter().zip(out.chunks_exact_mut(n_classes)) {
            let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
            row.iter_mut()
                .zip(&self.base)
                .for_each(|(o, b)| *o = b + *o * scale);
        }
    }
}

/// An empty vector with room for `len` values. A large buffer (≥ 4 MiB) is asked to be backed
/// by transparent huge pages on Linux, as numpy does for its arrays: a batch output of tens of
/// MB otherwise costs one page fault per 4 KiB when it is first written, a sizeable part of a
/// batch evaluation. Nothing is written here, so the pages are faulted in by the parallel
/// workers that fill them ([`zero_filled`]), not by a serial fill before they start.
pub(super) fn output_buffer(len: usize) -> Vec<f64> {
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
pub(super) fn zero_filled(piece: &mut [std::mem::MaybeUninit<f64>]) -> &mut [f64] {
    for x in piece.iter_mut() {
        x.write(0.0);
    }
    // SAFETY: every element was just initialised, and `MaybeUninit<f64>` has the layout of f64.
    unsafe { &mut *(piece as *mut [std::mem::MaybeUninit<f64>] as *mut [f64]) }
}
