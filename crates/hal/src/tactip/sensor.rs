//! [`TacTipSensor`]: camera frames → tracked pins → a `Tap` of pin displacements.

use super::{
    DetectorConfig, FrameSource, GrayFrame, Pin, PinDetector, PinReference, PinTracker, TrackStep,
    TrackerConfig,
};
use crate::HalError;
use activetouch_devices::{DeviceError, TactileSensor, TapContext};
use activetouch_perception::Tap;

/// A TacTip read through a camera: detects and tracks every pin of a reference (no-contact)
/// frame, and records taps as `n_samples × 2·n_pins` displacements in pixels, interleaved
/// `dx0, dy0, dx1, dy1, …` per sample.
pub struct TacTipSensor<F> {
    name: String,
    source: F,
    detector: PinDetector,
    tracker: PinTracker,
    detections: Vec<Pin>,
    frames_seen: u64,
}

impl<F: FrameSource> TacTipSensor<F> {
    /// Takes the next frame of `source` as the no-contact reference: finds the dome once (the
    /// camera is fixed to it) and the pins, checking their count against `expected_pins`.
    pub fn calibrate(
        mut source: F,
        detector_config: DetectorConfig,
        tracker_config: TrackerConfig,
        expected_pins: Option<usize>,
    ) -> Result<Self, HalError> {
        let frame = source.next_frame()?.ok_or_else(|| {
            HalError::Reference(format!("{}: no frame for the reference", source.name()))
        })?;
        let mut detector = PinDetector::new(detector_config)?;
        let dome = detector.find_dome(&frame)?;
        detector.set_dome(Some(dome));
        let reference = PinReference::from_frame(&mut detector, &frame, expected_pins)?;
        Self::from_reference(source, detector, reference, tracker_config)
    }

    /// Builds the sensor from an existing reference; `detector` should have its dome fixed.
    pub fn from_reference(
        source: F,
        detector: PinDetector,
        reference: PinReference,
        tracker_config: TrackerConfig,
    ) -> Result<Self, HalError> {
        let tracker = PinTracker::new(reference, tracker_config)?;
        Ok(Self {
            name: format!("tactip({})", source.name()),
            source,
            detector,
            tracker,
            detections: Vec::new(),
            frames_seen: 0,
        })
    }

    pub fn n_pins(&self) -> usize {
        self.tracker.n_pins()
    }

    pub fn tracker(&self) -> &PinTracker {
        &self.tracker
    }

    pub fn tracker_mut(&mut self) -> &mut PinTracker {
        &mut self.tracker
    }

    pub fn reference(&self) -> &PinReference {
        self.tracker.reference()
    }

    /// The detections of the last processed frame.
    pub fn detections(&self) -> &[Pin] {
        &self.detections
    }

    /// Detects and tracks one frame. Refuses frames of another size than the reference and
    /// frames where fewer than a quarter of the pins are visible (blank, covered, wrong camera).
    pub fn process_frame(&mut self, frame: &GrayFrame) -> Result<TrackStep, HalError> {
        process_frame(
            &mut self.detector,
            &mut self.tracker,
            &mut self.detections,
            frame,
            self.frames_seen,
        )
        .inspect(|_| self.frames_seen += 1)
    }

    /// Reads the next frame from the source and processes it; `None` when the source ended.
    pub fn step(&mut self) -> Result<Option<TrackStep>, HalError> {
        match self.source.next_frame()? {
            Some(frame) => self.process_frame(&frame).map(Some),
            None => Ok(None),
        }
    }

    /// Reads `n_samples` frames now, tracking from the reference layout, into a tap.
    pub(crate) fn record_frames(&mut self, n_samples: usize) -> Result<Tap, HalError> {
        if n_samples == 0 {
            return Err(HalError::Config("a tap needs at least one sample".into()));
        }
        self.tracker.reset();
        let n_dims = 2 * self.n_pins();
        let mut values = vec![0f32; n_samples * n_dims];
        for (j, row) in values.chunks_exact_mut(n_dims).enumerate() {
            if self.step()?.is_none() {
                return Err(HalError::Device(DeviceError::Disconnected {
                    device: self.name.clone(),
                    reason: format!("frame source ended after {j} of {n_samples} samples"),
                }));
            }
            self.tracker.write_displacements(row);
        }
        Tap::new(n_samples, n_dims, values).map_err(|e| HalError::Config(e.to_string()))
    }
}

/// One detection + tracking step with the checks of [`TacTipSensor::process_frame`].
pub fn process_frame(
    detector: &mut PinDetector,
    tracker: &mut PinTracker,
    detections: &mut Vec<Pin>,
    frame: &GrayFrame,
    frame_index: u64,
) -> Result<TrackStep, HalError> {
    let reference = tracker.reference();
    if frame.width() != reference.width || frame.height() != reference.height {
        return Err(HalError::FrameSize(format!(
            "frame {frame_index} is {} × {} px, the reference is {} × {}",
            frame.width(),
            frame.height(),
            reference.width,
            reference.height
        )));
    }
    detector.detect_into(frame, detections)?;
    if detections.len() * 4 < tracker.n_pins() {
        return Err(HalError::BlankFrame(format!(
            "frame {frame_index}: only {} detections for {} pins (blank, covered or wrong camera?)",
            detections.len(),
            tracker.n_pins()
        )));
    }
    tracker.update(detections)
}

impl<F: FrameSource> TactileSensor for TacTipSensor<F> {
    fn name(&self) -> &str {
        &self.name
    }

    fn n_dims(&self) -> usize {
        2 * self.n_pins()
    }

    /// Records `context.n_samples` frames from the source, starting from the reference layout.
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        let name = self.name.clone();
        self.record_frames(context.n_samples)
            .map_err(|e| e.into_device_error(&name))
    }
}
