//! [`RecordingRobot`]: a robot that goes wherever it is told at once and keeps a log of every
//! command, for testing controllers and wrappers (such as [`crate::SafeRobot`]) and for dry
//! runs, without hardware or a simulated world.

use crate::{DeviceError, Pose, Robot, Speed};

/// One command a [`RecordingRobot`] received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobotCommand {
    /// A linear move, with the pose the robot was at when it was sent.
    MoveLinear {
        from: Pose,
        to: Pose,
    },
    MoveJoints([f64; 6]),
    SetSpeed(Speed),
    SetTcp(Pose),
    SetWorkObject(Pose),
    Stop,
}

/// A robot without dynamics or kinematics: a linear move puts it at its target at once (a
/// joint move, having no kinematics to follow, leaves the pose as it is), and every command is
/// appended to [`RecordingRobot::log`]. Nothing fails.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingRobot {
    pose: Pose,
    log: Vec<RobotCommand>,
}

impl RecordingRobot {
    /// A robot at `pose` with an empty log.
    pub fn at(pose: Pose) -> Self {
        Self {
            pose,
            log: Vec::new(),
        }
    }

    /// Where it is now (as [`Robot::pose`] reports, without needing `&mut`).
    pub fn current_pose(&self) -> Pose {
        self.pose
    }

    /// Every command received, oldest first.
    pub fn log(&self) -> &[RobotCommand] {
        &self.log
    }

    /// The targets of the linear moves, oldest first.
    pub fn targets(&self) -> impl Iterator<Item = Pose> + '_ {
        self.log.iter().filter_map(|c| match c {
            RobotCommand::MoveLinear { to, .. } => Some(*to),
            _ => None,
        })
    }

    /// The last speed set, if any.
    pub fn last_speed(&self) -> Option<Speed> {
        self.log.iter().rev().find_map(|c| match c {
            RobotCommand::SetSpeed(s) => Some(*s),
            _ => None,
        })
    }
}

impl Robot for RecordingRobot {
    fn name(&self) -> &str {
        "recording"
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        Ok(self.pose)
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::MoveLinear {
            from: self.pose,
            to: *target,
        });
        self.pose = *target;
        Ok(())
    }
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::MoveJoints(*joints_deg));
        Ok(())
    }
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::SetSpeed(speed));
        Ok(())
    }
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::SetTcp(*tool));
        Ok(())
    }
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::SetWorkObject(*work_object));
        Ok(())
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        self.log.push(RobotCommand::Stop);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goes_where_it_is_told_and_logs_every_command_in_order() {
        let start = Pose::from_xyz_mm(1.0, 2.0, 3.0);
        let target = Pose::from_xyz_mm(4.0, 5.0, 6.0);
        let speed = Speed {
            linear_mm_s: 10.0,
            angular_deg_s: 5.0,
        };
        let mut r = RecordingRobot::at(start);
        r.set_speed(speed).unwrap();
        r.move_linear(&target).unwrap();
        r.move_joints(&[1.0; 6]).unwrap();
        r.set_tcp(&start).unwrap();
        r.set_work_object(&target).unwrap();
        r.stop().unwrap();
        assert_eq!(r.pose().unwrap(), target);
        assert_eq!(r.current_pose(), target);
        assert_eq!(r.targets().collect::<Vec<_>>(), [target]);
        assert_eq!(r.last_speed(), Some(speed));
        assert_eq!(
            r.log(),
            [
                RobotCommand::SetSpeed(speed),
                RobotCommand::MoveLinear {
                    from: start,
                    to: target
                },
                RobotCommand::MoveJoints([1.0; 6]),
                RobotCommand::SetTcp(start),
                RobotCommand::SetWorkObject(target),
                RobotCommand::Stop,
            ]
        );
    }
}
