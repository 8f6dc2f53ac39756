//! The rig layer: which robot, sensor, vision source, object, policy with its parameters, work
//! object and safety envelope a command runs with — read once, typed, and brought up once.
//!
//! - [`config`]: the options of `follow`, `manipulate` and `collect` as typed structs that are
//!   both the flags and the setup-file tables; [`config::merged`] overlays the flags on the
//!   setup (the flags win), and [`FollowRigConfig::resolve`] turns the result into a [`FollowRigConfig`]
//!   with every default filled in and every value checked.
//! - [`robots`]: the robot registry by URL scheme (`sim`, `replay`, `rapid`, `egm`; others
//!   register one opener).
//! - [`sensor`]: the one sensor vocabulary and what each kind means for the rig.
//! - [`policy`]: the follow policies by name.
//! - [`object`]: the one object loader (short forms with checked keys, JSON shapes).
//! - [`defaults`]: the production defaults — base seed, default models, tap motions, ground
//!   truth, each paper's loop settings — that `follow`, `manipulate` and the paper runners share.
//! - [`prior`]: the visual prior (simulated Kinect V2 frame, depth → contour, the eq. 9 hook).
//! - [`follow`]: [`FollowRig::open`] — model, perceiver, policy, vision prior, robot, sensor,
//!   approach and safety envelope — and its run, with the typed run log; [`SimFollow`], the
//!   simulated path with a model, object, policy, loop settings and prior already in hand (the
//!   paper runners).
//! - [`manipulate`]: the roller rig and [`manipulate::run_once`], the simulated manipulation run.
//! - [`approach`]: the safe approach every robot command sequence starts with.
//! - [`hardware`]: opening real tactile sensors (TacTip camera / frames, iCub CAN / candump).
//! - [`wrap`]: [`RunWrappers`], what a command wraps the devices and perceiver in (recording).

pub mod approach;
pub mod collect;
pub mod config;
pub mod defaults;
pub mod follow;
pub mod hardware;
pub mod manipulate;
pub mod object;
pub mod policy;
pub mod prior;
pub mod robots;
pub mod sensor;
pub mod wrap;

pub use follow::{FollowOutcome, FollowReport, FollowRig, FollowRigConfig, SimFollow, VisionInput};
pub use policy::PolicyKind;
pub use robots::{RobotRegistry, RobotUrl};
pub use sensor::SensorKind;
pub use wrap::RunWrappers;

/// Why a rig could not be set up or run, by whose fault.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// A flag, setup key, file or value refused (the user fixes the input).
    #[error("{0}")]
    Config(String),
    /// A robot, sensor, camera or link that failed to open or failed mid-run.
    #[error("{0}")]
    Device(String),
    /// The simulated world, its data or its object geometry refused a value.
    #[error(transparent)]
    Sim(#[from] activetouch_sim::SimError),
    #[error(transparent)]
    Geometry(#[from] activetouch_sim::GeometryError),
    /// Training or using a model failed.
    #[error(transparent)]
    Perception(#[from] activetouch_perception::PerceptionError),
    /// The simulated camera or the depth pipeline failed to give a frame.
    #[error("{0}")]
    Vision(String),
    #[error(transparent)]
    Control(#[from] activetouch_control::ControlError),
}

impl RigError {
    pub fn config(message: impl Into<String>) -> Self {
        RigError::Config(message.into())
    }
}

impl From<activetouch_devices::DeviceError> for RigError {
    fn from(e: activetouch_devices::DeviceError) -> Self {
        RigError::Device(e.to_string())
    }
}
