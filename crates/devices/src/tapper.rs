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
        let orientation = self.robot.pose()?.orientation;
        self.tap_at_pose(&Pose {
            position_mm: Vector3::new(x_mm, y_mm, 0.0),
            orientation,
        })
    }

    /// Taps at the planar position of `target` with its orientation (its z is ignored: the tap
    /// motion sets the heights). The sensor is lifted before any sideways travel, so the pad is
    /// never dragged over the object.
    pub fn tap_at_pose(&mut self, target: &Pose) -> Result<Tap, DeviceError> {
        if !target.is_finite() {
            return Err(DeviceError::InvalidArgument {
                command: "tap".into(),
                reason: format!("non-finite tap pose {:?}", target.to_wire()),
            });
        }
        let (x_mm, y_mm) = (target.position_mm.x, target.position_mm.y);
        let current = self.robot.pose()?;
        let above = Pose {
            position_mm: Vector3::new(x_mm, y_mm, self.motion.approach_height_mm),
            orientation: target.orientation,
        };
        let pressed = Pose {
            position_mm: Vector3::new(x_mm, y_mm, -self.motion.press_depth_mm),
            orientation: target.orientation,
        };
        let already_above = (current.position_mm - above.position_mm).norm() < 1e-9
            && current.orientation.angle_to(&above.orientation) < 1e-9;
        if !already_above {
            let lifted = Pose {
                position_mm: Vector3::new(
                    current.position_mm.x,
                    current.position_mm.y,
                    current.position_mm.z.max(self.motion.approach_height_mm),
                ),
                orientation: current.orientation,
            };
            if (lifted.position_mm - current.position_mm).norm() > 1e-9 {
                self.robot.move_linear(&lifted)?;
            }
            self.robot.move_linear(&above)?;
        }
        self.sensor.begin_tap(&TapContext {
            pose: above,
            n_samples: self.motion.n_samples,
        })?;
        // From here on the pad may touch the object: whatever fails, lift before returning.
        let recorded = self.robot.move_linear(&pressed).and_then(|()| {
            let at_bottom = self.robot.pose()?;
            self.sensor.record_tap(&TapContext {
                pose: at_bottom,
                n_samples: self.motion.n_samples,
            })
        });
        let lifted = self.robot.move_linear(&above);
        let tap = recorded?;
        lifted?;
        if tap.n_samples() != self.motion.n_samples || tap.n_dims() != self.sensor.n_dims() {
            return Err(DeviceError::Malformed {
                device: self.sensor.name().to_string(),
                reason: format!(
                    "tap of {} × {} values, expected {} samples × {} dims",
                    tap.n_samples(),
                    tap.n_dims(),
                    self.motion.n_samples,
                    self.sensor.n_dims()
                ),
            });
        }
        Ok(tap)
    }

    /// Current planar position of the sensor (x, y) in mm.
    pub fn position_xy(&mut self) -> Result<(f64, f64), DeviceError> {
        let pose = self.robot.pose()?;
        Ok((pose.position_mm.x, pose.position_mm.y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RecordingRobot, Speed};

    struct FakeSensor {
        fail: bool,
        contexts: Vec<TapContext>,
    }

    impl TactileSensor for FakeSensor {
        fn name(&self) -> &str {
            "fake"
        }
        fn n_dims(&self) -> usize {
            2
        }
        fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
            self.contexts.push(*context);
            if self.fail {
                return Err(DeviceError::Other("sensor unplugged".into()));
            }
            Tap::new(context.n_samples, 2, vec![1.0; context.n_samples * 2])
                .map_err(|e| DeviceError::Other(e.to_string()))
        }
    }

    fn tapper(fail: bool) -> Tapper<RecordingRobot, FakeSensor> {
        Tapper::new(
            RecordingRobot::default(),
            FakeSensor {
                fail,
                contexts: Vec::new(),
            },
            TapMotion {
                approach_height_mm: 5.0,
                press_depth_mm: 2.0,
                n_samples: 4,
            },
        )
        .unwrap()
    }

    #[test]
    fn a_tap_lifts_travels_descends_records_at_the_bottom_and_lifts() {
        let mut t = tapper(false);
        let tap = t.tap_at(10.0, -3.0).unwrap();
        assert_eq!(tap.n_samples(), 4);
        let z: Vec<f64> = t.robot.targets().map(|p| p.position_mm.z).collect();
        assert_eq!(z, vec![5.0, 5.0, -2.0, 5.0]);
        let bottom = t.sensor.contexts[0].pose.position_mm;
        assert_eq!((bottom.x, bottom.y, bottom.z), (10.0, -3.0, -2.0));
        // A second tap at the same place skips the travel moves.
        t.tap_at(10.0, -3.0).unwrap();
        assert_eq!(t.robot.targets().count(), 6);
    }

    #[test]
    fn the_pad_is_lifted_even_when_recording_fails() {
        let mut t = tapper(true);
        assert!(t.tap_at(1.0, 1.0).is_err());
        assert_eq!(t.robot.current_pose().position_mm.z, 5.0);
    }

    #[test]
    fn a_failed_press_still_lifts_and_wrong_shaped_taps_are_refused() {
        struct FailingPress(RecordingRobot);
        impl Robot for FailingPress {
            fn name(&self) -> &str {
                "failing"
            }
            fn pose(&mut self) -> Result<Pose, DeviceError> {
                self.0.pose()
            }
            fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
                if target.position_mm.z < 0.0 {
                    return Err(DeviceError::Other("collision".into()));
                }
                self.0.move_linear(target)
            }
            fn move_joints(&mut self, j: &[f64; 6]) -> Result<(), DeviceError> {
                self.0.move_joints(j)
            }
            fn set_speed(&mut self, s: Speed) -> Result<(), DeviceError> {
                self.0.set_speed(s)
            }
            fn set_tcp(&mut self, p: &Pose) -> Result<(), DeviceError> {
                self.0.set_tcp(p)
            }
            fn set_work_object(&mut self, p: &Pose) -> Result<(), DeviceError> {
                self.0.set_work_object(p)
            }
            fn stop(&mut self) -> Result<(), DeviceError> {
                self.0.stop()
            }
        }
        let mut t = Tapper::new(
            FailingPress(RecordingRobot::default()),
            FakeSensor {
                fail: false,
                contexts: Vec::new(),
            },
            TapMotion::default(),
        )
        .unwrap();
        assert!(t.tap_at(1.0, 2.0).is_err());
        let last = t.robot.0.targets().last().unwrap().position_mm;
        assert_eq!(last.z, TapMotion::default().approach_height_mm);
        assert!(
            t.sensor.contexts.is_empty(),
            "nothing recorded when the press failed"
        );

        struct WrongShape;
        impl TactileSensor for WrongShape {
            fn name(&self) -> &str {
                "wrong"
            }
            fn n_dims(&self) -> usize {
                3
            }
            fn record_tap(&mut self, _: &TapContext) -> Result<Tap, DeviceError> {
                Ok(Tap::new(1, 3, vec![0.0; 3]).unwrap())
            }
        }
        let mut t =
            Tapper::new(RecordingRobot::default(), WrongShape, TapMotion::default()).unwrap();
        let err = t.tap_at(0.0, 0.0).unwrap_err();
        assert!(matches!(err, DeviceError::Malformed { .. }), "{err}");
    }

    #[test]
    fn bad_motions_and_positions_are_refused() {
        let bad = TapMotion {
            approach_height_mm: -1.0,
            ..TapMotion::default()
        };
        assert!(bad.validate().is_err());
        assert!(TapMotion {
            n_samples: 0,
            ..TapMotion::default()
        }
        .validate()
        .is_err());
        let mut t = tapper(false);
        assert!(t.tap_at(f64::NAN, 0.0).is_err());
        assert!(t.robot.targets().next().is_none());
    }

    #[test]
    fn pose_wire_layout_round_trips_and_rejects_garbage() {
        let p = Pose::from_wire([1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 2.0]).unwrap();
        let w = p.to_wire();
        assert_eq!(&w[..3], &[1.0, 2.0, 3.0]);
        assert!((w[6].abs() - 1.0).abs() < 1e-12);
        assert!(Pose::from_wire([0.0; 7]).is_none());
        assert!(Pose::from_wire([f64::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).is_none());
    }
}
