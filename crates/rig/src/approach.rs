//! The safe approach that starts every robot command sequence, and envelope refusals in the
//! user's words.

use crate::robots::FrameSupport;
use crate::RigError;
use activetouch_devices::{
    DeviceError, LocalWorkObject, Pose, Robot, SafeRobot, SafetyEnvelope, TapMotion,
    ViolationPolicy,
};
use nalgebra::{UnitQuaternion, Vector3};

/// Where a task on a real robot runs ([`place_for_task`]).
pub struct TaskPlacement {
    /// The work object `x, y, z` (mm, robot base frame).
    pub work_object_mm: [f64; 3],
    /// The point (work object frame) the approach ends above, at the approach height.
    pub start_xy_mm: [f64; 2],
    /// The task's xy range, grown by `margin_mm` into the envelope's box.
    pub xy_lo_mm: [f64; 2],
    pub xy_hi_mm: [f64; 2],
    pub margin_mm: f64,
    pub max_step_mm: f64,
    pub motion: TapMotion,
    /// What the start is, for the error ("the start point", "the start of the trajectory").
    pub start_name: &'static str,
}

/// A real robot made ready for a task: the work object set (on this side where the
/// controller's frame is fixed), the robot brought above the start in small steps with the
/// tool pointing down, then wrapped in the task's envelope (the xy range grown by the margin,
/// from below the press depth to above the approach height), refusing what leaves it.
pub fn place_for_task(
    robot: Box<dyn Robot + Send>,
    frame: FrameSupport,
    place: &TaskPlacement,
) -> Result<Box<dyn Robot + Send>, RigError> {
    let mut robot: Box<dyn Robot + Send> = match frame {
        FrameSupport::Fixed => Box::new(LocalWorkObject::new(robot)),
        FrameSupport::Controller => robot,
    };
    let [wx, wy, wz] = place.work_object_mm;
    robot
        .set_work_object(&Pose::from_xyz_mm(wx, wy, wz))
        .map_err(|e| RigError::Device(format!("setting the work object: {e}")))?;
    let motion = place.motion;
    // Tool pointing down (180° about x keeps the tool x axis, hence the sensor yaw, at 0).
    let [sx, sy] = place.start_xy_mm;
    let above_start = Pose {
        position_mm: Vector3::new(sx, sy, motion.approach_height_mm),
        orientation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    };
    approach(
        robot.as_mut(),
        &above_start,
        crate::follow::APPROACH_STEP_MM,
        crate::follow::APPROACH_ROTATION_DEG,
    )
    .map_err(|e| {
        RigError::Device(format!(
            "approaching {} from the robot's current pose: {e}",
            place.start_name
        ))
    })?;
    let (lo, hi, m) = (place.xy_lo_mm, place.xy_hi_mm, place.margin_mm);
    let mut envelope = SafetyEnvelope::with_box(
        [lo[0] - m, lo[1] - m, -motion.press_depth_mm - 1.0],
        [hi[0] + m, hi[1] + m, motion.approach_height_mm + 50.0],
    );
    envelope.max_step_mm = place.max_step_mm;
    envelope.policy = ViolationPolicy::Refuse;
    Ok(Box::new(SafeRobot::try_new(robot, envelope)?))
}

/// Brings a robot from wherever it is to `target`: first straight up to the target's height if
/// it is lower, then along a straight line in steps of at most `max_step_mm` and
/// `max_rotation_deg`, so that no single command is a long blind move. Runs before the safety
/// envelope of the task takes over (the robot may start outside it).
pub fn approach(
    robot: &mut dyn Robot,
    target: &Pose,
    max_step_mm: f64,
    max_rotation_deg: f64,
) -> Result<(), DeviceError> {
    let mut current = robot.pose()?;
    if current.position_mm.z < target.position_mm.z {
        let mut up = current;
        up.position_mm.z = target.position_mm.z;
        robot.move_linear(&up)?;
        current = up;
    }
    let distance = (target.position_mm - current.position_mm).norm();
    let rotation = current
        .orientation
        .angle_to(&target.orientation)
        .to_degrees();
    let steps = ((distance / max_step_mm)
        .max(rotation / max_rotation_deg)
        .ceil() as usize)
        .max(1);
    for k in 1..=steps {
        let t = k as f64 / steps as f64;
        let orientation = current
            .orientation
            .try_slerp(&target.orientation, t, 1e-9)
            .unwrap_or(target.orientation);
        robot.move_linear(&Pose {
            position_mm: current.position_mm + (target.position_mm - current.position_mm) * t,
            orientation,
        })?;
    }
    Ok(())
}

/// Where the envelope limit a refusal names is set, to follow the refusal (which names the limit) (`how`: e.g. "--max-step-mm
/// or `max_step_mm` in the setup's [follow]").
pub fn explain_refusal(error: &DeviceError, box_how: &str, step_how: &str) -> Option<String> {
    let DeviceError::Refused { reason, .. } = error else {
        return None;
    };
    let how = if reason.contains("exceeds the maximum of") && reason.contains("mm per command") {
        step_how
    } else if reason.contains("outside the workspace box")
        || reason.contains("outside the envelope")
    {
        box_how
    } else {
        return None;
    };
    Some(format!(
        "the safety envelope refused that move; to change the limit: {how}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use activetouch_devices::{RecordingRobot, RobotCommand};
    use nalgebra::Vector3;

    #[test]
    fn the_approach_lifts_first_then_travels_in_bounded_steps() {
        let start = Pose::from_xyz_mm(175.0, 0.0, -20.0);
        let mut robot = RecordingRobot::at(start);
        let target = Pose::from_xyz_mm(0.0, 0.0, 5.0);
        approach(&mut robot, &target, 10.0, 10.0).unwrap();
        let moves: Vec<Pose> = robot
            .log()
            .iter()
            .filter_map(|c| match c {
                RobotCommand::MoveLinear { to, .. } => Some(*to),
                _ => None,
            })
            .collect();
        assert_eq!(moves[0].position_mm, Vector3::new(175.0, 0.0, 5.0));
        let mut previous = moves[0].position_mm;
        for m in &moves[1..] {
            assert!((m.position_mm - previous).norm() <= 10.0 + 1e-9);
            assert!(
                (m.position_mm.z - 5.0).abs() < 1e-9,
                "travels at the safe height"
            );
            previous = m.position_mm;
        }
        assert_eq!(robot.current_pose().position_mm, target.position_mm);
    }
}
