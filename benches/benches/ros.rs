//! What an MCAP recording costs a run: a whole simulated edge follow (TacTip edge setup, a
//! 30 mm disk, physics world) with and without `activetouch-ros`'s live recording (every raw
//! tap, commanded and measured pose and belief, then the run log). The world and the perceiver
//! (a copy of the trained model) are built outside the timing; the recorded run's timing starts
//! before its file is created and ends once it is closed. Budget: recording ≤ 2 % of the
//! follow's wall time.
//!
//! Besides criterion's estimates of each, the bench runs the two interleaved (plain, recorded,
//! plain, …; the same run each time, same seed) and prints the median of the per-pair ratios
//! recorded / plain, so a machine busy with other work loads both sides alike.
//!
//! `cargo bench -p activetouch-benches --bench ros`

use activetouch_control::{follow_edge, BayesPerceiver, EdgeServo, FollowConfig, FollowHooks};
use activetouch_devices::Tapper;
use activetouch_experiments::{common, exploration};
use activetouch_perception::HistogramModel;
use activetouch_ros::RunRecorder;
use activetouch_sim::{EdgeSetup, Object, SensorKind, SimWorld};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

struct Bench {
    setup: EdgeSetup,
    model: HistogramModel,
    object: Object,
    config: FollowConfig,
    start: [f64; 2],
}

impl Bench {
    /// The run log a command writes (and a recording is completed from).
    fn log(&self, run: &activetouch_control::FollowRun) -> serde_json::Value {
        serde_json::json!({
            "status": run.status, "reason": run.reason, "summary": run.summary,
            "outline_mm": self.object.outline_mm(), "decisions": run.decisions,
            "steps": run.steps,
        })
    }

    /// One follow on a fresh world; with `record`, recorded to `path`. Returns the wall time
    /// of the run (the world's and the perceiver's construction excluded) and the number of
    /// taps.
    fn run(&self, record: Option<&Path>) -> (Duration, usize) {
        let world = SimWorld::physics_edge(self.setup.clone(), self.object.clone(), 7);
        let bayes = BayesPerceiver::new(self.model.clone());
        let policy = EdgeServo::paper(1.0);
        let motion = common::edge_motion(&self.setup);
        let truth = |p: [f64; 2]| Some(common::true_edge(&self.object, p));
        let hooks = FollowHooks {
            truth: Some(&truth),
            ..Default::default()
        };
        let t = Instant::now();
        let taps = match record {
            None => {
                let mut tapper =
                    Tapper::new(world.robot(), world.sensor(), motion).expect("tapper");
                let mut perceiver = bayes;
                let run = follow_edge(
                    &mut tapper,
                    &mut perceiver,
                    &policy,
                    &self.config,
                    self.start,
                    hooks,
                )
                .expect("run");
                // A command writes its log whether or not it records.
                black_box(self.log(&run));
                black_box(run).steps.len()
            }
            Some(path) => {
                let rec = RunRecorder::create(path).expect("mcap");
                let mut tapper =
                    Tapper::new(rec.robot(world.robot()), rec.sensor(world.sensor()), motion)
                        .expect("tapper");
                let mut perceiver = rec.perceiver(bayes);
                let run = follow_edge(
                    &mut tapper,
                    &mut perceiver,
                    &policy,
                    &self.config,
                    self.start,
                    hooks,
                )
                .expect("run");
                let log = self.log(&run);
                rec.finish("follow", &log).expect("finish");
                black_box(run).steps.len()
            }
        };
        (t.elapsed(), taps)
    }
}

fn ros(c: &mut Criterion) {
    let setup = common::edge_setup(SensorKind::TactipEdge);
    let model = common::train_edge(&setup, 7).expect("training").model;
    let object = Object::disk([0.0, 0.0], 30.0).expect("disk");
    let mut config = exploration::follow_config(&setup);
    config.start_angle_deg = Some(90.0);
    let start = common::rightmost_point(&object).0;
    let bench = Bench {
        setup,
        model,
        object,
        config,
        start,
    };
    let dir = std::env::temp_dir().join(format!("activetouch-ros-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("bench directory");
    let path = dir.join("run.mcap");

    // Interleaved pairs: the ratio recorded / plain of each pair, then its median.
    let pairs = 41;
    let (mut plain, mut recorded, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut n_taps = 0;
    for _ in 0..pairs {
        let (p, taps) = bench.run(None);
        let (r, _) = bench.run(Some(&path));
        n_taps = taps;
        plain.push(p.as_secs_f64() * 1e3);
        recorded.push(r.as_secs_f64() * 1e3);
        ratios.push(r.as_secs_f64() / p.as_secs_f64());
    }
    for v in [&mut plain, &mut recorded, &mut ratios] {
        v.sort_by(f64::total_cmp);
    }
    let mcap_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "ros/follow_disk30_tactip ({n_taps} taps, MCAP {mcap_bytes} B): plain median {:.1} ms, \
         recorded median {:.1} ms, recording cost median {:+.2} % (quartiles {:+.2} % … {:+.2} %, \
         {pairs} interleaved pairs)",
        plain[pairs / 2],
        recorded[pairs / 2],
        (ratios[pairs / 2] - 1.0) * 100.0,
        (ratios[pairs / 4] - 1.0) * 100.0,
        (ratios[3 * pairs / 4] - 1.0) * 100.0,
    );

    let mut group = c.benchmark_group("ros/follow_disk30_tactip");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("plain", |b| b.iter(|| bench.run(None)));
    group.bench_function("recorded_mcap", |b| b.iter(|| bench.run(Some(&path))));
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, ros);
criterion_main!(benches);
