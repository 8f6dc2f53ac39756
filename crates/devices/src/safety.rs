//! The safety layer: [`SafeRobot`] wraps any [`Robot`] and keeps every command it forwards
//! inside a [`SafetyEnvelope`] — a workspace box, a floor in z, a maximum step per command and
//! maximum speeds — refusing or clamping what would leave it.
//!
//! A decorator rather than checks inside each driver (as openrr's `arci` limiters do), so the
//! simulated world, the RAPID client and the EGM client are guarded the same way. The envelope
//! is expressed in the work object the wrapped robot's poses are in; frame changes are refused
//! by default because they would silently move the envelope.

use crate::{DeviceError, Pose, Robot, Speed};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// What to do with a command that would leave the envelope.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViolationPolicy {
    /// Return [`DeviceError::Refused`] and send nothing.
    #[default]
    Refuse,
    /// Send the nearest allowed command instead: the target clamped into the box and above the
    /// floor, the step shortened to the maximum, the speed lowered to the maximum.
    Clamp,
}

/// Limits every command must respect. Distances in mm, in the robot's work object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyEnvelope {
    /// Lower corner of the workspace box (mm).
    pub min_mm: [f64; 3],
    /// Upper corner of the workspace box (mm).
    pub max_mm: [f64; 3],
    /// No target below this z (mm); may be tighter than the box.
    pub z_floor_mm: f64,
    /// Largest translation of one `move_linear` from the robot's current position (mm).
    pub max_step_mm: f64,
    /// Largest rotation of one `move_linear` (degrees).
    pub max_rotation_deg: f64,
    pub max_linear_speed_mm_s: f64,
    pub max_angular_speed_deg_s: f64,
    pub policy: ViolationPolicy,
    /// Joint moves cannot be checked against a Cartesian box without the arm's kinematics:
    /// refused unless this is set.
    pub allow_joint_moves: bool,
    /// `set_tcp` / `set_work_object` change what the envelope's coordinates mean: refused unless
    /// this is set.
    pub allow_frame_changes: bool,
}

impl Default for SafetyEnvelope {
    /// The RAPID server's world-zone box shrunk by 10 mm on every side, 10 mm steps, 100 mm/s,
    /// 45 deg/s, refuse on violation.
    fn default() -> Self {
        Self {
            min_mm: [-590.0, -490.0, 40.0],
            max_mm: [590.0, 490.0, 490.0],
            z_floor_mm: 40.0,
            max_step_mm: 10.0,
            max_rotation_deg: 15.0,
            max_linear_speed_mm_s: 100.0,
            max_angular_speed_deg_s: 45.0,
            policy: ViolationPolicy::Refuse,
            allow_joint_moves: false,
            allow_frame_changes: false,
        }
    }
}

impl SafetyEnvelope {
    /// An envelope with the given box (z floor at the box's bottom) and default limits otherwise.
    pub fn with_box(min_mm: [f64; 3], max_mm: [f64; 3]) -> Self {
        Self {
            min_mm,
            max_mm,
            z_floor_mm: min_mm[2],
            ..Self::default()
        }
    }

    /// Checks the envelope itself makes sense.
    pub fn validate(&self) -> Result<(), DeviceError> {
        let bad = |reason: String| {
            Err(DeviceError::InvalidArgument {
                command: "safety envelope".into(),
                reason,
            })
        };
        for k in 0..3 {
            if !(self.min_mm[k].is_finite() && self.max_mm[k].is_finite()) {
                return bad("box corners must be finite".into());
            }
            if self.min_mm[k] > self.max_mm[k] {
                return bad(format!(
                    "box min_mm[{k}] = {} is above max_mm[{k}] = {}",
                    self.min_mm[k], self.max_mm[k]
                ));
            }
        }
        if !self.z_floor_mm.is_finite() || self.z_floor_mm > self.max_mm[2] {
            return bad(format!(
                "z_floor_mm = {} must be finite and not above the box top {}",
                self.z_floor_mm, self.max_mm[2]
            ));
        }
        for (name, v) in [
            ("max_step_mm", self.max_step_mm),
            ("max_rotation_deg", self.max_rotation_deg),
            ("max_linear_speed_mm_s", self.max_linear_speed_mm_s),
            ("max_angular_speed_deg_s", self.max_angular_speed_deg_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be a positive number, got {v}"));
            }
        }
        Ok(())
    }

