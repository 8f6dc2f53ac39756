//! Pin identification against a reference frame and frame-to-frame tracking.
//!
//! As in the TacTip papers, each pin is matched to the nearest detection within a radius, and
//! keeps its previous position when there is none. The matching here is one-to-one: all
//! (pin, detection) pairs within the radius are taken in order of increasing distance, and a pair
//! is accepted only if neither side is taken yet — so two pins can never claim the same detection
//! or swap. Candidate pairs come from a uniform grid with cells of the radius' size, so a frame
//! costs O(pins + detections).

use super::{GrayFrame, Pin, PinDetector};
use crate::HalError;
use serde::{Deserialize, Serialize};

/// The no-contact pin layout that displacements are measured from. Pins are numbered in the
/// order of the reference frame's detections sorted by y, then x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinReference {
    /// Frame size the reference was taken at.
    pub width: usize,
    pub height: usize,
    /// Pin centres (px), pin `i` at `positions[i]`.
    pub positions: Vec<[f32; 2]>,
}

impl PinReference {
    /// Detects the pins of a no-contact frame. With `expected_pins`, a different count is an
    /// error that says how many were found.
    pub fn from_frame(
        detector: &mut PinDetector,
        frame: &GrayFrame,
        expected_pins: Option<usize>,
    ) -> Result<Self, HalError> {
        let pins = detector.detect(frame)?;
        Self::from_pins(frame.width(), frame.height(), &pins, expected_pins)
    }

    pub fn from_pins(
        width: usize,
        height: usize,
        pins: &[Pin],
        expected_pins: Option<usize>,
    ) -> Result<Self, HalError> {
        if pins.is_empty() {
            return Err(HalError::Reference(
                "no pins detected in the reference frame".into(),
            ));
        }
        if let Some(n) = expected_pins {
            if pins.len() != n {
                return Err(HalError::Reference(format!(
                    "expected {n} pins in the reference frame, detected {}",
                    pins.len()
                )));
            }
        }
        let mut positions: Vec<[f32; 2]> = pins.iter().map(|p| [p.x, p.y]).collect();
        positions.sort_by(|a, b| a[1].total_cmp(&b[1]).then(a[0].total_cmp(&b[0])));
        Ok(Self {
            width,
            height,
            positions,
        })
    }

    pub fn n_pins(&self) -> usize {
        self.positions.len()
    }

    /// Median nearest-neighbour distance between reference pins (the lattice pitch), px.
    pub fn pitch_px(&self) -> Option<f32> {
        let mut d = nearest_neighbour_distances(&self.positions);
        if d.is_empty() {
            return None;
        }
        let mid = d.len() / 2;
        Some(*d.select_nth_unstable_by(mid, f32::total_cmp).1)
    }
}

/// Distance from each point to its nearest other point (empty for fewer than 2 points).
pub fn nearest_neighbour_distances(points: &[[f32; 2]]) -> Vec<f32> {
    if points.len() < 2 {
        return Vec::new();
    }
    // O(n²) is fine: this runs once per reference, on a few hundred pins.
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            points
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt())
                .fold(f32::MAX, f32::min)
        })
        .collect()
}

/// Tracker settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Largest frame-to-frame motion of a pin (px); `None` = half the reference pitch.
    pub radius_px: Option<f32>,
    /// A pin unmatched for more consecutive frames than this is an error
    /// ([`HalError::PinLost`]); until then it keeps its last position.
    pub max_lost_frames: u32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            radius_px: None,
            max_lost_frames: 10,
        }
    }
}

/// What one tracking step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackStep {
    /// Pins matched to a detection in this frame.
    pub matched: usize,
    /// Pins that kept their previous position.
    pub lost: usize,
    /// Detections that matched no pin (specks, glints, ...).
    pub unmatched_detections: usize,
}

/// Follows every reference pin from frame to frame.
#[derive(Debug, Clone)]
pub struct PinTracker {
    reference: PinReference,
    config: TrackerConfig,
    radius_px: f32,
    current: Vec<[f32; 2]>,
    lost_for: Vec<u32>,
    matched_now: Vec<bool>,
    // Scratch, reused between frames.
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cursor: Vec<u32>,
    pairs: Vec<(f32, u32, u32)>,
    taken: Vec<bool>,
}

