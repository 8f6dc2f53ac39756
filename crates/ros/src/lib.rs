//! ROS 2 interoperability for activetouch, in pure Rust (no ROS installation needed).
//!
//! - [`cdr`]: the CDR (XCDR1, little-endian) encoder and decoder ROS 2 middleware and rosbag2
//!   use, written from the OMG CDR alignment rules;
//! - [`msg`]: the ROS 2 message types a rig exchanges — `geometry_msgs/PoseStamped`,
//!   `sensor_msgs/Image`, `std_msgs/Header`, … and the project's own `activetouch_msgs`
//!   (`Tap`, `Belief`, `Decision`, `FollowStep`, `TrajectoryStep`, `RunStatus`, whose `.msg`
//!   files form the ROS 2 package `ros/activetouch_msgs`);
//! - [`convert`]: the unit boundary (the project's millimetres and degrees, ROS's metres and
//!   radians, REP-103);
//! - [`record`]: MCAP run recordings with `ros2msg` schemas, written live through device and
//!   perceiver wrappers and from a run's JSON log, and read back;
//! - [`type_hash`]: ROS 2's type-description hashes (REP-2011, `RIHS01_…`) and DDS type
//!   names, which rmw_zenoh's key expressions carry;
//! - `zenoh_link` (feature `zenoh`): device nodes and their clients over Zenoh, key expressions
//!   and payloads after rmw_zenoh's conventions.

pub mod cdr;
pub mod convert;
mod log_head;
pub mod msg;
pub mod record;
pub mod type_hash;
#[cfg(feature = "zenoh")]
pub mod zenoh_link;

pub use cdr::{CdrError, CdrReader, CdrWriter};
pub use msg::RosMessage;
pub use record::{
    read_recording, record_follow_run, record_run_log, Finishing, McapRecorder, RecordError,
    Recording, RunRecorder,
};
