//! The AVX2 level (x86-64-v3: AVX2, FMA, BMI2).
//!
//! Every column is summed exactly in integers, 32 classes at a time: per two runs and byte
//! `p` of the fixed-point delta `q`, the runs' bytes are interleaved (`vpunpck*bw`: one
//! 16-bit lane per class holding both runs' bytes), and `vpmaddubsw` forms
//! `count_a · byte_a + count_b · byte_b` per class, added in 16-bit lanes (widened to 32 bits
//! before they could overflow). The bytes come from the plan's [`PlaneTable`] (the three byte
//! planes of each column's `q`, for the columns with a count of 16 or more), or, for the
//! nibble-coded columns (every count below 16), by an in-lane lookup (`vpshufb`, 16 entries)
//! of their counts, two per byte, in the [`NibbleTable`], a sixth of the bytes. Both tables
//! hold a column's classes together, and a tap's runs are added two pairs at a time into every
//! class chunk at once (the 16-bit sums of all chunks kept in L1), so each run reads one
//! contiguous stretch of the table. The same integers as the scalar reference, so the same
//! bits.
//!
//! Every entry point is a safe method of the witness [`Avx2`], which only exists where the CPU
//! has the features.

use std::arch::x86_64::*;

use super::portable::{PairedRuns, PlaneTable, RunPair, Slot, WideSums, PLANE_CHUNK};
use crate::model::{CodeLine, ColumnCode, CODE_LUT};

/// Classes per lookup vector of the nibble kernel.
const CHUNK: usize = PLANE_CHUNK;

/// The features of the level, as `is_x86_feature_detected!` names them.
fn features() -> [(&'static str, bool); 3] {
    [
        ("avx2", std::arch::is_x86_feature_detected!("avx2")),
        ("fma", std::arch::is_x86_feature_detected!("fma")),
        ("bmi2", std::arch::is_x86_feature_detected!("bmi2")),
    ]
}

/// The features of the level this CPU lacks.
pub(super) fn missing_features() -> Vec<&'static str> {
    features()
        .into_iter()
        .filter(|&(_, has)| !has)
        .map(|(name, _)| name)
        .collect()
}

/// Witness that the CPU has AVX2, FMA and BMI2 (zero-sized; only [`Avx2::new`] makes one).
#[derive(Debug, Clone, Copy)]
pub(in crate::model) struct Avx2(());

/// The nibble-coded columns' counts, two classes per byte, for the AVX2 kernel: `[column][64
/// classes][32 bytes]`, a column's classes together, as in the [`PlaneTable`]; byte `j` of
/// 64-class group `m` holds class `64 m + j` in its low nibble and class `64 m + 32 + j` in its
/// high nibble (so one 32-byte load brings two 32-class chunks). Columns that are not
/// nibble-coded stay zero here.
#[derive(Debug, Clone, Default)]
pub(in crate::model) struct NibbleTable {
    data: Vec<[u8; CHUNK]>,
    n_columns: usize,
    /// 32-class chunks (of the sums).
    n_chunks: usize,
    /// 64-class groups per column (`n_chunks` / 2, rounded up).
    n_groups: usize,
}

impl NibbleTable {
    /// Built from the byte codes of the plan (`lines` 64-class lines per column, class
    /// `64 L + c` at byte `code_pos(c)` of line `L`); empty when there are none.
    pub(in crate::model) fn build(
        column_code: &[ColumnCode],
        dense_code: &[CodeLine],
        lines: usize,
        n_classes: usize,
    ) -> Self {
        if dense_code.is_empty() {
            return Self::default();
        }
        let n_columns = column_code.len();
        let n_chunks = n_classes.div_ceil(CHUNK);
        let n_groups = n_chunks.div_ceil(2);
        let mut data = vec![[0u8; CHUNK]; n_columns * n_groups];
        for (col, &code) in column_code.iter().enumerate() {
            if code != ColumnCode::Nibble {
                continue;
            }
            let column = &dense_code[col * lines..(col + 1) * lines];
            for c in 0..n_classes {
                let count = column[c / 64].0[crate::model::code_pos(c % 64)];
                debug_assert!(count < 16);
                let half = (c / CHUNK) % 2;
                data[col * n_groups + c / (2 * CHUNK)][c % CHUNK] |= count << (4 * half);
            }
        }
        Self {
            data,
            n_columns,
            n_chunks,
            n_groups,
        }
    }

