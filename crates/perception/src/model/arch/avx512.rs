//! The AVX-512 level: the byte-code kernel of `HistogramModel::evaluate_coded`. Per 64-class line and four coded
//! rows: the rows' counts (bytes, or one nibble half of a nibble line) are interleaved
//! (unpacks: one dword per class holding its four rows' counts), each byte is mapped to one
//! byte of its fixed-point delta by an in-register lookup (`vpermb` over 64 entries, or
//! `vpermt2b` over 128, one per delta byte), and `vpdpbusd` adds `Σ_rows count · byte` into
//! i32 lanes — 64 table entries per instruction, exact.
//!
//! Every entry point is a safe method of the witness [`Avx512`] (or [`Avx512Sort`]), which
//! exists only where the CPU has the features.
use crate::model::evaluate::CodedRuns;
use crate::model::{CodeLine, ColumnCode, CODE_LUT};
use std::arch::x86_64::*;
use std::mem::MaybeUninit;

/// The features of the level, as `is_x86_feature_detected!` names them.
fn features() -> [(&'static str, bool); 5] {
    [
        ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
        ("avx512bw", std::arch::is_x86_feature_detected!("avx512bw")),
        ("avx512dq", std::arch::is_x86_feature_detected!("avx512dq")),
        (
            "avx512vbmi",
            std::arch::is_x86_feature_detected!("avx512vbmi"),
        ),
        (
            "avx512vnni",
            std::arch::is_x86_feature_detected!("avx512vnni"),
        ),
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

/// Witness that the CPU has AVX-512 F/BW/DQ/VBMI/VNNI (zero-sized; only [`Avx512::new`]
/// makes one).
#[derive(Debug, Clone, Copy)]
pub(in crate::model) struct Avx512(());

/// Witness that the CPU also has AVX-512 VBMI2 (sorting runs while binning, [`sort_chunk`]).
#[derive(Debug, Clone, Copy)]
pub(in crate::model) struct Avx512Sort(());

impl Avx512 {
    pub(in crate::model) fn new() -> Option<Self> {
        missing_features().is_empty().then_some(Avx512(()))
    }

    /// The sorting witness, where the CPU has VBMI2.
    pub(in crate::model) fn sorter(self) -> Option<Avx512Sort> {
        std::arch::is_x86_feature_detected!("avx512vbmi2").then_some(Avx512Sort(()))
    }

    /// Runs `f` compiled with AVX-512 F/BW/DQ (inlined into a function with those features).
    #[inline(always)]
    pub(in crate::model) fn vectorize<R>(self, f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx512f,avx512bw,avx512dq")]
        #[inline]
        unsafe fn call<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the witness exists only where the CPU has the features.
        unsafe { call(f) }
    }

    /// [`dense_sums`]; panics where a row lies outside its table or a count does not fit.
    pub(in crate::model) fn dense_sums(
        self,
        tables: &Tables,
        planes: &[[u8; CODE_LUT]; 3],
        runs: &CodedRuns,
        total: &mut [u64],
        partial: &mut Vec<[i32; 16]>,
    ) {
        check_weights(runs);
        // SAFETY: the witness proves the CPU features; counts were checked just above.
        unsafe { dense_sums(tables, planes, runs, total, partial) }
    }

    /// [`dense_sums_by_line`]; panics as [`Avx512::dense_sums`] does.
    pub(in crate::model) fn dense_sums_by_line(
        self,
        tables: &Tables,
        planes: &[[u8; CODE_LUT]; 3],
        runs: &[CodedRuns],
        out: &mut [MaybeUninit<f64>],
        finish: (&[f64], f64, &[f64]),
    ) {
        runs.iter().for_each(check_weights);
        // SAFETY: the witness proves the CPU features; counts were checked just above.
        unsafe { dense_sums_by_line(tables, planes, runs, out, finish) }
    }

    /// [`finish`].
    pub(in crate::model) fn finish(
        self,
        out: &mut [f64],
        total: &[u64],
        base: &[f64],
        unit: f64,
        scale: f64,
    ) {
        // SAFETY: the witness proves the CPU features; `finish` asserts the lengths.
        unsafe { finish(out, total, base, unit, scale) }
    }
}

impl Avx512Sort {
    /// Runs `f` compiled with AVX-512 F/BW/DQ/VBMI/VBMI2.
    #[inline(always)]
    pub(in crate::model) fn vectorize<R>(self, f: impl FnOnce() -> R) -> R {
        #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vbmi2")]
        #[inline]
        unsafe fn call<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the witness exists only where the CPU has the features.
        unsafe { call(f) }
    }

    /// [`sort_chunk`]; panics unless `cells` has 64 entries, `col0` is a column of `codes`
    /// and every list of `runs` has room for 64 more entries.
    pub(in crate::model) fn sort_chunk(
        self,
        runs: &mut CodedRuns,
        codes: &[ColumnCode],
        row_bytes: &[u32; 3],
        col0: u32,
        cells: &[u8],
        occupied: u64,
    ) {
        // SAFETY: the witness proves the CPU features; `sort_chunk` asserts the rest.
        unsafe { sort_chunk(runs, codes, row_bytes, col0, cells, occupied) }
    }

    /// [`occupied`].
    pub(in crate::model) fn occupied(self, cells: &[u8]) -> u64 {
        // SAFETY: the witness proves the CPU features; `occupied` asserts the length.
        unsafe { occupied(cells) }
    }
}

/// Asserts what the kernel's signed-byte weights and i32 lanes need: every count ≤ 127 and
/// `255 · Σ counts < 2³¹`.
fn check_weights(runs: &CodedRuns) {
    let mut sum = 0u64;
    for v in 0..4 {
        for &w in runs.rows(v).1 {
            assert!(
                w <= 127,
                "a count above 127 does not fit the AVX-512 kernel"
            );
            sum += u64::from(w);
        }
    }
    assert!(
        sum * 255 < i32::MAX as u64,
        "too many samples for the AVX-512 kernel"
    );
}

/// The occupied cells of one 64-cell chunk of a dim (`occupied`: bit `j` set where
/// `cells[j] > 0`; cell `j` is column `col0 + j`), sorted into `runs` by their columns'
/// codes (`codes`, one per column) without a branch per cell: per code, a compare mask
/// compresses the cells' indices and counts (VBMI2), the indices become the byte offsets
/// of the rows (`(col0 + j) · row_bytes[v]`, 16 per instruction) and both are stored whole.
///
/// # Safety
/// The CPU must have what [`Avx512::sorter`] checks; `cells` has 64 entries; `col0` is
/// a column of `codes`; every list of `runs` has room for 64 more entries.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vbmi2")]
unsafe fn sort_chunk(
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
                let j = _mm512_cvtepu8_epi32(_mm_loadu_si128(index.as_ptr().add(16 * b).cast()));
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
unsafe fn occupied(cells: &[u8]) -> u64 {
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
    let l = planes.map(|p| unsafe { _mm512_broadcast_i32x4(_mm_loadu_si128(p.as_ptr().cast())) });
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
    // an uncoded row's three planes, `lines` lines each, from its plane-0 line on
    check_rows(tables.raw, 3 * lines, runs.rows(3).0);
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
/// ([`code_pos`](crate::model)), for the first `V` vectors `q` (the others stay zero: a line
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
    rows: (&[u32], &[u8]),
    luts: &Luts,
) -> [[__m512i; 4]; 3] {
    let mut acc = [[_mm512_setzero_si512(); 4]; 3];
    // SAFETY: as the caller promises.
    unsafe { add_line_sums::<MODE, V>(&mut acc, base, line, rows, luts) };
    acc
}

/// As [`line_sums`], added into `acc`.
///
/// # Safety
/// As [`line_sums`].
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
unsafe fn add_line_sums<const MODE: u8, const V: usize>(
    acc: &mut [[__m512i; 4]; 3],
    base: *const CodeLine,
    line: usize,
    (at, weight): (&[u32], &[u8]),
    (lut_lo, lut_hi): &Luts,
) {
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
}

/// `Σ_rows count · byte` of one 64-class line of uncoded rows' three byte planes (no lookup:
/// the bytes are the planes themselves), added into `acc` laid out as [`line_sums`] returns
/// it; from the plane-0 rows (`at`, `weight`; plane `p` of a column is `p · lines` lines after
/// its plane 0): one pass over the groups, one weight broadcast per group.
///
/// # Safety
/// As [`line_sums`]; the plane-0 rows and the planes after them were checked.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
unsafe fn add_raw_planes_line_sums<const V: usize>(
    acc: &mut [[__m512i; 4]; 3],
    base: *const CodeLine,
    (line, lines): (usize, usize),
    (at, weight): (&[u32], &[u8]),
) {
    // SAFETY: `line` is a line of every checked row.
    let line_base = unsafe { base.add(line).cast::<u8>() };
    let plane_bytes = 64 * lines;
    for (g, w) in at.chunks_exact(4).zip(weight.chunks_exact(4)) {
        let wv = _mm512_set1_epi32(i32::from_le_bytes([w[0], w[1], w[2], w[3]]));
        for (p, acc_p) in acc.iter_mut().enumerate() {
            // SAFETY: every checked row has its planes' lines inside the plane table.
            let r: [__m512i; 4] = std::array::from_fn(|i| unsafe {
                _mm512_load_si512(line_base.add(g[i] as usize + p * plane_bytes).cast())
            });
            let y = interleave(r);
            for (a, &yq) in acc_p.iter_mut().zip(&y).take(V) {
                *a = _mm512_dpbusd_epi32(*a, yq, wv);
            }
        }
    }
}

/// Adds the uncoded rows' byte planes into `partial` (12 lane sums per line).
///
/// # Safety
/// As [`add_chunks`].
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
unsafe fn add_raw(
    base: *const CodeLine,
    (lines, n): (usize, usize),
    rows: (&[u32], &[u8]),
    partial: &mut [[i32; 16]],
) {
    for line in 0..lines {
        let mut acc = [[_mm512_setzero_si512(); 4]; 3];
        // SAFETY: the rows were checked; `line < lines`.
        unsafe {
            match vectors(line, lines, n) {
                1 => add_raw_planes_line_sums::<1>(&mut acc, base, (line, lines), rows),
                2 => add_raw_planes_line_sums::<2>(&mut acc, base, (line, lines), rows),
                3 => add_raw_planes_line_sums::<3>(&mut acc, base, (line, lines), rows),
                _ => add_raw_planes_line_sums::<4>(&mut acc, base, (line, lines), rows),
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

/// The 64 class sums `Σ count · q` of one line from its per-plane lane sums (`sums[4 p + q]`:
/// plane `p`, vector `q` of [`line_sums`], classes `16 q .. 16 q + 16` in order, as
/// [`code_pos`](crate::model) stores them): `plane 0 + plane 1 · 2⁸ + plane 2 · 2¹⁶` in 64-bit lanes
/// (the sums are non-negative).
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
fn line_totals(sums: &[[i32; 16]]) -> [u64; 64] {
    assert!(sums.len() >= 12);
    let mut totals = [0u64; 64];
    for q in 0..4 {
        // SAFETY: 16 i32 per array.
        let v: [__m512i; 3] =
            std::array::from_fn(|p| unsafe { _mm512_loadu_si512(sums[4 * p + q].as_ptr().cast()) });
        for (h, t) in vector_totals(v).into_iter().enumerate() {
            // SAFETY: 8 u64 into the 64-entry array.
            unsafe { _mm512_storeu_si512(totals[16 * q + 8 * h..].as_mut_ptr().cast(), t) };
        }
    }
    totals
}

/// The totals of one vector's 16 classes from its three planes' lane sums (`v[p]`), as two
/// vectors of eight u64: `plane 0 + plane 1 · 2⁸ + plane 2 · 2¹⁶` (the sums are non-negative).
#[inline]
#[target_feature(enable = "avx512f")]
fn vector_totals(v: [__m512i; 3]) -> [__m512i; 2] {
    let halves = |x: __m512i| {
        [
            _mm512_cvtepi32_epi64(_mm512_castsi512_si256(x)),
            _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64::<1>(x)),
        ]
    };
    let planes = v.map(halves);
    std::array::from_fn(|h| {
        _mm512_add_epi64(
            planes[0][h],
            _mm512_add_epi64(
                _mm512_slli_epi64::<8>(planes[1][h]),
                _mm512_slli_epi64::<16>(planes[2][h]),
            ),
        )
    })
}

/// `out = base + (total · unit) · scale` per class, eight at a time — the same operations,
/// so the same bits, as the scalar `HistogramModel::finish_fixed` (the totals are below
/// 2⁵³, so converting them is exact).
///
/// # Safety
/// The CPU must have AVX-512 F/DQ; the three slices have the same length.
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn finish(out: &mut [f64], total: &[u64], base: &[f64], unit: f64, scale: f64) {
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
pub(in crate::model) struct Tables<'a> {
    pub(in crate::model) bytes: &'a [CodeLine],
    pub(in crate::model) lines: usize,
    pub(in crate::model) nibbles: &'a [CodeLine],
    pub(in crate::model) nibble_lines: usize,
    pub(in crate::model) raw: &'a [CodeLine],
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
/// The CPU must have what [`Avx512::new`] checks; every count must be ≤ 127 and
/// `255 · Σ counts < 2³¹`; `total.len() ≤ 64 · lines`. Rows outside their table panic.
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi,avx512vnni")]
unsafe fn dense_sums(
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
        add_raw(tables.raw.as_ptr(), shape, runs.rows(3), partial);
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
/// together, overflow L2. Each line's sums are finished as soon as they are made. Every entry
/// of `out` is written (so it may start uninitialised: no zero fill before).
///
/// # Safety
/// As [`dense_sums`], for every tap.
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vbmi,avx512vnni")]
unsafe fn dense_sums_by_line(
    tables: &Tables,
    planes: &[[u8; CODE_LUT]; 3],
    runs: &[CodedRuns],
    out: &mut [MaybeUninit<f64>],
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
            // One dispatch per tap and line, so that each variant inlines its six row loops
            // with `V` fixed (a per-loop dispatch, as `line_sums_of` does for the tap-by-tap
            // path, was measured to leave the plane loops out of line here).
            // SAFETY: the rows were checked against their tables just above.
            let acc = unsafe {
                match vectors(line, lines, n) {
                    1 => tap_line_sums::<1>(tables, &luts, r, line),
                    2 => tap_line_sums::<2>(tables, &luts, r, line),
                    3 => tap_line_sums::<3>(tables, &luts, r, line),
                    _ => tap_line_sums::<4>(tables, &luts, r, line),
                }
            };
            let classes = 64 * line..n.min(64 * (line + 1));
            finish_line(&mut row[classes.clone()], &acc, &base[classes], unit, scale);
        }
    }
}

/// [`line_totals`] and [`finish`] of one line straight from its lane sums in registers (`acc`
/// as [`line_sums`] returns it; `out` and `base`: the line's classes, at most 64): the same
/// operations, so the same bits.
#[inline]
#[target_feature(enable = "avx512f,avx512dq")]
fn finish_line(
    out: &mut [MaybeUninit<f64>],
    acc: &[[__m512i; 4]; 3],
    base: &[f64],
    unit: f64,
    scale: f64,
) {
    assert!(out.len() == base.len() && out.len() <= 64);
    let (u, s) = (_mm512_set1_pd(unit), _mm512_set1_pd(scale));
    let vectors = acc[0].iter().zip(&acc[1]).zip(&acc[2]).enumerate();
    for (q, ((&p0, &p1), &p2)) in vectors {
        for (h, total) in vector_totals([p0, p1, p2]).into_iter().enumerate() {
            let start = 16 * q + 8 * h;
            if start >= out.len() {
                return;
            }
            let t = _mm512_cvtepu64_pd(total);
            let m: __mmask8 = if out.len() - start >= 8 {
                0xff
            } else {
                (1u8 << (out.len() - start)) - 1
            };
            // SAFETY: the mask covers only entries `start..out.len()` of both slices
            // (`MaybeUninit<f64>` has the layout of f64; storing initialises the entries).
            unsafe {
                let b = _mm512_maskz_loadu_pd(m, base.as_ptr().add(start));
                let x = _mm512_add_pd(b, _mm512_mul_pd(_mm512_mul_pd(t, u), s));
                _mm512_mask_storeu_pd(out.as_mut_ptr().add(start).cast::<f64>(), m, x);
            }
        }
    }
}

/// One tap's lane sums on one line (as [`line_sums`] returns them) from all its rows, with the
/// first `V` vectors of each.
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
) -> [[__m512i; 4]; 3] {
    let (bytes, nibbles, raw) = (
        tables.bytes.as_ptr(),
        tables.nibbles.as_ptr(),
        tables.raw.as_ptr(),
    );
    // One set of accumulators through all six lists (no per-list zeroing and combining).
    let mut acc = [[_mm512_setzero_si512(); 4]; 3];
    // SAFETY: as the caller promises.
    unsafe {
        if line.is_multiple_of(2) {
            add_line_sums::<NIBBLE_LOW, V>(&mut acc, nibbles, line, r.rows(0), nibble_luts);
        } else {
            add_line_sums::<NIBBLE_HIGH, V>(&mut acc, nibbles, line, r.rows(0), nibble_luts);
        }
        add_line_sums::<NARROW, V>(&mut acc, bytes, line, r.rows(1), byte_luts);
        add_line_sums::<WIDE, V>(&mut acc, bytes, line, r.rows(2), byte_luts);
        add_raw_planes_line_sums::<V>(&mut acc, raw, (line, tables.lines), r.rows(3));
    }
    acc
}

/// Rows per chunk of [`add_chunks`].
const CHUNK: usize = 64;
