//! The edge frame the follower reasons in, and contour-closure detection.
//!
//! **Convention.** An edge angle θ (degrees) is the direction of the edge tangent
//! `t = (cos θ, sin θ)` oriented so that the object lies on its *left*; following the tangent
//! therefore goes counter-clockwise around an outline. The outward normal is
//! `n = (sin θ, −cos θ)` (t rotated by −90°). The radial displacement `r` (mm) is the signed
//! distance of the sensor centre from the edge along `n`: `r > 0` in free space, `r < 0` on the
//! object, `r = 0` centred on the edge. A [`RadialAxis`] maps a perception grid's location
//! values onto `r`, so that datasets with any location convention can drive the same loop.

use serde::{Deserialize, Serialize};

/// Wraps an angle to (−180°, 180°].
pub fn wrap_deg(angle_deg: f64) -> f64 {
    let a = angle_deg.rem_euclid(360.0);
    if a > 180.0 {
        a - 360.0
    } else {
        a
    }
}

/// Unit tangent `(cos θ, sin θ)` of an edge at angle θ.
pub fn tangent(angle_deg: f64) -> [f64; 2] {
    let r = angle_deg.to_radians();
    [r.cos(), r.sin()]
}

/// Unit outward normal `(sin θ, −cos θ)` of an edge at angle θ (object on the tangent's left).
pub fn outward_normal(angle_deg: f64) -> [f64; 2] {
    let r = angle_deg.to_radians();
    [r.sin(), -r.cos()]
}

/// Maps a grid's location values (mm) to the radial displacement `r` (mm) of the edge frame:
/// `r = outward_sign · (location − edge_location_mm)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadialAxis {
    /// Location value at which the sensor is centred on the edge.
    pub edge_location_mm: f64,
    /// +1 when larger location values are further into free space, −1 when further onto the object.
    pub outward_sign: f64,
}

impl RadialAxis {
    pub fn radial_mm(&self, location_mm: f64) -> f64 {
        self.outward_sign * (location_mm - self.edge_location_mm)
    }
    pub fn location_mm(&self, radial_mm: f64) -> f64 {
        self.edge_location_mm + radial_mm / self.outward_sign
    }
    /// Number of location classes the belief shifts when the sensor moves `radial_move_mm` along
    /// the outward normal (the sensor's own `r` grows by the move).
    pub fn shift_classes(&self, radial_move_mm: f64, location_step_mm: f64) -> i64 {
        (self.outward_sign * radial_move_mm / location_step_mm).round() as i64
    }
}

/// Detects that an edge follower has gone once around a closed outline.
///
/// It integrates the turning of the decided edge angles (each change wrapped to ±180°, so the
/// sum is the tangent's winding) and declares the contour closed when the accumulated turning has
/// reached `min_turning_deg` *and* the sensor is back within `radius_mm` of the start of its
/// path — any decision made while the turning was still below 90°, so that a transient at the
/// start (e.g. settling from the given start point onto the perceived edge) does not prevent
/// closure. Turning is a property of any simple closed curve (±360° for convex and
/// non-convex outlines alike), and the radius scales with the step, so nothing here depends on
/// an outline's shape or size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosureTracker {
    pub min_turning_deg: f64,
    pub radius_mm: f64,
    start_mm: Option<[f64; 2]>,
    last_angle_deg: Option<f64>,
    turning_deg: f64,
    path_mm: f64,
    last_mm: Option<[f64; 2]>,
    #[serde(default)]
    early_mm: Vec<[f64; 2]>,
}

impl ClosureTracker {
    /// `radius_mm` is typically one exploratory step plus a few millimetres of perceptual slack.
    pub fn new(min_turning_deg: f64, radius_mm: f64) -> Self {
        Self {
            min_turning_deg,
            radius_mm,
            start_mm: None,
            last_angle_deg: None,
            turning_deg: 0.0,
            path_mm: 0.0,
            last_mm: None,
            early_mm: Vec::new(),
        }
    }

