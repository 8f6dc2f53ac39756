//! The perceptual classes: a location axis (mm) × an identity axis (degrees, circular).

use serde::{Deserialize, Serialize};

use crate::PerceptionError;

/// The perceptual classes of a task: a location axis (values in mm, strictly increasing) × an
/// identity axis (angles in degrees, circular; a single entry for location-only tasks).
///
/// Class order everywhere in this crate (likelihood vectors, beliefs, `loglik` arrays of shape
/// `[n_taps, n_locations, n_identities]`): `class = location * n_identities + identity`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassGrid {
    locations_mm: Vec<f64>,
    identities_deg: Vec<f64>,
}

/// Wraps an angle difference in degrees to [-180, 180).
pub fn wrap_angle_deg(delta_deg: f64) -> f64 {
    (delta_deg + 180.0).rem_euclid(360.0) - 180.0
}

impl ClassGrid {
    /// Validates: at least one location and one identity, all values finite, locations strictly
    /// increasing, identities distinct modulo 360°.
    pub fn new(locations_mm: Vec<f64>, identities_deg: Vec<f64>) -> Result<Self, PerceptionError> {
        if locations_mm.is_empty() {
            return Err(PerceptionError::InvalidGrid(
                "the location axis (locations_mm) is empty".into(),
            ));
        }
        if identities_deg.is_empty() {
            return Err(PerceptionError::InvalidGrid(
                "the identity axis (identities_deg) is empty; use [0.0] for location-only tasks"
                    .into(),
            ));
        }
        if let Some(i) = locations_mm.iter().position(|v| !v.is_finite()) {
            return Err(PerceptionError::InvalidGrid(format!(
                "locations_mm[{i}] = {} is not finite",
                locations_mm[i]
            )));
        }
        if let Some(i) = identities_deg.iter().position(|v| !v.is_finite()) {
            return Err(PerceptionError::InvalidGrid(format!(
                "identities_deg[{i}] = {} is not finite",
                identities_deg[i]
            )));
        }
        if let Some(i) = locations_mm.windows(2).position(|w| w[1] <= w[0]) {
            return Err(PerceptionError::InvalidGrid(format!(
                "locations_mm must be strictly increasing, but locations_mm[{}] = {} follows {}",
                i + 1,
                locations_mm[i + 1],
                locations_mm[i]
            )));
        }
        for a in 0..identities_deg.len() {
            for b in a + 1..identities_deg.len() {
                if wrap_angle_deg(identities_deg[a] - identities_deg[b]).abs() < 1e-9 {
                    return Err(PerceptionError::InvalidGrid(format!(
                        "identities_deg[{a}] = {} and identities_deg[{b}] = {} are the same angle",
                        identities_deg[a], identities_deg[b]
                    )));
                }
            }
        }
        Ok(Self {
            locations_mm,
            identities_deg,
        })
    }

    /// A regular grid: `n_loc` locations from `loc_start_mm` in steps of `loc_step_mm`, and
    /// `n_id` identities from `id_start_deg` in steps of `id_step_deg`.
    pub fn regular(
        loc_start_mm: f64,
        loc_step_mm: f64,
        n_loc: usize,
        id_start_deg: f64,
        id_step_deg: f64,
        n_id: usize,
    ) -> Result<Self, PerceptionError> {
        Self::new(
            (0..n_loc)
                .map(|l| loc_start_mm + l as f64 * loc_step_mm)
                .collect(),
            (0..n_id)
                .map(|i| id_start_deg + i as f64 * id_step_deg)
                .collect(),
        )
    }

    /// A location-only grid (one identity at 0°).
    pub fn locations_only(locations_mm: Vec<f64>) -> Result<Self, PerceptionError> {
        Self::new(locations_mm, vec![0.0])
    }

    pub fn n_locations(&self) -> usize {
        self.locations_mm.len()
    }

    /// 1 for location-only tasks.
    pub fn n_identities(&self) -> usize {
        self.identities_deg.len()
    }

    pub fn n_classes(&self) -> usize {
        self.locations_mm.len() * self.identities_deg.len()
    }

    pub fn locations_mm(&self) -> &[f64] {
        &self.locations_mm
    }

    pub fn identities_deg(&self) -> &[f64] {
        &self.identities_deg
    }

