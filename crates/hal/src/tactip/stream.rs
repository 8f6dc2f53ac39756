//! Streaming capture during the press: a capture thread that owns the sensor from
//! `TactileSensor::begin_tap` (the tapper is above the tap point and about to press) until
//! `record_tap` (the tapper is at the bottom), reading samples as fast as the device delivers
//! them into a bounded buffer; the tap is those samples resampled to the `n_samples` the model
//! was trained with. [`StreamingTacTip`] does this for the TacTip camera; the iCub fingertip's
//! `StreamingFingertip` reuses [`StreamCapture`].
//!
//! The buffer holds at most `capacity` samples: when it fills up, every second sample is dropped
//! and from then on only every second sample is kept, so a long press is still covered from
//! start to end at an even (coarser) spacing, in bounded memory.
//!
//! The tapper lifts after `record_tap`, so a tap covers the descent and the bottom of the press,
//! not the release.

use super::{FrameSource, TacTipSensor};
use crate::HalError;
use activetouch_devices::{DeviceError, TactileSensor, TapContext};
use activetouch_perception::Tap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Default capacity of the capture buffer (samples).
pub const DEFAULT_CAPACITY: usize = 1024;

/// Rows of `n_dims` values, at most `capacity` of them, halving the kept rate when full.
#[derive(Debug, Clone, PartialEq)]
pub struct DecimatingBuffer {
    n_dims: usize,
    capacity: usize,
    values: Vec<f32>,
    /// Keep one offered row in `stride`.
    stride: usize,
    offered: usize,
}

impl DecimatingBuffer {
    /// `capacity` is raised to at least 2 rows.
    pub fn new(n_dims: usize, capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            n_dims,
            capacity,
            values: Vec::with_capacity(capacity.min(4096) * n_dims),
            stride: 1,
            offered: 0,
        }
    }

    /// Offers one row (`n_dims` values, checked by the caller).
    pub fn push(&mut self, row: &[f32]) {
        if self.offered.is_multiple_of(self.stride) {
            self.values.extend_from_slice(row);
            if self.len() == self.capacity {
                // Keep rows 0, 2, 4, …: they are the offered rows 0, 2s, 4s, … of the new stride.
                let d = self.n_dims;
                let kept: Vec<f32> = self
                    .values
                    .chunks_exact(d)
                    .step_by(2)
                    .flatten()
                    .copied()
                    .collect();
                self.values = kept;
                self.stride *= 2;
            }
        }
        self.offered += 1;
    }

    /// Rows kept.
    pub fn len(&self) -> usize {
        self.values.len() / self.n_dims.max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Rows offered so far (kept or not).
    pub fn offered(&self) -> usize {
        self.offered
    }

    /// One kept row per `stride` offered rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Kept rows, row-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

/// Resamples `rows` (row-major, `n_dims` per row, at least one row) to `n_out` rows evenly
/// spaced from the first to the last, interpolating linearly between neighbours.
pub fn resample_rows(rows: &[f32], n_dims: usize, n_out: usize) -> Vec<f32> {
    let n_in = rows.len().checked_div(n_dims).unwrap_or(0);
    let mut out = Vec::with_capacity(n_out * n_dims);
    if n_in == 0 {
        return out;
    }
    for j in 0..n_out {
        let t = if n_out > 1 {
            j as f64 * (n_in - 1) as f64 / (n_out - 1) as f64
        } else {
            (n_in - 1) as f64
        };
        let i0 = (t.floor() as usize).min(n_in - 1);
        let i1 = (i0 + 1).min(n_in - 1);
        let w = (t - i0 as f64) as f32;
        let (a, b) = (
            &rows[i0 * n_dims..(i0 + 1) * n_dims],
            &rows[i1 * n_dims..(i1 + 1) * n_dims],
        );
        out.extend(a.iter().zip(b).map(|(x, y)| x + w * (y - x)));
    }
    out
}

/// What a capture thread gives back when stopped.
pub struct Captured<S> {
    /// The device, back from the thread.
    pub device: S,
    pub buffer: DecimatingBuffer,
    /// The device reported the end of its data (closed bus, finite frame source).
    pub ended: bool,
    /// The error that stopped the capture early, if any.
    pub error: Option<HalError>,
}

/// One sample from the device into `row`; `Ok(false)` when the device has no more data.
pub type StepFn<S> = dyn FnMut(&mut S, &mut [f32]) -> Result<bool, HalError> + Send;

/// A capture thread that owns a device and reads samples until stopped (or the device ends or
/// fails).
pub struct StreamCapture<S> {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<Captured<S>>,
}

impl<S: Send + 'static> StreamCapture<S> {
    /// Starts reading `device` with `step` into a buffer of `capacity` rows of `n_dims`.
    pub fn start(
        mut device: S,
        n_dims: usize,
        capacity: usize,
        mut step: Box<StepFn<S>>,
    ) -> Result<Self, HalError> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("tap-capture".into())
            .spawn(move || {
                let mut buffer = DecimatingBuffer::new(n_dims, capacity);
                let mut row = vec![0f32; n_dims];
                let (mut ended, mut error) = (false, None);
                while !flag.load(Ordering::Acquire) {
                    match step(&mut device, &mut row) {
                        Ok(true) => buffer.push(&row),
                        Ok(false) => {
                            ended = true;
                            break;
                        }
                        Err(e) => {
                            error = Some(e);
                            break;
                        }
                    }
                }
                Captured {
                    device,
                    buffer,
                    ended,
                    error,
                }
            })
            .map_err(|e| HalError::Config(format!("cannot start the capture thread: {e}")))?;
        Ok(Self { stop, handle })
    }

    /// The thread has stopped by itself (device ended or failed).
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Stops the thread (after the sample it is reading) and takes the device and samples back.
    /// A panic in the thread is an error: the device is then lost.
    pub fn stop(self) -> Result<Captured<S>, HalError> {
        self.stop.store(true, Ordering::Release);
        self.handle.join().map_err(|_| {
            HalError::Device(DeviceError::Disconnected {
                device: "capture thread".into(),
                reason: "the capture thread panicked; the sensor is lost".into(),
            })
        })
    }
}

