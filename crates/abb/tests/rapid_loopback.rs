//! Every RAPID command over loopback against the virtual controller, plus the failure paths:
//! ack 0, world zones, dropped connections and explicit reconnect, reply timeouts.

use activetouch_abb::rapid::{RapidReply, RapidRequest};
use activetouch_abb::{
    RapidClient, RapidClientConfig, RapidCommand, RapidFaults, RapidRobot, VirtualController,
    VirtualControllerConfig, VirtualControllerHandle, Zone, ZoneViolation,
};
use activetouch_devices::{DeviceError, Pose, Robot, Speed};
use nalgebra::{UnitQuaternion, Vector3};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn controller(time_scale: f64) -> VirtualControllerHandle {
    VirtualController::spawn(VirtualControllerConfig {
        rapid: Some("127.0.0.1:0".into()),
        time_scale,
        ..Default::default()
    })
    .expect("virtual controller starts")
}

fn fast_config() -> RapidClientConfig {
    RapidClientConfig {
        lab_defaults: false,
        motion_timeout_ms: 10_000,
        ..Default::default()
    }
}

fn connect(vc: &VirtualControllerHandle) -> RapidClient {
    RapidClient::connect(vc.rapid_addr().unwrap(), fast_config()).expect("client connects")
}

const DOWN: [f32; 4] = [0.0, 0.0, 1.0, 0.0];

fn pose_down(x: f32, y: f32, z: f32) -> [f32; 7] {
    [x, y, z, DOWN[0], DOWN[1], DOWN[2], DOWN[3]]
}

fn assert_pose_near(got: [f32; 7], want: [f32; 7], tol: f32) {
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < tol, "pose {got:?} != {want:?}");
    }
    // q and -q are the same rotation.
    let dot: f32 = (3..7).map(|k| got[k] * want[k]).sum();
    assert!(dot.abs() > 1.0 - 1e-4, "orientation {got:?} != {want:?}");
}

#[test]
fn get_info_reports_serial_version_type_and_ip() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    let info = c.info().unwrap();
    let fields: Vec<&str> = info.split(", ").collect();
    assert_eq!(fields.len(), 4, "{info}");
    assert_eq!(fields[2], "IRB 120-3/0.6");
    assert_eq!(fields[3], "127.0.0.1");
}

#[test]
fn move_linear_then_get_pose() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    c.set_zone(Zone::FINE).unwrap();
    let target = pose_down(400.0, 50.0, 150.0);
    c.move_linear(target).unwrap();
    assert_pose_near(c.pose().unwrap(), target, 1e-3);
    assert!(!vc.is_moving(), "fine points: the ack comes after the move");
    let tap = vc.pose_tap().tcp_pose();
    assert!((tap.position_mm - Vector3::new(400.0, 50.0, 150.0)).norm() < 1e-3);
}

#[test]
fn move_joints_then_get_joints_and_pose() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    let joints = [10.0, 30.0, 10.0, 5.0, 40.0, -15.0];
    c.move_joints(joints).unwrap();
    let got = c.joints().unwrap();
    for k in 0..6 {
        assert!((got[k] - joints[k]).abs() < 1e-3, "{got:?}");
    }
    // get joints after a Cartesian move is consistent with get pose (inverse kinematics).
    c.move_linear(pose_down(380.0, 0.0, 250.0)).unwrap();
    let j = c.joints().unwrap();
    c.move_joints(j).unwrap();
    assert_pose_near(c.pose().unwrap(), pose_down(380.0, 0.0, 250.0), 0.1);
}

#[test]
fn move_circular_ends_at_the_end_pose_via_the_arc() {
    let vc = controller(20.0);
    let mut c = connect(&vc);
    // A fine point: with the controller's default z0 the ack comes 0.3 mm before the end, and
    // a pose read right after it may still be on the arc.
    c.set_zone(Zone::FINE).unwrap();
    c.move_linear(pose_down(400.0, 0.0, 200.0)).unwrap();
    let via = pose_down(450.0, 50.0, 200.0);
    let end = pose_down(500.0, 0.0, 200.0);
    let tap = vc.pose_tap();
    let watcher = std::thread::spawn(move || {
        let mut max_y: f64 = 0.0;
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(400) {
            max_y = max_y.max(tap.tcp_pose().position_mm.y);
            std::thread::sleep(Duration::from_millis(2));
        }
        max_y
    });
    c.move_circular(via, end).unwrap();
    assert_pose_near(c.pose().unwrap(), end, 1e-2);
    let max_y = watcher.join().unwrap();
    assert!(
        max_y > 40.0,
        "the arc passes near the via point (max y {max_y})"
    );
}

