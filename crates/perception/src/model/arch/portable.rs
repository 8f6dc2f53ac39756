//! The portable level: no `core::arch`, only plain loops over fixed-size arrays that the
//! compiler vectorises for the target it builds (SSE2 on any x86-64, NEON on aarch64).
//!
//! The level sums a single tap on its own (`HistogramModel::evaluate_q`) and a batch up to 128
//! taps at a time (`HistogramModel::evaluate_q_block`: the dense table walked once for the block, a
//! [`Q_STRETCH_BYTES`] stretch at a time for every tap, [`QBlockTap`], so that each row comes
//! from memory once per block instead of once per tap that uses it): the
//! sparse rows scattered in f64, the dense rows as their fixed-point deltas `q` (u32) in exact
//! integer sums, up to eight rows per pass over u32 lanes ([`q_row_sums`]; on x86-64's SSE2
//! baseline, which has no 32-bit lane multiply, a count `2^a ± 2^b` as shifted rows) — a
//! quarter of the operations of the f32 rows summed in f64 and the same bytes. Both parts are exact (every
//! stored delta is a multiple of the fixed-point unit, and the sums stay below 2⁵³ units), so
//! the same bits as the scalar reference. (Measured on AMD EPYC, simulated TacTip, under load:
//! 163 against 199 µs of CPU per single tap, and the batch 158 µs per tap against 220 µs by
//! the class-blocked f64 table ([`add_blocked_generic`]), which the other levels still use for
//! a model too large to byte-code.)
//!
//! This module also holds what the AVX2 level's plane kernel shares with plain code: the
//! [`PlaneTable`] (the three byte planes of every column's fixed-point deltas, 32 classes per
//! slot), the runs paired for it ([`PairedRuns`]), and [`plane_sums_chunk`], the same exact
//! integer sums as plain u16/u32 loops — tested against the scalar sums, but not chosen for
//! the portable level: compiled for SSE2 it measured slower than the f32 rows (TacTip 1.38 ms
//! against 0.51 ms of CPU per tap on AMD EPYC Zen 3).

use crate::model::{Line, CLASS_BLOCK};

