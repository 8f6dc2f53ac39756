//! Criterion benchmarks for the activetouch workspace; see `benches/` and `cargo xtask bench`.
