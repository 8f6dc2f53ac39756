//! Perception-core benchmarks (issue 2, item 6): single-tap likelihood for the three paper setups,
//! batch likelihood of 2000 taps, belief update, and Monte Carlo validation throughput for the
//! angle/position setup (1296 classes). Also times one full validation of that setup (20
//! thresholds × 10000 iterations × passive and active) and writes it to
//! `target/criterion/summary-extra.txt`.

use std::hint::black_box;
use std::io::Write;
use std::time::{Duration, Instant};

use activetouch_perception::synthetic::{
    synthetic_contact_dataset, synthetic_dataset, SyntheticSpec,
};
use activetouch_perception::validation::{
    run_validation, LikelihoodTable, ValidationConfig, ValidationMode,
};
use activetouch_perception::{Belief, ClassGrid, Dataset, HistogramConfig, HistogramModel};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

struct Setup {
    name: &'static str,
    grid: ClassGrid,
    n_dims: usize,
    n_samples: usize,
}

fn setups() -> Vec<Setup> {
    vec![
        // TacTip edge (exploration paper): 20 radial × 18 angle classes, 127 pins × 2, 25 samples
        Setup {
            name: "tactip_edge_360x254x25",
            grid: ClassGrid::regular(-10.0, 1.0, 20, 0.0, 20.0, 18).unwrap(),
            n_dims: 254,
            n_samples: 25,
        },
        // iCub fingertip (angle/position paper): 18 positions × 72 angles, 12 taxels, 100 samples
        Setup {
            name: "icub_1296x12x100",
            grid: ClassGrid::regular(0.5, 1.0, 18, 0.0, 5.0, 72).unwrap(),
            n_dims: 12,
            n_samples: 100,
        },
        // TacTip roller (manipulation paper): 800 locations of 0.1 mm, 18 pins × 2, 15 samples
        Setup {
            name: "roller_800x36x15",
            grid: ClassGrid::locations_only((0..800).map(|l| l as f64 * 0.1).collect()).unwrap(),
            n_dims: 36,
            n_samples: 15,
        },
    ]
}

fn spec(s: &Setup, taps_per_class: usize, seed: u64, noise: f64) -> SyntheticSpec {
    SyntheticSpec {
        n_samples: s.n_samples,
        n_dims: s.n_dims,
        taps_per_class,
        noise,
        seed,
    }
}

/// Contact-like taps (localised contact, rest phases): the realistic case.
fn data(s: &Setup, taps_per_class: usize, seed: u64) -> Dataset {
    synthetic_contact_dataset(&s.grid, &spec(s, taps_per_class, seed, 0.02)).unwrap()
}

/// Every dim moves through many bins in every tap: the worst case for the kernel.
fn dense_data(s: &Setup, taps_per_class: usize, seed: u64) -> Dataset {
    synthetic_dataset(&s.grid, &spec(s, taps_per_class, seed, 0.15)).unwrap()
}

fn likelihood(c: &mut Criterion) {
    let mut group = c.benchmark_group("perception_likelihood_single");
    group.throughput(Throughput::Elements(1));
    for (s, dense) in setups()
        .into_iter()
        .map(|s| (s, false))
        .chain([(setups().remove(0), true)])
    {
        let make = if dense { dense_data } else { data };
        let train = make(&s, 2, 1);
        let model = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
        // cycle over many different test taps so the bench is not a cache-hot single tap
        let test = make(&s, 1, 2);
        let name = if dense {
            format!("{}_dense_worst_case", s.name)
        } else {
            s.name.to_string()
        };
        let taps: Vec<_> = test
            .taps()
            .iter()
            .step_by(test.len() / 97 + 1)
            .cloned()
            .collect();
        let mut out = vec![0.0; model.n_classes()];
        let mut k = 0;
        group.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                k = (k + 1) % taps.len();
                model
                    .log_likelihood_into(black_box(&taps[k]), &mut out)
                    .unwrap();
                black_box(out[0])
            })
        });
    }
    group.finish();

    let s = &setups()[0];
    let model = HistogramModel::train(&data(s, 2, 1), &HistogramConfig::default()).unwrap();
    let test = data(s, 6, 3);
    let taps = &test.taps()[..2000];
    let mut group = c.benchmark_group("perception_likelihood_batch");
    group.throughput(Throughput::Elements(taps.len() as u64));
    group.sample_size(10);
    group.bench_function("tactip_edge_2000_taps", |b| {
        b.iter(|| black_box(model.log_likelihood_batch(black_box(taps)).unwrap()))
    });
    group.finish();
}

fn belief_update(c: &mut Criterion) {
    let grid = ClassGrid::regular(0.5, 1.0, 18, 0.0, 5.0, 72).unwrap();
    let loglik: Vec<f64> = (0..grid.n_classes())
        .map(|i| -((i % 37) as f64) * 0.1)
        .collect();
    let lik: Vec<f64> = loglik.iter().map(|l| l.exp()).collect();
    let mut group = c.benchmark_group("perception_belief_update_1296");
    let mut b0 = Belief::uniform(&grid);
    group.bench_function("log_domain_update_and_decide", |b| {
        b.iter(|| {
            b0.update(black_box(&loglik)).unwrap();
            black_box(b0.decide(0.9))
        })
    });
    let mut b1 = Belief::uniform(&grid);
    group.bench_function("likelihood_update", |b| {
        b.iter(|| b1.update_with_likelihood(black_box(&lik)).unwrap())
    });
    group.finish();
}

fn monte_carlo(c: &mut Criterion) {
    let s = &setups()[1];
    let model = HistogramModel::train(&data(s, 2, 1), &HistogramConfig::default()).unwrap();
    let test = data(s, 2, 2);
    let table = LikelihoodTable::from_model(&model, &test).unwrap();
    let mut group = c.benchmark_group("perception_monte_carlo_1296");
    group.sample_size(10);
    let iterations = 2000;
    group.throughput(Throughput::Elements(iterations as u64));
    for mode in [ValidationMode::Passive, ValidationMode::Active] {
        let cfg = ValidationConfig::new(mode, vec![0.8], iterations, 5);
        group.bench_function(format!("{mode:?}_trials").to_lowercase(), |b| {
            b.iter(|| black_box(run_validation(&table, &cfg).unwrap()))
        });
    }
    group.finish();

    // One full run of the paper's protocol, timed once (not a criterion measurement).
    let thresholds: Vec<f64> = (1..=19).map(|i| i as f64 * 0.05).chain([0.999]).collect();
    let start = Instant::now();
    let prep = Instant::now();
    let table = LikelihoodTable::from_model(&model, &test).unwrap();
    let prep = prep.elapsed();
    let mut taps = 0.0;
    for mode in [ValidationMode::Passive, ValidationMode::Active] {
        let r = run_validation(
            &table,
            &ValidationConfig::new(mode, thresholds.clone(), 10_000, 7),
        )
        .unwrap();
        taps += r
            .results
            .iter()
            .map(|t| t.mean_reaction_time_taps * t.iterations as f64)
            .sum::<f64>();
    }
    let total = start.elapsed();
    let line = format!(
        "perception full validation (1296 classes, {} test taps, 20 thresholds x 10000 iterations x passive+active, {} threads): {:.2} s total ({:.3} s batch likelihood), {:.0} taps accumulated",
        test.len(),
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        total.as_secs_f64(),
        prep.as_secs_f64(),
        taps
    );
    println!("{line}");
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/criterion");
    let _ = std::fs::create_dir_all(&dir);
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("summary-extra.txt"))
    {
        let _ = writeln!(f, "{line}");
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = likelihood, belief_update, monte_carlo
}
criterion_main!(benches);
