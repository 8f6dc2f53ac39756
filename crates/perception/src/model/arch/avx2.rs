//! The AVX2 level (x86-64-v3: AVX2, FMA, BMI2).
//!
//! Every column is summed exactly in integers, 32 classes at a time: per two runs and byte
//! `p` of the fixed-point delta `q`, the runs' bytes are interleaved (`vpunpck*bw`: one
//! 16-bit lane per class holding both runs' bytes), and `vpmaddubsw` forms
//! `count_a · byte_a + count_b · byte_b` per class, added in 16-bit lanes (widened to 32 bits
//! before they could overflow). The bytes come from the plan's [`PlaneTable`] (the three byte
//! planes of each column's `q`), or, for the nibble-coded columns (every count below 16), by
//! an in-lane lookup (`vpshufb`, 16 entries) of their counts in the [`NibbleTable`], a third
//! of the bytes. The same integers as the scalar reference, so the same bits.
//!
//! Every entry point is a safe method of the witness [`Avx2`], which only exists where the CPU
//! has the features.

use std::arch::x86_64::*;

#[cfg(test)]
use super::portable::combine;
use super::portable::{PairedRuns, PlaneTable, Slot, WideSums, PLANE_CHUNK};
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

/// The nibble-coded columns' counts, one byte per class, for the AVX2 kernel: `[class chunk
/// of 32][column][32 bytes]`, so that one pass over a chunk reads each run's 32 bytes from a
/// slab of the table that is walked in column order (a tap's runs are sorted by column).
/// Columns that are not nibble-coded stay zero here.
#[derive(Debug, Clone, Default)]
pub(in crate::model) struct NibbleTable {
    data: Vec<[u8; CHUNK]>,
    n_columns: usize,
    n_chunks: usize,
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
        let (n_columns, n_chunks) = (column_code.len(), n_classes.div_ceil(CHUNK));
        let mut data = vec![[0u8; CHUNK]; n_columns * n_chunks];
        for (col, &code) in column_code.iter().enumerate() {
            if code != ColumnCode::Nibble {
                continue;
            }
            let column = &dense_code[col * lines..(col + 1) * lines];
            for c in 0..n_classes {
                let byte = column[c / 64].0[crate::model::code_pos(c % 64)];
                data[(c / CHUNK) * n_columns + col][c % CHUNK] = byte;
            }
        }
        Self {
            data,
            n_columns,
            n_chunks,
        }
    }

    #[allow(dead_code)]
    pub(in crate::model) fn is_empty(&self) -> bool {
        self.data.is_empty()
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

    /// `sums[i] = Σ count · q(class 32 · chunk + i)` over the prepared runs, from `table`'s
    /// slab of `chunk`: the same integers as
    /// [`plane_sums_chunk`](super::portable::plane_sums_chunk). Panics when the runs do not
    /// [`fit`](PairedRuns::fit) the table or `chunk` is not one of its chunks.
    #[cfg(test)] // the tests' whole-chunk form of the windowed kernel
    #[inline(always)]
    pub(in crate::model) fn plane_sums_chunk(
        self,
        table: &PlaneTable,
        runs: &PairedRuns,
        chunk: usize,
        sums: &mut [u64; PLANE_CHUNK],
    ) {
        let mut wide = [[0u32; PLANE_CHUNK]; 3];
        self.plane_add_windows(table, runs, 0..runs.windows.len(), chunk, &mut wide);
        combine(&wide, sums);
    }

    /// `wide[p][i] += Σ count · byte p of q(class 32 · chunk + i)` over the runs of the
    /// windows `windows`, from `table`'s slab of `chunk`. Panics when the runs do not
    /// [`fit`](PairedRuns::fit) the table, `chunk` is not one of its chunks or `windows` is
    /// not a range of the runs' windows.
    #[inline(always)]
    pub(in crate::model) fn plane_add_windows(
        self,
        table: &PlaneTable,
        runs: &PairedRuns,
        windows: std::ops::Range<usize>,
        chunk: usize,
        wide: &mut WideSums,
    ) {
        assert!(runs.fit(table));
        let slab = table.slab(chunk);
        let windows = &runs.windows[windows];
        // SAFETY: the witness proves the CPU features; `fit` checked every column against
        // the slab's length (one slot per column), and the windows are `prepare`'s.
        unsafe { plane_add_windows(slab, runs, windows, wide) }
    }
}