/// Where a streaming sensor's device is: idle with the caller, or inside a capture thread.
enum State<S> {
    Idle(S),
    Capturing(StreamCapture<S>),
    /// The device was lost (a panicked capture thread).
    Lost,
}

/// Holds a device for a streaming `TactileSensor`: start, stop and the fallback to reading at
/// the bottom when `record_tap` comes without `begin_tap`.
pub(crate) struct Streamer<S> {
    state: State<S>,
    name: String,
    n_dims: usize,
    capacity: usize,
}

impl<S: Send + 'static> Streamer<S> {
    pub(crate) fn new(device: S, name: String, n_dims: usize, capacity: usize) -> Self {
        Self {
            state: State::Idle(device),
            name,
            n_dims,
            capacity: capacity.max(2),
        }
    }

    fn lost(&self) -> DeviceError {
        DeviceError::Disconnected {
            device: self.name.clone(),
            reason: "the sensor was lost by a failed capture thread".into(),
        }
    }

    pub(crate) fn device_mut(&mut self) -> Result<&mut S, DeviceError> {
        self.finish_capture()?;
        let lost = self.lost();
        match &mut self.state {
            State::Idle(d) => Ok(d),
            _ => Err(lost),
        }
    }

    pub(crate) fn into_device(mut self) -> Result<S, DeviceError> {
        self.finish_capture()?;
        match self.state {
            State::Idle(d) => Ok(d),
            _ => Err(DeviceError::Disconnected {
                device: self.name,
                reason: "the sensor was lost by a failed capture thread".into(),
            }),
        }
    }

    pub(crate) fn is_capturing(&self) -> bool {
        matches!(self.state, State::Capturing(_))
    }

    /// The capture thread stopped by itself (or there is none).
    pub(crate) fn capture_finished(&self) -> bool {
        match &self.state {
            State::Capturing(c) => c.is_finished(),
            _ => true,
        }
    }

    /// Stops a running capture, if any, puts the device back and returns what it captured.
    fn finish_capture(&mut self) -> Result<Option<Finished>, DeviceError> {
        match std::mem::replace(&mut self.state, State::Lost) {
            State::Capturing(c) => {
                let captured = c.stop().map_err(|e| e.into_device_error(&self.name))?;
                self.state = State::Idle(captured.device);
                Ok(Some(Finished {
                    buffer: captured.buffer,
                    ended: captured.ended,
                    error: captured.error,
                }))
            }
            other => {
                self.state = other;
                Ok(None)
            }
        }
    }

    /// Starts capturing: any earlier capture (a tap that failed before `record_tap`) is
    /// discarded, `prepare` readies the device, then the thread reads it with `step`.
    pub(crate) fn begin(
        &mut self,
        prepare: impl FnOnce(&mut S),
        step: Box<StepFn<S>>,
    ) -> Result<(), DeviceError> {
        self.finish_capture()?;
        let State::Idle(mut device) = std::mem::replace(&mut self.state, State::Lost) else {
            return Err(self.lost());
        };
        prepare(&mut device);
        let capture = StreamCapture::start(device, self.n_dims, self.capacity, step)
            .map_err(|e| e.into_device_error(&self.name))?;
        self.state = State::Capturing(capture);
        Ok(())
    }

    /// Ends the capture and returns its samples resampled to `n_samples`. Without a capture
    /// (no `begin_tap`), or when it caught no sample, `fallback` records at the bottom.
    pub(crate) fn end(
        &mut self,
        n_samples: usize,
        fallback: impl FnOnce(&mut S, usize) -> Result<Tap, HalError>,
    ) -> Result<Tap, DeviceError> {
        if n_samples == 0 {
            return Err(DeviceError::Malformed {
                device: self.name.clone(),
                reason: "a tap needs at least one sample".into(),
            });
        }
        let finished = self.finish_capture()?;
        if let Some(Finished { error: Some(e), .. }) = finished {
            return Err(e.into_device_error(&self.name));
        }
        match finished {
            Some(f) if !f.buffer.is_empty() => {
                if f.ended {
                    tracing::warn!(
                        "{}: the device ended during the press; the tap uses the {} samples before",
                        self.name,
                        f.buffer.len()
                    );
                }
                let values = resample_rows(f.buffer.values(), self.n_dims, n_samples);
                Tap::new(n_samples, self.n_dims, values).map_err(|e| DeviceError::Malformed {
                    device: self.name.clone(),
                    reason: e.to_string(),
                })
            }
            _ => {
                let name = self.name.clone();
                let device = self.device_mut()?;
                fallback(device, n_samples).map_err(|e| e.into_device_error(&name))
            }
        }
    }
}