    pub(in crate::model) fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The model's columns (the nibble-coded ones hold counts, the others zeros).
    pub(in crate::model) fn n_columns(&self) -> usize {
        self.n_columns
    }
}

impl Avx2 {
    pub(in crate::model) fn new() -> Option<Self> {
        missing_features().is_empty().then_some(Avx2(()))
    }

    /// Runs `f` compiled with AVX2, FMA and BMI2 (inlined into a function with those
    /// features).
    #[inline(always)]
    pub(in crate::model) fn vectorize<R>(self, f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx2,fma,bmi1,bmi2")]
        #[inline]
        unsafe fn call<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the witness exists only where the CPU has the features.
        unsafe { call(f) }
    }

    /// `wide[k][p][i] += Σ count · byte p of q(class 32 · k + i)` over all the runs, for every
    /// chunk `k` of the table at once (`wide` has one entry per chunk): each run's column is
    /// read as one contiguous stretch. The same integers as the portable
    /// [`plane_add_windows`](super::portable::plane_add_windows) over every chunk. Panics when
    /// the runs do not fit the table or `wide` is not one entry per chunk.
    pub(in crate::model) fn plane_add_all(
        self,
        table: &PlaneTable,
        runs: &PairedRuns,
        wide: &mut [WideSums],
    ) {
        assert!(runs.fit(table) && wide.len() == table.n_chunks());
        // SAFETY: the witness proves the CPU features; `fit` checked every column against
        // the table's, and `wide` has a chunk's sums per chunk.
        unsafe { plane_add_all(table.slots().as_ptr(), table.n_chunks(), runs, wide) }
    }
}

impl Avx2 {
    /// Bit `j` set where `chunk[j]` is not zero (`chunk` has 64 cells): two byte compares
    /// and two mask moves.
    #[inline(always)]
    pub(in crate::model) fn occupied(self, chunk: &[u8]) -> u64 {
        let chunk: &[u8; 64] = chunk[..64].try_into().expect("64 cells");
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn occupied(chunk: &[u8; 64]) -> u64 {
            let zero = _mm256_setzero_si256();
            // SAFETY: 64 bytes.
            let (lo, hi) = unsafe {
                (
                    _mm256_loadu_si256(chunk.as_ptr().cast()),
                    _mm256_loadu_si256(chunk.as_ptr().add(32).cast()),
                )
            };
            let empty_lo = _mm256_movemask_epi8(_mm256_cmpeq_epi8(lo, zero)) as u32;
            let empty_hi = _mm256_movemask_epi8(_mm256_cmpeq_epi8(hi, zero)) as u32;
            !(u64::from(empty_lo) | (u64::from(empty_hi) << 32))
        }
        // SAFETY: the witness proves the CPU has AVX2.
        unsafe { occupied(chunk) }
    }

    /// `wide[k][p][i] += Σ count · byte p of q(code of class 32 · k + i)` over the runs
    /// (nibble-coded columns), for every chunk `k` at once (`wide` has one entry per chunk),
    /// looked up from their count bytes in `table` (`code_q`: `q` per count; only its first 16
    /// entries are read). Panics when the runs do not fit the table or `wide` is not one entry
    /// per chunk.
    pub(in crate::model) fn nibble_add_all(
        self,
        table: &NibbleTable,
        code_q: &[u32; CODE_LUT],
        runs: &PairedRuns,
        wide: &mut [WideSums],
    ) {
        assert!(runs.fit_columns(table.n_columns) && wide.len() == table.n_chunks);
        debug_assert!(table.n_groups == table.n_chunks.div_ceil(2));
        // SAFETY: the witness proves the CPU features; every column is in the table, and
        // `wide` has a chunk's sums per chunk.
        unsafe { nibble_add_all(table.data.as_ptr(), table.n_groups, code_q, runs, wide) }
    }
}