impl Avx2 {
    /// `wide[p][i] += Σ count · byte p of q(code of class 32 · chunk + i)` over the runs of
    /// the windows `windows` (nibble-coded columns), looked up from their count bytes in
    /// `table` (`code_q`: `q` per count; only its first 16 entries are read). Panics when the
    /// runs do not fit the table or `windows` is not a range of their windows.
    #[inline(always)]
    pub(in crate::model) fn nibble_add_windows(
        self,
        table: &NibbleTable,
        code_q: &[u32; CODE_LUT],
        runs: &PairedRuns,
        windows: std::ops::Range<usize>,
        chunk: usize,
        wide: &mut WideSums,
    ) {
        assert!(runs.fit_columns(table.n_columns) && chunk < table.n_chunks);
        let slab = &table.data[chunk * table.n_columns..(chunk + 1) * table.n_columns];
        let windows = &runs.windows[windows];
        // SAFETY: the witness proves the CPU features; every column indexes the slab.
        unsafe { nibble_add_windows(slab, code_q, runs, windows, wide) }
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

/// See [`Avx2::nibble_add_windows`].
///
/// # Safety
/// The CPU has AVX2; every pair's columns index `slab`, and the windows lie inside the pairs.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn nibble_add_windows(
    slab: &[[u8; CHUNK]],
    code_q: &[u32; CODE_LUT],
    runs: &PairedRuns,
    windows: &[(u32, u32)],
    out: &mut WideSums,
) {
    let luts: [__m256i; 3] = std::array::from_fn(|p| {
        let bytes: [u8; 16] = std::array::from_fn(|n| (code_q[n] >> (8 * p)) as u8);
        // SAFETY: 16 bytes.
        let lane = unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) };
        _mm256_broadcastsi128_si256(lane)
    });
    let base = slab.as_ptr();
    let mut wide = [[_mm256_setzero_si256(); 4]; 3];
    for &(start, end) in windows {
        let mut acc = [[_mm256_setzero_si256(); 2]; 3];
        for i in start as usize..end as usize {
            // SAFETY: the windows lie inside the pairs.
            let pair = unsafe { runs.pairs.get_unchecked(i) };
            if let Some(ahead) = runs.pairs.get(i + PREFETCH_PAIRS) {
                // SAFETY: prefetch never faults; the rows are inside the slab anyway.
                unsafe {
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.a as usize).cast());
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.b as usize).cast());
                }
            }
            // SAFETY: both columns index the slab (checked by the caller).
            let (va, vb) = unsafe {
                (
                    _mm256_loadu_si256(base.add(pair.a as usize).cast()),
                    _mm256_loadu_si256(base.add(pair.b as usize).cast()),
                )
            };
            let (lo, hi) = (_mm256_unpacklo_epi8(va, vb), _mm256_unpackhi_epi8(va, vb));
            let w = _mm256_set1_epi16(i16::from_le_bytes(pair.weights));
            for (a, lut) in acc.iter_mut().zip(&luts) {
                let ql = _mm256_shuffle_epi8(*lut, lo);
                let qh = _mm256_shuffle_epi8(*lut, hi);
                a[0] = _mm256_add_epi16(a[0], _mm256_maddubs_epi16(ql, w));
                a[1] = _mm256_add_epi16(a[1], _mm256_maddubs_epi16(qh, w));
            }
        }
        for (wp, ap) in wide.iter_mut().zip(&acc) {
            for (h, &a) in ap.iter().enumerate() {
                let low = _mm256_cvtepu16_epi32(_mm256_castsi256_si128(a));
                let high = _mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(a));
                wp[2 * h] = _mm256_add_epi32(wp[2 * h], low);
                wp[2 * h + 1] = _mm256_add_epi32(wp[2 * h + 1], high);
            }
        }
    }
    for (o, wp) in out.iter_mut().zip(wide) {
        // SAFETY: the CPU has AVX2.
        unsafe { add_plane(o, wp) };
    }
}