    /// Lower corner with the floor applied.
    fn lower(&self) -> Vector3<f64> {
        Vector3::new(
            self.min_mm[0],
            self.min_mm[1],
            self.min_mm[2].max(self.z_floor_mm),
        )
    }

    fn upper(&self) -> Vector3<f64> {
        Vector3::new(self.max_mm[0], self.max_mm[1], self.max_mm[2])
    }

    /// Whether a position is inside the box and above the floor (tolerance 1e-9 mm).
    pub fn contains(&self, position_mm: &Vector3<f64>) -> bool {
        let (lo, hi) = (self.lower(), self.upper());
        (0..3).all(|k| position_mm[k] >= lo[k] - 1e-9 && position_mm[k] <= hi[k] + 1e-9)
    }

    fn clamp_into(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (lo, hi) = (self.lower(), self.upper());
        Vector3::new(
            p.x.clamp(lo.x, hi.x),
            p.y.clamp(lo.y, hi.y),
            p.z.clamp(lo.z, hi.z),
        )
    }

    /// The target that may be sent for a move from `current` to `target`, or why none may.
    pub fn admit_move(&self, current: &Pose, target: &Pose) -> Result<Pose, DeviceError> {
        let refuse = |reason: String| DeviceError::Refused {
            command: "move_linear".into(),
            reason,
        };
        if !target.is_finite() {
            return Err(DeviceError::InvalidArgument {
                command: "move_linear".into(),
                reason: "target pose has a non-finite value".into(),
            });
        }
        if !current.is_finite() {
            return Err(refuse("the robot reports a non-finite pose".into()));
        }
        let clamp = self.policy == ViolationPolicy::Clamp;
        let mut goal = target.position_mm;
        if !self.contains(&goal) {
            if !clamp {
                return Err(refuse(format!(
                    "target ({:.1}, {:.1}, {:.1}) mm is outside the workspace box \
                     {:?}..{:?} mm / below the floor z = {} mm",
                    goal.x, goal.y, goal.z, self.min_mm, self.max_mm, self.z_floor_mm
                )));
            }
            goal = self.clamp_into(&goal);
        }
        let delta = goal - current.position_mm;
        let step = delta.norm();
        if step > self.max_step_mm {
            if !clamp {
                return Err(refuse(format!(
                    "step of {step:.2} mm exceeds the maximum of {} mm per command",
                    self.max_step_mm
                )));
            }
            goal = current.position_mm + delta * (self.max_step_mm / step);
        }
        let max_rot = self.max_rotation_deg.to_radians();
        let angle = current.orientation.angle_to(&target.orientation);
        let orientation = if angle > max_rot {
            if !clamp {
                return Err(refuse(format!(
                    "rotation of {:.2} deg exceeds the maximum of {} deg per command",
                    angle.to_degrees(),
                    self.max_rotation_deg
                )));
            }
            current
                .orientation
                .try_slerp(&target.orientation, max_rot / angle, 1e-9)
                .ok_or_else(|| refuse("rotation by 180 deg has no unique clamped path".into()))?
        } else {
            target.orientation
        };
        // A shortened step from a position outside the box could still end outside it.
        if !self.contains(&goal) {
            return Err(refuse(format!(
                "the robot is outside the envelope at ({:.1}, {:.1}, {:.1}) mm and the \
                 allowed step does not reach it; move it inside without the safety layer first",
                current.position_mm.x, current.position_mm.y, current.position_mm.z
            )));
        }
        Ok(Pose {
            position_mm: goal,
            orientation,
        })
    }

