//! The TacTip optical tactile sensor: pin detection ([`PinDetector`]), identification against a
//! no-contact reference ([`PinReference`]), one-to-one frame-to-frame tracking ([`PinTracker`]),
//! synthetic frames with a known ground truth ([`render_frame`]), frame sources ([`PngSequence`],
//! [`MemorySource`]), the [`TacTipSensor`] that turns frames into a `Tap`, and
//! [`StreamingTacTip`], which streams frames during the press ([`stream`]).
//!
//! Coordinates are pixels with pixel centres at integers (see [`GrayFrame`]).

mod detect;
mod frame;
mod render;
mod sensor;
mod sequence;
mod source;
pub mod stream;
mod track;

pub use detect::{DetectorConfig, Dome, Pin, PinDetector};
pub use frame::{GrayFrame, PNG_MAX_EXPANSION};
pub use render::{hex_lattice, render_frame, RenderConfig};
pub use sensor::{process_frame, TacTipSensor};
pub use sequence::{track_frames, TrackResult};
pub use source::{FrameSource, MemorySource, PngSequence};
pub use stream::{StreamingTacTip, DEFAULT_CAPACITY as DEFAULT_STREAM_CAPACITY};
pub use track::{nearest_neighbour_distances, PinReference, PinTracker, TrackStep, TrackerConfig};
