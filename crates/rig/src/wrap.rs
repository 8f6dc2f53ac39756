//! Wrappers a command puts around a rig's devices and perceiver before it runs — for instance to
//! record every commanded pose, tap and belief — without the rig knowing what they do.

use activetouch_control::{BayesPerceiver, DecisionRecord, FollowStep, Perceiver};
use activetouch_devices::{Robot, TactileSensor};

/// What wraps a rig's robot, sensor and perceiver. Every method defaults to no wrapper.
///
/// `follow` wraps the robot outside its safety envelope (the wrapper sees every pose the loop
/// commands), `collect` inside it, in the work object's frame (every pose the envelope let
/// through); the sensor is wrapped around the device itself, and the perceiver once per run.
pub trait RunWrappers {
    fn robot(&self, robot: Box<dyn Robot + Send>) -> Box<dyn Robot + Send> {
        robot
    }
    fn sensor(&self, sensor: Box<dyn TactileSensor>) -> Box<dyn TactileSensor> {
        sensor
    }
    fn perceiver(&self, perceiver: BayesPerceiver) -> Box<dyn Perceiver> {
        Box::new(perceiver)
    }
    /// Sees every step of a `follow` as it is logged, with the decision it made if any.
    fn follow_step(&self, _step: &FollowStep, _decision: Option<&DecisionRecord>) {}
}
