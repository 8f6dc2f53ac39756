//! The one error type of the vision pipeline.

/// Why a step of the vision pipeline could not produce its result.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A depth frame does not have the size the intrinsics say it must have.
    #[error("depth frame is {got_width}x{got_height} pixels but the intrinsics are for {want_width}x{want_height}")]
    FrameSize {
        got_width: usize,
        got_height: usize,
        want_width: usize,
        want_height: usize,
    },
    /// A buffer's length does not match its declared width × height.
    #[error("{what}: buffer holds {len} values, expected width {width} x height {height} = {}", width * height)]
    BufferLength {
        what: &'static str,
        len: usize,
        width: usize,
        height: usize,
    },
    /// Every pixel of the frame is invalid (0 or NaN depth).
    #[error(
        "depth frame has no valid pixel (all 0 or NaN): check the camera, its range, or the file"
    )]
    AllInvalid,
    /// Camera intrinsics that cannot describe a pinhole camera.
    #[error("invalid intrinsics: {0}")]
    Intrinsics(String),
    /// Camera extrinsics that are not a rigid transform.
    #[error("invalid extrinsics: {0}")]
    Extrinsics(String),
    /// A parameter outside its meaningful range.
    #[error("invalid parameter `{name}`: {reason}")]
    Parameter { name: &'static str, reason: String },
    /// No seed for region growing could be found or the given seed is unusable.
    #[error("region growing seed: {0}")]
    Seed(String),
    /// The segmented region is not bounded by a closed loop inside the image.
    #[error("segmented region does not close: {0}")]
    RegionNotClosed(String),
    /// Too few contour points for the requested operation.
    #[error("contour has {got} points but at least {need} are needed")]
    ContourTooShort { got: usize, need: usize },
    /// A PNG or PLY file that is not what we can read.
    #[error("{path}: {reason}")]
    Format { path: String, reason: String },
    /// File system error on the named path.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, VisionError>;
