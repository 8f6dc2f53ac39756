//! EGM over loopback: the client against the virtual controller (one 10 s run at 250 Hz with
//! correctness asserted, short fault-injection runs), and against hand-built controller
//! datagrams, as an independent controller implementation would send them.

use activetouch_abb::egm::{decode_sensor, pose_from_egm, pose_to_egm, proto};
use activetouch_abb::{
    EgmConfig, EgmFaults, EgmRobot, EgmStates, LinkState, VirtualController,
    VirtualControllerConfig, VirtualControllerHandle,
};
use activetouch_devices::{DeviceError, Pose, Robot, Speed};
use nalgebra::Vector3;
use prost::Message;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

fn pair(config: EgmConfig) -> (EgmRobot, VirtualControllerHandle) {
    let robot = EgmRobot::bind("127.0.0.1:0", config).expect("bind sensor");
    let vc = VirtualController::spawn(VirtualControllerConfig {
        egm_to: Some(robot.client().local_addr().to_string()),
        egm_bind: "127.0.0.1:0".into(),
        ..Default::default()
    })
    .expect("virtual controller starts");
    (robot, vc)
}

/// Polls `cond` for up to 3 s (the machine may be loaded); returns whether it became true.
fn eventually(mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    cond()
}

/// Tolerant of a loaded CI machine: the link is declared lost only after 300 ms of silence.
fn tolerant() -> EgmConfig {
    EgmConfig {
        link_timeout_ms: 300,
        max_speed_mm_s: 100.0,
        ..Default::default()
    }
}