/// Pairs of runs prefetched ahead of the pair being added.
const PREFETCH_PAIRS: usize = 8;

/// See [`Avx2::plane_add_windows`].
///
/// # Safety
/// The CPU has AVX2; every pair's columns index `slab`, and the windows lie inside the pairs.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn plane_add_windows(
    slab: &[Slot],
    runs: &PairedRuns,
    windows: &[(u32, u32)],
    out: &mut WideSums,
) {
    let base = slab.as_ptr();
    // per plane: classes 0..8, 16..24 | 8..16, 24..32, as 32-bit sums
    let mut wide = [[_mm256_setzero_si256(); 2]; 3];
    let mut wide_hi = [[_mm256_setzero_si256(); 2]; 3];
    for &(start, end) in windows {
        let mut acc = [[_mm256_setzero_si256(); 2]; 3];
        let (start, end) = (start as usize, end as usize);
        for i in start..end {
            // SAFETY: the windows lie inside the pairs.
            let pair = unsafe { runs.pairs.get_unchecked(i) };
            // the slots are scattered over a slab larger than L1: ask for the slots a few
            // pairs ahead (a hint; no effect on results)
            if let Some(ahead) = runs.pairs.get(i + PREFETCH_PAIRS) {
                // SAFETY: prefetch never faults; the slots are inside the slab anyway.
                unsafe {
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.a as usize).cast());
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.a as usize).cast::<i8>().add(64));
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.b as usize).cast());
                    _mm_prefetch::<_MM_HINT_T0>(base.add(ahead.b as usize).cast::<i8>().add(64));
                }
            }
            let w = _mm256_set1_epi16(i16::from_le_bytes(pair.weights));
            // SAFETY: both columns index the slab (checked by the caller).
            let (a, b) = unsafe { (&*base.add(pair.a as usize), &*base.add(pair.b as usize)) };
            for (p, acc) in acc.iter_mut().enumerate() {
                // SAFETY: each plane is 32 bytes.
                let (va, vb) = unsafe {
                    (
                        _mm256_load_si256(a.0[p].as_ptr().cast()),
                        _mm256_load_si256(b.0[p].as_ptr().cast()),
                    )
                };
                let (lo, hi) = (_mm256_unpacklo_epi8(va, vb), _mm256_unpackhi_epi8(va, vb));
                acc[0] = _mm256_add_epi16(acc[0], _mm256_maddubs_epi16(lo, w));
                acc[1] = _mm256_add_epi16(acc[1], _mm256_maddubs_epi16(hi, w));
            }
        }
        for ((wl, wh), ap) in wide.iter_mut().zip(&mut wide_hi).zip(&acc) {
            for h in 0..2 {
                let low = _mm256_cvtepu16_epi32(_mm256_castsi256_si128(ap[h]));
                let high = _mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(ap[h]));
                wl[h] = _mm256_add_epi32(wl[h], low);
                wh[h] = _mm256_add_epi32(wh[h], high);
            }
        }
    }
    for ((o, wl), wh) in out.iter_mut().zip(wide).zip(wide_hi) {
        // acc[0] (lo): lane 0 classes 0..8, lane 1 classes 16..24; acc[1] (hi): 8..16, 24..32.
        // cvtepu16 of the low 128 bits gives lane 0's classes, of the high 128 bits lane 1's.
        // SAFETY: the CPU has AVX2.
        unsafe { add_plane(o, [wl[0], wh[0], wl[1], wh[1]]) };
    }
}
