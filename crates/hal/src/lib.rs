//! Sensor drivers of activetouch, implementing the device traits of `activetouch-devices`:
//!
//! - [`tactip`]: the TacTip optical tactile sensor in pure Rust — pin detection on grayscale
//!   frames (sub-pixel centroids, robust to illumination, the bright background and rim glints),
//!   identification against a no-contact reference, one-to-one frame-to-frame tracking, synthetic
//!   frames with known pins for tests, PNG frame sequences, and [`tactip::TacTipSensor`], a
//!   `TactileSensor` whose taps are `n_samples × 2·n_pins` pin displacements;
//! - [`icub`]: the iCub capacitive fingertip (12 taxels) over CAN — frame codec, per-taxel
//!   baseline, candump log replay, the [`icub::CanTransport`] trait with a SocketCAN transport
//!   (feature `socketcan`), and [`icub::IcubFingertip`], a `TactileSensor`;
//! - `camera` (feature `opencv`): live capture from a V4L2 camera or a video file as a
//!   [`tactip::FrameSource`];
//! - `kinect2` (feature `kinect2`): the Kinect V2 through a small C++ shim over libfreenect2, a
//!   `DepthCamera`.
//!
//! Errors are [`HalError`]; they convert to `DeviceError` at the trait boundary. Nothing here
//! panics on input from outside.

#[cfg(feature = "opencv")]
pub mod camera;
mod error;
pub mod icub;
#[cfg(feature = "kinect2")]
pub mod kinect2;
pub mod tactip;

pub use error::HalError;
