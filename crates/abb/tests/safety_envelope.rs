//! Property test of the safety decorator (`activetouch_devices::SafeRobot`): whatever sequence
//! of commands is issued, in refuse or clamp mode, no target that reaches the wrapped robot is
//! outside the envelope or further than the maximum step from where the robot was, and no speed
//! above the maximum is set. (It lives here because this crate has proptest as a dev-dependency.)

use activetouch_devices::{
    Pose, RecordingRobot, Robot, RobotCommand, SafeRobot, SafetyEnvelope, Speed, ViolationPolicy,
};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Cmd {
    Move {
        x: f64,
        y: f64,
        z: f64,
        yaw_deg: f64,
    },
    Relative {
        dx: f64,
        dy: f64,
        dz: f64,
    },
    Speed {
        linear: f64,
        angular: f64,
    },
    Joints,
    Tool,
    WorkObject,
    Stop,
}

fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -1000.0..1000.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
    ]
}

fn cmd() -> impl Strategy<Value = Cmd> {
    prop_oneof![
        4 => (coordinate(), coordinate(), coordinate(), -180.0..180.0f64)
            .prop_map(|(x, y, z, yaw_deg)| Cmd::Move { x, y, z, yaw_deg }),
        4 => (-30.0..30.0f64, -30.0..30.0f64, -30.0..30.0f64)
            .prop_map(|(dx, dy, dz)| Cmd::Relative { dx, dy, dz }),
        2 => (-50.0..500.0f64, -10.0..200.0f64)
            .prop_map(|(linear, angular)| Cmd::Speed { linear, angular }),
        1 => Just(Cmd::Joints),
        1 => Just(Cmd::Tool),
        1 => Just(Cmd::WorkObject),
        1 => Just(Cmd::Stop),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn no_command_sequence_leaves_the_envelope(
        clamp in any::<bool>(),
        start in (350.0..450.0f64, -50.0..50.0f64, 80.0..150.0f64),
        commands in prop::collection::vec(cmd(), 1..60),
    ) {
        let envelope = SafetyEnvelope {
            policy: if clamp { ViolationPolicy::Clamp } else { ViolationPolicy::Refuse },
            z_floor_mm: 60.0,
            ..SafetyEnvelope::with_box([300.0, -100.0, 50.0], [500.0, 100.0, 200.0])
        };
        let recorder = RecordingRobot::at(Pose::from_xyz_mm(start.0, start.1, start.2));
        let mut robot = SafeRobot::new(recorder, envelope);
        for c in &commands {
            // Errors are allowed (that is what refusing means); what got through is checked below.
            let _ = match c {
                Cmd::Move { x, y, z, yaw_deg } => robot.move_linear(&Pose {
                    position_mm: Vector3::new(*x, *y, *z),
                    orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians()),
                }),
                Cmd::Relative { dx, dy, dz } => {
                    let here = robot.pose().unwrap();
                    robot.move_linear(&here.translated(Vector3::new(*dx, *dy, *dz)))
                }
                Cmd::Speed { linear, angular } => robot.set_speed(Speed {
                    linear_mm_s: *linear,
                    angular_deg_s: *angular,
                }),
                Cmd::Joints => robot.move_joints(&[0.0; 6]),
                Cmd::Tool => robot.set_tcp(&Pose::identity()),
                Cmd::WorkObject => robot.set_work_object(&Pose::identity()),
                Cmd::Stop => robot.stop(),
            };
        }
        for command in robot.inner().log() {
            match command {
                RobotCommand::MoveLinear { from, to } => {
                    prop_assert!(to.is_finite());
                    prop_assert!(envelope.contains(&to.position_mm), "target {:?} outside", to.position_mm);
                    prop_assert!(to.position_mm.z >= 60.0 - 1e-9);
                    let step = (to.position_mm - from.position_mm).norm();
                    prop_assert!(step <= envelope.max_step_mm + 1e-9, "step {step}");
                    let rot = from.orientation.angle_to(&to.orientation).to_degrees();
                    prop_assert!(rot <= envelope.max_rotation_deg + 1e-6, "rotation {rot}");
                }
                RobotCommand::SetSpeed(s) => {
                    prop_assert!(s.linear_mm_s > 0.0 && s.linear_mm_s <= envelope.max_linear_speed_mm_s);
                    prop_assert!(s.angular_deg_s > 0.0 && s.angular_deg_s <= envelope.max_angular_speed_deg_s);
                }
                RobotCommand::Stop => {}
                other => prop_assert!(false, "{other:?} got through the envelope"),
            }
        }
    }
}
