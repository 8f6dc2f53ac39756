//! Times single-tap likelihood evaluation on a synthetic TacTip-sized model (360 classes, 254 dims,
//! 25 samples) and prints the mean number of distinct (dim, bin) rows per tap.
//! `cargo run --release -p activetouch-perception --example likelihood_timing [noise] [out_dir]`

use std::time::Instant;

use activetouch_perception::synthetic::{
    synthetic_contact_dataset as synthetic_dataset, SyntheticSpec,
};
use activetouch_perception::{ClassGrid, HistogramConfig, HistogramModel};

fn main() {
    let noise: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.15);
    let grid = ClassGrid::regular(-10.0, 1.0, 20, 0.0, 20.0, 18).unwrap();
    let spec = |seed, taps_per_class| SyntheticSpec {
        n_samples: 25,
        n_dims: 254,
        taps_per_class,
        noise,
        seed,
    };
    let train = synthetic_dataset(&grid, &spec(1, 2)).unwrap();
    let test = synthetic_dataset(&grid, &spec(2, 1)).unwrap();
    // With a directory argument, also write train.npz / test.npz (e.g. for scripts/numpy_likelihood.py).
    if let Some(dir) = std::env::args().nth(2) {
        let dir = std::path::Path::new(&dir);
        train.save_npz(dir.join("train.npz")).unwrap();
        test.save_npz(dir.join("test.npz")).unwrap();
    }
    let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let mut distinct = 0usize;
    for tap in test.taps() {
        for k in 0..254 {
            let mut b: Vec<usize> = (0..25).map(|j| model.bin(k, tap.sample(j)[k])).collect();
            b.sort_unstable();
            b.dedup();
            distinct += b.len();
        }
    }
    let mut out = vec![0.0; 360];
    let cpu0 = cpu_ns();
    let start = Instant::now();
    let reps = 3;
    for _ in 0..reps {
        for tap in test.taps() {
            model.log_likelihood_into(tap, &mut out).unwrap();
        }
    }
    let per = start.elapsed().as_secs_f64() / (reps * test.len()) as f64;
    let per_cpu = (cpu_ns() - cpu0) as f64 * 1e-9 / (reps * test.len()) as f64;
    let cpu1 = cpu_ns();
    let t1 = Instant::now();
    let batch = model.log_likelihood_batch(test.taps()).unwrap();
    std::hint::black_box(&batch);
    println!(
        "batch: {:.1} us per tap wall, {:.1} us per tap on-CPU (this thread)",
        t1.elapsed().as_secs_f64() * 1e6 / test.len() as f64,
        (cpu_ns() - cpu1) as f64 * 1e-3 / test.len() as f64
    );
    println!(
        "noise {noise}: {:.0} distinct (dim, bin) rows per tap; {:.1} us per tap wall, {:.1} us per tap on-CPU",
        distinct as f64 / test.len() as f64,
        per * 1e6,
        per_cpu * 1e6
    );
}

/// Nanoseconds this thread has been on a CPU (Linux `/proc/thread-self/schedstat`; 0 elsewhere).
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}