/// Adds the four 8-class vectors of one plane (`wide[0]`: classes 0..8, `[1]`: 16..24,
/// `[2]`: 8..16, `[3]`: 24..32) to `out` in class order.
///
/// # Safety
/// The CPU has AVX2.
#[target_feature(enable = "avx2")]
unsafe fn add_plane(out: &mut [u32; CHUNK], v: [__m256i; 4]) {
    for (v, first) in v.into_iter().zip([0usize, 16, 8, 24]) {
        let p = out[first..first + 8].as_mut_ptr().cast::<__m256i>();
        // SAFETY: 8 u32 of the 32-entry array from `first` (at most 24).
        unsafe { _mm256_storeu_si256(p, _mm256_add_epi32(_mm256_loadu_si256(p), v)) };
    }
}

/// Adds one window's 16-bit sums (`acc[2p]`: `vpunpcklbw` order, `acc[2p + 1]`: `vpunpckhbw`)
/// to a chunk's 32-bit sums.
///
/// # Safety
/// The CPU has AVX2.
#[target_feature(enable = "avx2")]
unsafe fn widen_window(acc: &WindowSums, wide: &mut WideSums) {
    for (p, out) in wide.iter_mut().enumerate() {
        let (lo, hi) = (acc[2 * p], acc[2 * p + 1]);
        let v = [
            _mm256_cvtepu16_epi32(_mm256_castsi256_si128(lo)),
            _mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(lo)),
            _mm256_cvtepu16_epi32(_mm256_castsi256_si128(hi)),
            _mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(hi)),
        ];
        // SAFETY: the CPU has AVX2.
        unsafe { add_plane(out, v) };
    }
}

/// The 16-bit sums of one window, per class chunk (`[plane 0 lo, hi, plane 1 lo, …]`).
type WindowSums = [__m256i; 6];

thread_local! {
    /// [`WindowSums`] of every chunk, reused so that a warm call does not allocate.
    static ACC: std::cell::Cell<Vec<WindowSums>> = const { std::cell::Cell::new(Vec::new()) };
}

/// This thread's window sums for `n_chunks` chunks.
fn take_acc(n_chunks: usize) -> Vec<WindowSums> {
    let mut acc = ACC.take();
    // SAFETY: an all-zero `__m256i` is a valid value (no feature is needed to write one).
    acc.resize(n_chunks, unsafe { std::mem::zeroed() });
    acc
}

fn give_back_acc(acc: Vec<WindowSums>) {
    ACC.set(acc);
}

/// Asks for the `bytes` bytes from `at` (one column of a table) a line at a time: a hint,
/// no effect on results (a prefetch never faults).
#[inline(always)]
fn prefetch_column(at: *const i8, bytes: usize) {
    for line in (0..bytes).step_by(64) {
        // SAFETY: prefetching never faults, whatever the address; SSE is x86-64's baseline.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(at.wrapping_add(line)) };
    }
}

/// Pairs ahead of the two being added whose columns the run-by-run kernels ask for.
const PREFETCH_PAIRS: usize = 4;