    /// Default for an exploratory step: 300° of turning, back within `step + 2 mm` of the start.
    pub fn for_step(step_mm: f64) -> Self {
        Self::new(300.0, step_mm.abs() + 2.0)
    }

    /// Records a decision (edge angle at the sensor position) and returns whether the contour is
    /// now closed.
    pub fn update(&mut self, position_mm: [f64; 2], angle_deg: f64) -> bool {
        if let Some(last) = self.last_angle_deg {
            self.turning_deg += wrap_deg(angle_deg - last);
        }
        if let Some(last) = self.last_mm {
            self.path_mm += dist(last, position_mm);
        }
        self.last_angle_deg = Some(angle_deg);
        self.last_mm = Some(position_mm);
        self.start_mm.get_or_insert(position_mm);
        if self.turning_deg.abs() < 90.0 {
            self.early_mm.push(position_mm);
        }
        self.turning_deg.abs() >= self.min_turning_deg
            && self
                .early_mm
                .iter()
                .any(|&e| dist(e, position_mm) <= self.radius_mm)
            && self.path_mm > 2.0 * self.radius_mm
    }

    /// Accumulated signed turning (degrees; positive = counter-clockwise).
    pub fn turning_deg(&self) -> f64 {
        self.turning_deg
    }
    /// Path length between decisions so far (mm).
    pub fn path_mm(&self) -> f64 {
        self.path_mm
    }
    pub fn start_mm(&self) -> Option<[f64; 2]> {
        self.start_mm
    }
}

pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_in_half_open_range() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(720.0), 0.0);
    }

    #[test]
    fn normal_points_away_from_the_left_side() {
        // Rightmost point of a CCW circle: tangent +y, outward +x.
        let n = outward_normal(90.0);
        assert!((n[0] - 1.0).abs() < 1e-12 && n[1].abs() < 1e-12);
    }

    #[test]
    fn radial_axis_round_trips_and_shifts() {
        let ax = RadialAxis {
            edge_location_mm: 9.0,
            outward_sign: -1.0,
        };
        assert_eq!(ax.radial_mm(7.0), 2.0);
        assert_eq!(ax.location_mm(2.0), 7.0);
        // Moving 2 mm outward lowers this grid's location by 2 classes of 1 mm.
        assert_eq!(ax.shift_classes(2.0, 1.0), -2);
    }

    fn trace(points: &[[f64; 2]], tracker: &mut ClosureTracker) -> Option<usize> {
        // Walk the polygon twice, one decision per vertex, angle of the outgoing segment.
        let n = points.len();
        for k in 0..2 * n {
            let a = points[k % n];
            let b = points[(k + 1) % n];
            let angle = (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees();
            if tracker.update(a, angle) {
                return Some(k);
            }
        }
        None
    }

    #[test]
    fn closes_once_around_a_circle_not_before() {
        let pts: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let t = i as f64 / 40.0 * std::f64::consts::TAU;
                [20.0 * t.cos(), 20.0 * t.sin()]
            })
            .collect();
        let mut tr = ClosureTracker::for_step(3.1);
        // The last vertex before the start is already within one step of it.
        let k = trace(&pts, &mut tr).expect("closed");
        assert!((39..=40).contains(&k), "closed at {k}");
    }

    #[test]
    fn closes_around_a_non_convex_star() {
        let pts: Vec<[f64; 2]> = (0..60)
            .map(|i| {
                let t = i as f64 / 60.0 * std::f64::consts::TAU;
                let r = 25.0 + 8.0 * (5.0 * t).cos();
                [r * t.cos(), r * t.sin()]
            })
            .collect();
        let mut tr = ClosureTracker::for_step(3.0);
        let k = trace(&pts, &mut tr).expect("closed");
        assert!((59..=61).contains(&k), "closed at {k}");
    }
}
