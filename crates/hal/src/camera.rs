//! Camera capture through OpenCV (feature `opencv`): a V4L2 device or a video file, with frame
//! size, rate and exposure, and dropping of stale buffered frames so that each frame handed to
//! the tracker is the newest one. Frames are converted to [`GrayFrame`].
//!
//! System packages (Debian/Ubuntu): `libopencv-dev clang libclang-dev`.

use crate::tactip::{FrameSource, GrayFrame};
use crate::HalError;
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::{imgproc, videoio};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Where frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraSource {
    /// A V4L2 device index (`/dev/video<N>`).
    Device(i32),
    /// A video file (any container/codec OpenCV's backends read).
    File(PathBuf),
}

/// Capture settings; `None` leaves the device default.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    pub source: CameraSource,
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub fps: Option<f64>,
    /// Manual exposure in the driver's units (V4L2: 100 µs steps); `None` keeps auto exposure.
    pub exposure: Option<f64>,
    /// Drop frames that were already buffered when a frame is requested (live devices only).
    pub drop_stale: bool,
    /// At most this many frames are dropped per request.
    pub max_dropped: u32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: CameraSource::Device(0),
            width: Some(640),
            height: Some(480),
            fps: None,
            exposure: None,
            drop_stale: true,
            max_dropped: 8,
        }
    }
}

/// An open OpenCV capture.
pub struct OpenCvCamera {
    name: String,
    capture: videoio::VideoCapture,
    config: CameraConfig,
    frame_period: Duration,
    bgr: Mat,
    gray: Mat,
    dropped: u64,
}

fn cv_err(name: &str, what: &str, e: opencv::Error) -> HalError {
    HalError::Image {
        path: name.to_string(),
        reason: format!("{what}: {e}"),
    }
}

impl OpenCvCamera {
    pub fn open(config: CameraConfig) -> Result<Self, HalError> {
        let (name, capture) = match &config.source {
            CameraSource::Device(i) => (
                format!("/dev/video{i}"),
                videoio::VideoCapture::new(*i, videoio::CAP_V4L2),
            ),
            CameraSource::File(p) => (
                p.display().to_string(),
                videoio::VideoCapture::from_file(p.as_os_str(), videoio::CAP_ANY),
            ),
        };
        let mut capture = capture.map_err(|e| cv_err(&name, "cannot open", e))?;
        if !capture
            .is_opened()
            .map_err(|e| cv_err(&name, "cannot open", e))?
        {
            return Err(HalError::Image {
                path: name,
                reason: "OpenCV could not open this camera or file".into(),
            });
        }
        let live = matches!(config.source, CameraSource::Device(_));
        if live {
            let mut set = |prop: i32, value: f64, what: &str| -> Result<(), HalError> {
                let ok = capture
                    .set(prop, value)
                    .map_err(|e| cv_err(&name, what, e))?;
                if !ok {
                    tracing::warn!("{name}: the driver ignored {what} = {value}");
                }
                Ok(())
            };
            if let Some(w) = config.width {
                set(videoio::CAP_PROP_FRAME_WIDTH, w as f64, "frame width")?;
            }
            if let Some(h) = config.height {
                set(videoio::CAP_PROP_FRAME_HEIGHT, h as f64, "frame height")?;
            }
            if let Some(fps) = config.fps {
                set(videoio::CAP_PROP_FPS, fps, "frame rate")?;
            }
            if let Some(exposure) = config.exposure {
                // V4L2 through OpenCV: 1 = manual exposure, 3 = aperture priority (auto).
                set(videoio::CAP_PROP_AUTO_EXPOSURE, 1.0, "manual exposure")?;
                set(videoio::CAP_PROP_EXPOSURE, exposure, "exposure")?;
            }
            // Keep the driver's queue short; stale frames are dropped below as well.
            let _ = capture.set(videoio::CAP_PROP_BUFFERSIZE, 1.0);
        }
        let fps = capture.get(videoio::CAP_PROP_FPS).unwrap_or(0.0);
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            config.fps.unwrap_or(30.0)
        };
        Ok(Self {
            name,
            capture,
            frame_period: Duration::from_secs_f64(1.0 / fps),
            config,
            bgr: Mat::default(),
            gray: Mat::default(),
            dropped: 0,
        })
    }

    /// Frames dropped as stale so far.
    pub fn dropped_frames(&self) -> u64 {
        self.dropped
    }

    fn grab(&mut self) -> Result<bool, HalError> {
        self.capture
            .grab()
            .map_err(|e| cv_err(&self.name, "grab", e))
    }
}

impl FrameSource for OpenCvCamera {
    fn name(&self) -> &str {
        &self.name
    }

    fn next_frame(&mut self) -> Result<Option<GrayFrame>, HalError> {
        let live = matches!(self.config.source, CameraSource::Device(_));
        if !self.grab()? {
            return Ok(None);
        }
        if live && self.config.drop_stale {
            // A buffered frame is returned at once; a fresh one takes about a frame period.
            for _ in 0..self.config.max_dropped {
                let t = Instant::now();
                if !self.grab()? {
                    return Ok(None);
                }
                self.dropped += 1;
                if t.elapsed() > self.frame_period / 2 {
                    break;
                }
            }
        }
        let ok = self
            .capture
            .retrieve(&mut self.bgr, 0)
            .map_err(|e| cv_err(&self.name, "retrieve", e))?;
        if !ok || self.bgr.empty() {
            return Ok(None);
        }
        let gray = if self.bgr.channels() == 1 {
            &self.bgr
        } else {
            let code = if self.bgr.channels() == 4 {
                imgproc::COLOR_BGRA2GRAY
            } else {
                imgproc::COLOR_BGR2GRAY
            };
            imgproc::cvt_color_def(&self.bgr, &mut self.gray, code)
                .map_err(|e| cv_err(&self.name, "convert to gray", e))?;
            &self.gray
        };
        let (w, h) = (gray.cols() as usize, gray.rows() as usize);
        let mut pixels = Vec::with_capacity(w * h);
        for y in 0..h as i32 {
            let row = gray
                .at_row::<u8>(y)
                .map_err(|e| cv_err(&self.name, "read pixels", e))?;
            pixels.extend_from_slice(&row[..w.min(row.len())]);
        }
        GrayFrame::new(w, h, pixels).map(Some)
    }
}
