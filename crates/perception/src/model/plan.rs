//! The evaluation plan of a [`HistogramModel`](super::HistogramModel): every table a level's
//! kernels read, built from the model's definition (its training counts) for one level. The
//! model file holds only the definition; a plan is rebuilt from it exactly, so a model saved
//! and loaded evaluates the same at every level.

use super::arch::portable::PlaneTable;
use super::arch::{Kernel, Level};
use super::binning::{DIM_BLOCK, PASS_VALUES};
use super::{
    code_pos, fixed_shift, CodeLine, ColumnCode, Line, Row, CODE_LUT, DENSE, DENSE_FRACTION,
    MAX_CODE_BYTES,
};

/// The parts of a model's definition a plan is built from.
pub(super) struct Definition<'a> {
    pub(super) n_classes: usize,
    pub(super) n_bins: usize,
    pub(super) epsilon: f64,
    pub(super) n_dims: usize,
    pub(super) mins: &'a [f32],
    pub(super) maxs: &'a [f32],
    /// `[class][dim][bin]`.
    pub(super) counts: &'a [u32],
    /// The largest delta `ln((max count + ε) / ε)`.
    pub(super) max_delta: f64,
}

/// The tables of one level (see the field docs for which level reads which).
#[derive(Debug, Clone)]
pub(super) struct Plan {
    /// The level, with its witness.
    pub(super) kernel: Kernel,
    /// Per (dim, bin) column `k * n_bins + b`: where its deltas live.
    pub(super) rows: Vec<Row>,
    /// Deltas `ln(n_kc(b) + ε) − ln ε` of dense rows (every class, in class order), rounded to
    /// f32 (see [`HistogramModel::tolerance`]).
    pub(super) dense: Vec<f32>,
    /// Classes and f32 deltas of sparse rows (only classes with `n_kc(b) > 0`); u16 classes, so
    /// a grid of more than 65536 classes stores every non-empty row densely.
    pub(super) sparse_class: Vec<u16>,
    pub(super) sparse_delta: Vec<f32>,
    /// The dense rows again as their fixed-point deltas `q` (u32, `[dense row][class]`), for
    /// the portable level's integer kernel ([`q_row_sums`](super::arch::portable::q_row_sums));
    /// empty at the other levels.
    pub(super) dense_q: Vec<u32>,
    /// Every (dim, bin) column again as its training counts `n_kc(b)`, one byte per class,
    /// padded to whole 64-class lines (column `k · n_bins + b` at lines `col · code_lines ..`;
    /// class `64 L + c` at byte [`code_pos`]`(c)` of line `L`, as in the nibble and plane
    /// tables), when the table is at most [`MAX_CODE_BYTES`] and at most an eighth of the columns have a
    /// count ≥ [`CODE_LUT`] (those stay zero here and are marked [`ColumnCode::Uncoded`] in `column_code`); empty
    /// otherwise. Every stored delta is a function of its count only, so
    /// [`HistogramModel::code_q`] recovers it exactly from a quarter of the bytes of an f32 row:
    /// the single-tap kernel reads these (see [`HistogramModel::evaluate_coded`]) and needs no
    /// per-column lookup.
    pub(super) dense_code: Vec<CodeLine>,
    /// 64-byte lines per coded column.
    pub(super) code_lines: usize,
    /// The columns whose counts are all below 16 again, two per byte (half the bytes the
    /// single-tap kernel reads for them): column `col` at lines `col · nibble_lines ..`; line
    /// `L`, byte `code_pos(j)` holds class `128 L + j` in its low nibble and class
    /// `128 L + 64 + j` in its high nibble (so its two nibble halves are lines `2 L` and `2 L + 1` of `dense_code`).
    /// Zero for the other columns; empty when `dense_code` is.
    pub(super) nibble_code: Vec<CodeLine>,
    /// 64-byte lines per column of `nibble_code`.
    pub(super) nibble_lines: usize,
    /// Per column of a coded model: how its counts are coded (empty when `dense_code` is).
    pub(super) column_code: Vec<ColumnCode>,
    /// The uncoded columns' fixed-point deltas `q` (below 2²⁴) as three byte planes, one
    /// per class (`raw_planes[(3 s + p) · code_lines ..]`: byte `p` of the `s`-th uncoded
    /// column), so that the kernel adds them exactly with the byte-coded columns, without a
    /// lookup.
    pub(super) raw_planes: Vec<CodeLine>,
    /// Per column: the first line of its planes in `raw_planes` (uncoded columns only).
    pub(super) raw_first_line: Vec<u32>,
    /// `q(n) = round(δ(n) · 2^fixed_shift)` for `n < CODE_LUT` (`q(0)` = 0): the dense deltas
    /// are exactly `q · 2^−fixed_shift` (below 2²⁴, so also exact in f32).
    pub(super) code_q: [u32; CODE_LUT],
    /// Byte `j` of `code_q`, per `j` (the in-register lookup tables of the AVX-512 kernel).
    pub(super) code_planes: [[u8; CODE_LUT]; 3],
    /// `2^−fixed_shift`: the unit of the fixed-point dense deltas.
    pub(super) fixed_unit: f64,
    /// The dense rows again (the same f32-rounded values, widened to f64), class-blocked for
    /// batches: `[class block][dense row][CLASS_BLOCK]` (last block zero-padded), built on the
    /// first batch call. One class block of every dense
    /// row is small enough to stay in L2 while a whole block of taps is evaluated against it.
    pub(super) blocked: std::sync::OnceLock<Vec<Line>>,
    /// Per dim: `f64(min_k)` and `max_k − min_k` (+∞ for a constant dim, so that its values
    /// divide to 0: bin 0), for the vectorised bin definition of [`HistogramModel::tap_runs`]
    /// (two arrays, so a block of dims loads each with contiguous vector loads).
    /// When the dims fit one block of [`DIM_BLOCK`], both are tiled `rows_per_pass` times, so
    /// that many sample rows are binned in one vectorised pass.
    pub(super) bin_lo: Vec<f64>,
    pub(super) bin_range: Vec<f64>,
    /// Per dim (tiled as `bin_lo`): `n_bins / range` (0 for a constant dim), the multiply of
    /// the binning's first pass.
    pub(super) bin_scale: Vec<f64>,
    /// Whether every `bin_scale` is finite (always, for ranges of f32 values): else every
    /// value is binned by the divide alone.
    pub(super) fast_binning: bool,
    pub(super) rows_per_pass: usize,
    /// Cells per dim in the binning table: `n_bins` rounded up to whole 64-cell chunks.
    pub(super) cell_stride: usize,
    /// Per value of a binning pass: where its dim's cells start (`dim in block · cell_stride`).
    pub(super) cell_offset: Vec<u32>,
    /// The plane table of the AVX2 level's kernel: every column of a model without byte
    /// codes, else the columns that are not nibble-coded (empty at the other levels, and for a
    /// model whose table would exceed [`MAX_CODE_BYTES`]).
    pub(super) planes: PlaneTable,
    /// The AVX2 level's nibble table: the nibble-coded columns' counts, which its kernel
    /// looks up, two per byte (a sixth of their planes' bytes); empty elsewhere.
    #[cfg(target_arch = "x86_64")]
    pub(super) nibbles: super::arch::avx2::NibbleTable,
}

