//! The [`CanTransport`] trait: where CAN frames come from (a SocketCAN interface, a recorded
//! log, a test double).

use super::CanFrame;
use crate::HalError;
use std::collections::VecDeque;
use std::time::Duration;

/// A received frame with its timestamp (s), when the transport knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedFrame {
    pub timestamp_s: Option<f64>,
    pub frame: CanFrame,
}

/// The outcome of one receive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recv {
    Frame(TimedFrame),
    /// Nothing arrived within the timeout (live transports).
    Timeout,
    /// No frame will ever come again (end of a log, closed interface).
    Closed,
}

/// A CAN bus connection.
pub trait CanTransport {
    fn name(&self) -> &str;
    /// Waits up to `timeout` for the next frame.
    fn recv(&mut self, timeout: Duration) -> Result<Recv, HalError>;
    fn send(&mut self, frame: &CanFrame) -> Result<(), HalError>;
}

impl<T: CanTransport + ?Sized> CanTransport for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn recv(&mut self, timeout: Duration) -> Result<Recv, HalError> {
        (**self).recv(timeout)
    }
    fn send(&mut self, frame: &CanFrame) -> Result<(), HalError> {
        (**self).send(frame)
    }
}

/// An in-memory bus for tests and simulation: frames pushed in come out in order; sent frames
/// are kept for inspection.
#[derive(Debug, Clone, Default)]
pub struct MemoryTransport {
    pub incoming: VecDeque<TimedFrame>,
    pub sent: Vec<CanFrame>,
    /// When true, an empty queue reports `Closed` instead of `Timeout`.
    pub close_when_empty: bool,
}

impl MemoryTransport {
    pub fn new(frames: impl IntoIterator<Item = CanFrame>) -> Self {
        Self {
            incoming: frames
                .into_iter()
                .map(|frame| TimedFrame {
                    timestamp_s: None,
                    frame,
                })
                .collect(),
            sent: Vec::new(),
            close_when_empty: true,
        }
    }
}

impl CanTransport for MemoryTransport {
    fn name(&self) -> &str {
        "memory"
    }
    fn recv(&mut self, _timeout: Duration) -> Result<Recv, HalError> {
        Ok(match self.incoming.pop_front() {
            Some(f) => Recv::Frame(f),
            None if self.close_when_empty => Recv::Closed,
            None => Recv::Timeout,
        })
    }
    fn send(&mut self, frame: &CanFrame) -> Result<(), HalError> {
        self.sent.push(*frame);
        Ok(())
    }
}
