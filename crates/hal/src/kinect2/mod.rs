//! Kinect V2 depth camera through libfreenect2 (feature `kinect2`): a small C++ shim
//! (`shim.cpp`, compiled by `build.rs` only with the feature) opens the device with the CPU
//! depth pipeline and copies 512×424 depth (mm) and IR frames out; the factory IR intrinsics
//! become the [`CameraIntrinsics`] of the [`DepthCamera`].
//!
//! libfreenect2 is not packaged by Debian; build it from source (see the crate README) and set
//! `FREENECT2_DIR` to its install prefix if it is not in the system paths.

use activetouch_devices::{CameraIntrinsics, DepthCamera, DepthFrame, DeviceError};
use std::ffi::{c_char, c_int, CString};

/// Frame size of the Kinect V2 depth/IR camera.
pub const WIDTH: u32 = 512;
pub const HEIGHT: u32 = 424;

#[repr(C)]
struct RawDevice {
    _private: [u8; 0],
}

extern "C" {
    fn at_fn2_open(serial: *const c_char, err: *mut c_char, err_len: usize) -> *mut RawDevice;
    fn at_fn2_close(d: *mut RawDevice);
    fn at_fn2_intrinsics(
        d: *mut RawDevice,
        fx: *mut f64,
        fy: *mut f64,
        cx: *mut f64,
        cy: *mut f64,
    ) -> c_int;
    fn at_fn2_capture(
        d: *mut RawDevice,
        timeout_ms: c_int,
        depth_mm: *mut u16,
        ir: *mut u16,
        n_pixels: usize,
        err: *mut c_char,
        err_len: usize,
    ) -> c_int;
}

fn message(buf: &[u8]) -> String {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// An open Kinect V2.
pub struct Kinect2 {
    name: String,
    device: *mut RawDevice,
    intrinsics: CameraIntrinsics,
    timeout_ms: i32,
    ir: Vec<u16>,
}

// The shim's device is used from one thread at a time through `&mut self`.
unsafe impl Send for Kinect2 {}

impl Kinect2 {
    /// Opens the device with `serial`, or the first one found.
    pub fn open(serial: Option<&str>) -> Result<Self, DeviceError> {
        let name = format!("kinect2({})", serial.unwrap_or("default"));
        let serial_c =
            CString::new(serial.unwrap_or("")).map_err(|_| DeviceError::InvalidArgument {
                command: "open".into(),
                reason: "serial number contains a NUL byte".into(),
            })?;
        let mut err = [0u8; 256];
        // SAFETY: valid NUL-terminated string and a writable buffer of the stated length.
        let device = unsafe { at_fn2_open(serial_c.as_ptr(), err.as_mut_ptr().cast(), err.len()) };
        if device.is_null() {
            return Err(DeviceError::Disconnected {
                device: name,
                reason: message(&err),
            });
        }
        let (mut fx, mut fy, mut cx, mut cy) = (0f64, 0f64, 0f64, 0f64);
        // SAFETY: device is non-null and open; the out-pointers are valid.
        let rc = unsafe { at_fn2_intrinsics(device, &mut fx, &mut fy, &mut cx, &mut cy) };
        let intrinsics = if rc == 0 && fx > 0.0 && fy > 0.0 {
            CameraIntrinsics {
                width: WIDTH,
                height: HEIGHT,
                fx,
                fy,
                cx,
                cy,
            }
        } else {
            CameraIntrinsics::kinect2()
        };
        Ok(Self {
            name,
            device,
            intrinsics,
            timeout_ms: 2000,
            ir: vec![0; (WIDTH * HEIGHT) as usize],
        })
    }

    /// Longest wait for one frame.
    pub fn set_timeout_ms(&mut self, timeout_ms: i32) {
        self.timeout_ms = timeout_ms.max(1);
    }

    /// The IR image of the last captured frame (0..65535).
    pub fn last_ir(&self) -> &[u16] {
        &self.ir
    }
}

impl Drop for Kinect2 {
    fn drop(&mut self) {
        // SAFETY: the pointer came from at_fn2_open and is closed exactly once.
        unsafe { at_fn2_close(self.device) };
    }
}

impl DepthCamera for Kinect2 {
    fn name(&self) -> &str {
        &self.name
    }

    fn intrinsics(&self) -> CameraIntrinsics {
        self.intrinsics
    }

    fn capture(&mut self) -> Result<DepthFrame, DeviceError> {
        let n = (WIDTH * HEIGHT) as usize;
        let mut depth = vec![0u16; n];
        let mut err = [0u8; 256];
        // SAFETY: both buffers hold n pixels; the error buffer has the stated length.
        let rc = unsafe {
            at_fn2_capture(
                self.device,
                self.timeout_ms,
                depth.as_mut_ptr(),
                self.ir.as_mut_ptr(),
                n,
                err.as_mut_ptr().cast(),
                err.len(),
            )
        };
        match rc {
            0 => Ok(DepthFrame {
                width: WIDTH,
                height: HEIGHT,
                depth_mm: depth,
            }),
            1 => Err(DeviceError::Timeout {
                device: self.name.clone(),
                command: "capture".into(),
                timeout: std::time::Duration::from_millis(self.timeout_ms as u64),
            }),
            _ => Err(DeviceError::Malformed {
                device: self.name.clone(),
                reason: message(&err),
            }),
        }
    }
}
