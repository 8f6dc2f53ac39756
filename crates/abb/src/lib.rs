//! ABB robot drivers for activetouch: the RAPID socket client, the Externally Guided Motion
//! (EGM) client, and a virtual ABB controller to develop and test against.
//!
//! - [`rapid`]: the byte protocol of the lab's RAPID socket server ("cri / open_abb"), a blocking
//!   [`RapidClient`] (one whole request written, exactly the expected reply read, with timeouts;
//!   ack 0 → [`DeviceError::CommandFailed`](activetouch_devices::DeviceError) naming the command;
//!   a dropped connection → an error, then an explicit [`RapidClient::reconnect`]) and
//!   [`RapidRobot`], its [`Robot`](activetouch_devices::Robot).
//! - [`egm`]: the project's own proto2 `egm.proto` (compiled by `build.rs` with protox, no system
//!   `protoc`), the sensor-side session logic, [`EgmClient`] (UDP, answers every `EgmRobot` from
//!   its own thread with a rate-limited set-point, detects link loss, counts everything) and
//!   [`EgmRobot`], a [`Robot`](activetouch_devices::Robot) over Cartesian position guidance.
//! - [`virtual_controller`]: [`VirtualController`], an in-process IRC5 + IRB 120 stand-in with
//!   the RAPID server and the EGM robot side, world zones, a speed/acceleration-limited motion
//!   model and fault injection; `activetouch abb serve` runs it from the command line.
//!
//! Robot URLs (`rapid://host:5000`, `egm://0.0.0.0:6510`) are opened by the robot registry of
//! `activetouch-rig`, which other robots register with too.
//!
//! Units are millimetres and degrees, quaternions scalar-first (`qw, qx, qy, qz`), as on the
//! wire. Every decoder of outside bytes refuses bad input with an error and never panics; the
//! fuzz targets in the repository's `fuzz/` directory exercise them (see `fuzz/README.md`:
//! `cargo +nightly fuzz run egm_robot` from `fuzz/`).
//!
//! # Closed loop over the wire
//!
//! ```no_run
//! use activetouch_abb::{RapidClientConfig, RapidRobot, VirtualController, VirtualControllerConfig};
//! use activetouch_devices::{Robot, SafeRobot, SafetyEnvelope};
//!
//! // A virtual controller on a free port (a real one: rapid://192.168.125.1:5000).
//! let vc = VirtualController::spawn(VirtualControllerConfig {
//!     rapid: Some("127.0.0.1:0".into()),
//!     ..Default::default()
//! })?;
//! let rapid = RapidRobot::connect(vc.rapid_addr().unwrap(), RapidClientConfig::default())?;
//! let mut robot = SafeRobot::new(rapid, SafetyEnvelope::default());
//! let here = robot.pose()?;
//! robot.move_linear(&here.translated(nalgebra::Vector3::new(5.0, 0.0, 0.0)))?;
//! // A simulated sensor taps where the virtual robot is:
//! let tap_at = vc.pose_tap().tcp_pose();
//! # let _ = tap_at;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! For EGM, bind the sensor side first (`egm://127.0.0.1:0` in tests; read the port from
//! [`EgmClient::local_addr`]) and start the controller with `egm_to` set to it
//! (`activetouch abb serve --egm-to 127.0.0.1:6510`).

pub mod egm;
pub mod rapid;
pub mod virtual_controller;

pub use egm::{
    EgmClient, EgmConfig, EgmCounters, EgmLinkReport, EgmMonitor, EgmRobot, LinkState,
    RealtimeStatus,
};
pub use rapid::{RapidClient, RapidClientConfig, RapidCommand, RapidRobot, Zone};
pub use virtual_controller::{
    EgmFaults, EgmServerStats, EgmStates, PoseTap, RapidFaults, RapidServerStats,
    VirtualController, VirtualControllerConfig, VirtualControllerError, VirtualControllerHandle,
    ZoneViolation,
};
