//! [`StreamingFingertip`]: the iCub fingertip read by a capture thread during the press (see
//! [`crate::tactip::stream`] for the capture, the bounded buffer and the resampling).

use super::{CanTransport, IcubFingertip, N_TAXELS};
use crate::tactip::stream::{Streamer, DEFAULT_CAPACITY};
use crate::HalError;
use activetouch_devices::{DeviceError, TactileSensor, TapContext};
use activetouch_perception::Tap;

/// An [`IcubFingertip`] that streams readings during the press: `begin_tap` hands the driver to
/// a capture thread that turns every reading on the bus into baseline-compensated pressures;
/// `record_tap` stops it and resamples the readings to `n_samples`. The end of the transport
/// (a replayed log running out) ends the capture; other errors (a silent bus timing out) fail
/// the tap. Without a preceding `begin_tap`, `record_tap` reads `n_samples` readings at the
/// bottom as the plain driver does.
pub struct StreamingFingertip<T> {
    streamer: Streamer<IcubFingertip<T>>,
    name: String,
}

impl<T: CanTransport + Send + 'static> StreamingFingertip<T> {
    /// Wraps a driver (with its baseline already measured); `capacity` bounds the readings
    /// kept per tap (`None`: [`DEFAULT_CAPACITY`]).
    pub fn new(fingertip: IcubFingertip<T>, capacity: Option<usize>) -> Self {
        let name = format!("{} (streaming)", fingertip.name());
        Self {
            streamer: Streamer::new(
                fingertip,
                name.clone(),
                N_TAXELS,
                capacity.unwrap_or(DEFAULT_CAPACITY),
            ),
            name,
        }
    }

    /// The wrapped driver (stops a running capture first).
    pub fn fingertip_mut(&mut self) -> Result<&mut IcubFingertip<T>, DeviceError> {
        self.streamer.device_mut()
    }

    /// Stops a running capture and returns the plain driver.
    pub fn into_inner(self) -> Result<IcubFingertip<T>, DeviceError> {
        self.streamer.into_device()
    }

    /// A capture is running (between `begin_tap` and `record_tap`).
    pub fn is_capturing(&self) -> bool {
        self.streamer.is_capturing()
    }

    /// The capture thread has stopped by itself: the transport ended or failed (or no capture).
    pub fn capture_finished(&self) -> bool {
        self.streamer.capture_finished()
    }
}

