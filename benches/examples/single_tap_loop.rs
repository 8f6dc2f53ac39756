//! Single-tap likelihood of the simulated TacTip edge (360 classes) in a loop, for profiling
//! one level (`perf record`): `ACTIVETOUCH_SIMD=avx2 cargo run --release -p activetouch-benches
//! --example single_tap_loop -- SECONDS`. Prints the 10th percentile and the median time per tap
//! over batches of the 97 taps it cycles through (figures belong to `cargo xtask bench`).

use activetouch_perception::{HistogramConfig, HistogramModel};
use activetouch_sim::{generate, GenerateOptions, SensorKind, Split};
use std::time::Instant;
fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let train = generate(
        SensorKind::TactipEdge,
        &GenerateOptions::new(1, Split::Train),
    )
    .unwrap();
    let mut o = GenerateOptions::new(2, Split::Test);
    o.repeats = Some(1);
    let test = generate(SensorKind::TactipEdge, &o).unwrap();
    let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let taps: Vec<_> = test
        .taps()
        .iter()
        .step_by(test.len() / 97 + 1)
        .cloned()
        .collect();
    let mut out = vec![0.0; model.n_classes()];
    let t = Instant::now();
    let mut b = Vec::new();
    while t.elapsed().as_secs_f64() < secs {
        let t0 = Instant::now();
        for tap in &taps {
            model.log_likelihood_into(tap, &mut out).unwrap();
            std::hint::black_box(out[0]);
        }
        b.push(t0.elapsed().as_secs_f64() * 1e6 / taps.len() as f64);
    }
    b.sort_by(f64::total_cmp);
    println!(
        "p10 {:.1} p50 {:.1} us per tap",
        b[b.len() / 10],
        b[b.len() / 2]
    );
}
