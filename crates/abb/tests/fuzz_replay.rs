//! Replays the fuzz targets of the ABB wire decoders (EGM robot and sensor datagrams, RAPID
//! requests and replies) on stable: seeds encoded here, the checked-in corpus and regressions,
//! and mutations of them (see `fuzz/replay.rs`); plus linear decoding time.

#[path = "../../../fuzz/replay.rs"]
mod replay;

#[path = "../../../fuzz/targets/egm_robot.rs"]
mod egm_robot_target;
#[path = "../../../fuzz/targets/egm_sensor.rs"]
mod egm_sensor_target;
#[path = "../../../fuzz/targets/rapid_reply.rs"]
mod rapid_reply_target;
#[path = "../../../fuzz/targets/rapid_request.rs"]
mod rapid_request_target;

use activetouch_abb::egm::{decode_robot, pose_to_egm, proto};
use activetouch_abb::rapid::{encode_reply, RapidCommand, RapidReply, RapidRequest};
use activetouch_devices::Pose;
use prost::Message;

fn header(seqno: u32, tm: u32, mtype: proto::egm_header::MessageType) -> Option<proto::EgmHeader> {
    Some(proto::EgmHeader {
        seqno: Some(seqno),
        tm: Some(tm),
        mtype: Some(mtype as i32),
    })
}

fn robot_message(seqno: u32, x: f64) -> proto::EgmRobot {
    let pose = Pose::from_xyz_mm(x, 20.0, 300.0);
    proto::EgmRobot {
        header: header(
            seqno,
            4 * seqno,
            proto::egm_header::MessageType::MsgtypeData,
        ),
        feed_back: Some(proto::EgmFeedBack {
            joints: Some(proto::EgmJoints {
                joints: vec![0.0, 10.0, -20.0, 0.0, 45.0, 0.0],
            }),
            cartesian: Some(pose_to_egm(&pose)),
            external_joints: None,
            time: Some(proto::EgmClock { sec: 1, usec: 4000 }),
        }),
        planned: Some(proto::EgmPlanned {
            joints: None,
            cartesian: Some(pose_to_egm(&pose)),
            external_joints: None,
            time: None,
        }),
        motor_state: Some(proto::EgmMotorState {
            state: proto::egm_motor_state::MotorStateType::MotorsOn as i32,
        }),
        mci_state: Some(proto::EgmMciState {
            state: proto::egm_mci_state::MciStateType::MciRunning as i32,
        }),
        mci_convergence_met: Some(true),
        test_signals: None,
        rapid_exec_state: Some(proto::EgmRapidCtrlExecState {
            state: proto::egm_rapid_ctrl_exec_state::RapidCtrlExecStateType::RapidRunning as i32,
        }),
        utilization_rate: Some(12.5),
    }
}

fn robot_seeds() -> Vec<Vec<u8>> {
    let mut seeds: Vec<Vec<u8>> = (0..3)
        .map(|i| robot_message(i, 100.0 + f64::from(i)).encode_to_vec())
        .collect();
    // a stream of datagrams as the target splits them (at 0xFF)
    let mut stream = Vec::new();
    for i in 0..4 {
        stream.extend(robot_message(10 + i, 1.0).encode_to_vec());
        stream.push(0xFF);
    }
    seeds.push(stream);
    seeds.push(
        proto::EgmRobot {
            header: header(7, 0, proto::egm_header::MessageType::MsgtypeData),
            ..Default::default()
        }
        .encode_to_vec(),
    );
    seeds
}

fn sensor_seeds() -> Vec<Vec<u8>> {
    let pose = Pose::from_xyz_mm(400.0, -10.0, 250.0);
    let msg = proto::EgmSensor {
        header: header(3, 12, proto::egm_header::MessageType::MsgtypeCorrection),
        planned: Some(proto::EgmPlanned {
            joints: None,
            cartesian: Some(pose_to_egm(&pose)),
            external_joints: None,
            time: None,
        }),
        speed_ref: None,
    };
    vec![
        msg.encode_to_vec(),
        proto::EgmSensor {
            header: header(0, 0, proto::egm_header::MessageType::MsgtypeCorrection),
            ..Default::default()
        }
        .encode_to_vec(),
    ]
}

fn request_seeds() -> Vec<Vec<u8>> {
    let pose = [400.0, 0.0, 300.0, 0.0, 1.0, 0.0, 0.0];
    [
        RapidRequest::GetInfo,
        RapidRequest::MoveJoints {
            joints_deg: [0.0, 10.0, -20.0, 0.0, 45.0, 0.0],
        },
        RapidRequest::MoveLinear { pose },
        RapidRequest::MoveCircular {
            via: pose,
            end: [410.0, 5.0, 300.0, 0.0, 1.0, 0.0, 0.0],
        },
        RapidRequest::SetTool { tool: pose },
        RapidRequest::SetWorkObject { work_object: pose },
        RapidRequest::SetSpeed {
            linear_mm_s: 50.0,
            angular_deg_s: 10.0,
        },
        RapidRequest::SetZone {
            fine: true,
            pzone_tcp_mm: 0.3,
            pzone_ori_mm: 0.3,
            zone_ori_deg: 0.03,
        },
        RapidRequest::GetJoints,
        RapidRequest::GetPose,
        RapidRequest::Close,
        RapidRequest::Unknown { code: 99 },
    ]
    .iter()
    .map(RapidRequest::encode)
    .collect()
}

fn reply_seeds() -> Vec<Vec<u8>> {
    let pick = |c: RapidCommand| {
        RapidCommand::ALL
            .iter()
            .position(|&a| a == c)
            .expect("a command") as u8
    };
    let with = |c: RapidCommand, reply: RapidReply| {
        let mut bytes = vec![pick(c)];
        bytes.extend(encode_reply(&reply));
        bytes
    };
    vec![
        with(
            RapidCommand::GetInfo,
            RapidReply::Info("ABB IRB 120 RAPID server".into()),
        ),
        with(RapidCommand::MoveLinear, RapidReply::Ack),
        with(
            RapidCommand::GetJoints,
            RapidReply::Joints([0.0, 10.0, -20.0, 0.0, 45.0, 0.0]),
        ),
        with(
            RapidCommand::GetPose,
            RapidReply::Pose([400.0, 0.0, 300.0, 0.0, 1.0, 0.0, 0.0]),
        ),
        vec![pick(RapidCommand::MoveJoints), 0, 0],
    ]
}

#[test]
fn egm_robot_target_replays_its_corpus() {
    replay::replay("egm_robot", egm_robot_target::run, &robot_seeds());
}

#[test]
fn egm_sensor_target_replays_its_corpus() {
    replay::replay("egm_sensor", egm_sensor_target::run, &sensor_seeds());
}

#[test]
fn rapid_request_target_replays_its_corpus() {
    replay::replay("rapid_request", rapid_request_target::run, &request_seeds());
}

#[test]
fn rapid_reply_target_replays_its_corpus() {
    replay::replay("rapid_reply", rapid_reply_target::run, &reply_seeds());
}

/// An EgmRobot datagram with `n` joint values (a repeated field, the only way a datagram grows)
/// decodes in time linear in its size.
#[test]
fn egm_decoding_time_is_linear_in_the_input() {
    replay::assert_linear_time(
        "EgmRobot",
        |n| {
            let mut msg = robot_message(1, 1.0);
            msg.feed_back.as_mut().unwrap().joints = Some(proto::EgmJoints {
                joints: (0..n).map(|i| i as f64).collect(),
            });
            msg.encode_to_vec()
        },
        |b| {
            decode_robot(b).unwrap();
        },
    );
}
