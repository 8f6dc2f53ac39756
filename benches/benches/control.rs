//! One closed-loop step of edge following — likelihood + Bayesian update + decision + policy +
//! belief shift — for the TacTip edge setup (360 classes, 254 dims, 25 samples) and the iCub setup
//! (1296 classes, 12 taxels, 100 samples). Budget: well under 1 ms (the EGM cycle is 4 ms).
//!
//! `control/infogain_step/*`: one decision of the information-gain policy (scoring every move
//! along the location axis) on beliefs after one and two taps of the simulated test data.
//! Budget: ≤ 1 ms per decision on one core for the 1296-class iCub grid.

use activetouch_control::{
    decide, estimate, BayesPerceiver, EdgePolicy, EdgeServo, Fill, InfoGain, InfoGainConfig,
    Perceiver,
};
use activetouch_perception::{HistogramConfig, HistogramModel};
use activetouch_sim::{generate_edge, EdgeSetup, GenerateOptions, Split};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench_step(c: &mut Criterion, name: &str, setup: &EdgeSetup) {
    let mut options = GenerateOptions::new(7, Split::Train);
    options.repeats = Some(1);
    let train = generate_edge(setup, &options).expect("dataset");
    let model = HistogramModel::train(&train, &HistogramConfig::default()).expect("model");
    let taps: Vec<_> = train.taps().iter().step_by(37).take(64).cloned().collect();
    let mut perceiver = BayesPerceiver::new(model);
    let policy = EdgeServo::paper(1.0);
    let step_mm = perceiver.location_step_mm();
    let mut k = 0usize;
    c.bench_function(&format!("control/closed_loop_step/{name}"), |b| {
        b.iter(|| {
            let tap = &taps[k % taps.len()];
            k += 1;
            perceiver.observe(black_box(tap)).expect("observe");
            let d = decide(&perceiver, 0.8);
            let e = estimate(&perceiver);
            let r = perceiver.locations_mm()[e.location];
            let mv = policy.corrective_mm(r, step_mm);
            if d.is_some() {
                perceiver.reset(None).expect("reset");
            } else {
                perceiver.shift_locations((mv / step_mm).round() as i64, Fill::Uniform);
            }
            black_box((d, mv))
        })
    });
}

fn bench_infogain(c: &mut Criterion, name: &str, setup: &EdgeSetup) {
    let mut options = GenerateOptions::new(7, Split::Train);
    options.repeats = Some(1);
    let train = generate_edge(setup, &options).expect("dataset");
    let test = generate_edge(setup, &GenerateOptions::new(8, Split::Test)).expect("dataset");
    let model = HistogramModel::train(&train, &setup.histogram_config()).expect("model");
    let policy = InfoGain::new(&model, InfoGainConfig::default()).expect("policy");
    // Beliefs after one tap and after two taps at the same class, from spread-out classes.
    let mut perceiver = BayesPerceiver::new(model);
    let mut beliefs = Vec::new();
    for class in (0..test.grid().n_classes()).step_by(test.grid().n_classes() / 16) {
        perceiver.reset(None).expect("reset");
        let taps = (0..test.len()).filter(|&i| test.class_of(i) == class);
        for i in taps.take(2) {
            perceiver.observe(&test.taps()[i]).expect("observe");
            beliefs.push(perceiver.probabilities().to_vec());
        }
    }
    let mut k = 0usize;
    c.bench_function(&format!("control/infogain_step/{name}"), |b| {
        b.iter(|| {
            let belief = &beliefs[k % beliefs.len()];
            k += 1;
            black_box(policy.choose(black_box(belief)).expect("choose"))
        })
    });
}

fn control(c: &mut Criterion) {
    bench_step(c, "tactip_edge_360_classes", &EdgeSetup::tactip_edge());
    bench_step(c, "icub_edge_1296_classes", &EdgeSetup::icub_edge());
    bench_infogain(c, "tactip_edge_360_classes", &EdgeSetup::tactip_edge());
    bench_infogain(c, "icub_edge_1296_classes", &EdgeSetup::icub_edge());
}

criterion_group!(benches, control);
criterion_main!(benches);
