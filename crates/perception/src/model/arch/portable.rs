//! The portable level: no `core::arch`, only plain loops over slices that the compiler
//! vectorises for the target it builds (SSE2 on any x86-64, NEON on aarch64) — the f32 rows
//! of the plan summed in f64 (`HistogramModel::accumulate_runs_generic`: four dense rows per
//! pass over the output) for single taps, and the class-blocked f64 table
//! (`add_blocked_generic`) for batches. Both sums are exact (every stored delta is a multiple of
//! the fixed-point unit, and the sums stay below 2⁵³ units), so this level returns the same
//! bits as the integer sums of the scalar reference.
