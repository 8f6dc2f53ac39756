//! The iCub capacitive fingertip (12 taxels) over CAN: the frame codec ([`decode`], [`encode`],
//! [`FingertipAssembler`]), raw → pressure with a per-taxel [`Baseline`], the [`CanTransport`]
//! trait with a recorded-log replay ([`CandumpReplay`]) and, behind feature `socketcan`, a
//! SocketCAN transport; [`IcubFingertip`], the `TactileSensor`, and [`StreamingFingertip`], which
//! streams readings during the press.

mod candump;
mod codec;
mod dump;
mod pressure;
mod sensor;
#[cfg(feature = "socketcan")]
mod socket;
mod stream;
mod transport;

pub use candump::{format_line, parse_line, CandumpLine, CandumpReplay};
pub use codec::{
    board_config_frame, decode, encode, AssemblerStats, CanFrame, Diagnostics, FingertipAssembler,
    FingertipReading, SkinFrame, SkinFrameError, SkinId, CLASS_PERIODIC_ANALOG_SENSOR,
    CLASS_PERIODIC_SKIN, CLASS_POLLING_ANALOG_SENSOR, CMD_SET_BOARD_CONFIG, N_TAXELS,
};
pub use dump::{dump, Dump};
pub use pressure::Baseline;
pub use sensor::{FingertipConfig, IcubFingertip};
#[cfg(feature = "socketcan")]
pub use socket::SocketCanTransport;
pub use stream::StreamingFingertip;
pub use transport::{CanTransport, MemoryTransport, Recv, TimedFrame};