    /// The speed that may be set, or why none may.
    pub fn admit_speed(&self, speed: Speed) -> Result<Speed, DeviceError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(speed.linear_mm_s) || !ok(speed.angular_deg_s) {
            return Err(DeviceError::InvalidArgument {
                command: "set_speed".into(),
                reason: format!("speeds must be positive numbers, got {speed:?}"),
            });
        }
        let too_fast = speed.linear_mm_s > self.max_linear_speed_mm_s
            || speed.angular_deg_s > self.max_angular_speed_deg_s;
        if too_fast && self.policy == ViolationPolicy::Refuse {
            return Err(DeviceError::Refused {
                command: "set_speed".into(),
                reason: format!(
                    "{} mm/s, {} deg/s exceeds the maximum {} mm/s, {} deg/s",
                    speed.linear_mm_s,
                    speed.angular_deg_s,
                    self.max_linear_speed_mm_s,
                    self.max_angular_speed_deg_s
                ),
            });
        }
        Ok(Speed {
            linear_mm_s: speed.linear_mm_s.min(self.max_linear_speed_mm_s),
            angular_deg_s: speed.angular_deg_s.min(self.max_angular_speed_deg_s),
        })
    }
}

/// A [`Robot`] decorator that keeps every forwarded command inside a [`SafetyEnvelope`].
///
/// Each `move_linear` is checked against the robot's *measured* pose (one `pose()` call on the
/// inner robot), so the step limit holds even if something else moved the robot.
pub struct SafeRobot<R> {
    inner: R,
    envelope: SafetyEnvelope,
    name: String,
}

impl<R: Robot> SafeRobot<R> {
    /// Wraps `inner`. An invalid envelope is replaced by refusing every move; call
    /// [`SafeRobot::try_new`] to get the error instead.
    pub fn new(inner: R, envelope: SafetyEnvelope) -> Self {
        let name = format!("safe({})", inner.name());
        Self {
            inner,
            envelope,
            name,
        }
    }

    /// Wraps `inner` after checking the envelope.
    pub fn try_new(inner: R, envelope: SafetyEnvelope) -> Result<Self, DeviceError> {
        envelope.validate()?;
        Ok(Self::new(inner, envelope))
    }

    pub fn envelope(&self) -> &SafetyEnvelope {
        &self.envelope
    }

    pub fn inner(&self) -> &R {
        &self.inner
    }

    /// The wrapped robot, bypassing the envelope (for driver-specific calls such as reconnect).
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    pub fn into_inner(self) -> R {
        self.inner
    }

    fn check_envelope(&self, command: &str) -> Result<(), DeviceError> {
        self.envelope.validate().map_err(|e| DeviceError::Refused {
            command: command.into(),
            reason: format!("the safety envelope is invalid: {e}"),
        })
    }
}

impl<R: Robot> Robot for SafeRobot<R> {
    fn name(&self) -> &str {
        &self.name
    }

