use activetouch_devices::DeviceError;

/// Everything that can go wrong in the drivers. Messages name the file, frame, pin, CAN id or
/// log line that is wrong, so a user can fix the input.
#[derive(Debug, thiserror::Error)]
pub enum HalError {
    /// A frame does not have the size the pipeline was set up for, or its buffer is inconsistent.
    #[error("frame size: {0}")]
    FrameSize(String),
    /// A frame carries no usable image (uniform, no dome, no pins).
    #[error("blank frame: {0}")]
    BlankFrame(String),
    /// Pin detection on a reference frame did not give what was expected.
    #[error("reference: {0}")]
    Reference(String),
    /// A pin could not be matched for too many consecutive frames.
    #[error("pin {pin} lost for {frames} consecutive frames (last seen at ({x:.1}, {y:.1}) px)")]
    PinLost {
        pin: usize,
        frames: u32,
        x: f32,
        y: f32,
    },
    /// A CAN frame that is not a valid skin frame.
    #[error("CAN frame 0x{id:03X}: {reason}")]
    Can { id: u32, reason: String },
    /// A line of a candump log that cannot be parsed.
    #[error("{path}:{line}: {reason}")]
    Candump {
        path: String,
        line: usize,
        reason: String,
    },
    /// A malformed or unsupported image file.
    #[error("{path}: {reason}")]
    Image { path: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A configuration value that makes no sense.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Anything a device reported.
    #[error(transparent)]
    Device(#[from] DeviceError),
}

impl HalError {
    pub(crate) fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        HalError::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }

    /// Converts to the device-trait error, naming the device.
    pub fn into_device_error(self, device: &str) -> DeviceError {
        match self {
            HalError::Device(e) => e,
            other => DeviceError::Malformed {
                device: device.to_string(),
                reason: other.to_string(),
            },
        }
    }
}