/// Pairs `i` and `i + 1` of a window ending at `end` as the run-by-run kernels take them
/// (the second weightless, adding nothing, when `i` is the window's last pair): their
/// broadcast weights and the starts of their columns `[a, b]` of each, in a table at `table`
/// holding `stride` entries per column — after asking for the columns of the two pairs
/// [`PREFETCH_PAIRS`] ahead.
///
/// # Safety
/// The CPU has AVX2; every pair's column `c` has its `stride` entries at `table + c · stride`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn two_pairs<T>(
    runs: &PairedRuns,
    i: usize,
    end: usize,
    table: *const T,
    stride: usize,
) -> ([__m256i; 2], [*const T; 4]) {
    for ahead in runs.pairs.iter().skip(i + PREFETCH_PAIRS).take(2) {
        for col in [ahead.a, ahead.b] {
            // SAFETY: the column is in the table (the caller's contract).
            let at = unsafe { table.add(col as usize * stride) };
            prefetch_column(at.cast(), stride * std::mem::size_of::<T>());
        }
    }
    let first = runs.pairs[i];
    let second = if i + 1 < end {
        runs.pairs[i + 1]
    } else {
        RunPair {
            weights: [0, 0],
            ..first
        }
    };
    let weights = [first, second].map(|p| _mm256_set1_epi16(i16::from_le_bytes(p.weights)));
    // SAFETY: the columns are in the table (the caller's contract).
    let columns = [first.a, first.b, second.a, second.b]
        .map(|col| unsafe { table.add(col as usize * stride) });
    (weights, columns)
}

/// Plane `p` of one chunk of columns `a` and `b` as `[lo, hi]` 16-bit lanes of (a's byte,
/// b's byte), in `vpunpcklbw` / `vpunpckhbw` order.
///
/// # Safety
/// The CPU has AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn plane_lanes(a: &Slot, b: &Slot, p: usize) -> [__m256i; 2] {
    // SAFETY: each plane is 32 aligned bytes.
    let (va, vb) = unsafe {
        (
            _mm256_load_si256(a.0[p].as_ptr().cast()),
            _mm256_load_si256(b.0[p].as_ptr().cast()),
        )
    };
    [_mm256_unpacklo_epi8(va, vb), _mm256_unpackhi_epi8(va, vb)]
}

/// See [`Avx2::plane_add_all`].
///
/// # Safety
/// The CPU has AVX2; every pair's column `c` has its `n_chunks` slots at `slots + c ·
/// n_chunks`, and `wide` has `n_chunks` entries.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn plane_add_all(
    slots: *const Slot,
    n_chunks: usize,
    runs: &PairedRuns,
    wide: &mut [WideSums],
) {
    let mut acc = take_acc(n_chunks);
    for &(start, end) in &runs.windows {
        acc.fill([_mm256_setzero_si256(); 6]);
        // two pairs at a time, as in `nibble_add_all`
        for i in (start as usize..end as usize).step_by(2) {
            // SAFETY: every column is in the table (checked by the caller).
            let ([w0, w1], [a0, b0, a1, b1]) =
                unsafe { two_pairs(runs, i, end as usize, slots, n_chunks) };
            for (k, acc) in acc.iter_mut().enumerate() {
                for p in 0..3 {
                    // SAFETY: chunk `k` of the columns is in the table; each plane is 32
                    // aligned bytes.
                    let [x0, x1] = unsafe {
                        [
                            plane_lanes(&*a0.add(k), &*b0.add(k), p),
                            plane_lanes(&*a1.add(k), &*b1.add(k), p),
                        ]
                    };
                    let lo = _mm256_add_epi16(
                        _mm256_maddubs_epi16(x0[0], w0),
                        _mm256_maddubs_epi16(x1[0], w1),
                    );
                    let hi = _mm256_add_epi16(
                        _mm256_maddubs_epi16(x0[1], w0),
                        _mm256_maddubs_epi16(x1[1], w1),
                    );
                    acc[2 * p] = _mm256_add_epi16(acc[2 * p], lo);
                    acc[2 * p + 1] = _mm256_add_epi16(acc[2 * p + 1], hi);
                }
            }
        }
        for (acc, wide) in acc.iter().zip(wide.iter_mut()) {
            // SAFETY: the CPU has AVX2.
            unsafe { widen_window(acc, wide) };
        }
    }
    give_back_acc(acc);
}

