//! Device traits shared by simulated and real hardware: [`Robot`], [`TactileSensor`],
//! [`DepthCamera`], the [`Pose`] they speak in, and the [`Tapper`] that turns a robot plus a
//! tactile sensor into "tap here".
//!
//! The perceive–act loop in `activetouch-control` is written once against these traits; the
//! simulated worlds of `activetouch-sim` and the drivers of `activetouch-abb` / `activetouch-hal`
//! implement them. Units follow the project convention: millimetres, degrees, and scalar-first
//! quaternions at every public boundary.
//!
//! This crate is deliberately small (one file per trait, as in openrr's `arci`) so that a third
//! party can implement a device without pulling in any driver.

mod camera;
mod error;
mod frame;
mod pose;
mod recording;
mod robot;
mod safety;
mod tactile;
mod tapper;

pub use camera::{CameraIntrinsics, DepthCamera, DepthFrame};
pub use error::DeviceError;
pub use frame::LocalWorkObject;
pub use pose::Pose;
pub use recording::{RecordingRobot, RobotCommand};
pub use robot::{Robot, Speed};
pub use safety::{SafeRobot, SafetyEnvelope, ViolationPolicy};
pub use tactile::{TactileSensor, TapContext};
pub use tapper::{TapMotion, Tapper};
