//! What an MCAP recording costs a run: a whole simulated edge follow (TacTip edge setup, a
//! 30 mm disk, physics world) with and without `activetouch-ros`'s live recording (every raw
//! tap, commanded and measured pose and belief, then the run log; the world is built outside the
//! timing). Budget: recording ≤ 2 % of the
//! follow's wall time. The two are run interleaved, the same run each iteration (same seed).

use activetouch_control::{follow_edge, BayesPerceiver, EdgeServo, FollowHooks};
use activetouch_devices::Tapper;
use activetouch_experiments::{common, exploration};
use activetouch_ros::RunRecorder;
use activetouch_sim::{Object, SensorKind, SimWorld};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use std::time::Duration;

fn ros(c: &mut Criterion) {
    let setup = common::edge_setup(SensorKind::TactipEdge);
    let model = common::train_edge(&setup, 7).expect("training").model;
    let object = Object::disk([0.0, 0.0], 30.0).expect("disk");
    let mut config = exploration::follow_config(&setup);
    config.start_angle_deg = Some(90.0);
    let start = common::rightmost_point(&object).0;
    let policy = EdgeServo::paper(1.0);
    let motion = common::edge_motion(&setup);
    let truth = |p: [f64; 2]| Some(common::true_edge(&object, p));
    let dir = std::env::temp_dir().join(format!("activetouch-ros-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("bench directory");
    let path = dir.join("run.mcap");

    let mut group = c.benchmark_group("ros/follow_disk30_tactip");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("plain", |b| {
        b.iter_batched(
            || SimWorld::physics_edge(setup.clone(), object.clone(), 7),
            |world| {
                let mut tapper =
                    Tapper::new(world.robot(), world.sensor(), motion).expect("tapper");
                let mut perceiver = BayesPerceiver::new(model.clone());
                let hooks = FollowHooks {
                    truth: Some(&truth),
                    ..Default::default()
                };
                black_box(
                    follow_edge(&mut tapper, &mut perceiver, &policy, &config, start, hooks)
                        .expect("run"),
                )
            },
            BatchSize::PerIteration,
        )
    });
    group.bench_function("recorded_mcap", |b| {
        b.iter_batched(
            || SimWorld::physics_edge(setup.clone(), object.clone(), 7),
            |world| {
            let rec = RunRecorder::create(&path).expect("mcap");
            let mut tapper =
                Tapper::new(rec.robot(world.robot()), rec.sensor(world.sensor()), motion).expect("tapper");
            let mut perceiver = rec.perceiver(BayesPerceiver::new(model.clone()));
            let hooks = FollowHooks { truth: Some(&truth), ..Default::default() };
            let run = follow_edge(&mut tapper, &mut perceiver, &policy, &config, start, hooks).expect("run");
            let log = serde_json::json!({
                "status": run.status, "reason": run.reason, "summary": run.summary,
                "outline_mm": object.outline_mm(), "decisions": run.decisions, "steps": run.steps,
            });
            rec.finish("follow", &log).expect("finish");
            black_box(run)
        }, BatchSize::PerIteration)
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, ros);
criterion_main!(benches);