    /// `location * n_identities + identity`: THE class order of this crate.
    pub fn class_index(&self, location: usize, identity: usize) -> usize {
        location * self.identities_deg.len() + identity
    }

    /// Inverse of [`ClassGrid::class_index`]: `(location, identity)`.
    pub fn class_labels(&self, class: usize) -> (usize, usize) {
        let n_id = self.identities_deg.len();
        (class / n_id, class % n_id)
    }

    /// Index of the location nearest to `location_mm` (the lower one on a tie).
    pub fn nearest_location(&self, location_mm: f64) -> usize {
        let mut best = 0;
        for (l, &x) in self.locations_mm.iter().enumerate() {
            if (x - location_mm).abs() < (self.locations_mm[best] - location_mm).abs() {
                best = l;
            }
        }
        best
    }

    /// Index of the identity nearest to `angle_deg`, circularly (the lower index on a tie).
    pub fn nearest_identity(&self, angle_deg: f64) -> usize {
        let mut best = 0;
        let dist = |a: f64| wrap_angle_deg(a - angle_deg).abs();
        for (i, &a) in self.identities_deg.iter().enumerate() {
            if dist(a) < dist(self.identities_deg[best]) {
                best = i;
            }
        }
        best
    }

    /// Mean spacing of the location axis in mm (`(last − first) / (n − 1)`; 1.0 for a single
    /// location, where no move between classes exists).
    pub fn location_step_mm(&self) -> f64 {
        let n = self.locations_mm.len();
        if n < 2 {
            1.0
        } else {
            (self.locations_mm[n - 1] - self.locations_mm[0]) / (n - 1) as f64
        }
    }

    /// The location range κ_r of the visual prior (exploration paper eq. 9): the span covered by
    /// the classes, `n_locations × location_step_mm` (20 classes of 1 mm span 20 mm).
    pub fn location_range_mm(&self) -> f64 {
        self.locations_mm.len() as f64 * self.location_step_mm()
    }

    /// The location class half-way along the axis (nearest to the mid-point of first and last).
    pub fn centre_location(&self) -> usize {
        let n = self.locations_mm.len();
        self.nearest_location(0.5 * (self.locations_mm[0] + self.locations_mm[n - 1]))
    }

    /// Absolute circular difference between two identity classes in degrees (0..=180).
    pub fn identity_error_deg(&self, a: usize, b: usize) -> f64 {
        wrap_angle_deg(self.identities_deg[a] - self.identities_deg[b]).abs()
    }

    /// Absolute difference between two location classes in mm.
    pub fn location_error_mm(&self, a: usize, b: usize) -> f64 {
        (self.locations_mm[a] - self.locations_mm[b]).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_order_and_labels_round_trip() {
        let g = ClassGrid::regular(0.0, 1.0, 18, 0.0, 5.0, 72).unwrap();
        assert_eq!(g.n_classes(), 1296);
        assert_eq!(g.class_index(3, 7), 3 * 72 + 7);
        for c in [0, 1, 71, 72, 1295] {
            let (l, i) = g.class_labels(c);
            assert_eq!(g.class_index(l, i), c);
        }
    }

    #[test]
    fn nearest_identity_is_circular() {
        let g = ClassGrid::regular(0.0, 1.0, 2, 0.0, 5.0, 72).unwrap();
        assert_eq!(g.nearest_identity(358.0), 0);
        assert_eq!(g.nearest_identity(-6.0), 71);
        assert_eq!(g.nearest_identity(12.0), 2);
        assert!((g.identity_error_deg(0, 71) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_axes() {
        assert!(ClassGrid::new(vec![], vec![0.0]).is_err());
        assert!(ClassGrid::new(vec![1.0, 1.0], vec![0.0]).is_err());
        assert!(ClassGrid::new(vec![f64::NAN], vec![0.0]).is_err());
        let e = ClassGrid::new(vec![0.0], vec![0.0, 360.0]).unwrap_err();
        assert!(e.to_string().contains("same angle"), "{e}");
    }

    #[test]
    fn wrap_angle() {
        assert_eq!(wrap_angle_deg(190.0), -170.0);
        assert_eq!(wrap_angle_deg(-190.0), 170.0);
        assert_eq!(wrap_angle_deg(0.0), 0.0);
    }
}