/// `q(n) = round(δ(n) · 2^s)`, `δ(n) = ln(n + ε) − ln ε` (eq. 3's log-probability of a bin
/// with `n` training samples above that of an empty one), `s` = [`fixed_shift`]; `q(0)` = 0.
fn quantizer(d: &Definition) -> impl Fn(u32) -> u32 {
    let (epsilon, ln_eps) = (d.epsilon, d.epsilon.ln());
    let scale = 2f64.powi(fixed_shift(d.max_delta));
    move |n: u32| {
        if n > 0 {
            (((f64::from(n) + epsilon).ln() - ln_eps) * scale).round() as u32
        } else {
            0
        }
    }
}

/// The fixed-point deltas `q` of the columns where `held(column)` as byte planes
/// ([`PlaneTable`]), or an empty table when it would exceed [`MAX_CODE_BYTES`].
pub(super) fn plane_table(d: &Definition, held: impl Fn(usize) -> bool) -> PlaneTable {
    let n_columns = d.n_dims * d.n_bins;
    let n_held = (0..n_columns).filter(|&col| held(col)).count();
    if PlaneTable::bytes(n_held, d.n_classes).is_none_or(|b| b > MAX_CODE_BYTES) {
        return PlaneTable::default();
    }
    let q = quantizer(d);
    let (n_bins, n_dims) = (d.n_bins, d.n_dims);
    PlaneTable::build(n_columns, d.n_classes, held, |col, c| {
        let (k, b) = (col / n_bins, col % n_bins);
        q(d.counts[(c * n_dims + k) * n_bins + b])
    })
}

