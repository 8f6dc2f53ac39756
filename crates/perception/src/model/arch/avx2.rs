//! The AVX2 level (x86-64-v3: AVX2, FMA, BMI2).
//!
//! The nibble-coded columns (every training count below 16, most of a paper model's columns)
//! are summed exactly in integers: per 32 classes and two runs, the runs' count bytes are
//! interleaved (`vpunpck*bw`: one 16-bit lane per class holding both runs' codes), each code
//! is mapped to one byte of its fixed-point delta `q` by an in-lane lookup (`vpshufb`, 16
//! entries, one per delta byte), and `vpmaddubsw` forms `count_a · byte_a + count_b · byte_b`
//! per class, added in 16-bit lanes (widened to 32 bits before they could overflow). The other
//! columns are added from their f32 rows in f64 (exact: every stored delta is a multiple of
//! the fixed-point unit), compiled for this level by [`Avx2::vectorize`].
//!
//! Every entry point is a safe method of the witness [`Avx2`], which only exists where the CPU
//! has the features.

use std::arch::x86_64::*;

use crate::model::{CodeLine, ColumnCode, CODE_LUT};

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

/// Classes per lookup vector.
const CHUNK: usize = 32;

/// Largest count of one run in the kernel: two runs' `count · byte` must fit a signed 16-bit
/// lane (`255 · (64 + 64) < 2¹⁵`); longer runs are split.
const MAX_RUN: u32 = 64;

/// Pairs of rows prefetched ahead of the pair being added.
const PREFETCH_PAIRS: usize = 12;

/// Largest sum of counts added into the 16-bit lanes between two widenings:
/// `255 · 257 = 65535`, the largest unsigned 16-bit value.
const WINDOW: u32 = 257;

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

/// A pair of runs for the kernel: their columns and their counts packed as the two signed
/// bytes of `vpmaddubsw`'s second operand.
#[derive(Debug, Clone, Copy, Default)]
pub(in crate::model) struct RunPair {
    a: u32,
    b: u32,
    weights: i16,
}

/// A tap's nibble-column runs prepared for [`Avx2::nibble_sums`]: pairs, and the pair ranges
/// whose counts fit the 16-bit lanes together.
#[derive(Debug, Default)]
pub(in crate::model) struct PairedRuns {
    pairs: Vec<RunPair>,
    windows: Vec<(u32, u32)>,
    weight_sum: u64,
}

