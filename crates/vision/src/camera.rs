//! Pinhole intrinsics and camera-to-robot extrinsics.
//!
//! **Camera frame** (OpenCV convention, the one every depth SDK uses): origin at the optical centre,
//! `x` to the right in the image, `y` down, `z` forward along the optical axis; depth is the `z`
//! coordinate (not the range along the ray). A pixel `(u, v)` (column, row, integers at pixel
//! centres) with depth `z` back-projects to `((u − cx) z / fx, (v − cy) z / fy, z)`.
//!
//! **Extrinsics** map camera coordinates to robot (base) coordinates: `p_robot = R · p_cam + t`, so
//! `R`'s columns are the camera axes expressed in the robot frame and `t` is the camera's optical
//! centre in the robot frame, in mm.

use crate::error::{Result, VisionError};
use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of a depth camera, in pixels (image size and focal lengths / principal point).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Typical factory values of a Kinect V2 depth camera (512 × 424), identical to
    /// `activetouch_devices::CameraIntrinsics::kinect2()`.
    pub fn kinect2() -> Self {
        Self {
            width: 512,
            height: 424,
            fx: 365.5,
            fy: 365.5,
            cx: 254.9,
            cy: 205.4,
        }
    }

    /// Checks that these numbers can describe a pinhole camera.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(VisionError::Intrinsics(format!(
                "image size {}x{} is empty",
                self.width, self.height
            )));
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(VisionError::Intrinsics(format!(
                    "{name} = {v} must be a positive number of pixels"
                )));
            }
        }
        for (name, v, lim) in [
            ("cx", self.cx, self.width as f64),
            ("cy", self.cy, self.height as f64),
        ] {
            if !(v.is_finite() && v >= -0.5 && v <= lim - 0.5) {
                return Err(VisionError::Intrinsics(format!(
                    "{name} = {v} lies outside the {}x{} image",
                    self.width, self.height
                )));
            }
        }
        Ok(())
    }

    /// Back-projects pixel `(u, v)` at depth `z_mm` into the camera frame (mm).
    #[inline]
    pub fn backproject(&self, u: f64, v: f64, z_mm: f64) -> Point3<f64> {
        Point3::new(
            (u - self.cx) * z_mm / self.fx,
            (v - self.cy) * z_mm / self.fy,
            z_mm,
        )
    }

    /// Projects a camera-frame point to pixel coordinates `(u, v)`; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }
}

/// A rigid camera-to-robot transform: `p_robot = rotation · p_cam + translation_mm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrinsics {
    pub rotation: Rotation3<f64>,
    pub translation_mm: Vector3<f64>,
}

impl Default for Extrinsics {
    fn default() -> Self {
        Self::identity()
    }
}

impl Extrinsics {
    /// The camera frame is the robot frame.
    pub fn identity() -> Self {
        Self {
            rotation: Rotation3::identity(),
            translation_mm: Vector3::zeros(),
        }
    }

    /// A camera at `eye_mm` looking at `target_mm`, with the robot-frame direction `up` appearing
    /// upward in the image (image `−y`). Fails if `up` is parallel to the viewing direction.
    pub fn look_at(eye_mm: [f64; 3], target_mm: [f64; 3], up: [f64; 3]) -> Result<Self> {
        let eye = Vector3::from(eye_mm);
        let forward = Vector3::from(target_mm) - eye;
        let up = Vector3::from(up);
        if !(forward.iter().chain(up.iter()).all(|v| v.is_finite())) || forward.norm() < 1e-9 {
            return Err(VisionError::Extrinsics(
                "look_at needs finite eye, target and up with eye != target".into(),
            ));
        }
        let z = forward.normalize();
        let x = z.cross(&up);
        if x.norm() < 1e-9 * up.norm().max(1e-300) || up.norm() == 0.0 {
            return Err(VisionError::Extrinsics(
                "look_at: `up` is parallel to the viewing direction".into(),
            ));
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let m = Matrix3::from_columns(&[x, y, z]);
        Ok(Self {
            rotation: Rotation3::from_matrix_unchecked(m),
            translation_mm: eye,
        })
    }

    /// Camera frame → robot frame.
    #[inline]
    pub fn to_robot(&self, p_cam: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation * p_cam.coords + self.translation_mm)
    }

    /// Robot frame → camera frame.
    #[inline]
    pub fn to_camera(&self, p_robot: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation.inverse() * (p_robot.coords - self.translation_mm))
    }

    /// The camera's optical centre in the robot frame (mm).
    pub fn eye_mm(&self) -> [f64; 3] {
        self.translation_mm.into()
    }
}

/// Serde form of [`Extrinsics`], e.g. a `cam.toml`:
///
/// ```toml
/// # p_robot = R * p_cam + t ; camera frame x right, y down, z forward (optical axis)
/// translation_mm = [0.0, -900.0, 810.0]   # optical centre in the robot frame
/// # exactly one of the three rotation forms:
/// rotation = [[1.0, 0.0, 0.0], [0.0, -0.66, 0.75], [0.0, -0.75, -0.66]]  # rows of R
/// # quaternion_wxyz = [w, x, y, z]                                       # R as a unit quaternion
/// # look_at_mm = [0.0, 0.0, 10.0]  (with optional up = [0.0, 0.0, 1.0])  # aim the camera
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtrinsicsConfig {
    /// Optical centre of the camera in the robot frame, mm.
    pub translation_mm: [f64; 3],
    /// Rotation matrix camera → robot, given as its three rows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
    /// Rotation camera → robot as a scalar-first unit quaternion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion_wxyz: Option<[f64; 4]>,
    /// Point in the robot frame the optical axis passes through (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_at_mm: Option<[f64; 3]>,
    /// Robot-frame direction that appears upward in the image, for `look_at_mm` (default `+z`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f64; 3]>,
}

