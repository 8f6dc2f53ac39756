use crate::{DeviceError, Pose, Robot, Speed};

/// Expresses a robot's poses in a work object applied on this side of the wire, for interfaces
/// whose frame is fixed on the controller (EGM's correction frame is set by RAPID
/// `EGMActPose`). As RAPID's `wobjdata` does, a pose `p` in the work object is the pose
/// `work_object ∘ p` in the robot's frame. `set_work_object` sets the work object here instead
/// of sending it; every other call passes through. A decorator like [`crate::SafeRobot`].
pub struct LocalWorkObject<R> {
    inner: R,
    work_object: Pose,
    name: String,
}

impl<R: Robot> LocalWorkObject<R> {
    /// Starts with the identity work object (poses as the robot reports them).
    pub fn new(inner: R) -> Self {
        let name = format!("{} (work object on this side)", inner.name());
        Self {
            inner,
            work_object: Pose::identity(),
            name,
        }
    }

    pub fn work_object(&self) -> &Pose {
        &self.work_object
    }

    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Robot> Robot for LocalWorkObject<R> {
    fn name(&self) -> &str {
        &self.name
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        Ok(self.work_object.inverse().compose(&self.inner.pose()?))
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.inner.move_linear(&self.work_object.compose(target))
    }
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        self.inner.move_joints(joints_deg)
    }
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        self.inner.set_speed(speed)
    }
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        self.inner.set_tcp(tool)
    }
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        if !work_object.is_finite() {
            return Err(DeviceError::InvalidArgument {
                command: "set_work_object".into(),
                reason: format!("the work object must be finite, got {work_object:?}"),
            });
        }
        self.work_object = *work_object;
        Ok(())
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        self.inner.stop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RecordingRobot, RobotCommand};
    use nalgebra::{UnitQuaternion, Vector3};

    fn close(a: &Pose, b: &Pose) -> bool {
        (a.position_mm - b.position_mm).norm() < 1e-9
            && a.orientation.angle_to(&b.orientation) < 1e-9
    }

    #[test]
    fn moves_and_poses_are_in_the_work_object() {
        // The setups' work object: 400, 0, 60 mm, turned 180° about y (tool pointing down).
        let work_object = Pose::from_wire([400.0, 0.0, 60.0, 0.0, 0.0, 1.0, 0.0]).unwrap();
        let mut robot = LocalWorkObject::new(RecordingRobot::at(Pose::identity()));
        robot.set_work_object(&work_object).unwrap();
        let target = Pose {
            position_mm: Vector3::new(10.0, -5.0, 2.0),
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        };
        robot.move_linear(&target).unwrap();
        let inner = robot.into_inner();
        let sent = inner
            .log()
            .iter()
            .rev()
            .find_map(|c| match c {
                RobotCommand::MoveLinear { to, .. } => Some(*to),
                _ => None,
            })
            .unwrap();
        assert!(
            !inner
                .log()
                .iter()
                .any(|c| matches!(c, RobotCommand::SetWorkObject(_))),
            "the work object is applied here, not sent"
        );
        // 180° about y keeps y and negates x and z
        assert!(
            (sent.position_mm - Vector3::new(390.0, -5.0, 58.0)).norm() < 1e-9,
            "{sent:?}"
        );
        assert!(close(&sent, &work_object.compose(&target)));

        let mut robot = LocalWorkObject::new(RecordingRobot::at(sent));
        robot.set_work_object(&work_object).unwrap();
        assert!(close(&robot.pose().unwrap(), &target));
        assert_eq!(robot.work_object(), &work_object);
    }

    #[test]
    fn a_non_finite_work_object_is_refused() {
        let mut robot = LocalWorkObject::new(RecordingRobot::at(Pose::identity()));
        let mut bad = Pose::identity();
        bad.position_mm.x = f64::NAN;
        assert!(robot.set_work_object(&bad).is_err());
        assert_eq!(robot.work_object(), &Pose::identity());
    }
}
