//! The portable level: no `core::arch`, only plain loops over slices that the compiler
//! vectorises for the target it builds (SSE2 on any x86-64, NEON on aarch64) — the f32 rows
//! of the plan summed in f64 (`HistogramModel::accumulate_runs_generic`: four dense rows per
//! pass over the output) for single taps, and the class-blocked f64 table
//! (`add_blocked_generic`) for batches. Both sums are exact (every stored delta is a multiple of
//! the fixed-point unit, and the sums stay below 2⁵³ units), so this level returns the same
//! bits as the integer sums of the scalar reference.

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