impl Plan {
    pub(super) fn build(d: &Definition, kernel: Kernel) -> Plan {
        let (n_classes, n_bins, n_dims, counts) = (d.n_classes, d.n_bins, d.n_dims, d.counts);
        let (mins, maxs) = (d.mins, d.maxs);
        let keep_q = matches!(kernel, Kernel::Portable);
        let mut dense_q = Vec::new();
        let (mut rows, mut dense, mut sparse_class, mut sparse_delta) = (
            Vec::with_capacity(n_dims * n_bins),
            Vec::new(),
            Vec::new(),
            Vec::new(),
        );
        let mut column = vec![0u32; n_classes];
        let sparse_allowed = n_classes <= usize::from(u16::MAX) + 1;
        let fixed_unit = 2f64.powi(-fixed_shift(d.max_delta));
        let quant = quantizer(d);
        let code_lines = n_classes.div_ceil(64);
        let n_columns = n_dims * n_bins;
        let column_max = |col: usize| {
            let (k, b) = (col / n_bins, col % n_bins);
            (0..n_classes)
                .map(|c| counts[(c * n_dims + k) * n_bins + b])
                .max()
                .unwrap_or(0)
        };
        let uncodable = (0..n_columns)
            .filter(|&col| column_max(col) as usize >= CODE_LUT)
            .count();
        let coded = n_columns
            .checked_mul(code_lines * 64)
            .is_some_and(|bytes| bytes <= MAX_CODE_BYTES)
            && uncodable * 8 <= n_columns;
        let nibble_lines = n_classes.div_ceil(128);
        let (mut dense_code, mut nibble_code, mut column_code) =
            (Vec::new(), Vec::new(), Vec::new());
        let (mut raw_planes, mut raw_first_line) = (Vec::new(), Vec::new());
        if coded {
            dense_code = vec![CodeLine([0; 64]); n_columns * code_lines];
            nibble_code = vec![CodeLine([0; 64]); n_columns * nibble_lines];
            column_code = Vec::with_capacity(n_columns);
            raw_planes = vec![CodeLine([0; 64]); uncodable * 3 * code_lines];
            raw_first_line = vec![u32::MAX; n_columns];
        }
        let mut n_raw = 0;
        let wide = |nnz: usize| nnz > 0 && (nnz * DENSE_FRACTION > n_classes || !sparse_allowed);
        for k in 0..n_dims {
            for b in 0..n_bins {
                let col = k * n_bins + b;
                for (c, n) in column.iter_mut().enumerate() {
                    *n = counts[(c * n_dims + k) * n_bins + b];
                }
                let nnz = column.iter().filter(|&&n| n > 0).count();
                let max = column.iter().copied().max().unwrap_or(0);
                if coded {
                    let code = ColumnCode::of_max_count(max);
                    column_code.push(code);
                    if code != ColumnCode::Uncoded {
                        let lines = &mut dense_code[col * code_lines..(col + 1) * code_lines];
                        for (c, &n) in column.iter().enumerate() {
                            lines[c / 64].0[code_pos(c % 64)] = n as u8;
                        }
                    }
                    if code == ColumnCode::Nibble {
                        let lines = &mut nibble_code[col * nibble_lines..(col + 1) * nibble_lines];
                        for (c, &n) in column.iter().enumerate() {
                            let (line, half, j) = (c / 128, (c / 64) % 2, c % 64);
                            lines[line].0[code_pos(j)] |= (n as u8) << (4 * half);
                        }
                    }
                    if code == ColumnCode::Uncoded {
                        let first = 3 * n_raw * code_lines;
                        raw_first_line[col] = first as u32;
                        let planes = &mut raw_planes[first..first + 3 * code_lines];
                        for (c, &n) in column.iter().enumerate() {
                            let q = quant(n);
                            for p in 0..3 {
                                let at = code_pos(c % 64);
                                planes[p * code_lines + c / 64].0[at] = (q >> (8 * p)) as u8;
                            }
                        }
                        n_raw += 1;
                    }
                }
                // Dense rows add with contiguous SIMD; sparse rows touch only occupied classes.
                // Both store the fixed-point deltas `q · 2^−s` (exact in f32).
                if wide(nnz) {
                    rows.push(Row {
                        start: (dense.len() / n_classes) as u32,
                        len: DENSE,
                    });
                    dense.extend(
                        column
                            .iter()
                            .map(|&n| (f64::from(quant(n)) * fixed_unit) as f32),
                    );
                    if keep_q {
                        dense_q.extend(column.iter().map(|&n| quant(n)));
                    }
                } else {
                    rows.push(Row {
                        start: sparse_class.len() as u32,
                        len: nnz as u32,
                    });
                    for (c, &n) in column.iter().enumerate().filter(|(_, &n)| n > 0) {
                        sparse_class.push(c as u16);
                        sparse_delta.push((f64::from(quant(n)) * fixed_unit) as f32);
                    }
                }
            }
        }
        let rows_per_pass = if n_dims <= DIM_BLOCK {
            (PASS_VALUES / n_dims).max(1)
        } else {
            1
        };
        let cell_stride = n_bins.div_ceil(64) * 64;
        let pass_dims = if n_dims <= DIM_BLOCK {
            n_dims
        } else {
            DIM_BLOCK
        };
        let cell_offset = (0..pass_dims * rows_per_pass)
            .map(|i| ((i % pass_dims) * cell_stride) as u32)
            .collect();
        let bin_lo: Vec<f64> = mins.iter().map(|&lo| f64::from(lo)).collect();
        let bin_range: Vec<f64> = mins
            .iter()
            .zip(maxs)
            .map(|(&lo, &hi)| {
                let range = f64::from(hi) - f64::from(lo);
                if range > 0.0 {
                    range
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        let bin_scale: Vec<f64> = bin_range.iter().map(|&r| n_bins as f64 / r).collect();
        let fast_binning = bin_scale.iter().all(|s| s.is_finite());
        let mut code_q = [0u32; CODE_LUT];
        let mut code_planes = [[0u8; CODE_LUT]; 3];
        for (n, q) in code_q.iter_mut().enumerate() {
            *q = quant(n as u32);
            for (j, plane) in code_planes.iter_mut().enumerate() {
                plane[n] = (*q >> (8 * j)) as u8;
            }
        }
        let planes = match kernel {
            #[cfg(target_arch = "x86_64")]
            // the nibble-coded columns are looked up from the nibble table instead
            Kernel::Avx2(_) => plane_table(d, |col| {
                column_code
                    .get(col)
                    .is_none_or(|&c| c != ColumnCode::Nibble)
            }),
            _ => PlaneTable::default(),
        };
        #[cfg(target_arch = "x86_64")]
        let nibbles = match kernel {
            Kernel::Avx2(_) if !planes.is_empty() => super::arch::avx2::NibbleTable::build(
                &column_code,
                &dense_code,
                code_lines,
                n_classes,
            ),
            _ => Default::default(),
        };
        Plan {
            kernel,
            rows,
            dense,
            sparse_class,
            sparse_delta,
            dense_q,
            dense_code,
            code_lines,
            nibble_code,
            nibble_lines,
            column_code,
            raw_planes,
            raw_first_line,
            code_q,
            code_planes,
            fixed_unit,
            blocked: std::sync::OnceLock::new(),
            bin_lo: bin_lo.repeat(rows_per_pass),
            bin_range: bin_range.repeat(rows_per_pass),
            bin_scale: bin_scale.repeat(rows_per_pass),
            fast_binning,
            rows_per_pass,
            cell_stride,
            cell_offset,
            planes,
            #[cfg(target_arch = "x86_64")]
            nibbles,
        }
    }

    /// The plan's level.
    #[allow(dead_code)]
    pub(super) fn level(&self) -> Level {
        self.kernel.level()
    }
}
