use std::time::Duration;

/// Why a device could not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    /// The device answered that it refuses or failed the named command.
    #[error("{device}: command `{command}` failed: {reason}")]
    CommandFailed {
        device: String,
        command: String,
        reason: String,
    },
    /// No answer arrived in time.
    #[error("{device}: `{command}` timed out after {timeout:?}")]
    Timeout {
        device: String,
        command: String,
        timeout: Duration,
    },
    /// The link to the device is gone; reconnect explicitly before using it again.
    #[error("{device}: connection lost: {reason}")]
    Disconnected { device: String, reason: String },
    /// A command was refused before it reached the device (e.g. by the safety envelope).
    #[error("refused `{command}`: {reason}")]
    Refused { command: String, reason: String },
    /// The request itself makes no sense (non-finite pose, negative speed, ...).
    #[error("invalid argument to `{command}`: {reason}")]
    InvalidArgument { command: String, reason: String },
    /// Bytes from the device could not be understood.
    #[error("{device}: malformed data: {reason}")]
    Malformed { device: String, reason: String },
    #[error("{device}: i/o error: {source}")]
    Io {
        device: String,
        #[source]
        source: std::io::Error,
    },
    /// Anything else a driver needs to report.
    #[error("{0}")]
    Other(String),
}
