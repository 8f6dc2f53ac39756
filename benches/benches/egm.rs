//! EGM benchmarks: message decode/encode cost, and a soak run of the EGM client against the
//! virtual controller at 250 Hz that reports the share of cycles answered within the 4 ms cycle
//! and the p99 answer latency. The soak lines are printed and written to
//! `target/criterion/summary-extra.txt`, which `cargo xtask bench` prints after its table.
//!
//! Soak length: `ACTIVETOUCH_EGM_SOAK_S` seconds (default 5; 0 skips the soak).
//! `ACTIVETOUCH_EGM_SOAK_REALTIME=PRIORITY` runs the client's answering thread under
//! `SCHED_FIFO` (`EgmConfig::realtime_priority`); the soak line says whether it was granted.

use activetouch_abb::egm::{decode_robot, decode_sensor, pose_to_egm, proto};
use activetouch_abb::{EgmConfig, EgmRobot, VirtualController, VirtualControllerConfig};
use activetouch_devices::{Pose, Robot};
use criterion::{criterion_group, Criterion};
use prost::Message;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn robot_message() -> Vec<u8> {
    let pose = Pose::from_xyz_mm(400.0, 10.0, 200.0);
    proto::EgmRobot {
        header: Some(proto::EgmHeader {
            seqno: Some(1234),
            tm: Some(56_789),
            mtype: Some(proto::egm_header::MessageType::MsgtypeData as i32),
        }),
        feed_back: Some(proto::EgmFeedBack {
            joints: Some(proto::EgmJoints {
                joints: vec![1.0, 20.0, 20.0, 0.0, 50.0, 3.0],
            }),
            cartesian: Some(pose_to_egm(&pose)),
            external_joints: None,
            time: Some(proto::EgmClock {
                sec: 1_700_000_000,
                usec: 1234,
            }),
        }),
        planned: Some(proto::EgmPlanned {
            cartesian: Some(pose_to_egm(&pose)),
            ..Default::default()
        }),
        motor_state: Some(proto::EgmMotorState { state: 1 }),
        mci_state: Some(proto::EgmMciState { state: 3 }),
        mci_convergence_met: Some(true),
        test_signals: None,
        rapid_exec_state: Some(proto::EgmRapidCtrlExecState { state: 2 }),
        utilization_rate: Some(12.5),
    }
    .encode_to_vec()
}

fn codec(c: &mut Criterion) {
    let robot = robot_message();
    c.bench_function("egm/decode_robot", |b| {
        b.iter(|| decode_robot(black_box(&robot)).unwrap())
    });
    let sensor = proto::EgmSensor {
        header: Some(proto::EgmHeader {
            seqno: Some(99),
            tm: Some(1000),
            mtype: Some(proto::egm_header::MessageType::MsgtypeCorrection as i32),
        }),
        planned: Some(proto::EgmPlanned {
            cartesian: Some(pose_to_egm(&Pose::from_xyz_mm(401.0, 10.0, 200.0))),
            ..Default::default()
        }),
        speed_ref: None,
    };
    c.bench_function("egm/encode_sensor", |b| {
        b.iter(|| black_box(&sensor).encode_to_vec())
    });
    let bytes = sensor.encode_to_vec();
    c.bench_function("egm/decode_sensor", |b| {
        b.iter(|| decode_sensor(black_box(&bytes)).unwrap())
    });
}

criterion_group!(benches, codec);

fn soak() {
    let seconds: f64 = std::env::var("ACTIVETOUCH_EGM_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|s: &f64| s.is_finite() && *s >= 0.0)
        .unwrap_or(5.0);
    if seconds == 0.0 {
        return;
    }
    let realtime_priority = std::env::var("ACTIVETOUCH_EGM_SOAK_REALTIME")
        .ok()
        .and_then(|p| p.parse().ok());
    let mut robot = EgmRobot::bind(
        "127.0.0.1:0",
        EgmConfig {
            link_timeout_ms: 500,
            max_speed_mm_s: 100.0,
            realtime_priority,
            ..Default::default()
        },
    )
    .expect("bind EGM sensor socket");
    let vc = VirtualController::spawn(VirtualControllerConfig {
        egm_to: Some(robot.client().local_addr().to_string()),
        egm_bind: "127.0.0.1:0".into(),
        ..Default::default()
    })
    .expect("start virtual controller");
    let start = robot.pose().expect("EGM link comes up");
    let t0 = Instant::now();
    let mut i = 0;
    while t0.elapsed() < Duration::from_secs_f64(seconds) {
        let mut target = start;
        target.position_mm.y += if i % 2 == 0 { 20.0 } else { 0.0 };
        if let Err(e) = robot.move_linear(&target) {
            eprintln!("egm soak: move failed: {e}");
            break;
        }
        i += 1;
    }
    let elapsed = t0.elapsed().as_secs_f64();
    // Stop sending and let the last answer arrive, so that a message still in flight when the
    // soak ends is not counted as a missed cycle (the client's link timeout is far longer).
    vc.pause_egm(Duration::from_secs(1));
    std::thread::sleep(Duration::from_millis(50));
    let stats = vc.egm_stats();
    let counters = robot.client().counters();
    let client_latency = robot.client().answer_latency();
    let rt = &stats.round_trip;
    let within = if stats.sent > 0 {
        100.0 * stats.answered_within_cycle as f64 / stats.sent as f64
    } else {
        0.0
    };
    let ms = |us: Option<u64>| us.map_or(f64::NAN, |u| u as f64 / 1000.0);
    let lines = vec![
        format!(
            "egm soak: {} cycles in {elapsed:.1} s ({:.0} Hz, nominal 250 Hz), {i} moves; answered within 4 ms: {within:.2} % of cycles",
            stats.sent,
            stats.sent as f64 / elapsed
        ),
        format!(
            "egm soak: round trip (controller send -> answer) p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            ms(rt.quantile_us(0.5)),
            ms(rt.quantile_us(0.99)),
            rt.max_us() as f64 / 1000.0
        ),
        format!(
            "egm soak: client answer latency (receive -> send) p99 {:.3} ms; late {} malformed {} rejected {} link losses {}; scheduling {}",
            ms(client_latency.quantile_us(0.99)),
            counters.late,
            counters.malformed,
            counters.rejected,
            counters.link_losses,
            robot.client().realtime()
        ),
    ];
    for l in &lines {
        println!("{l}");
    }
    activetouch_benches::write_summary_lines("egm ", &lines);
}

fn main() {
    benches();
    // `cargo bench -- <filter>` with a filter that excludes egm skips the soak too (flag values
    // such as `--measurement-time 3` are numbers and not filters).
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-') && a.parse::<f64>().is_err())
        .collect();
    let wanted = args.is_empty() || args.iter().any(|a| "egm/soak".contains(a.as_str()));
    if wanted {
        soak();
    }
    Criterion::default().configure_from_args().final_summary();
}