    fn pose(&mut self) -> Result<Pose, DeviceError> {
        self.inner.pose()
    }

    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.check_envelope("move_linear")?;
        let current = self.inner.pose()?;
        let admitted = self.envelope.admit_move(&current, target)?;
        self.inner.move_linear(&admitted)
    }

    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        if !self.envelope.allow_joint_moves {
            return Err(DeviceError::Refused {
                command: "move_joints".into(),
                reason: "joint moves cannot be checked against the workspace box; set \
                         allow_joint_moves in the safety envelope to permit them"
                    .into(),
            });
        }
        if joints_deg.iter().any(|j| !j.is_finite()) {
            return Err(DeviceError::InvalidArgument {
                command: "move_joints".into(),
                reason: "joint angle is not finite".into(),
            });
        }
        self.inner.move_joints(joints_deg)
    }

    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        self.check_envelope("set_speed")?;
        let admitted = self.envelope.admit_speed(speed)?;
        self.inner.set_speed(admitted)
    }

    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        if !self.envelope.allow_frame_changes {
            return Err(DeviceError::Refused {
                command: "set_tcp".into(),
                reason: "changing the tool moves the envelope with it; set the tool before \
                         wrapping the robot, or set allow_frame_changes"
                    .into(),
            });
        }
        self.inner.set_tcp(tool)
    }

    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        if !self.envelope.allow_frame_changes {
            return Err(DeviceError::Refused {
                command: "set_work_object".into(),
                reason: "changing the work object moves the envelope with it; set it before \
                         wrapping the robot, or set allow_frame_changes"
                    .into(),
            });
        }
        self.inner.set_work_object(work_object)
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.inner.stop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RecordingRobot;

    fn robot_at(x: f64, y: f64, z: f64) -> RecordingRobot {
        RecordingRobot::at(Pose::from_xyz_mm(x, y, z))
    }

    #[test]
    fn refuses_big_steps_and_targets_outside() {
        let mut r = SafeRobot::new(robot_at(400.0, 0.0, 100.0), SafetyEnvelope::default());
        assert!(r.move_linear(&Pose::from_xyz_mm(405.0, 0.0, 100.0)).is_ok());
        let err = r
            .move_linear(&Pose::from_xyz_mm(430.0, 0.0, 100.0))
            .unwrap_err();
        assert!(matches!(err, DeviceError::Refused { .. }), "{err}");
        let err = r
            .move_linear(&Pose::from_xyz_mm(405.0, 0.0, 35.0))
            .unwrap_err();
        assert!(err.to_string().contains("floor"), "{err}");
        assert_eq!(r.inner().targets().count(), 1);
    }

    #[test]
    fn clamps_when_configured() {
        let envelope = SafetyEnvelope {
            policy: ViolationPolicy::Clamp,
            ..SafetyEnvelope::with_box([300.0, -100.0, 50.0], [500.0, 100.0, 200.0])
        };
        let mut r = SafeRobot::new(robot_at(400.0, 0.0, 55.0), envelope);
        r.move_linear(&Pose::from_xyz_mm(400.0, 0.0, -100.0))
            .unwrap();
        assert_eq!(
            r.inner().current_pose().position_mm,
            Vector3::new(400.0, 0.0, 50.0)
        );
        r.move_linear(&Pose::from_xyz_mm(1000.0, 0.0, 50.0))
            .unwrap();
        assert!((r.inner().current_pose().position_mm.x - 410.0).abs() < 1e-9);
        r.set_speed(Speed {
            linear_mm_s: 500.0,
            angular_deg_s: 10.0,
        })
        .unwrap();
        assert_eq!(r.inner().last_speed().unwrap().linear_mm_s, 100.0);
    }

    #[test]
    fn refuses_joint_moves_frame_changes_and_fast_speeds_by_default() {
        let mut r = SafeRobot::new(robot_at(400.0, 0.0, 100.0), SafetyEnvelope::default());
        assert!(r.move_joints(&[0.0; 6]).is_err());
        assert!(r.set_tcp(&Pose::identity()).is_err());
        assert!(r.set_work_object(&Pose::identity()).is_err());
        assert!(r
            .set_speed(Speed {
                linear_mm_s: 1000.0,
                angular_deg_s: 10.0
            })
            .is_err());
        assert!(r
            .set_speed(Speed {
                linear_mm_s: f64::NAN,
                angular_deg_s: 10.0
            })
            .is_err());
    }

    #[test]
    fn a_robot_outside_the_box_cannot_be_moved_out_further() {
        let envelope = SafetyEnvelope {
            policy: ViolationPolicy::Clamp,
            ..SafetyEnvelope::with_box([300.0, -100.0, 50.0], [500.0, 100.0, 200.0])
        };
        let mut r = SafeRobot::new(robot_at(600.0, 0.0, 100.0), envelope);
        assert!(r
            .move_linear(&Pose::from_xyz_mm(600.0, 0.0, 100.0))
            .is_err());
        assert!(r.inner().targets().next().is_none());
    }

    #[test]
    fn invalid_envelope_refuses_everything() {
        let envelope = SafetyEnvelope {
            max_step_mm: -1.0,
            ..SafetyEnvelope::default()
        };
        assert!(SafeRobot::try_new(robot_at(400.0, 0.0, 100.0), envelope).is_err());
        let mut r = SafeRobot::new(robot_at(400.0, 0.0, 100.0), envelope);
        assert!(r
            .move_linear(&Pose::from_xyz_mm(401.0, 0.0, 100.0))
            .is_err());
    }
}