#[test]
fn ten_seconds_at_250_hz_every_answer_decodes_seqnos_increase_robot_converges() {
    let (mut robot, vc) = pair(tolerant());
    let start = robot.pose().expect("first EgmRobot arrives");
    let corners = [
        Vector3::new(20.0, 0.0, 0.0),
        Vector3::new(20.0, 20.0, 0.0),
        Vector3::new(0.0, 20.0, -10.0),
        Vector3::new(0.0, 0.0, 0.0),
    ];
    let t0 = Instant::now();
    let mut moves = 0;
    while t0.elapsed() < Duration::from_secs(10) {
        let target = start.translated(corners[moves % corners.len()]);
        robot.move_linear(&target).expect("move converges");
        let here = robot.pose().unwrap();
        assert!((here.position_mm - target.position_mm).norm() <= 0.5);
        moves += 1;
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let stats = vc.egm_stats();
    let counters = robot.client().counters();
    // 250 Hz: about 2500 messages in 10 s. The rate itself is measured by the egm bench; here a
    // loaded machine may lose cycles (the controller resynchronises rather than bursting).
    eprintln!("{} EgmRobot messages in {elapsed:.2} s", stats.sent);
    assert!(
        stats.sent as f64 >= 0.4 * 250.0 * elapsed,
        "sent {} in {elapsed} s",
        stats.sent
    );
    assert_eq!(stats.bad_answers, 0, "every answer decodes");
    assert_eq!(stats.wrong_mtype, 0, "every answer is a CORRECTION");
    assert_eq!(stats.seqno_violations, 0, "sensor seqnos increase");
    assert!(
        stats.answers + stats.extra_answers + 5 >= stats.sent,
        "{stats:?}"
    );
    assert_eq!(counters.malformed, 0);
    assert_eq!(counters.rejected, 0);
    assert_eq!(counters.sessions, 1);
    assert_eq!(counters.link_losses, 0);
    assert!(counters.answered + 5 >= counters.received, "{counters:?}");
    assert!(moves >= 20, "only {moves} moves");
    assert!(vc.egm_stats().round_trip.count() > 0);
}

#[test]
fn link_loss_stops_commanding_until_reconnect() {
    let (mut robot, vc) = pair(EgmConfig {
        max_speed_mm_s: 50.0,
        ..tolerant()
    });
    let start = robot.pose().unwrap();
    let far = start.translated(Vector3::new(0.0, 100.0, 0.0));
    let tap = vc.pose_tap();
    let mover = std::thread::spawn(move || {
        let t = Instant::now();
        let r = robot.move_linear(&far);
        (robot, r, t.elapsed())
    });
    std::thread::sleep(Duration::from_millis(300));
    vc.pause_egm(Duration::from_millis(800));
    let paused_at = Instant::now();
    let (mut robot, result, _) = mover.join().unwrap();
    let detected_after = paused_at.elapsed();
    match result {
        Err(DeviceError::Disconnected { reason, .. }) => {
            assert!(reason.contains("lost"), "{reason}")
        }
        other => panic!("expected a link-loss error, got {other:?}"),
    }
    assert!(
        detected_after < Duration::from_millis(800),
        "detected after {detected_after:?}"
    );
    assert!(matches!(robot.client().link(), LinkState::Lost { .. }));
    assert_eq!(robot.client().counters().link_losses, 1);
    assert!(robot.client().goal().is_none());
    // While held, commands are refused.
    assert!(robot.move_linear(&start).is_err());

    // After the outage the client answers with the measured pose: the robot stays put.
    std::thread::sleep(Duration::from_millis(700));
    let a = tap.tcp_pose();
    std::thread::sleep(Duration::from_millis(300));
    let b = tap.tcp_pose();
    assert!(
        (a.position_mm - b.position_mm).norm() < 0.5,
        "robot kept moving: {a:?} -> {b:?}"
    );
    let target = vc.egm_target().unwrap();
    assert!((target.position_mm - b.position_mm).norm() < 0.5);
    assert!(b.position_mm.y - start.position_mm.y < 60.0);

    robot.reconnect().expect("link alive again");
    let back = start.translated(Vector3::new(0.0, 5.0, 0.0));
    robot
        .move_linear(&back)
        .expect("commanding again after reconnect");
}

#[test]
fn faulty_datagrams_are_counted_and_the_robot_still_converges() {
    let (mut robot, vc) = pair(tolerant());
    let start = robot.pose().unwrap();
    vc.set_egm_faults(EgmFaults {
        drop_probability: 0.03,
        duplicate_probability: 0.05,
        corrupt_probability: 0.05,
        delay_probability: 0.03,
        delay_ms: 24,
        seed: 7,
        ..Default::default()
    })
    .unwrap();
    for dy in [15.0, 0.0, 15.0, 0.0] {
        robot
            .move_linear(&start.translated(Vector3::new(0.0, dy, 0.0)))
            .expect("converges despite faults");
    }
    // Stop injecting, then let the datagrams still in flight (delayed ones included) reach the
    // client before comparing the two sides' counts.
    vc.set_egm_faults(EgmFaults::default()).unwrap();
    assert!(
        eventually(|| robot.client().counters().malformed == vc.egm_stats().corrupted),
        "every corrupted datagram is counted as malformed: client {:?}, controller {:?}",
        robot.client().counters(),
        vc.egm_stats()
    );
    let c = robot.client().counters();
    let s = vc.egm_stats();
    assert!(
        s.corrupted > 0 && s.delayed > 0 && s.duplicated > 0 && s.dropped > 0,
        "{s:?}"
    );
    assert_eq!(
        c.malformed, s.corrupted,
        "every corrupted datagram is counted as malformed"
    );
    assert!(
        c.rejected > 0,
        "late (reordered) datagrams have decreasing seqnos: {c:?}"
    );
    assert!(c.repeated_seqnos > 0 && c.skipped_seqnos > 0, "{c:?}");
    assert_eq!(s.bad_answers, 0);
    assert_eq!(s.seqno_violations, 0);
}

#[test]
fn motors_off_refuses_commands_and_holds() {
    let (mut robot, vc) = pair(tolerant());
    let start = robot.pose().unwrap();
    vc.set_egm_states(EgmStates {
        motors_on: false,
        ..Default::default()
    });
    assert!(eventually(|| !robot
        .client()
        .state()
        .unwrap()
        .readiness
        .motors_on));
    let err = robot
        .move_linear(&start.translated(Vector3::new(5.0, 0.0, 0.0)))
        .unwrap_err();
    assert!(err.to_string().contains("motors"), "{err}");
    vc.set_egm_states(EgmStates {
        mci_running: false,
        ..Default::default()
    });
    assert!(eventually(|| {
        let r = robot.client().state().unwrap().readiness;
        r.motors_on && !r.mci_running
    }));
    let err = robot
        .move_linear(&start.translated(Vector3::new(5.0, 0.0, 0.0)))
        .unwrap_err();
    assert!(
        err.to_string().contains("motion control interface"),
        "{err}"
    );
    vc.set_egm_states(EgmStates::default());
    assert!(eventually(|| robot
        .client()
        .state()
        .unwrap()
        .readiness
        .ready()));
    robot
        .move_linear(&start.translated(Vector3::new(5.0, 0.0, 0.0)))
        .unwrap();
}

#[test]
fn new_session_and_unavailable_commands() {
    let (mut robot, vc) = pair(tolerant());
    robot.pose().unwrap();
    vc.restart_egm_session();
    eventually(|| robot.client().counters().sessions == 2);
    assert_eq!(
        robot.client().counters().sessions,
        2,
        "{:?} {:?}",
        robot.client().counters(),
        vc.egm_stats()
    );
    assert_eq!(robot.client().link(), LinkState::Alive);
    assert!(matches!(
        robot.move_joints(&[0.0; 6]).unwrap_err(),
        DeviceError::CommandFailed { .. }
    ));
    assert!(robot.set_tcp(&Pose::identity()).is_err());
    assert!(robot.set_work_object(&Pose::identity()).is_err());
    robot
        .set_speed(Speed {
            linear_mm_s: 10.0,
            angular_deg_s: 10.0,
        })
        .unwrap();
    robot.stop().unwrap();
    assert!(robot.client().goal().is_none());
}

/// A controller built by hand from the schema, standing in for an independent implementation.
struct RawController {
    socket: UdpSocket,
    to: std::net::SocketAddr,
}

impl RawController {
    fn new(to: std::net::SocketAddr) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        Self { socket, to }
    }

    fn robot_msg(seqno: u32, tm: u32, motors_on: bool) -> Vec<u8> {
        let pose = Pose::from_xyz_mm(400.0, 0.0, 200.0);
        proto::EgmRobot {
            header: Some(proto::EgmHeader {
                seqno: Some(seqno),
                tm: Some(tm),
                mtype: Some(proto::egm_header::MessageType::MsgtypeData as i32),
            }),
            feed_back: Some(proto::EgmFeedBack {
                cartesian: Some(pose_to_egm(&pose)),
                ..Default::default()
            }),
            motor_state: Some(proto::EgmMotorState {
                state: if motors_on { 1 } else { 2 },
            }),
            mci_state: Some(proto::EgmMciState { state: 3 }),
            // UNDEFINED is accepted (controller quirk).
            rapid_exec_state: Some(proto::EgmRapidCtrlExecState { state: 0 }),
            ..Default::default()
        }
        .encode_to_vec()
    }

    fn send(&self, bytes: &[u8]) {
        self.socket.send_to(bytes, self.to).unwrap();
    }

    fn answer(&self) -> Option<proto::EgmSensor> {
        let mut buf = [0u8; 2048];
        match self.socket.recv_from(&mut buf) {
            Ok((n, _)) => Some(decode_sensor(&buf[..n]).expect("answer decodes")),
            Err(_) => None,
        }
    }
}