/// One 64-class group of the columns at `a` and `b` as lookup indices: per half (the group's
/// first and second 32-class chunk), `[lo, hi]` 16-bit lanes of (a's count, b's count) in
/// `vpunpcklbw` / `vpunpckhbw` order.
///
/// # Safety
/// The CPU has AVX2; both pointers are valid for 32 bytes.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn nibble_halves(
    a: *const [u8; CHUNK],
    b: *const [u8; CHUNK],
    low_nibbles: __m256i,
) -> [[__m256i; 2]; 2] {
    // SAFETY: 32 bytes each (the caller's contract).
    let (va, vb) = unsafe { (_mm256_loadu_si256(a.cast()), _mm256_loadu_si256(b.cast())) };
    let (lo, hi) = (_mm256_unpacklo_epi8(va, vb), _mm256_unpackhi_epi8(va, vb));
    // the high nibbles shift down by 4 within each 16-bit lane
    let (lo4, hi4) = (_mm256_srli_epi16::<4>(lo), _mm256_srli_epi16::<4>(hi));
    [
        [
            _mm256_and_si256(lo, low_nibbles),
            _mm256_and_si256(hi, low_nibbles),
        ],
        [
            _mm256_and_si256(lo4, low_nibbles),
            _mm256_and_si256(hi4, low_nibbles),
        ],
    ]
}

/// See [`Avx2::nibble_add_all`].
///
/// # Safety
/// The CPU has AVX2; every pair's column `c` has its `n_groups` 64-class groups at `data + c ·
/// n_groups`, and `wide` has `2 · n_groups` or `2 · n_groups − 1` entries.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn nibble_add_all(
    data: *const [u8; CHUNK],
    n_groups: usize,
    code_q: &[u32; CODE_LUT],
    runs: &PairedRuns,
    wide: &mut [WideSums],
) {
    let luts: [__m256i; 3] = std::array::from_fn(|p| {
        let bytes: [u8; 16] = std::array::from_fn(|n| (code_q[n] >> (8 * p)) as u8);
        // SAFETY: 16 bytes.
        let lane = unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) };
        _mm256_broadcastsi128_si256(lane)
    });
    let low_nibbles = _mm256_set1_epi8(0x0f);
    // one chunk's sums per half group (the last one only padding when the chunks are odd)
    let mut acc = take_acc(2 * n_groups);
    for &(start, end) in &runs.windows {
        acc.fill([_mm256_setzero_si256(); 6]);
        // two pairs at a time, so that each chunk's sums are loaded and stored once per two
        // (a window of an odd number of pairs ends with its last pair and a weightless one)
        for i in (start as usize..end as usize).step_by(2) {
            // SAFETY: every column is in the table (checked by the caller).
            let ([w0, w1], [a0, b0, a1, b1]) =
                unsafe { two_pairs(runs, i, end as usize, data, n_groups) };
            for (g, acc) in acc.chunks_exact_mut(2).enumerate() {
                // SAFETY: group `g` of the columns is in the table.
                let [x0, x1] = unsafe {
                    [
                        nibble_halves(a0.add(g), b0.add(g), low_nibbles),
                        nibble_halves(a1.add(g), b1.add(g), low_nibbles),
                    ]
                };
                for ((acc, h0), h1) in acc.iter_mut().zip(x0).zip(x1) {
                    for (p, lut) in luts.iter().enumerate() {
                        let lo = _mm256_add_epi16(
                            _mm256_maddubs_epi16(_mm256_shuffle_epi8(*lut, h0[0]), w0),
                            _mm256_maddubs_epi16(_mm256_shuffle_epi8(*lut, h1[0]), w1),
                        );
                        let hi = _mm256_add_epi16(
                            _mm256_maddubs_epi16(_mm256_shuffle_epi8(*lut, h0[1]), w0),
                            _mm256_maddubs_epi16(_mm256_shuffle_epi8(*lut, h1[1]), w1),
                        );
                        acc[2 * p] = _mm256_add_epi16(acc[2 * p], lo);
                        acc[2 * p + 1] = _mm256_add_epi16(acc[2 * p + 1], hi);
                    }
                }
            }
        }
        for (acc, wide) in acc.iter().zip(wide.iter_mut()) {
            // SAFETY: the CPU has AVX2.
            unsafe { widen_window(acc, wide) };
        }
    }
    give_back_acc(acc);
}