/// `out[t] += Σ w · dense row` over each tap's dense runs, class block by class block (see
/// `HistogramModel::batch_block_blocked`); compiled for the plan's level by its caller.
#[inline(always)]
pub(in crate::model) fn add_blocked_generic(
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

/// Dense rows per tile of [`add_blocked_generic`] (256 lines = 16 KiB, half an L1 data cache).
pub(in crate::model) const ROW_TILE: usize = 256;

/// One tap's dense runs for [`add_blocked_generic`]: rows with count 1, and rows with their counts.
#[derive(Default)]
pub(in crate::model) struct DenseRuns {
    pub(in crate::model) ones: Vec<u32>,
    pub(in crate::model) weighted: Vec<(u32, f64)>,
}

/// Classes per chunk of a [`PlaneTable`].
pub(in crate::model) const PLANE_CHUNK: usize = 32;

/// Bytes of a fixed-point delta `q` (below 2²⁴): three byte planes.
const PLANES: usize = 3;

/// One column's deltas for one chunk of classes: byte `p` of `q` of class `32 · chunk + i` at
/// `[p][i]` (aligned so that each plane is one 32-byte load).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
pub(in crate::model) struct Slot(pub(in crate::model) [[u8; PLANE_CHUNK]; PLANES]);

/// The fixed-point deltas `q` of a model's (dim, bin) columns as three byte planes, for the
/// plane kernels of the AVX2 and portable levels: `[entry][class chunk of 32]` slots, so that
/// all of a column's classes lie together (one run's bytes are one contiguous stretch, which
/// the AVX2 single-tap kernel streams whole). Only the columns a plan adds from planes are
/// held (at the AVX2 level: those with a count of 16 or more; the others are looked up from
/// its nibble table), each as one entry, found through [`PlaneTable::entry`]. Counts of any
/// size are stored (no byte code, no lookup): a run adds `count · byte` per plane, exactly,
/// in 16-bit lanes.
#[derive(Debug, Clone, Default)]
pub(in crate::model) struct PlaneTable {
    slots: Vec<Slot>,
    /// Per model column: its entry, or `u32::MAX` where the column is not held.
    entries: Vec<u32>,
    n_held: usize,
    n_chunks: usize,
}

impl PlaneTable {
    /// Bytes the table of `n_held` columns and `n_classes` classes takes.
    pub(in crate::model) fn bytes(n_held: usize, n_classes: usize) -> Option<usize> {
        n_held
            .checked_mul(n_classes.div_ceil(PLANE_CHUNK))?
            .checked_mul(std::mem::size_of::<Slot>())
    }

    /// The table of `q(column, class)` (each below 2²⁴; padding classes are 0) for the
    /// columns `column < n_columns` where `held(column)`, in column order.
    pub(in crate::model) fn build(
        n_columns: usize,
        n_classes: usize,
        held: impl Fn(usize) -> bool,
        q: impl Fn(usize, usize) -> u32,
    ) -> Self {
        let n_chunks = n_classes.div_ceil(PLANE_CHUNK);
        let mut entries = vec![u32::MAX; n_columns];
        let mut n_held = 0;
        for (col, entry) in entries.iter_mut().enumerate() {
            if held(col) {
                *entry = n_held as u32;
                n_held += 1;
            }
        }
        let mut slots = vec![Slot([[0; PLANE_CHUNK]; PLANES]); n_chunks * n_held];
        for (col, &entry) in entries.iter().enumerate() {
            if entry == u32::MAX {
                continue;
            }
            for c in 0..n_classes {
                let v = q(col, c);
                debug_assert!(v < 1 << 24);
                let slot = &mut slots[entry as usize * n_chunks + c / PLANE_CHUNK];
                for (p, plane) in slot.0.iter_mut().enumerate() {
                    plane[c % PLANE_CHUNK] = (v >> (8 * p)) as u8;
                }
            }
        }
        Self {
            slots,
            entries,
            n_held,
            n_chunks,
        }
    }

    /// Whether the plan has no plane table (a built table has at least one chunk, even when it
    /// holds no column).
    pub(in crate::model) fn is_empty(&self) -> bool {
        self.n_chunks == 0
    }

    pub(in crate::model) fn n_chunks(&self) -> usize {
        self.n_chunks
    }

    /// The number of columns held (entries).
    pub(in crate::model) fn n_held(&self) -> usize {
        self.n_held
    }

    /// The entry of model column `column`, if the table holds it.
    #[inline(always)]
    pub(in crate::model) fn entry(&self, column: u32) -> Option<u32> {
        self.entries
            .get(column as usize)
            .copied()
            .filter(|&e| e != u32::MAX)
    }

    /// Every slot, entry by entry (`slots[entry · n_chunks + chunk]`).
    pub(in crate::model) fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// The slot of `entry` and `chunk`.
    #[inline(always)]
    pub(in crate::model) fn slot(&self, entry: usize, chunk: usize) -> &Slot {
        &self.slots[entry * self.n_chunks + chunk]
    }
}

/// Largest count of one run in the plane kernels: two runs' `count · byte` must fit a signed
/// 16-bit lane (`255 · (64 + 64) < 2¹⁵`, for `vpmaddubsw`); longer runs are split.
const MAX_RUN: u32 = 64;

/// Largest sum of counts added into the 16-bit lanes between two widenings:
/// `255 · 257 = 65535`, the largest unsigned 16-bit value.
const WINDOW: u32 = 257;

/// Per-plane 32-bit sums of one chunk's classes (`[plane][class in chunk]`), which the plane
/// kernels add to.
pub(in crate::model) type WideSums = [[u32; PLANE_CHUNK]; PLANES];

/// `Σ_p wide[p][i] · 2^(8p)` per class: the exact integer sums `Σ count · q`.
#[inline(always)]
pub(in crate::model) fn combine(wide: &WideSums, sums: &mut [u64; PLANE_CHUNK]) {
    for (i, s) in sums.iter_mut().enumerate() {
        *s = u64::from(wide[0][i]) + (u64::from(wide[1][i]) << 8) + (u64::from(wide[2][i]) << 16);
    }
}

/// A pair of runs for the plane kernels: their columns and counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(in crate::model) struct RunPair {
    pub(in crate::model) a: u32,
    pub(in crate::model) b: u32,
    /// The two counts, as the two bytes of `vpmaddubsw`'s second operand (each ≤ 64).
    pub(in crate::model) weights: [u8; 2],
}