#[test]
fn hand_built_controller_session_rules() {
    let robot = EgmRobot::bind("127.0.0.1:0", tolerant()).unwrap();
    let c = RawController::new(robot.client().local_addr());
    for i in 0..5u32 {
        c.send(&RawController::robot_msg(i, 1000 + 4 * i, true));
        let a = c.answer().expect("answered");
        let h = a.header.unwrap();
        assert_eq!(h.seqno, Some(i), "sensor seqno counts from 0");
        assert_eq!(
            h.mtype,
            Some(proto::egm_header::MessageType::MsgtypeCorrection as i32)
        );
        let target = pose_from_egm(a.planned.unwrap().cartesian.as_ref().unwrap()).unwrap();
        assert!((target.position_mm - Vector3::new(400.0, 0.0, 200.0)).norm() < 1e-9);
    }
    // Decreasing seqno: refused, no answer.
    c.send(&RawController::robot_msg(2, 1024, true));
    assert!(c.answer().is_none());
    // Garbage: ignored and counted, no answer.
    c.send(&[0x07, 0xff, 0x00]);
    assert!(c.answer().is_none());
    // A new session restarts the sensor's numbering.
    c.send(&RawController::robot_msg(0, 5000, true));
    assert_eq!(c.answer().unwrap().header.unwrap().seqno, Some(0));
    // The counters are updated just after the answer is sent.
    eventually(|| robot.client().counters().answered == 6);
    let counters = robot.client().counters();
    assert_eq!(counters.rejected, 1);
    assert_eq!(counters.malformed, 1);
    assert_eq!(counters.sessions, 2);
    assert_eq!(counters.answered, 6);
    assert!(robot.client().state().unwrap().readiness.ready());
}