#[test]
fn set_tool_and_work_object_change_the_reported_pose() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    c.move_linear(pose_down(400.0, 0.0, 200.0)).unwrap();
    // A 100 mm long tool along the flange z axis (pointing down): TCP 100 mm lower.
    c.set_tool([0.0, 0.0, 100.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    assert_pose_near(c.pose().unwrap(), pose_down(400.0, 0.0, 100.0), 1e-2);
    // A work object shifted by (300, 0, 0): x shrinks by 300.
    c.set_work_object([300.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_pose_near(c.pose().unwrap(), pose_down(100.0, 0.0, 100.0), 1e-2);
    assert!((vc.work_object().position_mm.x - 300.0).abs() < 1e-9);
    assert!((vc.tool().position_mm.z - 100.0).abs() < 1e-9);
}

#[test]
fn set_speed_and_zone_reach_the_controller_and_set_motion_time() {
    let vc = controller(1.0);
    let mut c = connect(&vc);
    c.set_speed(200.0, 90.0).unwrap();
    assert_eq!(vc.speed(), (200.0, 90.0));
    let z10 = Zone::preset("z10").unwrap();
    c.set_zone(z10).unwrap();
    assert_eq!(vc.zone(), z10);
    c.set_zone(Zone::FINE).unwrap();
    assert!(vc.zone().fine);
    // 20 mm at 200 mm/s in real time: about 100 ms, with the ack after the move.
    let start = c.pose().unwrap();
    let t0 = Instant::now();
    c.move_linear([
        start[0] + 20.0,
        start[1],
        start[2],
        start[3],
        start[4],
        start[5],
        start[6],
    ])
    .unwrap();
    let took = t0.elapsed();
    assert!(took >= Duration::from_millis(95), "move took {took:?}");
}

#[test]
fn close_lets_the_server_accept_the_next_client() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    c.close().unwrap();
    assert!(!c.is_connected());
    let mut c2 = connect(&vc);
    assert!(c2.info().is_ok());
    drop(c2);
    c.reconnect().unwrap();
    assert!(c.pose().is_ok());
    assert!(vc.rapid_stats().connections >= 3);
}

#[test]
fn unknown_code_gets_ack_zero_raw_bytes() {
    let vc = controller(100.0);
    let mut s = TcpStream::connect(vc.rapid_addr().unwrap()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    s.write_all(&RapidRequest::Unknown { code: 42 }.encode())
        .unwrap();
    let mut reply = [0u8; 2];
    s.read_exact(&mut reply).unwrap();
    assert_eq!(reply, [0, 0]);
    // The connection stays usable: get pose answers 30 bytes starting with ack 1.
    s.write_all(&[0, 9]).unwrap();
    let mut pose = [0u8; 30];
    s.read_exact(&mut pose).unwrap();
    assert_eq!(&pose[..2], &[0, 1]);
    assert_eq!(vc.rapid_stats().unknown_codes, 1);
}

#[test]
fn ack_zero_fault_is_an_error_naming_the_command() {
    let vc = controller(100.0);
    let mut robot = RapidRobot::connect(vc.rapid_addr().unwrap(), fast_config()).unwrap();
    vc.set_rapid_faults(RapidFaults {
        ack_zero_on: [RapidCommand::MoveLinear].into(),
        ..Default::default()
    });
    let here = robot.pose().unwrap();
    let err = robot
        .move_linear(&here.translated(Vector3::new(5.0, 0.0, 0.0)))
        .unwrap_err();
    match &err {
        DeviceError::CommandFailed { command, .. } => assert_eq!(command, "move_linear"),
        other => panic!("expected CommandFailed, got {other}"),
    }
    // Ack 0 does not break the connection.
    assert!(robot.pose().is_ok());
    assert_eq!(vc.rapid_stats().ack_zero, 1);
}

#[test]
fn world_zone_drops_the_connection_then_reconnect_restores_settings() {
    let vc = controller(100.0);
    let mut robot = RapidRobot::connect(
        vc.rapid_addr().unwrap(),
        RapidClientConfig {
            lab_defaults: true,
            ..fast_config()
        },
    )
    .unwrap();
    robot
        .set_speed(Speed {
            linear_mm_s: 80.0,
            angular_deg_s: 30.0,
        })
        .unwrap();
    let here = robot.pose().unwrap();
    // Below the 30 mm floor of the server's world zones.
    let err = robot
        .move_linear(&Pose {
            position_mm: Vector3::new(here.position_mm.x, 0.0, 10.0),
            orientation: here.orientation,
        })
        .unwrap_err();
    assert!(matches!(err, DeviceError::Disconnected { .. }), "{err}");
    assert!(vc.pose_tap().tcp_pose_base().position_mm.z >= 30.0 - 1e-6);
    // Every call fails until reconnect.
    assert!(matches!(
        robot.pose().unwrap_err(),
        DeviceError::Disconnected { .. }
    ));
    // Reconnect re-applies tool, work object, speed and zone (4 requests).
    let before = vc.rapid_stats().requests;
    robot.reconnect().unwrap();
    assert_eq!(vc.rapid_stats().requests, before + 4);
    assert_eq!(vc.speed(), (80.0, 30.0));
    assert!(vc.zone().fine);
    assert!(robot.pose().is_ok());
}

#[test]
fn world_zone_can_answer_ack_zero_instead() {
    let vc = VirtualController::spawn(VirtualControllerConfig {
        rapid: Some("127.0.0.1:0".into()),
        time_scale: 100.0,
        zone_violation: ZoneViolation::AckZero,
        ..Default::default()
    })
    .unwrap();
    let mut c = connect(&vc);
    let err = c.move_linear(pose_down(150.0, 0.0, 200.0)).unwrap_err();
    assert!(matches!(err, DeviceError::CommandFailed { .. }), "{err}");
    assert!(c.is_connected());
}

#[test]
fn injected_disconnect_and_handle_disconnect_then_reconnect() {
    let vc = controller(100.0);
    let mut c = connect(&vc);
    vc.set_rapid_faults(RapidFaults {
        disconnect_after_requests: Some(1),
        ..Default::default()
    });
    assert!(c.pose().is_ok());
    let err = c.pose().unwrap_err();
    assert!(matches!(err, DeviceError::Disconnected { .. }), "{err}");
    c.reconnect().unwrap();
    assert!(c.pose().is_ok());

    vc.disconnect_rapid_client();
    // The server notices within one of its 20 ms receive polls; allow a loaded machine more.
    let t0 = Instant::now();
    while c.pose().is_ok() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!c.is_connected(), "the server closed the connection");
    c.reconnect().unwrap();
    assert!(c.info().is_ok());
}

#[test]
fn slow_reply_times_out_and_drops_the_connection() {
    let vc = controller(100.0);
    let mut c = RapidClient::connect(
        vc.rapid_addr().unwrap(),
        RapidClientConfig {
            reply_timeout_ms: 100,
            ..fast_config()
        },
    )
    .unwrap();
    vc.set_rapid_faults(RapidFaults {
        reply_delay_ms: 400,
        ..Default::default()
    });
    let err = c.pose().unwrap_err();
    assert!(matches!(err, DeviceError::Timeout { .. }), "{err}");
    assert!(
        !c.is_connected(),
        "a timed-out stream is out of step: dropped"
    );
    vc.set_rapid_faults(RapidFaults::default());
    std::thread::sleep(Duration::from_millis(500));
    c.reconnect().unwrap();
    assert!(c.pose().is_ok());
}

#[test]
fn connecting_to_a_closed_port_is_an_error() {
    let vc = controller(100.0);
    let addr = vc.rapid_addr().unwrap();
    vc.shutdown();
    std::thread::sleep(Duration::from_millis(50));
    let err = RapidClient::connect(
        addr,
        RapidClientConfig {
            connect_timeout_ms: 500,
            ..fast_config()
        },
    )
    .unwrap_err();
    assert!(
        matches!(err, DeviceError::Io { .. } | DeviceError::Timeout { .. }),
        "{err}"
    );
}

#[test]
fn robot_trait_moves_and_rejects_bad_arguments() {
    let vc = controller(100.0);
    let mut robot = RapidRobot::connect(vc.rapid_addr().unwrap(), fast_config()).unwrap();
    let here = robot.pose().unwrap();
    let target = Pose {
        position_mm: here.position_mm + Vector3::new(-10.0, 20.0, -30.0),
        orientation: here.orientation * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2),
    };
    robot.move_linear(&target).unwrap();
    let now = robot.pose().unwrap();
    assert!((now.position_mm - target.position_mm).norm() < 1e-3);
    assert!(now.orientation.angle_to(&target.orientation) < 1e-4);
    robot.set_tcp(&Pose::identity()).unwrap();
    robot.set_work_object(&Pose::identity()).unwrap();
    robot.stop().unwrap();
    assert!(matches!(
        robot
            .move_linear(&Pose::from_xyz_mm(f64::NAN, 0.0, 0.0))
            .unwrap_err(),
        DeviceError::InvalidArgument { .. }
    ));
    assert!(robot
        .set_speed(Speed {
            linear_mm_s: -1.0,
            angular_deg_s: 1.0
        })
        .is_err());
    match robot.client().request(&RapidRequest::GetPose).unwrap() {
        RapidReply::Pose(_) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_connected_robot_gets_the_lab_defaults() {
    let vc = controller(100.0);
    let mut robot = activetouch_abb::RapidRobot::connect(
        vc.rapid_addr().unwrap(),
        activetouch_abb::RapidClientConfig::default(),
    )
    .unwrap();
    assert!(robot.name().starts_with("rapid://"));
    // Lab defaults were applied on connect.
    assert_eq!(vc.speed(), (20.0, 20.0));
    assert!(vc.zone().fine);
    assert!(robot.pose().is_ok());
}
