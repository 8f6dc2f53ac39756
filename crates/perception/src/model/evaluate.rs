//! Single-tap evaluation: the f32-row paths, the fixed-point sums of the byte-coded columns
//! (the scalar reference of the AVX-512 kernel) and the per-thread buffers they reuse.

#[cfg(target_arch = "x86_64")]
use super::arch::avx512::Avx512;
use super::arch::portable::{
    combine, plane_add_windows, q_row_sums, PairedRuns, QBlockTap, QLanes, QRuns, WideSums,
    PLANE_CHUNK,
};
#[cfg(target_arch = "x86_64")]
use super::arch::Kernel;
use super::batch::{Taps, PLANE_TAPS};
use super::binning::BinScratch;
use super::{code_pos, ColumnCode, HistogramModel, Row, CODE_LUT};

impl HistogramModel {
    /// `out += w · deltas` of one sparse row.
    #[inline(always)]
    pub(super) fn add_sparse_row(&self, out: &mut [f64], row: Row, w: f64) {
        let range = row.start as usize..row.start as usize + row.len as usize;
        for (&c, &v) in self.plan.sparse_class[range.clone()]
            .iter()
            .zip(&self.plan.sparse_delta[range])
        {
            out[usize::from(c)] += w * f64::from(v);
        }
    }

    /// `out += count · deltas[col]` for every run, from the f32 rows, compiled for the plan's
    /// level (no FMA in the source, and every class's sum is formed in the same order at every
    /// level; the sums are exact anyway: every stored delta is a multiple of the fixed-point
    /// unit).
    pub(super) fn accumulate_f32_rows(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        self.plan.kernel.vectorize(
            #[inline(always)]
            || self.accumulate_runs_generic(out, runs),
        );
    }

