//! Opening real tactile sensors named in a setup file (`sensor.kind` + `sensor.device`).

use crate::{RigError, SensorKind};
use activetouch_devices::TactileSensor;
use activetouch_hal::icub::{CandumpReplay, FingertipConfig, IcubFingertip};
use activetouch_hal::tactip::{DetectorConfig, PngSequence, TacTipSensor, TrackerConfig};
use std::path::Path;

type Result<T> = std::result::Result<T, RigError>;

fn bail_device(message: String) -> RigError {
    RigError::Device(message)
}

trait Context<T> {
    fn with_context(self, what: impl FnOnce() -> String) -> Result<T>;
    fn context(self, what: &str) -> Result<T>;
}

impl<T, E: std::fmt::Display> Context<T> for std::result::Result<T, E> {
    fn with_context(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| RigError::Device(format!("{}: {e}", what())))
    }
    fn context(self, what: &str) -> Result<T> {
        self.map_err(|e| RigError::Device(format!("{what}: {e}")))
    }
}

macro_rules! bail {
    ($($t:tt)*) => { return Err(bail_device(format!($($t)*))) };
}

/// Opens the sensor: a TacTip from a directory of PNG frames (or a camera with the `opencv`
/// feature), an iCub fingertip from a candump log (or a SocketCAN interface with `socketcan`).
pub fn open_sensor(
    kind: SensorKind,
    device: &str,
    elements: Option<usize>,
) -> Result<Box<dyn TactileSensor>> {
    #[cfg(feature = "zenoh")]
    if device.starts_with("zenoh/") {
        return Ok(Box::new(crate::robots::zenoh::open_sensor(device)?));
    }
    match kind {
        SensorKind::TactipCamera => {
            if Path::new(device).is_dir() {
                let source = PngSequence::open(device)
                    .with_context(|| format!("opening the PNG frame directory {device}"))?;
                let sensor = TacTipSensor::calibrate(
                    source,
                    DetectorConfig::default(),
                    TrackerConfig::default(),
                    elements,
                )
                .with_context(|| {
                    format!("calibrating the TacTip on the first frame of {device}")
                })?;
                return Ok(Box::new(sensor));
            }
            open_camera(device, elements)
        }
        SensorKind::IcubCan => {
            if let Some(n) = elements {
                if n != 12 {
                    return Err(RigError::config(format!(
                        "sensor.elements = {n}: the iCub fingertip has 12 taxels"
                    )));
                }
            }
            if Path::new(device).is_file() {
                let replay = CandumpReplay::open(device)
                    .with_context(|| format!("opening the candump log {device}"))?;
                let mut sensor = IcubFingertip::new(replay, FingertipConfig::default())
                    .context("opening the iCub fingertip")?;
                sensor
                    .calibrate_baseline(10)
                    .context("measuring the no-contact baseline")?;
                return Ok(Box::new(sensor));
            }
            open_can_interface(device)
        }
        SensorKind::TactipEdge | SensorKind::IcubEdge | SensorKind::TactipRoller => Err(
            RigError::config(format!("sensor {kind} is simulated, not a device")),
        ),
    }
}

/// A live camera (`/dev/videoN` or `N`) or a video file, through OpenCV. A live camera streams
/// from the start of the press; a video file is not real time and keeps the plain driver.
#[cfg(feature = "opencv")]
fn open_camera(device: &str, elements: Option<usize>) -> Result<Box<dyn TactileSensor>> {
    use activetouch_hal::camera::{CameraConfig, CameraSource, OpenCvCamera};
    use activetouch_hal::tactip::{StreamingTacTip, DEFAULT_STREAM_CAPACITY};
    let index = device
        .strip_prefix("/dev/video")
        .unwrap_or(device)
        .parse::<i32>()
        .ok();
    let source = match index {
        Some(i) => CameraSource::Device(i),
        None if Path::new(device).is_file() => CameraSource::File(device.into()),
        None => bail!(
            "sensor.device = \"{device}\" is neither a PNG frame directory, a camera \
             (/dev/videoN or N) nor a video file"
        ),
    };
    let live = index.is_some();
    let camera = OpenCvCamera::open(CameraConfig {
        source,
        ..CameraConfig::default()
    })
    .with_context(|| format!("opening the camera {device}"))?;
    let sensor = TacTipSensor::calibrate(
        camera,
        DetectorConfig::default(),
        TrackerConfig::default(),
        elements,
    )
    .with_context(|| format!("calibrating the TacTip on the first frame of {device}"))?;
    if live {
        Ok(Box::new(StreamingTacTip::new(
            sensor,
            DEFAULT_STREAM_CAPACITY,
        )))
    } else {
        Ok(Box::new(sensor))
    }
}

#[cfg(not(feature = "opencv"))]
fn open_camera(device: &str, _elements: Option<usize>) -> Result<Box<dyn TactileSensor>> {
    bail!(
        "sensor.device = \"{device}\": live TacTip cameras need the `opencv` feature \
         (cargo build --release -p activetouch --features opencv); without it, give a \
         directory of PNG frames"
    )
}

#[cfg(feature = "socketcan")]
fn open_can_interface(interface: &str) -> Result<Box<dyn TactileSensor>> {
    let transport = activetouch_hal::icub::SocketCanTransport::open(interface)
        .with_context(|| format!("opening the CAN interface {interface}"))?;
    let mut sensor = IcubFingertip::new(transport, FingertipConfig::default())
        .context("opening the iCub fingertip")?;
    sensor
        .calibrate_baseline(10)
        .context("measuring the no-contact baseline")?;
    // A live bus streams from the start of the press (`begin_tap`) to its bottom; a replayed
    // candump log is not real time and keeps the plain driver.
    Ok(Box::new(activetouch_hal::icub::StreamingFingertip::new(
        sensor, None,
    )))
}

#[cfg(not(feature = "socketcan"))]
fn open_can_interface(interface: &str) -> Result<Box<dyn TactileSensor>> {
    bail!(
        "sensor.device = \"{interface}\" is not a candump file; live CAN interfaces need the \
         `socketcan` feature (cargo build --release -p activetouch --features socketcan)"
    )
}
