use crate::{DeviceError, Pose, Robot, Speed};
use nalgebra::Vector3;

/// Expresses a robot's poses in a work object translated by `offset_mm` from the robot's own
/// frame, on this side of the wire — for interfaces whose frame is fixed on the controller
/// (EGM's correction frame is set by RAPID `EGMActPose`). A decorator like [`crate::SafeRobot`].
pub struct WorkObjectOffset<R> {
    inner: R,
    offset_mm: Vector3<f64>,
}

impl<R: Robot> WorkObjectOffset<R> {
    pub fn new(inner: R, offset_mm: Vector3<f64>) -> Self {
        Self { inner, offset_mm }
    }

    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Robot> Robot for WorkObjectOffset<R> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        Ok(self.inner.pose()?.translated(-self.offset_mm))
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.inner.move_linear(&target.translated(self.offset_mm))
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
        self.inner.set_work_object(work_object)
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        self.inner.stop()
    }
}
