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
}