/// A tap's runs prepared for the plane kernels: pairs (counts above [`MAX_RUN`] split), and
/// the pair ranges whose counts fit the 16-bit lanes together.
#[derive(Debug, Default, Clone, PartialEq)]
pub(in crate::model) struct PairedRuns {
    pub(in crate::model) pairs: Vec<RunPair>,
    pub(in crate::model) windows: Vec<(u32, u32)>,
    weight_sum: u64,
    /// One past the largest column of the runs.
    column_end: usize,
}

impl PairedRuns {
    /// Pairs the runs `(column, count)` of a tap.
    pub(in crate::model) fn prepare(&mut self, runs: &[(u32, u32)]) {
        if runs.iter().all(|&(_, count)| count <= MAX_RUN) {
            self.prepare_short(runs);
        } else {
            self.prepare_splitting(runs);
        }
    }

    /// [`PairedRuns::prepare`] of any runs: those above [`MAX_RUN`] split.
    pub(in crate::model) fn prepare_splitting(&mut self, runs: &[(u32, u32)]) {
        self.pairs.clear();
        self.windows.clear();
        let (mut weight_sum, mut column_end) = (0u64, 0usize);
        let mut pending: Option<(u32, u32)> = None;
        let (mut start, mut sum) = (0u32, 0u32);
        let mut push = |this: &mut Self, a: (u32, u32), b: (u32, u32)| {
            let w = a.1 + b.1;
            let len = this.pairs.len() as u32;
            if len > start && sum + w > WINDOW {
                this.windows.push((start, len));
                (start, sum) = (len, 0);
            }
            sum += w;
            this.pairs.push(RunPair {
                a: a.0,
                b: b.0,
                weights: [a.1 as u8, b.1 as u8],
            });
        };
        for &(col, count) in runs {
            weight_sum += u64::from(count);
            column_end = column_end.max(col as usize + 1);
            let mut left = count;
            while left > 0 {
                let w = left.min(MAX_RUN);
                left -= w;
                match pending.take() {
                    None => pending = Some((col, w)),
                    Some(a) => push(self, a, (col, w)),
                }
            }
        }
        if let Some(a) = pending {
            push(self, a, (a.0, 0));
        }
        (self.weight_sum, self.column_end) = (weight_sum, column_end);
        if !self.pairs.is_empty() {
            self.windows.push((start, self.pairs.len() as u32));
        }
    }

    /// [`PairedRuns::prepare`] of runs none of which is split: runs `2k` and `2k + 1` are
    /// pair `k` (the last run of an odd number with a weightless copy of itself).
    fn prepare_short(&mut self, runs: &[(u32, u32)]) {
        self.pairs.clear();
        self.windows.clear();
        let (mut weight_sum, mut column_end) = (0u64, 0usize);
        let (mut start, mut sum) = (0u32, 0u32);
        self.pairs.reserve(runs.len().div_ceil(2));
        for (k, two) in runs.chunks(2).enumerate() {
            let (a, b) = (two[0], two.get(1).copied().unwrap_or((two[0].0, 0)));
            let w = a.1 + b.1;
            weight_sum += u64::from(w);
            column_end = column_end.max(a.0.max(b.0) as usize + 1);
            if k as u32 > start && sum + w > WINDOW {
                self.windows.push((start, k as u32));
                (start, sum) = (k as u32, 0);
            }
            sum += w;
            self.pairs.push(RunPair {
                a: a.0,
                b: b.0,
                weights: [a.1 as u8, b.1 as u8],
            });
        }
        if !self.pairs.is_empty() {
            self.windows.push((start, self.pairs.len() as u32));
        }
        (self.weight_sum, self.column_end) = (weight_sum, column_end);
    }

    /// The sum of the runs' counts.
    pub(in crate::model) fn weight_sum(&self) -> u64 {
        self.weight_sum
    }

    /// Whether the kernels can take these runs (of table entries) on `table`: every entry
    /// inside it, and the 32-bit sums hold them (`255 · Σ counts < 2³²`).
    pub(in crate::model) fn fit(&self, table: &PlaneTable) -> bool {
        self.fit_columns(table.n_held())
    }

