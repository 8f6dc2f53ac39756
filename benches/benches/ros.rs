//! What an MCAP recording costs a run: a whole simulated edge follow (TacTip edge setup, a
//! 30 mm disk, physics world) with and without `activetouch-ros`'s live recording (every raw
//! tap, commanded and measured pose, belief, step and decision, then the rest of the run log),
//! as `activetouch follow --record` records it. The world and the perceiver (a copy of the
//! trained model) are built outside the timing; the recorded run's timing starts before its
//! file is created and ends once it is closed. Each recorded run writes a new file, as a run
//! with its own `--run-dir` does: the last run's is removed before the timing (replacing it
//! instead costs the writer about 1.3 ms more CPU on the other core, the kernel freeing its
//! pages). Both runs end as the command does: the run log is serialized as pretty JSON (its
//! write to the file and sync are left out); a recorded run shares the log with the recording's
//! writer first, which turns it into messages and closes the MCAP meanwhile.
//! Budget: recording ≤ 2 % of the follow's wall time.
//!
//! Besides criterion's estimates of each, the bench runs the two interleaved (pairs of a plain
//! and a recorded run, which first alternating; the same run each time, same seed) and prints the median of the per-pair ratios
//! recorded / plain, so a machine busy with other work loads both sides alike; the same for
//! the CPU time of the run's own thread (what the loop itself spends on recording, and what
//! the writer thread's work on the other core slows it by), and the wall time from the last
//! tap to the closed file.
//!
//! `cargo bench -p activetouch-benches --bench ros`

use activetouch_control::{
    follow_edge, BayesPerceiver, DecisionRecord, EdgeServo, FollowConfig, FollowHooks, FollowStep,
};
use activetouch_devices::Tapper;
use activetouch_experiments::{common, exploration};
use activetouch_perception::HistogramModel;
use activetouch_ros::RunRecorder;
use activetouch_sim::{EdgeSetup, Object, SensorKind, SimWorld};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

/// CPU time of the calling thread.
fn thread_cpu() -> Duration {
    Duration::from_nanos(activetouch_benches::thread_cpu_ns().unwrap_or(0))
}

/// One run's timings.
struct Timed {
    wall: Duration,
    /// CPU time of the run's own thread (the loop's, and its share of finishing).
    loop_cpu: Duration,
    /// Wall time from the last tap's log to the closed file (zero unrecorded).
    finish: Duration,
    taps: usize,
}

/// What the bench's runs log: the follow's own log and the object's outline.
#[derive(serde::Serialize)]
struct RunLog {
    #[serde(flatten)]
    run: activetouch_control::FollowRun,
    outline_mm: Vec<[f64; 2]>,
}

struct Bench {
    setup: EdgeSetup,
    model: HistogramModel,
    object: Object,
    config: FollowConfig,
    start: [f64; 2],
}

impl Bench {
    /// The run log a command writes (and a recording is completed from).
    fn log(&self, run: activetouch_control::FollowRun) -> RunLog {
        RunLog {
            run,
            outline_mm: self.object.outline_mm(),
        }
    }

    /// The run log as `activetouch follow` writes its `--out`, pretty JSON. The command then
    /// writes it to the file and syncs it; that is left out (tens of ms on this disk, it would
    /// dilute the ratio).
    fn write_log(log: &RunLog) {
        black_box(serde_json::to_string_pretty(log).expect("JSON"));
    }

    /// One follow on a fresh world; with `record`, recorded to `path` as `activetouch follow
    /// --record` records it (steps and decisions live, the rest of the log at the end). The
    /// world's and the perceiver's construction are excluded from the timings.
    fn run(&self, record: Option<&Path>) -> Timed {
        let world = SimWorld::physics_edge(self.setup.clone(), self.object.clone(), 7);
        let bayes = BayesPerceiver::new(self.model.clone());
        let policy = EdgeServo::paper(1.0);
        let motion = common::edge_motion(&self.setup);
        let truth = |p: [f64; 2]| Some(common::true_edge(&self.object, p));
        let hooks = FollowHooks {
            truth: Some(&truth),
            ..Default::default()
        };
        if let Some(path) = record {
            let _ = std::fs::remove_file(path);
        }
        let (t, cpu) = (Instant::now(), thread_cpu());
        let (taps, finish) = match record {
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
                let log = self.log(run);
                Self::write_log(&log);
                (black_box(log).run.steps.len(), Duration::ZERO)
            }
            Some(path) => {
                let rec = RunRecorder::create(path).expect("mcap");
                let mut tapper =
                    Tapper::new(rec.robot(world.robot()), rec.sensor(world.sensor()), motion)
                        .expect("tapper");
                let mut perceiver = rec.perceiver(bayes);
                let on_step = |s: &FollowStep, d: Option<&DecisionRecord>| rec.follow_step(s, d);
                let hooks = FollowHooks {
                    on_step: Some(&on_step),
                    ..hooks
                };
                let run = follow_edge(
                    &mut tapper,
                    &mut perceiver,
                    &policy,
                    &self.config,
                    self.start,
                    hooks,
                )
                .expect("run");
                let last_tap = Instant::now();
                let log = std::sync::Arc::new(self.log(run));
                let finishing = rec.finish_in_background("follow", std::sync::Arc::clone(&log));
                Self::write_log(&log);
                finishing.wait().expect("finish");
                (black_box(log).run.steps.len(), last_tap.elapsed())
            }
        };
        Timed {
            wall: t.elapsed(),
            loop_cpu: thread_cpu().saturating_sub(cpu),
            finish,
            taps,
        }
    }
}

/// The median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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
    let pairs = 101;
    let (mut plain, mut recorded, mut wall, mut cpu, mut finish) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut n_taps = 0;
    for _ in 0..pairs {
        // Which runs first alternates, so a drift in the machine's speed favours neither.
        let (p, r) = if plain.len() % 2 == 0 {
            let p = bench.run(None);
            (p, bench.run(Some(&path)))
        } else {
            let r = bench.run(Some(&path));
            (bench.run(None), r)
        };
        n_taps = p.taps;
        plain.push(p.wall.as_secs_f64() * 1e3);
        recorded.push(r.wall.as_secs_f64() * 1e3);
        wall.push(r.wall.as_secs_f64() / p.wall.as_secs_f64());
        cpu.push(r.loop_cpu.as_secs_f64() / p.loop_cpu.as_secs_f64());
        finish.push(r.finish.as_secs_f64() * 1e3);
    }
    let quartiles = |v: &mut Vec<f64>| {
        let m = median(v);
        (m, v[pairs / 4], v[3 * pairs / 4])
    };
    let mcap_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let (w, w1, w3) = quartiles(&mut wall);
    let (l, l1, l3) = quartiles(&mut cpu);
    println!(
        "ros/follow_disk30_tactip ({n_taps} taps, MCAP {mcap_bytes} B): plain median {:.1} ms, \
         recorded median {:.1} ms, recording cost median {:+.2} % (quartiles {:+.2} % … {:+.2} %, \
         {pairs} interleaved pairs); the loop thread's CPU time {:+.2} % ({:+.2} % … {:+.2} %); \
         last tap to closed file median {:.2} ms",
        median(&mut plain),
        median(&mut recorded),
        (w - 1.0) * 100.0,
        (w1 - 1.0) * 100.0,
        (w3 - 1.0) * 100.0,
        (l - 1.0) * 100.0,
        (l1 - 1.0) * 100.0,
        (l3 - 1.0) * 100.0,
        median(&mut finish),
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
