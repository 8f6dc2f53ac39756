//! The AVX2 level (x86-64-v3: AVX2, FMA, BMI2).
//!
//! Every column is summed exactly in integers from the plan's [`PlaneTable`] (the three byte
//! planes of each fixed-point delta `q`, 32 classes per slot): per two runs and plane, the
//! runs' delta bytes are interleaved (`vpunpck*bw`: one 16-bit lane per class holding both
//! runs' bytes), and `vpmaddubsw` forms `count_a · byte_a + count_b · byte_b` per class,
//! added in 16-bit lanes (widened to 32 bits before they could overflow) — the same integers
//! as the plain-loop kernel of the portable level and the scalar reference.
//!
//! Every entry point is a safe method of the witness [`Avx2`], which only exists where the CPU
//! has the features.

use std::arch::x86_64::*;

use super::portable::{PairedRuns, PlaneTable, Slot, PLANE_CHUNK};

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
    #[inline(always)]
    pub(in crate::model) fn plane_sums_chunk(
        self,
        table: &PlaneTable,
        runs: &PairedRuns,
        chunk: usize,
        sums: &mut [u64; PLANE_CHUNK],
    ) {
        assert!(runs.fit(table));
        let slab = table.slab(chunk);
        // SAFETY: the witness proves the CPU features; `fit` checked every column against
        // the slab's length (one slot per column), and the windows are `prepare`'s.
        unsafe { plane_sums_chunk(slab, runs, sums) }
    }
}

/// Pairs of runs prefetched ahead of the pair being added.
const PREFETCH_PAIRS: usize = 8;

/// See [`Avx2::plane_sums_chunk`].
///
/// # Safety
/// The CPU has AVX2; every pair's columns index `slab`, and the windows lie inside the pairs.
#[target_feature(enable = "avx2,fma,bmi1,bmi2")]
unsafe fn plane_sums_chunk(slab: &[Slot], runs: &PairedRuns, sums: &mut [u64; PLANE_CHUNK]) {
    let base = slab.as_ptr();
    // per plane: classes 0..8, 16..24 | 8..16, 24..32, as 32-bit sums
    let mut wide = [[_mm256_setzero_si256(); 2]; 3];
    let mut wide_hi = [[_mm256_setzero_si256(); 2]; 3];
    for &(start, end) in &runs.windows {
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
    let mut planes = [[0u32; PLANE_CHUNK]; 3];
    for ((s, wl), wh) in planes.iter_mut().zip(&wide).zip(&wide_hi) {
        // acc[0] (lo): lane 0 classes 0..8, lane 1 classes 16..24; acc[1] (hi): 8..16, 24..32.
        // cvtepu16 of the low 128 bits gives lane 0's classes, of the high 128 bits lane 1's.
        let order = [(wl[0], 0usize), (wh[0], 16), (wl[1], 8), (wh[1], 24)];
        for (v, first) in order {
            // SAFETY: 8 u32 into the 32-entry array from `first` (at most 24).
            unsafe { _mm256_storeu_si256(s[first..].as_mut_ptr().cast(), v) };
        }
    }
    for (i, t) in sums.iter_mut().enumerate() {
        *t = u64::from(planes[0][i])
            + (u64::from(planes[1][i]) << 8)
            + (u64::from(planes[2][i]) << 16);
    }
}
