//! Batch likelihood of a simulated setup in a loop, for profiling one level:
//! `ACTIVETOUCH_SIMD=portable cargo run --release -p activetouch-benches --example batch_loop
//! -- SECONDS [same|spread] [tactip|icub|roller]` (`same`: one tap repeated, its rows in cache). Prints the 10th percentile and the median time per tap over
//! repeated batches of the setup's test taps (as the bench) (figures belong to `cargo xtask bench`).

use activetouch_perception::{HistogramConfig, HistogramModel};
use activetouch_sim::{generate, GenerateOptions, SensorKind, Split};
use std::time::Instant;
fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let kind = match std::env::args().nth(3).as_deref() {
        Some("icub") => SensorKind::IcubEdge,
        Some("roller") => SensorKind::TactipRoller,
        _ => SensorKind::TactipEdge,
    };
    let train = generate(kind, &GenerateOptions::new(1, Split::Train)).unwrap();
    let test = generate(kind, &GenerateOptions::new(2, Split::Test)).unwrap();
    let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let taps: Vec<_> = test.taps().to_vec();
    let taps: Vec<_> = if std::env::args().nth(2).as_deref() == Some("same") {
        vec![taps[100].clone(); taps.len()]
    } else {
        taps
    };
    let t = Instant::now();
    let mut b = Vec::new();
    while t.elapsed().as_secs_f64() < secs {
        let t0 = Instant::now();
        let out = model.log_likelihood_batch(&taps).unwrap();
        std::hint::black_box(out[0]);
        b.push(t0.elapsed().as_secs_f64() * 1e6 / taps.len() as f64);
    }
    b.sort_by(f64::total_cmp);
    println!(
        "p10 {:.1} p50 {:.1} us per tap ({} taps a batch)",
        b[b.len() / 10],
        b[b.len() / 2],
        taps.len()
    );
}