    /// Sparse rows are scattered as they come; dense rows are added four at a time
    /// (`out += (w0·r0 + w1·r1) + (w2·r2 + w3·r3)`, one pass over `out` per four rows), with the
    /// rows a few groups ahead prefetched: the runs are known up front and the rows are scattered
    /// over a table far larger than the caches.
    #[inline(always)]
    pub(super) fn accumulate_runs_generic(&self, out: &mut [f64], runs: &[(u32, u32)]) {
        let n = out.len();
        let mut dense: Vec<(usize, f64)> = Vec::with_capacity(runs.len());
        for &(col, count) in runs {
            let row = self.plan.rows[col as usize];
            if row.is_dense() {
                dense.push((row.start as usize * n, f64::from(count)));
            } else if row.len > 0 {
                self.add_sparse_row(out, row, f64::from(count));
            }
        }
        let row = |offset: usize| &self.plan.dense[offset..offset + n];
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
    pub(super) fn evaluate_fixed(
        &self,
        out: &mut [f64],
        runs: &[(u32, u32)],
        sums: &mut SumScratch,
        scale: f64,
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Kernel::Avx512(t) = self.plan.kernel {
            if kernel_fits(runs) {
                self.sort_runs(runs, &mut sums.coded);
                let coded = std::mem::take(&mut sums.coded);
                self.evaluate_coded(t, out, &coded, sums, scale);
                sums.coded = coded;
                return;
            }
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
    /// by the AVX-512 kernel (its `dense_sums`; the few uncoded columns through their
    /// byte planes), and one pass writes `base + Σ count · q · 2^−s · scale`. Integer sums do
    /// not depend on order, and the scalar path's f64 sums of the same multiples of `2^−s`
    /// are exact too, so every build and kernel gives the same result bit for bit.
    ///
    /// The kernel checks that the runs' counts fit it and that every row lies inside its
    /// table.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn evaluate_coded(
        &self,
        t: Avx512,
        out: &mut [f64],
        coded: &CodedRuns,
        sums: &mut SumScratch,
        scale: f64,
    ) {
        let SumScratch { total, partial, .. } = sums;
        // every entry is assigned by the kernel
        total.resize(out.len(), 0);
        let tables = self.code_tables();
        t.dense_sums(&tables, &self.plan.code_planes, coded, total, partial);
        // `finish_fixed` without an f32 part, vectorised (the same bits)
        t.finish(out, total, &self.base, self.plan.fixed_unit, scale);
    }

    /// Whether the AVX2 level's plane kernels evaluate this model.
    pub(super) fn uses_planes(&self) -> bool {
        !self.plan.planes.is_empty()
    }

    /// Splits a tap's runs for the plane kernels: nibble-coded columns to the nibble kernel
    /// when the plan has its table, every other column to the plane table. Whether the runs
    /// fit the kernels. The reference [`HistogramModel::tap_pairs`] is tested against.
    #[cfg(test)]
    pub(super) fn prepare_planes(&self, runs: &[(u32, u32)], tap: &mut TapPairs) -> bool {
        let has_nibbles = self.has_nibble_table();
        let [planes, nibbles] = &mut tap.split;
        planes.clear();
        nibbles.clear();
        for &(col, count) in runs {
            match self.plan.planes.entry(col) {
                // the plane kernel reads the table's entries, not the model's columns
                Some(entry) => planes.push((entry, count)),
                None if has_nibbles => nibbles.push((col, count)),
                None => return false,
            }
        }
        self.pair_split(tap)
    }

    /// Whether the plan has the AVX2 nibble table (then a column its plane table does not hold
    /// is nibble-coded).
    pub(super) fn has_nibble_table(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        return !self.plan.nibbles.is_empty();
        #[cfg(not(target_arch = "x86_64"))]
        false
    }

    /// Pairs the split runs of `tap` (as [`HistogramModel::prepare_planes`] or
    /// [`HistogramModel::tap_pairs`] left them); whether they fit the kernels.
    pub(super) fn pair_split(&self, tap: &mut TapPairs) -> bool {
        let [planes, nibbles] = &tap.split;
        tap.planes.prepare(planes);
        tap.nibbles.prepare(nibbles);
        #[cfg(target_arch = "x86_64")]
        let n_columns = self.plan.nibbles.n_columns();
        #[cfg(not(target_arch = "x86_64"))]
        let n_columns = 0;
        // both kernels add into the same 32-bit sums
        let both = tap.planes.weight_sum() + tap.nibbles.weight_sum();
        tap.planes.fit(&self.plan.planes)
            && tap.nibbles.fit_columns(n_columns)
            && both * 255 <= u64::from(u32::MAX)
    }

    /// The log-likelihoods of at most [`PLANE_TAPS`] taps from their prepared runs by the
    /// plane kernels (AVX2 level), tap by tap and, within a tap, run by run over every class
    /// chunk at once: a column's classes lie together in the tables, so each run is one
    /// contiguous stretch of memory. (Chunk by chunk, a TacTip tap's ≈ 2000 runs were
    /// scattered reads over a 27 MB table that waited on memory: 30 % slower per tap on an
    /// AVX-512 EPYC with AVX2 forced, and no faster in batches, where column tiles shared
    /// between taps were meant to keep them in L2.) Per class `c`,
    /// `out[t][c] = base + (Σ count · q · 2^−s) · scale[t]`, as
    /// [`HistogramModel::finish_fixed`] writes it; `out` holds one row per tap. The caller
    /// checks that every tap's runs fit ([`HistogramModel::prepare_planes`]).
    pub(super) fn evaluate_planes(
        &self,
        runs: &[TapPairs],
        scales: &[f64],
        out: &mut [std::mem::MaybeUninit<f64>],
        wide: &mut Vec<WideSums>,
    ) {
        let n = self.grid.n_classes();
        let (table, unit) = (&self.plan.planes, self.plan.fixed_unit);
        assert!(runs.len() == scales.len() && out.len() == runs.len() * n);
        assert!(runs.len() <= PLANE_TAPS);
        let mut sums = [0u64; PLANE_CHUNK];
        for ((r, &scale), out) in runs.iter().zip(scales).zip(out.chunks_exact_mut(n)) {
            wide.clear();
            wide.resize(table.n_chunks(), [[0; PLANE_CHUNK]; 3]);
            match self.plan.kernel {
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx2(t) => {
                    t.plane_add_all(table, &r.planes, wide);
                    if !r.nibbles.pairs.is_empty() {
                        let (nibbles, q) = (&self.plan.nibbles, &self.plan.code_q);
                        t.nibble_add_all(nibbles, q, &r.nibbles, wide);
                    }
                }
                // only the AVX2 level builds plane tables (and only it has nibble runs)
                _ => {
                    let windows = 0..r.planes.windows.len();
                    for (chunk, w) in wide.iter_mut().enumerate() {
                        plane_add_windows(table, &r.planes, windows.clone(), chunk, w);
                    }
                }
            }
            for (chunk, w) in wide.iter().enumerate() {
                combine(w, &mut sums);
                let classes = chunk * PLANE_CHUNK..n.min((chunk + 1) * PLANE_CHUNK);
                let row = out[classes.clone()].iter_mut().zip(&self.base[classes]);
                for ((o, b), &t) in row.zip(&sums) {
                    o.write(b + (t as f64 * unit) * scale);
                }
            }
        }
    }

    /// The log-likelihoods of a tap's runs by the portable level's integer kernel: the sparse
    /// rows are scattered in f64 (exact multiples of the fixed-point unit), the dense rows'
    /// `Σ count · q` formed exactly in integers ([`q_row_sums`]), and one pass writes
    /// `base + (sparse + Σ count · q · 2^−s) · scale` — exact sums, so the same bits as the
    /// scalar reference.
    pub(super) fn evaluate_q(
        &self,
        out: &mut [f64],
        runs: &[(u32, u32)],
        sums: &mut SumScratch,
        scale: f64,
    ) {
        let n = out.len();
        out.fill(0.0);
        let SumScratch {
            q_runs,
            q_lanes,
            total,
            ..
        } = sums;
        self.split_q_runs(out, runs, q_runs);
        total.clear();
        total.resize(n, 0);
        let q = &self.plan.dense_q;
        self.plan.kernel.vectorize(
            #[inline(always)]
            || q_row_sums(q, q_runs, q_lanes, total),
        );
        self.finish_fixed(out, total, true, scale);
    }

    /// A tap's runs for the portable integer kernel: the sparse rows added to `out` (length
    /// `n_classes`) in f64, the dense rows into `q_runs` (cleared first) by their offsets in
    /// the `q` table.
    #[inline(always)]
    fn split_q_runs(&self, out: &mut [f64], runs: &[(u32, u32)], q_runs: &mut QRuns) {
        let n = out.len() as u32;
        q_runs.clear();
        for &(col, count) in runs {
            let row = self.plan.rows[col as usize];
            if row.is_dense() {
                // the dense table has fewer than 2³¹ entries (`MAX_TABLE_ENTRIES`)
                q_runs.push(row.start * n, count);
            } else if row.len > 0 {
                self.add_sparse_row(out, row, f64::from(count));
            }
        }
    }

    /// [`HistogramModel::evaluate_q`] of every tap of a block at once, the dense table walked
    /// once for them all, a stretch of `stretch_bytes` (whole rows, at least one;
    /// [`Q_STRETCH_BYTES`](super::arch::portable::Q_STRETCH_BYTES) in batches) at a time: each stretch is read
    /// from memory once and then from cache by every tap with runs in it, where tap by tap
    /// every run's row came from memory (the portable kernel's rows are 4 bytes a class; a
    /// TacTip tap reads ≈ 3.6 MB of them). The same exact integer sums, so the same bits.
    pub(super) fn evaluate_q_block(&self, taps: Taps<'_>, out: &mut [f64], stretch_bytes: usize) {
        let n = self.grid.n_classes();
        assert_eq!(out.len(), taps.len() * n);
        SCRATCH.with(|scratch| {
            let mut scratch = scratch.borrow_mut();
            let Scratch { bins, sums, .. } = &mut *scratch;
            let block = &mut sums.q_block;
            if block.len() < taps.len() {
                block.resize_with(taps.len(), Default::default);
            }
            let block = &mut block[..taps.len()];
            for ((tap, row), state) in taps
                .iter()
                .zip(out.chunks_exact_mut(n))
                .zip(block.iter_mut())
            {
                self.tap_runs(tap, bins);
                row.fill(0.0);
                self.split_q_runs(row, &bins.runs, &mut state.runs);
                state.done = (0, 0);
                state.lanes.reset(n);
                state.total.clear();
                state.total.resize(n, 0);
                state.scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
            }
            let q = &self.plan.dense_q;
            // whole rows per stretch, at least one
            let stretch = (stretch_bytes / (4 * n)).max(1) * n;
            self.plan.kernel.vectorize(
                #[inline(always)]
                || {
                    let mut end = 0usize;
                    while end < q.len() {
                        end = (end + stretch).min(q.len());
                        for state in block.iter_mut() {
                            state.add_below(q, end as u32);
                        }
                    }
                },
            );
            for (row, state) in out.chunks_exact_mut(n).zip(block.iter_mut()) {
                state.lanes.widen_into(&mut state.total);
                self.finish_fixed(row, &state.total, true, state.scale);
            }
        });
    }

    /// `out = base + (out + total · 2^−s) · scale` (`out` ignored unless `has_f32_part`).
    pub(super) fn finish_fixed(
        &self,
        out: &mut [f64],
        total: &[u64],
        has_f32_part: bool,
        scale: f64,
    ) {
        let unit = self.plan.fixed_unit;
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
    pub(super) fn sort_runs(&self, runs: &[(u32, u32)], coded: &mut CodedRuns) {
        coded.start(runs.len());
        let (lines, nibble_lines) = (self.plan.code_lines, self.plan.nibble_lines);
        let mut len = [0usize; 3];
        let [nibble_at, narrow_at, wide_at, ..] = &mut coded.at;
        let [nibble_w, narrow_w, wide_w, ..] = &mut coded.weight;
        for &(col, count) in runs {
            let code = self.plan.column_code[col as usize];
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
        coded.finish(&self.plan.raw_first_line);
    }

    /// `total[c] += Σ count · q(code of class c in column r)` over `(r, count)` of coded
    /// columns: the scalar loop, the reference of the AVX-512 kernel.
    pub(super) fn dense_sums_generic(&self, coded: &[(u32, u32)], total: &mut [u64]) {
        for &(r, w) in coded {
            let start = r as usize * self.plan.code_lines;
            let lines = &self.plan.dense_code[start..start + self.plan.code_lines];
            for (c, t) in total.iter_mut().enumerate() {
                let code = lines[c / 64].0[code_pos(c % 64)];
                *t +=
                    u64::from(w) * u64::from(self.plan.code_q[usize::from(code) & (CODE_LUT - 1)]);
            }
        }
    }
}

/// Dense-row groups (of four rows) prefetched ahead of the one being added.
pub(super) const PREFETCH_GROUPS: usize = 2;
/// Leading cache lines of a row prefetched (the hardware prefetcher continues the stream).
pub(super) const PREFETCH_LINES: usize = 4;

/// Asks the CPU to bring every cache line of `values` into L2 (a hint; no effect on results).
#[inline(always)]
pub(super) fn prefetch_slice(values: &[f32]) {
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
pub(super) fn prefetch_row(row: &[f32]) {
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
/// ([`ColumnCode`]); list 3: the uncoded columns' byte plane 0 in `raw_planes` (plane `p` lies
/// `p · lines` lines after it), made from `uncoded` (`(column, count)`) by
/// [`CodedRuns::finish`]. The lists are longer than `len` (slack for whole-vector stores).
#[derive(Default)]
pub(super) struct CodedRuns {
    pub(super) at: [Vec<u32>; 4],
    pub(super) weight: [Vec<u8>; 4],
    pub(super) len: [usize; 4],
    pub(super) uncoded: Vec<(u32, u32)>,
}

impl CodedRuns {
    /// Empties the lists, with room for `n` rows in each and 64 entries of slack.
    pub(super) fn start(&mut self, n: usize) {
        self.len = [0; 4];
        self.uncoded.clear();
        for (at, weight) in self.at.iter_mut().zip(&mut self.weight) {
            if at.len() < n + 64 {
                at.resize(n + 64, 0);
                weight.resize(n + 64, 0);
            }
        }
    }

    /// Adds the uncoded runs' plane-0 rows (`raw_first_line`: per column, the first line of
    /// its planes) and pads every list to whole groups of four.
    pub(super) fn finish(&mut self, raw_first_line: &[u32]) {
        for &(col, count) in &self.uncoded {
            let first = raw_first_line[col as usize] as usize;
            let w = u8::try_from(count).expect("counts are checked to fit a byte");
            let len = self.len[3];
            // byte offsets in a coded table fit u32 (it is at most MAX_CODE_BYTES)
            (self.at[3][len], self.weight[3][len]) = ((64 * first) as u32, w);
            self.len[3] = len + 1;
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
    pub(super) fn rows(&self, v: usize) -> (&[u32], &[u8]) {
        (&self.at[v][..self.len[v]], &self.weight[v][..self.len[v]])
    }
}

/// Whether `(row, count)` runs fit the AVX-512 kernel: counts in its signed-byte weights, and
/// the sums in its i32 lanes.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) fn kernel_fits(runs: &[(u32, u32)]) -> bool {
    let weight_sum: u64 = runs.iter().map(|&(_, w)| u64::from(w)).sum();
    runs.iter().all(|&(_, w)| w <= 127) && weight_sum * 255 < i32::MAX as u64
}

/// A tap's runs prepared for the plane kernels ([`HistogramModel::prepare_planes`]).
#[derive(Default)]
pub(super) struct TapPairs {
    pub(super) planes: PairedRuns,
    pub(super) nibbles: PairedRuns,
    pub(super) split: [Vec<(u32, u32)>; 2],
}

/// Reused per-thread buffers of the single-tap path (no allocation per tap once warm).
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) bins: BinScratch,
    pub(super) sums: SumScratch,
    /// Per tap of [`HistogramModel::evaluate_by_line_uninit`]: its sorted runs.
    pub(super) by_line: Vec<CodedRuns>,
}

/// Buffers of [`HistogramModel::evaluate_fixed`] and [`HistogramModel::evaluate_coded`].
#[derive(Default)]
pub(super) struct SumScratch {
    pub(super) coded: CodedRuns,
    pub(super) coded_list: Vec<(u32, u32)>,
    pub(super) uncoded: Vec<(u32, u32)>,
    pub(super) total: Vec<u64>,
    /// The plane kernels' paired runs, per tap.
    pub(super) paired: Vec<TapPairs>,
    /// The plane kernels' 32-bit sums of one tap, per class chunk.
    pub(super) wide: Vec<WideSums>,
    /// The kernel's per-line lane sums.
    pub(super) partial: Vec<[i32; 16]>,
    /// The portable integer kernel's dense runs and u32 lanes.
    pub(super) q_runs: QRuns,
    pub(super) q_lanes: QLanes,
    /// The taps of [`HistogramModel::evaluate_q_block`].
    pub(super) q_block: Vec<QBlockTap>,
}

thread_local! {
    pub(super) static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}