impl ExtrinsicsConfig {
    /// Validates and converts to [`Extrinsics`]. A rotation matrix must be orthonormal with
    /// determinant +1 within 1e-3 (it is then re-orthonormalised).
    pub fn to_extrinsics(&self) -> Result<Extrinsics> {
        if !self.translation_mm.iter().all(|v| v.is_finite()) {
            return Err(VisionError::Extrinsics(
                "translation_mm must be finite".into(),
            ));
        }
        let given = [
            self.rotation.is_some(),
            self.quaternion_wxyz.is_some(),
            self.look_at_mm.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if given != 1 {
            return Err(VisionError::Extrinsics(format!(
                "give exactly one of `rotation`, `quaternion_wxyz`, `look_at_mm` (got {given})"
            )));
        }
        if self.up.is_some() && self.look_at_mm.is_none() {
            return Err(VisionError::Extrinsics(
                "`up` only makes sense with `look_at_mm`".into(),
            ));
        }
        let t = Vector3::from(self.translation_mm);
        if let Some(rows) = self.rotation {
            let m = Matrix3::from_row_slice(&rows.concat());
            if !m.iter().all(|v| v.is_finite()) {
                return Err(VisionError::Extrinsics("rotation must be finite".into()));
            }
            let err = (m.transpose() * m - Matrix3::identity()).abs().max();
            if err > 1e-3 || (m.determinant() - 1.0).abs() > 1e-3 {
                return Err(VisionError::Extrinsics(format!(
                    "rotation is not a proper rotation matrix (|RᵀR − I| = {err:.2e}, det = {:.4})",
                    m.determinant()
                )));
            }
            let rotation = Rotation3::from_matrix_eps(&m, 1e-12, 100, Rotation3::identity());
            return Ok(Extrinsics {
                rotation,
                translation_mm: t,
            });
        }
        if let Some([w, x, y, z]) = self.quaternion_wxyz {
            let q = nalgebra::Quaternion::new(w, x, y, z);
            let n = q.norm();
            if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
                return Err(VisionError::Extrinsics(format!(
                    "quaternion_wxyz has norm {n}, expected 1"
                )));
            }
            return Ok(Extrinsics {
                rotation: UnitQuaternion::from_quaternion(q).to_rotation_matrix(),
                translation_mm: t,
            });
        }
        let target = self.look_at_mm.unwrap_or_default();
        Extrinsics::look_at(
            self.translation_mm,
            target,
            self.up.unwrap_or([0.0, 0.0, 1.0]),
        )
    }

    /// The serde form of `e` (rotation as rows).
    pub fn from_extrinsics(e: &Extrinsics) -> Self {
        let m = e.rotation.matrix();
        Self {
            translation_mm: e.translation_mm.into(),
            rotation: Some([
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ]),
            quaternion_wxyz: None,
            look_at_mm: None,
            up: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_points_optical_axis_at_target_and_keeps_up() {
        let e =
            Extrinsics::look_at([0.0, -900.0, 800.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        // The target projects to the optical axis.
        let c = e.to_camera(&Point3::origin());
        assert!(c.x.abs() < 1e-9 && c.y.abs() < 1e-9 && c.z > 0.0);
        // A point above the target is higher in the image (smaller v, i.e. negative y).
        let up = e.to_camera(&Point3::new(0.0, 0.0, 100.0));
        assert!(up.y < 0.0);
        // Round trip.
        let p = Point3::new(12.0, -3.0, 40.0);
        assert!((e.to_robot(&e.to_camera(&p)) - p).norm() < 1e-9);
    }

    #[test]
    fn config_forms_agree_and_bad_ones_are_refused() {
        let look = ExtrinsicsConfig {
            translation_mm: [0.0, -900.0, 800.0],
            rotation: None,
            quaternion_wxyz: None,
            look_at_mm: Some([0.0, 0.0, 0.0]),
            up: None,
        };
        let e = look.to_extrinsics().unwrap();
        let rows = ExtrinsicsConfig::from_extrinsics(&e);
        let e2 = rows.to_extrinsics().unwrap();
        assert!((e.rotation.matrix() - e2.rotation.matrix()).abs().max() < 1e-12);
        let q = UnitQuaternion::from_rotation_matrix(&e.rotation);
        let quat = ExtrinsicsConfig {
            rotation: None,
            quaternion_wxyz: Some([q.w, q.i, q.j, q.k]),
            ..rows.clone()
        };
        let e3 = quat.to_extrinsics().unwrap();
        assert!((e.rotation.matrix() - e3.rotation.matrix()).abs().max() < 1e-9);

        let mut bad = rows.clone();
        bad.rotation = Some([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(bad.to_extrinsics().is_err());
        let both = ExtrinsicsConfig {
            quaternion_wxyz: Some([1.0, 0.0, 0.0, 0.0]),
            ..rows
        };
        assert!(both.to_extrinsics().is_err());
    }

    #[test]
    fn intrinsics_validation() {
        assert!(Intrinsics::kinect2().validate().is_ok());
        let mut i = Intrinsics::kinect2();
        i.fx = 0.0;
        assert!(i.validate().is_err());
        let mut i = Intrinsics::kinect2();
        i.cx = 900.0;
        assert!(i.validate().is_err());
    }
}