/// A stopped capture's samples, the device back in the streamer.
struct Finished {
    buffer: DecimatingBuffer,
    ended: bool,
    error: Option<HalError>,
}

/// A [`TacTipSensor`] that streams frames during the press (see the module docs): `begin_tap`
/// hands the sensor to a capture thread that detects and tracks every frame the source
/// delivers; `record_tap` stops it and resamples the tracked displacements to `n_samples`.
/// Without a preceding `begin_tap` (e.g. a tap taken while staying pressed), `record_tap` reads
/// `n_samples` frames at the bottom as the plain sensor does.
pub struct StreamingTacTip<F> {
    streamer: Streamer<TacTipSensor<F>>,
    name: String,
    n_dims: usize,
}

impl<F: FrameSource + Send + 'static> StreamingTacTip<F> {
    /// Wraps a calibrated sensor; `capacity` bounds the frames kept per tap
    /// ([`DEFAULT_CAPACITY`] is plenty for a press of a few seconds at camera rates).
    pub fn new(sensor: TacTipSensor<F>, capacity: usize) -> Self {
        let name = format!("{} (streaming)", sensor.name());
        let n_dims = sensor.n_dims();
        Self {
            streamer: Streamer::new(sensor, name.clone(), n_dims, capacity),
            name,
            n_dims,
        }
    }

    /// The wrapped sensor (stops a running capture first).
    pub fn sensor_mut(&mut self) -> Result<&mut TacTipSensor<F>, DeviceError> {
        self.streamer.device_mut()
    }

    /// Stops a running capture and returns the plain sensor.
    pub fn into_inner(self) -> Result<TacTipSensor<F>, DeviceError> {
        self.streamer.into_device()
    }

    /// A capture is running (between `begin_tap` and `record_tap`).
    pub fn is_capturing(&self) -> bool {
        self.streamer.is_capturing()
    }

    /// The capture thread has stopped by itself: the source ended or failed (or no capture).
    pub fn capture_finished(&self) -> bool {
        self.streamer.capture_finished()
    }
}