#[test]
fn realtime_answering_thread_converges_or_reports_why_it_was_refused() {
    use activetouch_abb::RealtimeStatus;
    let (mut robot, vc) = pair(EgmConfig {
        realtime_priority: Some(10),
        ..tolerant()
    });
    match robot.client().realtime() {
        RealtimeStatus::Granted { priority } => assert_eq!(*priority, 10),
        RealtimeStatus::Refused { priority, reason } => {
            assert_eq!(*priority, 10);
            assert!(reason.contains("SCHED_FIFO"), "{reason}");
            eprintln!("SCHED_FIFO not available here, ran time-shared: {reason}");
        }
        RealtimeStatus::NotRequested => panic!("a priority was requested"),
    }
    let start = robot.pose().expect("first EgmRobot arrives");
    let target = start.translated(Vector3::new(10.0, -5.0, 0.0));
    robot.move_linear(&target).expect("converges");
    let reached = vc.pose_tap().tcp_pose();
    assert!((reached.position_mm - target.position_mm).norm() < 1.0);
    let counters = robot.client().counters();
    assert!(counters.answered > 0 && counters.malformed == 0);

    // The monitor keeps reporting once the robot has gone into a box (as the CLI does).
    let monitor = robot.client().monitor();
    let status = robot.client().realtime().clone();
    let mut boxed: Box<dyn Robot + Send> = Box::new(robot);
    boxed.move_linear(&start).expect("back to the start");
    let report = monitor.report();
    assert!(report.counters.answered > counters.answered);
    assert_eq!(report.link, LinkState::Alive);
    assert_eq!(report.scheduling, status);
    let (p50, p99) = (
        report.answer_latency_p50_ms.unwrap(),
        report.answer_latency_p99_ms.unwrap(),
    );
    assert!(0.0 <= p50 && p50 <= p99 && p99 <= report.answer_latency_max_ms.unwrap());
    let json = serde_json::to_value(&report).unwrap();
    assert!(json["counters"]["answered"].as_u64().unwrap() > 0, "{json}");
    assert!(json["scheduling"]["status"].is_string(), "{json}");

    for bad in [0, 100] {
        let Err(e) = EgmRobot::bind(
            "127.0.0.1:0",
            EgmConfig {
                realtime_priority: Some(bad),
                ..tolerant()
            },
        ) else {
            panic!("priority {bad} accepted");
        };
        let e = e.to_string();
        assert!(
            e.contains("outside the SCHED_FIFO priorities 1..=99"),
            "{e}"
        );
    }
    let plain = EgmRobot::bind("127.0.0.1:0", tolerant()).unwrap();
    assert_eq!(plain.client().realtime(), &RealtimeStatus::NotRequested);
}

/// The number before `label` in a timeout message (`… 57 received, …`).
fn count_before(message: &str, label: &str) -> u64 {
    let at = message
        .find(label)
        .unwrap_or_else(|| panic!("no {label:?} in {message}"));
    message[..at]
        .rsplit(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count before {label:?} in {message}"))
}

/// A controller that keeps streaming but whose arm never moves (it ignores the set-points):
/// `move_linear` times out, and the message says what the client last saw — the measured pose
/// and its distance to the target, the target, the set-point, link, readiness and the counts.
#[test]
fn a_move_that_never_arrives_times_out_saying_what_the_client_last_saw() {
    let mut robot = EgmRobot::bind(
        "127.0.0.1:0",
        EgmConfig {
            move_slack_ms: 300,
            ..tolerant()
        },
    )
    .unwrap();
    let c = RawController::new(robot.client().local_addr());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let streaming = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut i = 0u32;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                c.send(&RawController::robot_msg(i, 4 * i, true));
                i += 1;
                std::thread::sleep(Duration::from_millis(4));
            }
        })
    };
    let err = robot
        .move_linear(&Pose::from_xyz_mm(410.0, 0.0, 200.0))
        .unwrap_err();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    streaming.join().unwrap();
    assert!(matches!(err, DeviceError::CommandFailed { .. }), "{err:?}");
    let m = err.to_string();
    for says in [
        "`move_linear` failed: timed out after",
        "without reaching the target",
        "measured pose (400.0, 0.0, 200.0) mm, 10.0 mm away",
        "target (410.0, 0.0, 200.0) mm",
        "link alive",
        "readiness ready",
        "last message 0.",
    ] {
        assert!(m.contains(says), "{says:?} missing from: {m}");
    }
    // The set-point sent last lies between the start and the target (rate-limited), not `none`.
    assert!(!m.contains("set-point none"), "{m}");
    let (received, answered) = (count_before(&m, " received"), count_before(&m, " answered"));
    assert!(received > 10 && answered > 10, "{m}");
    assert_eq!(count_before(&m, " malformed"), 0, "{m}");
}

/// A controller that never sends: `move_linear` times out waiting for a live link and says the
/// client has seen nothing (no pose, link waiting, 0 received) and where it listens.
#[test]
fn a_move_with_no_controller_times_out_saying_nothing_was_received() {
    let mut robot = EgmRobot::bind(
        "127.0.0.1:0",
        EgmConfig {
            link_wait_ms: 300,
            ..tolerant()
        },
    )
    .unwrap();
    let addr = robot.client().local_addr().to_string();
    let err = robot
        .move_linear(&Pose::from_xyz_mm(410.0, 0.0, 200.0))
        .unwrap_err();
    let m = err.to_string();
    for says in [
        "`move_linear` failed: timed out after 0.3 s waiting for a live EGM link",
        &format!("sending to {addr}"),
        "measured pose nothing",
        "link waiting for the first message",
        "readiness unknown",
        "last message never",
        "0 received, 0 answered",
    ] {
        assert!(m.contains(says), "{says:?} missing from: {m}");
    }
}
