//! Simulator budgets: the full TacTip training grid (360 classes × 5 taps, 25 frames, 254 dims)
//! should generate in seconds on 2 cores; single taps of each sensor for the online worlds.

use activetouch_sim::roller::{offset_of_location_mm, NOMINAL_DEPTH_MM};
use activetouch_sim::{
    generate, EdgeSetup, GenerateOptions, Object, PlanarPose, RollerSetup, SensorKind, Split,
};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use std::hint::black_box;

fn datasets(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_dataset");
    g.sample_size(10);
    g.bench_function("tactip_edge_full_grid_360x5", |b| {
        b.iter(|| {
            generate(
                SensorKind::TactipEdge,
                &GenerateOptions::new(1, Split::Train),
            )
            .unwrap()
        })
    });
    g.bench_function("tactip_roller_800", |b| {
        b.iter(|| {
            generate(
                SensorKind::TactipRoller,
                &GenerateOptions::new(1, Split::Train),
            )
            .unwrap()
        })
    });
    g.finish();
}

fn single_taps(c: &mut Criterion) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let disk = Object::disk([0.0, 0.0], 20.0).unwrap();
    let tape = Object::tape_dispenser([0.0, 0.0], 0.0).unwrap();
    let tactip = EdgeSetup::tactip_edge();
    let icub = EdgeSetup::icub_edge();
    let pose = PlanarPose::new(20.0, 0.0, 0.0);
    c.bench_function("sim_tap_tactip_disk", |b| {
        b.iter(|| {
            tactip
                .tap(&disk, black_box(&pose), 3.0, 25, &mut rng)
                .unwrap()
        })
    });
    c.bench_function("sim_tap_tactip_tape_dispenser_polygon", |b| {
        b.iter(|| {
            tactip
                .tap(
                    &tape,
                    black_box(&PlanarPose::new(0.0, 0.0, 0.0)),
                    3.0,
                    25,
                    &mut rng,
                )
                .unwrap()
        })
    });
    c.bench_function("sim_tap_icub_disk", |b| {
        b.iter(|| {
            icub.tap(&disk, black_box(&pose), 3.0, 100, &mut rng)
                .unwrap()
        })
    });
    let roller = RollerSetup::tactip_roller();
    c.bench_function("sim_tap_roller", |b| {
        b.iter(|| {
            roller
                .sensor()
                .increment(
                    offset_of_location_mm(30.0),
                    offset_of_location_mm(30.1),
                    NOMINAL_DEPTH_MM,
                    15,
                    &mut rng,
                )
                .unwrap()
        })
    });
}

criterion_group!(benches, datasets, single_taps);
criterion_main!(benches);
