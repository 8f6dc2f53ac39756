use crate::DeviceError;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of a depth camera, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl CameraIntrinsics {
    /// Typical factory values of a Kinect V2 infrared/depth camera.
    pub fn kinect2() -> Self {
        Self {
            width: 512,
            height: 424,
            fx: 365.5,
            fy: 365.5,
            cx: 254.9,
            cy: 205.4,
        }
    }
}

/// One depth frame in millimetres, row-major; `0` marks an invalid pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    pub width: u32,
    pub height: u32,
    pub depth_mm: Vec<u16>,
}

/// A depth camera (simulated Kinect V2, libfreenect2, or frames read from files).
pub trait DepthCamera {
    fn name(&self) -> &str;
    fn intrinsics(&self) -> CameraIntrinsics;
    fn capture(&mut self) -> Result<DepthFrame, DeviceError>;
}
