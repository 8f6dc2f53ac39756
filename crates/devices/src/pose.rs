use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid pose: position in millimetres and orientation as a unit quaternion.
///
/// On the wire (RAPID, EGM, files) the quaternion is scalar-first `(qw, qx, qy, qz)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position_mm: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    pub fn identity() -> Self {
        Self {
            position_mm: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        }
    }

    /// A pose at `(x, y, z)` mm with identity orientation.
    pub fn from_xyz_mm(x: f64, y: f64, z: f64) -> Self {
        Self {
            position_mm: Vector3::new(x, y, z),
            orientation: UnitQuaternion::identity(),
        }
    }

    /// Builds a pose from the wire layout `x, y, z, qw, qx, qy, qz`, normalising the quaternion.
    /// Returns `None` for non-finite values or a zero quaternion.
    pub fn from_wire(values: [f64; 7]) -> Option<Self> {
        if values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let q = Quaternion::new(values[3], values[4], values[5], values[6]);
        if q.norm() < 1e-9 {
            return None;
        }
        Some(Self {
            position_mm: Vector3::new(values[0], values[1], values[2]),
            orientation: UnitQuaternion::from_quaternion(q),
        })
    }

    /// The wire layout `x, y, z, qw, qx, qy, qz`.
    pub fn to_wire(&self) -> [f64; 7] {
        let q = self.orientation.quaternion();
        [
            self.position_mm.x,
            self.position_mm.y,
            self.position_mm.z,
            q.w,
            q.i,
            q.j,
            q.k,
        ]
    }

    pub fn is_finite(&self) -> bool {
        self.to_wire().iter().all(|v| v.is_finite())
    }

    /// The same orientation, translated by `delta_mm`.
    pub fn translated(&self, delta_mm: Vector3<f64>) -> Self {
        Self {
            position_mm: self.position_mm + delta_mm,
            orientation: self.orientation,
        }
    }

    /// `self ∘ inner`: `inner`, given in the frame `self`, expressed in the frame `self` is
    /// given in (a pose in a work object → the same pose in the robot's frame).
    pub fn compose(&self, inner: &Pose) -> Pose {
        Pose {
            position_mm: self.position_mm + self.orientation * inner.position_mm,
            orientation: self.orientation * inner.orientation,
        }
    }

    /// The inverse transform: `self.inverse().compose(&self.compose(p)) == p`.
    pub fn inverse(&self) -> Pose {
        let inverse = self.orientation.inverse();
        Pose {
            position_mm: -(inverse * self.position_mm),
            orientation: inverse,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(v: [f64; 7]) -> Pose {
        Pose::from_wire(v).unwrap()
    }

    #[test]
    fn compose_and_inverse_undo_each_other() {
        let frames = [
            pose([400.0, 0.0, 60.0, 0.0, 0.0, 1.0, 0.0]),
            pose([-3.0, 12.5, 7.0, 0.9, 0.1, -0.3, 0.2]),
            Pose::identity(),
        ];
        let p = pose([10.0, -5.0, 2.0, 0.7, 0.0, 0.7, 0.1]);
        for f in frames {
            let there = f.compose(&p);
            let back = f.inverse().compose(&there);
            assert!((back.position_mm - p.position_mm).norm() < 1e-9);
            assert!(back.orientation.angle_to(&p.orientation) < 1e-9);
            let identity = f.compose(&f.inverse());
            assert!(identity.position_mm.norm() < 1e-9);
            assert!(identity.orientation.angle() < 1e-9);
        }
        // a translation-only frame shifts positions and keeps orientations
        let shifted = Pose::from_xyz_mm(400.0, 0.0, 100.0).compose(&p);
        assert_eq!(shifted, p.translated(Vector3::new(400.0, 0.0, 100.0)));
    }
}