    /// Whether the kernels can take these runs on a table of `n_columns` columns.
    pub(in crate::model) fn fit_columns(&self, n_columns: usize) -> bool {
        self.weight_sum * 255 <= u64::from(u32::MAX) && self.column_end <= n_columns
    }
}

/// `sums[i] = Σ count · q(class 32 · chunk + i)` over the prepared runs, from `table`'s slab
/// of `chunk` — the plain-loop plane kernel (any target). Panics when a run's column is
/// outside the table (see [`PairedRuns::fit`]).
#[cfg(test)] // the tests' whole-chunk form of the windowed kernel
#[inline(always)]
pub(in crate::model) fn plane_sums_chunk(
    table: &PlaneTable,
    runs: &PairedRuns,
    chunk: usize,
    sums: &mut [u64; PLANE_CHUNK],
) {
    let mut wide = [[0u32; PLANE_CHUNK]; PLANES];
    plane_add_windows(table, runs, 0..runs.windows.len(), chunk, &mut wide);
    combine(&wide, sums);
}

/// `wide[p][i] += Σ count · byte p of q(class 32 · chunk + i)` over the runs of the windows
/// `windows` — the plain-loop plane kernel. Panics when a run's column is outside the table.
#[inline(always)]
pub(in crate::model) fn plane_add_windows(
    table: &PlaneTable,
    runs: &PairedRuns,
    windows: std::ops::Range<usize>,
    chunk: usize,
    wide: &mut WideSums,
) {
    for &(start, end) in &runs.windows[windows] {
        // 16-bit lanes: at most 255 · 257 per window, so the wrapping adds never wrap
        let mut acc = [[0u16; PLANE_CHUNK]; PLANES];
        for pair in &runs.pairs[start as usize..end as usize] {
            let a = &table.slot(pair.a as usize, chunk).0;
            let b = &table.slot(pair.b as usize, chunk).0;
            let (wa, wb) = (u16::from(pair.weights[0]), u16::from(pair.weights[1]));
            for ((acc, a), b) in acc.iter_mut().zip(a).zip(b) {
                for i in 0..PLANE_CHUNK {
                    let add = u16::from(a[i]) * wa + u16::from(b[i]) * wb;
                    acc[i] = acc[i].wrapping_add(add);
                }
            }
        }
        for (wide, acc) in wide.iter_mut().zip(&acc) {
            for i in 0..PLANE_CHUNK {
                wide[i] += u32::from(acc[i]);
            }
        }
    }
}

/// Weight units (sums of counts) the u32 lanes of [`q_row_sums`] take between two widenings:
/// every `q` is below 2²⁴, so `256 · q < 2³²`.
pub(in crate::model) const Q_WINDOW: u32 = 256;

/// Whether [`q_row_sums`] adds a row times a count of the form `2^a ± 2^b` as one or two
/// shifted copies of the row: x86-64's baseline (SSE2) has no 32-bit lane multiply, which the
/// compiler emulates with two 64-bit multiplies and five shuffles per four lanes. (Simulated
/// taps, per-tap minima interleaved on AMD EPYC: TacTip −24 %, iCub −8 %, roller −4 % of the
/// kernel's time per tap. Targets with the multiply, aarch64 among them, keep it.)
const MULTIPLY_BY_SHIFTS: bool = cfg!(all(target_arch = "x86_64", not(target_feature = "sse4.1")));

/// A count `w` as one or two shifts: `w = 2^a`, `2^a + 2^b` or `2^a − 2^b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::model) enum Shifts {
    One(u32),
    Sum(u32, u32),
    Difference(u32, u32),
}

/// `w` (1 ≤ `w` ≤ [`Q_WINDOW`]) as [`Shifts`], if it is one.
#[inline(always)]
pub(in crate::model) fn shifts_of(w: u32) -> Option<Shifts> {
    let low = w.trailing_zeros();
    let rest = w & w.wrapping_sub(1);
    if rest == 0 {
        return Some(Shifts::One(low));
    }
    if rest.is_power_of_two() {
        return Some(Shifts::Sum(low, rest.trailing_zeros()));
    }
    let above = w + (1 << low);
    above
        .is_power_of_two()
        .then(|| Shifts::Difference(above.trailing_zeros(), low))
}