impl PairedRuns {
    /// Pairs the runs `(column, count)` (every column below `n_columns`), splitting counts
    /// above [`MAX_RUN`].
    pub(in crate::model) fn prepare(&mut self, runs: &[(u32, u32)]) {
        self.pairs.clear();
        self.windows.clear();
        self.weight_sum = runs.iter().map(|&(_, w)| u64::from(w)).sum();
        let mut pending: Option<(u32, u32)> = None;
        let (mut start, mut sum) = (0u32, 0u32);
        let mut push = |this: &mut Self, a: (u32, u32), b: (u32, u32)| {
            let w = a.1 + b.1;
            if sum + w > WINDOW {
                this.windows.push((start, this.pairs.len() as u32));
                (start, sum) = (this.pairs.len() as u32, 0);
            }
            sum += w;
            this.pairs.push(RunPair {
                a: a.0,
                b: b.0,
                weights: i16::from_le_bytes([a.1 as u8, b.1 as u8]),
            });
        };
        for &(col, count) in runs {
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
        if !self.pairs.is_empty() {
            self.windows.push((start, self.pairs.len() as u32));
        }
    }

    /// Whether the kernel's 32-bit sums hold these runs: `255 · Σ counts < 2³²`.
    pub(in crate::model) fn fit(&self) -> bool {
        self.weight_sum * 255 <= u64::from(u32::MAX)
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

    /// `total[c] += Σ count · q(code of class c)` over the prepared runs (`code_q`: `q` per
    /// count; only its first 16 entries are read). Panics when a run's column is outside the
    /// table or `total` has more entries than the table has classes.
    pub(in crate::model) fn nibble_sums(
        self,
        table: &NibbleTable,
        code_q: &[u32; CODE_LUT],
        runs: &PairedRuns,
        total: &mut [u64],
    ) {
        assert!(total.len() <= table.n_chunks * CHUNK && runs.fit());
        assert!(runs
            .pairs
            .iter()
            .all(|p| (p.a as usize) < table.n_columns && (p.b as usize) < table.n_columns));
        assert!(runs
            .windows
            .iter()
            .all(|&(s, e)| s <= e && e as usize <= runs.pairs.len()));
        // SAFETY: the witness proves the CPU features; the columns were checked just above.
        unsafe { nibble_sums(table, code_q, runs, total) }
    }
}

/// See [`Avx2::nibble_sums`].
///
/// # Safety
/// The CPU has AVX2; every pair's columns are below `table.n_columns`, the windows lie inside
/// the pairs, and `total.len() ≤ 32 · table.n_chunks`.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn nibble_sums(
    table: &NibbleTable,
    code_q: &[u32; CODE_LUT],
    runs: &PairedRuns,
    total: &mut [u64],
) {
    let luts: [__m256i; 3] = std::array::from_fn(|p| {
        let bytes: [u8; 16] = std::array::from_fn(|n| (code_q[n] >> (8 * p)) as u8);
        // SAFETY: 16 bytes.
        let lane = unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) };
        _mm256_broadcastsi128_si256(lane)
    });
    let n = total.len();
    for chunk in 0..n.div_ceil(CHUNK) {
        // per plane: classes 0..8, 16..24 | 8..16, 24..32 of the chunk, as 32-bit sums
        let mut wide = [[_mm256_setzero_si256(); 4]; 3];
        // SAFETY: the chunk's slab holds `n_columns` entries.
        let slab = unsafe { table.data.as_ptr().add(chunk * table.n_columns) };
        for &(start, end) in &runs.windows {
            let mut acc = [[_mm256_setzero_si256(); 2]; 3];
            let (start, end) = (start as usize, end as usize);
            for (i, pair) in runs.pairs[start..end].iter().enumerate() {
                // the rows are scattered over a table far larger than L2: ask for the rows
                // a few pairs ahead (a hint; no effect on results)
                if let Some(ahead) = runs.pairs.get(start + i + PREFETCH_PAIRS) {
                    // SAFETY: prefetch never faults; the rows are inside the slab anyway.
                    unsafe {
                        _mm_prefetch::<_MM_HINT_T0>(slab.add(ahead.a as usize).cast());
                        _mm_prefetch::<_MM_HINT_T0>(slab.add(ahead.b as usize).cast());
                    }
                }
                // SAFETY: both columns are inside the slab (checked by the caller).
                let (va, vb) = unsafe {
                    (
                        _mm256_loadu_si256(slab.add(pair.a as usize).cast()),
                        _mm256_loadu_si256(slab.add(pair.b as usize).cast()),
                    )
                };
                let (lo, hi) = (_mm256_unpacklo_epi8(va, vb), _mm256_unpackhi_epi8(va, vb));
                let w = _mm256_set1_epi16(pair.weights);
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
        let mut sums = [[0u32; CHUNK]; 3];
        for (s, wp) in sums.iter_mut().zip(&wide) {
            // wide[.][0]: classes 0..8, [1]: 16..24, [2]: 8..16, [3]: 24..32
            for (v, &first) in wp.iter().zip(&[0usize, 16, 8, 24]) {
                // SAFETY: 8 u32 into the 32-entry array from `first` (at most 24).
                unsafe { _mm256_storeu_si256(s[first..].as_mut_ptr().cast(), *v) };
            }
        }
        let classes = chunk * CHUNK..n.min((chunk + 1) * CHUNK);
        for (j, t) in total[classes].iter_mut().enumerate() {
            *t += u64::from(sums[0][j])
                + (u64::from(sums[1][j]) << 8)
                + (u64::from(sums[2][j]) << 16);
        }
    }
}
