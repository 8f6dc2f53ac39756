use crate::{DeviceError, Pose};
use activetouch_perception::Tap;

/// What the tapper knows when it asks a sensor to record: where the robot says the sensor is
/// while pressed. Real sensors ignore it; simulated sensors generate the tap from contact
/// geometry at this pose, so the same loop drives both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapContext {
    /// Pose of the sensor tip as reported by the robot at the bottom of the tap.
    pub pose: Pose,
    /// Number of samples the caller wants in the tap.
    pub n_samples: usize,
}

/// A tactile sensor that records one tap as `n_samples × n_dims` values.
pub trait TactileSensor {
    fn name(&self) -> &str;
    /// Data dimensions per sample (2 × pins for a TacTip, taxels for the iCub fingertip).
    fn n_dims(&self) -> usize;
    /// Called by the [`crate::Tapper`] just before it starts pressing, with the pose above the
    /// tap point. Streaming sensors (cameras, CAN) start buffering here so that the tap can
    /// contain the whole press-and-release; the default does nothing.
    fn begin_tap(&mut self, _context: &TapContext) -> Result<(), DeviceError> {
        Ok(())
    }
    /// Records one tap while the sensor is in contact (the [`crate::Tapper`] has pressed it).
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError>;
}

impl<S: TactileSensor + ?Sized> TactileSensor for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn n_dims(&self) -> usize {
        (**self).n_dims()
    }
    fn begin_tap(&mut self, context: &TapContext) -> Result<(), DeviceError> {
        (**self).begin_tap(context)
    }
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        (**self).record_tap(context)
    }
}