/// Bytes of the dense table [`HistogramModel::evaluate_q_block`](crate::model::HistogramModel)
/// adds from for every tap of a block before it moves on: well inside a core's L2 (512 KiB
/// on AMD Zen 3, 1–2 MiB on later x86 and most aarch64 cores), beside the taps' lanes.
pub(in crate::model) const Q_STRETCH_BYTES: usize = 256 * 1024;

/// Counts up to which a dense run is added as that many plain row adds by [`q_row_sums`]
/// (cheaper than a u32 multiply where the target has none, as SSE2).
pub(in crate::model) const Q_REPEAT: u32 = 3;

/// One tap's dense runs for [`q_row_sums`]: the offsets (`row · n_classes`) of rows added
/// once each (a run of count `w ≤` [`Q_REPEAT`] appears `w` times), and of rows with their
/// counts (each below [`Q_WINDOW`]).
#[derive(Default)]
pub(in crate::model) struct QRuns {
    pub(in crate::model) ones: Vec<u32>,
    pub(in crate::model) weighted: Vec<(u32, u32)>,
}

impl QRuns {
    pub(in crate::model) fn clear(&mut self) {
        self.ones.clear();
        self.weighted.clear();
    }

    /// Adds a run of dense row `offset` (`row · n_classes`) with count `w`.
    #[inline(always)]
    pub(in crate::model) fn push(&mut self, offset: u32, mut w: u32) {
        if w <= Q_REPEAT {
            for _ in 0..w {
                self.ones.push(offset);
            }
            return;
        }
        while w > 0 {
            let piece = w.min(Q_WINDOW);
            self.weighted.push((offset, piece));
            w -= piece;
        }
    }
}

/// `total[c] += Σ w · q[row][c]` over the runs, exactly: the dense rows' fixed-point deltas
/// `q` (u32, each below 2²⁴; `q` holds `n = total.len()` per row) are added eight rows at a
/// time (the accumulator loaded and stored once per eight) into u32 lanes (`lanes`, reused), widened into `total` before [`Q_WINDOW`] weight units
/// could overflow them. Plain loops: the compiler vectorises them for the target (or the
/// level's features, when called inside its `vectorize`).
#[inline(always)]
pub(in crate::model) fn q_row_sums(q: &[u32], runs: &QRuns, lanes: &mut QLanes, total: &mut [u64]) {
    lanes.reset(total.len());
    lanes.add(q, &runs.ones, &runs.weighted, total);
    lanes.widen_into(total);
}

/// The u32 lanes of [`q_row_sums`] kept between calls, so that one tap's runs can be added
/// a stretch of the table at a time ([`QBlockTap`]): the lanes and the weight units they
/// hold since they were last widened.
#[derive(Default)]
pub(in crate::model) struct QLanes {
    acc: Vec<u32>,
    used: u32,
}

impl QLanes {
    /// Zeroes the lanes, for `n` classes.
    pub(in crate::model) fn reset(&mut self, n: usize) {
        self.acc.clear();
        self.acc.resize(n, 0);
        self.used = 0;
    }