impl<T: CanTransport + Send + 'static> TactileSensor for StreamingFingertip<T> {
    fn name(&self) -> &str {
        &self.name
    }

    fn n_dims(&self) -> usize {
        N_TAXELS
    }

    fn begin_tap(&mut self, _context: &TapContext) -> Result<(), DeviceError> {
        self.streamer.begin(
            |_| {},
            Box::new(
                |tip: &mut IcubFingertip<T>, row: &mut [f32]| match tip.read() {
                    Ok(r) => {
                        row.copy_from_slice(&tip.baseline().pressures(&r.raw));
                        Ok(true)
                    }
                    Err(HalError::Device(DeviceError::Disconnected { .. })) => Ok(false),
                    Err(e) => Err(e),
                },
            ),
        )
    }

    /// The readings since `begin_tap`, resampled to `context.n_samples`.
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        self.streamer
            .end(context.n_samples, |tip, n| tip.record_readings(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icub::{encode, FingertipConfig, MemoryTransport, SkinId};
    use activetouch_devices::Pose;

    const ME: SkinId = SkinId {
        class: 4,
        board: 14,
        triangle: 0,
    };

    fn context(n_samples: usize) -> TapContext {
        TapContext {
            pose: Pose::identity(),
            n_samples,
        }
    }

    /// Two idle readings for the baseline, then a press on taxel 5 deepening over 21 readings.
    fn press_frames() -> Vec<crate::icub::CanFrame> {
        let mut frames = Vec::new();
        for _ in 0..2 {
            frames.extend(encode(ME, &[245; 12], None));
        }
        for k in 0..21u8 {
            let mut raw = [245u8; 12];
            raw[5] = 245 - 5 * k;
            frames.extend(encode(ME, &raw, None));
        }
        frames
    }

    /// A streaming fingertip on `transport`, its baseline measured on the first two readings.
    fn streaming<T: CanTransport + Send + 'static>(
        transport: T,
        capacity: Option<usize>,
    ) -> StreamingFingertip<T> {
        let mut tip = IcubFingertip::new(transport, FingertipConfig::default()).unwrap();
        tip.calibrate_baseline(2).unwrap();
        StreamingFingertip::new(tip, capacity)
    }

    fn wait_until_finished<T: CanTransport + Send + 'static>(s: &StreamingFingertip<T>) {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while !s.capture_finished() {
            assert!(std::time::Instant::now() < deadline, "capture never ended");
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    #[test]
    fn the_press_is_streamed_and_resampled_to_the_model_samples() {
        let mut s = streaming(MemoryTransport::new(press_frames()), None);
        assert_eq!(s.n_dims(), 12);
        s.begin_tap(&context(5)).unwrap();
        assert!(s.is_capturing());
        wait_until_finished(&s);
        let tap = s.record_tap(&context(5)).unwrap();
        assert!(!s.is_capturing());
        assert_eq!((tap.n_samples(), tap.n_dims()), (5, 12));
        // 21 readings 0, 5, …, 100 resampled to 5: 0, 25, 50, 75, 100 on taxel 5.
        let p5: Vec<f32> = (0..5).map(|j| tap.sample(j)[5]).collect();
        assert_eq!(p5, vec![0.0, 25.0, 50.0, 75.0, 100.0]);
        assert!((0..5).all(|j| tap.sample(j)[0] == 0.0));
        // The transport has ended: with nothing captured the bottom read reports it.
        s.begin_tap(&context(5)).unwrap();
        wait_until_finished(&s);
        let err = s.record_tap(&context(5)).unwrap_err();
        assert!(err.to_string().contains("no more frames"), "{err}");
    }

    #[test]
    fn a_replayed_candump_log_streams_the_same_press() {
        let log: String = press_frames()
            .iter()
            .enumerate()
            .map(|(k, f)| crate::icub::format_line(100.0 + 0.01 * k as f64, "can0", f) + "\n")
            .collect();
        let replay = crate::icub::CandumpReplay::from_text("press.log", &log);
        let mut s = streaming(replay, None);
        s.begin_tap(&context(3)).unwrap();
        wait_until_finished(&s);
        let tap = s.record_tap(&context(3)).unwrap();
        let p5: Vec<f32> = (0..3).map(|j| tap.sample(j)[5]).collect();
        assert_eq!(p5, vec![0.0, 50.0, 100.0]);
    }

    #[test]
    fn a_small_buffer_still_spans_the_whole_press() {
        let mut s = streaming(MemoryTransport::new(press_frames()), Some(4));
        s.begin_tap(&context(3)).unwrap();
        wait_until_finished(&s);
        let tap = s.record_tap(&context(3)).unwrap();
        let p5: Vec<f32> = (0..3).map(|j| tap.sample(j)[5]).collect();
        // Kept readings 0, 8, 16 (stride 8 after two halvings): 0, 40, 80 → resampled 0, 40, 80.
        assert_eq!(p5, vec![0.0, 40.0, 80.0]);
    }

    #[test]
    fn without_begin_tap_the_tap_is_read_at_the_bottom() {
        let mut s = streaming(MemoryTransport::new(press_frames()), None);
        let tap = s.record_tap(&context(3)).unwrap();
        let p5: Vec<f32> = (0..3).map(|j| tap.sample(j)[5]).collect();
        assert_eq!(p5, vec![0.0, 5.0, 10.0]);
        // A begin_tap whose press failed (no record_tap) is discarded by the next begin_tap.
        s.begin_tap(&context(3)).unwrap();
        s.begin_tap(&context(3)).unwrap();
        let tip = s.into_inner().unwrap();
        assert!(tip.stats().readings >= 5);
    }

    #[test]
    fn a_silent_bus_fails_the_tap() {
        let mut t = MemoryTransport::new([]);
        t.close_when_empty = false;
        let cfg = FingertipConfig {
            reading_timeout: std::time::Duration::from_millis(20),
            ..Default::default()
        };
        let mut s = StreamingFingertip::new(IcubFingertip::new(t, cfg).unwrap(), None);
        s.begin_tap(&context(3)).unwrap();
        wait_until_finished(&s);
        let err = s.record_tap(&context(3)).unwrap_err();
        assert!(matches!(err, DeviceError::Timeout { .. }), "{err}");
        // The driver is back and usable.
        assert!(s.fingertip_mut().is_ok());
    }
}
