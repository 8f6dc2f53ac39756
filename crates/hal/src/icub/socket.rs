//! SocketCAN transport (feature `socketcan`, Linux): a raw CAN socket on an interface such as
//! `can0` or `vcan0`, through the pure-Rust `socketcan` crate.

use super::{CanFrame, CanTransport, Recv, TimedFrame};
use crate::HalError;
use socketcan::{EmbeddedFrame, ExtendedId, Id, Socket, StandardId};
use std::time::{Duration, SystemTime};

/// A raw SocketCAN socket bound to one interface. Error frames from the bus are counted and
/// skipped.
pub struct SocketCanTransport {
    name: String,
    socket: socketcan::CanSocket,
    error_frames: u64,
}

impl SocketCanTransport {
    /// Opens `interface` (e.g. `can0`); fails with the OS error if it does not exist or is down.
    pub fn open(interface: &str) -> Result<Self, HalError> {
        let socket = socketcan::CanSocket::open(interface).map_err(|e| HalError::Io {
            path: format!("CAN interface {interface}"),
            source: e,
        })?;
        Ok(Self {
            name: interface.to_string(),
            socket,
            error_frames: 0,
        })
    }

    /// Error frames received (and skipped) so far.
    pub fn error_frames(&self) -> u64 {
        self.error_frames
    }

    fn io(&self, e: std::io::Error) -> HalError {
        HalError::Io {
            path: format!("CAN interface {}", self.name),
            source: e,
        }
    }
}

fn to_socketcan(frame: &CanFrame) -> Option<socketcan::CanFrame> {
    let id: Id = if frame.is_extended() {
        Id::Extended(ExtendedId::new(frame.id())?)
    } else {
        Id::Standard(StandardId::new(u16::try_from(frame.id()).ok()?)?)
    };
    if frame.is_remote() {
        socketcan::CanFrame::new_remote(id, frame.dlc())
    } else {
        socketcan::CanFrame::new(id, frame.data())
    }
}

fn from_socketcan(frame: &socketcan::CanFrame) -> Option<CanFrame> {
    let (raw, extended) = match frame.id() {
        Id::Standard(s) => (s.as_raw() as u32, false),
        Id::Extended(e) => (e.as_raw(), true),
    };
    match frame {
        socketcan::CanFrame::Data(_) if extended => CanFrame::new_extended(raw, frame.data()),
        socketcan::CanFrame::Data(_) => CanFrame::new(raw, frame.data()),
        socketcan::CanFrame::Remote(_) => CanFrame::new_remote(raw, extended, frame.dlc() as u8),
        socketcan::CanFrame::Error(_) => None,
    }
}

impl CanTransport for SocketCanTransport {
    fn name(&self) -> &str {
        &self.name
    }

    fn recv(&mut self, timeout: Duration) -> Result<Recv, HalError> {
        match self.socket.read_frame_timeout(timeout) {
            Ok(f) => match from_socketcan(&f) {
                Some(frame) => {
                    let timestamp_s = SystemTime::now()
                        .duration_since(SystemTime::UNIX_EPOCH)
                        .ok()
                        .map(|d| d.as_secs_f64());
                    Ok(Recv::Frame(TimedFrame { timestamp_s, frame }))
                }
                None => {
                    self.error_frames += 1;
                    Ok(Recv::Timeout)
                }
            },
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) =>
            {
                Ok(Recv::Timeout)
            }
            Err(e) => Err(self.io(e)),
        }
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), HalError> {
        let f = to_socketcan(frame).ok_or_else(|| HalError::Can {
            id: frame.id(),
            reason: "cannot be represented as a SocketCAN frame".into(),
        })?;
        self.socket.write_frame(&f).map_err(|e| self.io(e))
    }
}