impl PinTracker {
    pub fn new(reference: PinReference, config: TrackerConfig) -> Result<Self, HalError> {
        let radius_px = match config.radius_px {
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                return Err(HalError::Config(format!(
                    "tracking radius_px must be positive, got {r}"
                )))
            }
            None => 0.5 * reference.pitch_px().unwrap_or(10.0),
        };
        let n = reference.n_pins();
        if n == 0 {
            return Err(HalError::Reference("the reference has no pins".into()));
        }
        Ok(Self {
            current: reference.positions.clone(),
            reference,
            config,
            radius_px,
            lost_for: vec![0; n],
            matched_now: vec![true; n],
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            cursor: Vec::new(),
            pairs: Vec::new(),
            taken: Vec::new(),
        })
    }

    pub fn reference(&self) -> &PinReference {
        &self.reference
    }

    pub fn radius_px(&self) -> f32 {
        self.radius_px
    }

    pub fn n_pins(&self) -> usize {
        self.current.len()
    }

    /// Current pin positions (px).
    pub fn positions(&self) -> &[[f32; 2]] {
        &self.current
    }

    /// Whether each pin was matched in the last frame.
    pub fn matched(&self) -> &[bool] {
        &self.matched_now
    }

    /// Puts every pin back at its reference position (e.g. between taps).
    pub fn reset(&mut self) {
        self.current.copy_from_slice(&self.reference.positions);
        self.lost_for.fill(0);
        self.matched_now.fill(true);
    }

    /// Writes the displacements from the reference, interleaved `dx0, dy0, dx1, dy1, …` (px),
    /// into `out` (length 2 × pins).
    pub fn write_displacements(&self, out: &mut [f32]) {
        for ((o, c), r) in out
            .chunks_exact_mut(2)
            .zip(&self.current)
            .zip(&self.reference.positions)
        {
            o[0] = c[0] - r[0];
            o[1] = c[1] - r[1];
        }
    }

    /// Displacements from the reference, interleaved `dx0, dy0, dx1, dy1, …` (px).
    pub fn displacements(&self) -> Vec<f32> {
        let mut out = vec![0.0; 2 * self.n_pins()];
        self.write_displacements(&mut out);
        out
    }

    /// Matches this frame's detections to the pins (one-to-one, within the radius).
    pub fn update(&mut self, detections: &[Pin]) -> Result<TrackStep, HalError> {
        let r = self.radius_px;
        let (w, h) = (self.reference.width.max(1), self.reference.height.max(1));
        let nx = (w as f32 / r).ceil() as usize + 1;
        let ny = (h as f32 / r).ceil() as usize + 1;
        let cell_of = |x: f32, y: f32| -> Option<(usize, usize)> {
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
            let cx = (x / r).floor();
            let cy = (y / r).floor();
            (cx >= 0.0 && cy >= 0.0 && (cx as usize) < nx && (cy as usize) < ny)
                .then_some((cx as usize, cy as usize))
        };
        // Counting sort of detections into cells.
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        for d in detections {
            if let Some((cx, cy)) = cell_of(d.x, d.y) {
                self.cell_start[cy * nx + cx + 1] += 1;
            }
        }
        for i in 1..self.cell_start.len() {
            self.cell_start[i] += self.cell_start[i - 1];
        }
        self.cell_items.clear();
        self.cell_items
            .resize(*self.cell_start.last().unwrap_or(&0) as usize, 0);
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start);
        for (k, d) in detections.iter().enumerate() {
            if let Some((cx, cy)) = cell_of(d.x, d.y) {
                let c = cy * nx + cx;
                self.cell_items[self.cursor[c] as usize] = k as u32;
                self.cursor[c] += 1;
            }
        }
        // Candidate pairs within the radius.
        self.pairs.clear();
        let r2 = r * r;
        for (i, p) in self.current.iter().enumerate() {
            let cx = (p[0] / r).floor() as isize;
            let cy = (p[1] / r).floor() as isize;
            for yy in cy - 1..=cy + 1 {
                for xx in cx - 1..=cx + 1 {
                    if xx < 0 || yy < 0 || xx as usize >= nx || yy as usize >= ny {
                        continue;
                    }
                    let c = yy as usize * nx + xx as usize;
                    for &k in &self.cell_items
                        [self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
                    {
                        let d = &detections[k as usize];
                        let (dx, dy) = (d.x - p[0], d.y - p[1]);
                        let dist2 = dx * dx + dy * dy;
                        if dist2 <= r2 {
                            self.pairs.push((dist2, i as u32, k));
                        }
                    }
                }
            }
        }
        self.pairs
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.matched_now.fill(false);
        self.taken.clear();
        self.taken.resize(detections.len(), false);
        let mut matched = 0;
        for &(_, i, k) in &self.pairs {
            let (i, k) = (i as usize, k as usize);
            if self.matched_now[i] || self.taken[k] {
                continue;
            }
            self.matched_now[i] = true;
            self.taken[k] = true;
            self.current[i] = [detections[k].x, detections[k].y];
            matched += 1;
        }
        let mut worst: Option<usize> = None;
        for i in 0..self.current.len() {
            if self.matched_now[i] {
                self.lost_for[i] = 0;
            } else {
                self.lost_for[i] += 1;
                if self.lost_for[i] > self.config.max_lost_frames
                    && worst.is_none_or(|j| self.lost_for[i] > self.lost_for[j])
                {
                    worst = Some(i);
                }
            }
        }
        if let Some(i) = worst {
            return Err(HalError::PinLost {
                pin: i,
                frames: self.lost_for[i],
                x: self.current[i][0],
                y: self.current[i][1],
            });
        }
        Ok(TrackStep {
            matched,
            lost: self.current.len() - matched,
            unmatched_detections: detections.len() - matched,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactip::hex_lattice;
    use proptest::prelude::*;

    fn pin(x: f32, y: f32) -> Pin {
        Pin {
            x,
            y,
            area_px: 50,
            contrast: 100.0,
        }
    }

    fn reference(points: Vec<[f32; 2]>) -> PinReference {
        PinReference::from_pins(
            640,
            480,
            &points.iter().map(|p| pin(p[0], p[1])).collect::<Vec<_>>(),
            None,
        )
        .unwrap()
    }

    #[test]
    fn two_pins_never_claim_one_detection() {
        let r = reference(vec![[100.0, 100.0], [110.0, 100.0]]);
        let mut t = PinTracker::new(
            r,
            TrackerConfig {
                radius_px: Some(8.0),
                max_lost_frames: 3,
            },
        )
        .unwrap();
        // One detection between both pins, nearer the second.
        let step = t.update(&[pin(106.0, 100.0)]).unwrap();
        assert_eq!((step.matched, step.lost), (1, 1));
        assert_eq!(t.positions()[0], [100.0, 100.0]);
        assert_eq!(t.positions()[1], [106.0, 100.0]);
        assert_eq!(t.matched(), &[false, true]);
    }

    #[test]
    fn bad_radius_and_empty_reference_are_refused() {
        let r = reference(vec![[1.0, 1.0], [5.0, 5.0]]);
        assert!(PinTracker::new(
            r,
            TrackerConfig {
                radius_px: Some(-1.0),
                max_lost_frames: 1
            }
        )
        .is_err());
        assert!(PinReference::from_pins(10, 10, &[], None).is_err());
    }

    proptest! {
        /// Pins moved by less than a third of the pitch, with detections shuffled, some missing
        /// and some spurious, are matched to their own detection and nothing else.
        #[test]
        fn matching_is_one_to_one_and_correct(
            seed_moves in proptest::collection::vec((-0.3f32..0.3, -0.3f32..0.3), 37),
            drop in proptest::collection::vec(any::<bool>(), 37),
            order in Just(()).prop_perturb(|_, mut rng| {
                let mut v: Vec<usize> = (0..37).collect();
                for i in (1..v.len()).rev() { v.swap(i, rng.random_range(0..=i)); }
                v
            }),
        ) {
            let pitch = 17.0;
            let base = hex_lattice(3, pitch, [320.0, 240.0]);
            let r = reference(base.clone());
            let mut t = PinTracker::new(r.clone(), TrackerConfig { radius_px: None, max_lost_frames: 5 }).unwrap();
            prop_assert!((t.radius_px() - pitch / 2.0).abs() < 1e-3);
            let moved: Vec<[f32; 2]> = r.positions.iter().zip(&seed_moves)
                .map(|(p, d)| [p[0] + d.0 * pitch, p[1] + d.1 * pitch]).collect();
            let mut dets: Vec<Pin> = order.iter().filter(|&&i| !drop[i]).map(|&i| pin(moved[i][0], moved[i][1])).collect();
            dets.push(pin(5.0, 5.0)); // a speck far away
            let step = t.update(&dets).unwrap();
            let kept = drop.iter().filter(|d| !**d).count();
            prop_assert_eq!(step.matched, kept);
            prop_assert_eq!(step.unmatched_detections, 1);
            for i in 0..37 {
                if drop[i] {
                    prop_assert_eq!(t.positions()[i], r.positions[i]);
                } else {
                    prop_assert_eq!(t.positions()[i], moved[i]);
                }
            }
        }
    }
}
