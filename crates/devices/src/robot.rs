use crate::{DeviceError, Pose};

/// Linear and angular speed limits for subsequent moves.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Speed {
    pub linear_mm_s: f64,
    pub angular_deg_s: f64,
}

/// A robot arm that moves the tactile sensor. All calls block until the controller has
/// acknowledged (and, for fine-point moves, finished) the command, or fail with a timeout.
///
/// Poses are of the tool centre point in the current work object. Implementations: the simulated
/// world (`activetouch-sim`), the RAPID and EGM clients (`activetouch-abb`), and decorators such as
/// the safety envelope ([`crate::Tapper`] uses any of them).
pub trait Robot {
    /// A short human-readable name used in error messages and logs.
    fn name(&self) -> &str;
    /// Current pose of the tool centre point.
    fn pose(&mut self) -> Result<Pose, DeviceError>;
    /// Moves the tool centre point on a straight line to `target`.
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError>;
    /// Moves to the given six joint angles (degrees).
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError>;
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError>;
    /// Sets the tool frame relative to the flange.
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError>;
    /// Sets the work object (user frame) that poses are expressed in.
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError>;
    /// Stops any motion as soon as possible.
    fn stop(&mut self) -> Result<(), DeviceError>;
}

impl<R: Robot + ?Sized> Robot for Box<R> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        (**self).pose()
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        (**self).move_linear(target)
    }
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        (**self).move_joints(joints_deg)
    }
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        (**self).set_speed(speed)
    }
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        (**self).set_tcp(tool)
    }
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        (**self).set_work_object(work_object)
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        (**self).stop()
    }
}
