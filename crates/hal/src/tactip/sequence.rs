//! Tracking a whole frame sequence against a reference frame (the `pins track` command).

use super::{
    process_frame, DetectorConfig, FrameSource, GrayFrame, Pin, PinDetector, PinReference,
    PinTracker, TrackStep, TrackerConfig,
};
use crate::HalError;
use activetouch_perception::npy::{NpyArray, NpyData};

/// Pin tracks of a sequence: per frame and pin the position, the displacement from the
/// reference and whether the pin was matched (else it kept its previous position).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackResult {
    pub reference: PinReference,
    pub n_frames: usize,
    /// `[n_frames][n_pins][2]` px, row-major.
    pub positions: Vec<f32>,
    /// `[n_frames][n_pins][2]` px, row-major.
    pub displacements: Vec<f32>,
    /// `[n_frames][n_pins]`, 1 = matched in that frame.
    pub matched: Vec<u8>,
    pub steps: Vec<TrackStep>,
}

impl TrackResult {
    /// Arrays for an `.npz`: `reference` f32 [n_pins, 2], `positions` and `displacements` f32
    /// [n_frames, n_pins, 2], `matched` u8 [n_frames, n_pins].
    pub fn npz_arrays(&self) -> Vec<(&'static str, NpyArray)> {
        let n = self.reference.n_pins();
        vec![
            (
                "reference",
                NpyArray::new(
                    vec![n, 2],
                    NpyData::F32(self.reference.positions.iter().flatten().copied().collect()),
                ),
            ),
            (
                "positions",
                NpyArray::new(
                    vec![self.n_frames, n, 2],
                    NpyData::F32(self.positions.clone()),
                ),
            ),
            (
                "displacements",
                NpyArray::new(
                    vec![self.n_frames, n, 2],
                    NpyData::F32(self.displacements.clone()),
                ),
            ),
            (
                "matched",
                NpyArray::new(vec![self.n_frames, n], NpyData::U8(self.matched.clone())),
            ),
        ]
    }
}

/// Detects the pins of `reference_frame` (checking `expected_pins`), fixes the dome found in it,
/// then tracks every frame of `frames`. An error names the frame index (0-based).
pub fn track_frames<F: FrameSource>(
    reference_frame: &GrayFrame,
    frames: &mut F,
    detector_config: DetectorConfig,
    tracker_config: TrackerConfig,
    expected_pins: Option<usize>,
) -> Result<TrackResult, HalError> {
    let mut detector = PinDetector::new(detector_config)?;
    let dome = detector.find_dome(reference_frame)?;
    detector.set_dome(Some(dome));
    let reference = PinReference::from_frame(&mut detector, reference_frame, expected_pins)?;
    let mut tracker = PinTracker::new(reference.clone(), tracker_config)?;
    let n = reference.n_pins();
    let mut result = TrackResult {
        reference,
        n_frames: 0,
        positions: Vec::new(),
        displacements: Vec::new(),
        matched: Vec::new(),
        steps: Vec::new(),
    };
    let mut detections: Vec<Pin> = Vec::new();
    let mut row = vec![0f32; 2 * n];
    let mut index = 0u64;
    while let Some(frame) = frames.next_frame()? {
        let step = process_frame(&mut detector, &mut tracker, &mut detections, &frame, index)
            .map_err(|e| match e {
                HalError::PinLost { .. } => HalError::Reference(format!("frame {index}: {e}")),
                other => other,
            })?;
        result
            .positions
            .extend(tracker.positions().iter().flatten().copied());
        tracker.write_displacements(&mut row);
        result.displacements.extend_from_slice(&row);
        result
            .matched
            .extend(tracker.matched().iter().map(|&m| m as u8));
        result.steps.push(step);
        result.n_frames += 1;
        index += 1;
    }
    Ok(result)
}