impl<F: FrameSource + Send + 'static> TactileSensor for StreamingTacTip<F> {
    fn name(&self) -> &str {
        &self.name
    }

    fn n_dims(&self) -> usize {
        self.n_dims
    }

    /// Starts tracking from the reference layout in a capture thread.
    fn begin_tap(&mut self, _context: &TapContext) -> Result<(), DeviceError> {
        self.streamer.begin(
            |s| s.tracker_mut().reset(),
            Box::new(|s: &mut TacTipSensor<F>, row: &mut [f32]| {
                Ok(match s.step()? {
                    Some(_) => {
                        s.tracker().write_displacements(row);
                        true
                    }
                    None => false,
                })
            }),
        )
    }

    /// The frames tracked since `begin_tap`, resampled to `context.n_samples`.
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        self.streamer
            .end(context.n_samples, |s, n| s.record_frames(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactip::{
        hex_lattice, render_frame, DetectorConfig, MemorySource, RenderConfig, TrackerConfig,
    };
    use activetouch_devices::Pose;

    /// A reference frame, then a press whose uniform shift grows by 0.5 px per frame.
    fn pressing_sensor(n_press: usize) -> TacTipSensor<MemorySource> {
        let pins = hex_lattice(10, 17.0, [322.3, 241.6]);
        let config = RenderConfig::default();
        let mut frames = vec![render_frame(&pins, &config, 1).unwrap()];
        for t in 0..n_press {
            let shift = 0.5 * t as f32;
            let moved: Vec<[f32; 2]> = pins.iter().map(|p| [p[0] + shift, p[1]]).collect();
            frames.push(render_frame(&moved, &config, 10 + t as u64).unwrap());
        }
        TacTipSensor::calibrate(
            MemorySource::new(frames),
            DetectorConfig::default(),
            TrackerConfig::default(),
            Some(331),
        )
        .unwrap()
    }

    fn mean_dx(tap: &Tap, j: usize) -> f32 {
        let s = tap.sample(j);
        s.chunks(2).map(|d| d[0]).sum::<f32>() / (s.len() / 2) as f32
    }

    #[test]
    fn the_tactip_press_is_streamed_from_the_synthetic_frames() {
        let mut s = StreamingTacTip::new(pressing_sensor(9), DEFAULT_CAPACITY);
        let context = TapContext {
            pose: Pose::identity(),
            n_samples: 5,
        };
        s.begin_tap(&context).unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        while !s.capture_finished() {
            assert!(std::time::Instant::now() < deadline, "capture never ended");
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        let tap = s.record_tap(&context).unwrap();
        assert_eq!((tap.n_samples(), tap.n_dims()), (5, 662));
        // Nine frames with shifts 0, 0.5, …, 4 px resampled to five: 0, 1, 2, 3, 4 px.
        for (j, want) in [0.0f32, 1.0, 2.0, 3.0, 4.0].iter().enumerate() {
            let got = mean_dx(&tap, j);
            assert!(
                (got - want).abs() < 0.05,
                "sample {j}: {got} px, want {want}"
            );
        }
        // The source has ended: a tap read at the bottom says so.
        let err = s
            .record_tap(&context)
            .expect_err("no frames are left for a bottom read");
        assert!(err.to_string().contains("frame source ended"), "{err}");
    }

    #[test]
    fn resampling_keeps_the_ends_and_interpolates() {
        let rows = [0.0, 10.0, 1.0, 20.0, 2.0, 40.0];
        assert_eq!(
            resample_rows(&rows, 2, 5),
            vec![0.0, 10.0, 0.5, 15.0, 1.0, 20.0, 1.5, 30.0, 2.0, 40.0]
        );
        assert_eq!(resample_rows(&rows, 2, 2), vec![0.0, 10.0, 2.0, 40.0]);
        assert_eq!(
            resample_rows(&rows[..2], 2, 3),
            vec![0.0, 10.0, 0.0, 10.0, 0.0, 10.0]
        );
        assert!(resample_rows(&[], 2, 3).is_empty());
    }

    #[test]
    fn a_full_buffer_halves_its_rate_and_spans_the_whole_stream() {
        let mut b = DecimatingBuffer::new(1, 8);
        for k in 0..100 {
            b.push(&[k as f32]);
            assert!(b.len() < 8, "bounded");
        }
        assert_eq!(b.offered(), 100);
        assert_eq!(b.stride(), 16);
        // Every kept row is an offered row on the current stride, from the first one on.
        let kept: Vec<f32> = b.values().to_vec();
        assert_eq!(kept, vec![0.0, 16.0, 32.0, 48.0, 64.0, 80.0, 96.0]);
    }

    #[test]
    fn capture_thread_reads_until_the_device_ends_and_gives_it_back() {
        let capture = StreamCapture::start(
            0u32,
            1,
            64,
            Box::new(|n: &mut u32, row: &mut [f32]| {
                *n += 1;
                row[0] = *n as f32;
                Ok(*n <= 10)
            }),
        )
        .unwrap();
        while !capture.is_finished() {
            std::thread::yield_now();
        }
        let c = capture.stop().unwrap();
        assert_eq!(c.device, 11);
        assert!(c.ended && c.error.is_none());
        assert_eq!(c.buffer.len(), 10);
    }
}