    /// Adds `Σ w · q[row]` over the runs (`ones`: offsets of rows added once each;
    /// `weighted`: offsets with their counts, each at most [`Q_WINDOW`]) into the lanes,
    /// widening them into `total` whenever more units would overflow them.
    #[inline(always)]
    pub(in crate::model) fn add(
        &mut self,
        q: &[u32],
        ones: &[u32],
        weighted: &[(u32, u32)],
        total: &mut [u64],
    ) {
        let n = total.len();
        let QLanes { acc, used } = self;
        let acc = &mut acc[..n];
        let row = |offset: u32| &q[offset as usize..offset as usize + n];
        // Takes `units` more weight units into the lanes, widening them first if they would overflow.
        let make_room = |used: &mut u32, units: u32, acc: &mut [u32], total: &mut [u64]| {
            if *used + units > Q_WINDOW {
                widen(acc, total);
                *used = 0;
            }
            *used += units;
        };
        let mut octets = ones.chunks_exact(8);
        for g in octets.by_ref() {
            make_room(used, 8, acc, total);
            let (r0, r1, r2, r3) = (row(g[0]), row(g[1]), row(g[2]), row(g[3]));
            let (r4, r5, r6, r7) = (row(g[4]), row(g[5]), row(g[6]), row(g[7]));
            for i in 0..n {
                let a = r0[i]
                    .wrapping_add(r1[i])
                    .wrapping_add(r2[i].wrapping_add(r3[i]));
                let b = r4[i]
                    .wrapping_add(r5[i])
                    .wrapping_add(r6[i].wrapping_add(r7[i]));
                acc[i] = acc[i].wrapping_add(a.wrapping_add(b));
            }
        }
        let mut quads = octets.remainder().chunks_exact(4);
        for g in quads.by_ref() {
            make_room(used, 4, acc, total);
            let (r0, r1, r2, r3) = (row(g[0]), row(g[1]), row(g[2]), row(g[3]));
            for i in 0..n {
                acc[i] = acc[i].wrapping_add(
                    r0[i]
                        .wrapping_add(r1[i])
                        .wrapping_add(r2[i].wrapping_add(r3[i])),
                );
            }
        }
        for &offset in quads.remainder() {
            make_room(used, 1, acc, total);
            let r = row(offset);
            for i in 0..n {
                acc[i] = acc[i].wrapping_add(r[i]);
            }
        }
        for &(offset, w) in weighted {
            make_room(used, w, acc, total);
            let r = row(offset);
            // `w ≤ 256`, so every shift is at most 8 and `q << 8 < 2³²`: each form is `w · q`
            let shifts = if MULTIPLY_BY_SHIFTS {
                shifts_of(w)
            } else {
                None
            };
            match shifts {
                Some(Shifts::One(a)) => {
                    for i in 0..n {
                        acc[i] = acc[i].wrapping_add(r[i] << a);
                    }
                }
                Some(Shifts::Sum(a, b)) => {
                    for i in 0..n {
                        acc[i] = acc[i].wrapping_add((r[i] << a).wrapping_add(r[i] << b));
                    }
                }
                Some(Shifts::Difference(a, b)) => {
                    for i in 0..n {
                        acc[i] = acc[i].wrapping_add((r[i] << a).wrapping_sub(r[i] << b));
                    }
                }
                None => {
                    for i in 0..n {
                        acc[i] = acc[i].wrapping_add(w.wrapping_mul(r[i]));
                    }
                }
            }
        }
    }

    /// Widens what the lanes hold into `total` (and zeroes them).
    pub(in crate::model) fn widen_into(&mut self, total: &mut [u64]) {
        widen(&mut self.acc[..total.len()], total);
        self.used = 0;
    }
}

/// `total += acc`, and `acc` zeroed.
#[inline(always)]
fn widen(acc: &mut [u32], total: &mut [u64]) {
    for (t, a) in total.iter_mut().zip(acc.iter_mut()) {
        *t += u64::from(*a);
        *a = 0;
    }
}

/// One tap of a block evaluated by [`HistogramModel::evaluate_q_block`](crate::model::HistogramModel):
/// its dense runs, how far along them the table's walk is, its lanes and its exact sums.
#[derive(Default)]
pub(in crate::model) struct QBlockTap {
    pub(in crate::model) runs: QRuns,
    /// Runs of `runs.ones` and `runs.weighted` already added.
    pub(in crate::model) done: (usize, usize),
    pub(in crate::model) lanes: QLanes,
    pub(in crate::model) total: Vec<u64>,
    /// `1 / (samples · dims)` of the tap.
    pub(in crate::model) scale: f64,
}

impl QBlockTap {
    /// Adds the tap's runs of the rows whose offsets are below `end` (those above the
    /// ones already added): the next stretch of the table.
    #[inline(always)]
    pub(in crate::model) fn add_below(&mut self, q: &[u32], end: u32) {
        let ones = &self.runs.ones[self.done.0..];
        let weighted = &self.runs.weighted[self.done.1..];
        // a stretch holds a few of a tap's runs: a scan from where the last one ended beats a
        // binary search (whose dependent loads miss the cache)
        let k = ones.iter().position(|&o| o >= end).unwrap_or(ones.len());
        let m = weighted
            .iter()
            .position(|&(o, _)| o >= end)
            .unwrap_or(weighted.len());
        self.lanes
            .add(q, &ones[..k], &weighted[..m], &mut self.total);
        self.done.0 += k;
        self.done.1 += m;
    }
}
