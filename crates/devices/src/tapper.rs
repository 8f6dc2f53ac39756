use crate::{DeviceError, Pose, Robot, TactileSensor, TapContext};
use activetouch_perception::Tap;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The vertical motion of one tap, in the work-object frame (z up, the object's top at z = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TapMotion {
    /// Height the sensor travels at between taps (mm above the object's top).
    pub approach_height_mm: f64,
    /// Depth the sensor tip is pressed to (mm below the object's top; positive = into it).
    pub press_depth_mm: f64,
    /// Samples recorded per tap.
    pub n_samples: usize,
}

impl Default for TapMotion {
    fn default() -> Self {
        Self {
            approach_height_mm: 5.0,
            press_depth_mm: 3.0,
            n_samples: 25,
        }
    }
}

impl TapMotion {
    /// Checks the motion makes physical sense.
    pub fn validate(&self) -> Result<(), DeviceError> {
        let bad = |reason: &str| {
            Err(DeviceError::InvalidArgument {
                command: "tap".into(),
                reason: reason.into(),
            })
        };
        if !(self.approach_height_mm.is_finite() && self.approach_height_mm > 0.0) {
            return bad("approach_height_mm must be a positive number");
        }
        if !(self.press_depth_mm.is_finite() && self.press_depth_mm >= 0.0) {
            return bad("press_depth_mm must be a non-negative number");
        }
        if self.n_samples == 0 {
            return bad("n_samples must be at least 1");
        }
        Ok(())
    }
}

/// Robot + tactile sensor → "tap here": move above the point, descend, record, lift.
///
/// Used by the perceive–act loop and by data collection, for simulated and real devices alike.
pub struct Tapper<R, S> {
    pub robot: R,
    pub sensor: S,
    pub motion: TapMotion,
}

impl<R: Robot, S: TactileSensor> Tapper<R, S> {
    pub fn new(robot: R, sensor: S, motion: TapMotion) -> Result<Self, DeviceError> {
        motion.validate()?;
        Ok(Self {
            robot,
            sensor,
            motion,
        })
    }

    /// Taps at the planar position `(x, y)` mm, keeping the current orientation.
    pub fn tap_at(&mut self, x_mm: f64, y_mm: f64) -> Result<Tap, DeviceError> {
        if !(x_mm.is_finite() && y_mm.is_finite()) {
            return Err(DeviceError::InvalidArgument {
                command: "tap".into(),
                reason: format!("non-finite tap position ({x_mm}, {y_mm})"),
            });
        }
        let current = self.robot.pose()?;
        let above = Pose {
            position_mm: Vector3::new(x_mm, y_mm, self.motion.approach_height_mm),
            orientation: current.orientation,
        };
        let pressed = Pose {
            position_mm: Vector3::new(x_mm, y_mm, -self.motion.press_depth_mm),
            orientation: current.orientation,
        };
        if (current.position_mm.xy() - above.position_mm.xy()).norm() > 1e-9
            || current.position_mm.z < above.position_mm.z - 1e-9
        {
            // Lift first if needed, then travel above the point: never drag the pad sideways.
            let lifted = Pose {
                position_mm: Vector3::new(
                    current.position_mm.x,
                    current.position_mm.y,
                    current.position_mm.z.max(self.motion.approach_height_mm),
                ),
                orientation: current.orientation,
            };
            self.robot.move_linear(&lifted)?;
            self.robot.move_linear(&above)?;
        }
        self.robot.move_linear(&pressed)?;
        let at_bottom = self.robot.pose()?;
        let recorded = self.sensor.record_tap(&TapContext {
            pose: at_bottom,
            n_samples: self.motion.n_samples,
        });
        // Lift even when recording failed, so the pad is never left pressed.
        let lifted = self.robot.move_linear(&above);
        let tap = recorded?;
        lifted?;
        Ok(tap)
    }

    /// Current planar position of the sensor (x, y) in mm.
    pub fn position_xy(&mut self) -> Result<(f64, f64), DeviceError> {
        let pose = self.robot.pose()?;
        Ok((pose.position_mm.x, pose.position_mm.y))
    }
}
