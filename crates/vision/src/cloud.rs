//! Depth images and the organized point clouds back-projected from them.

use crate::camera::{Extrinsics, Intrinsics};
use crate::error::{Result, VisionError};
use nalgebra::Point3;

/// A depth image in millimetres, row-major (`index = v * width + u`). Invalid pixels are `NaN`
/// (inputs with `0`, negative or non-finite depth are normalised to `NaN` on construction).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: usize,
    height: usize,
    depth_mm: Vec<f32>,
}

impl DepthImage {
    /// From `f32` millimetres; `0`, negatives, `NaN` and infinities mark invalid pixels.
    pub fn from_f32_mm(width: usize, height: usize, mut depth_mm: Vec<f32>) -> Result<Self> {
        check_len("depth image", depth_mm.len(), width, height)?;
        for d in &mut depth_mm {
            if !(d.is_finite() && *d > 0.0) {
                *d = f32::NAN;
            }
        }
        Ok(Self {
            width,
            height,
            depth_mm,
        })
    }

    /// From `u16` millimetres (Kinect / 16-bit PNG convention); `0` marks an invalid pixel.
    pub fn from_u16_mm(width: usize, height: usize, depth_mm: &[u16]) -> Result<Self> {
        check_len("depth image", depth_mm.len(), width, height)?;
        Ok(Self {
            width,
            height,
            depth_mm: depth_mm
                .iter()
                .map(|&d| if d == 0 { f32::NAN } else { d as f32 })
                .collect(),
        })
    }

    /// Depths rounded to whole millimetres, invalid (and > 65535 mm) as `0`.
    pub fn to_u16_mm(&self) -> Vec<u16> {
        self.depth_mm
            .iter()
            .map(|&d| {
                if (0.5..65535.5).contains(&d) {
                    d.round() as u16
                } else {
                    0
                }
            })
            .collect()
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    /// Row-major depths in mm, `NaN` = invalid.
    pub fn depth_mm(&self) -> &[f32] {
        &self.depth_mm
    }
    /// Depth at `(u, v)` in mm, `None` when invalid or outside the image.
    pub fn get(&self, u: usize, v: usize) -> Option<f32> {
        (u < self.width && v < self.height)
            .then(|| self.depth_mm[v * self.width + u])
            .filter(|d| d.is_finite())
    }
    /// Number of valid pixels.
    pub fn valid_count(&self) -> usize {
        self.depth_mm.iter().filter(|d| d.is_finite()).count()
    }
}

fn check_len(what: &'static str, len: usize, width: usize, height: usize) -> Result<()> {
    if width.checked_mul(height) != Some(len) || len == 0 {
        return Err(VisionError::BufferLength {
            what,
            len,
            width,
            height,
        });
    }
    Ok(())
}

/// A point cloud with one point per pixel (camera frame, mm); invalid pixels hold `NaN` points.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganizedCloud {
    width: usize,
    height: usize,
    points: Vec<[f64; 3]>,
}

impl OrganizedCloud {
    /// Back-projects a depth image through pinhole intrinsics (see [`crate::camera`] for the
    /// convention). Fails if the frame size differs from the intrinsics or no pixel is valid.
    pub fn from_depth(depth: &DepthImage, intrinsics: &Intrinsics) -> Result<Self> {
        intrinsics.validate()?;
        if depth.width != intrinsics.width || depth.height != intrinsics.height {
            return Err(VisionError::FrameSize {
                got_width: depth.width,
                got_height: depth.height,
                want_width: intrinsics.width,
                want_height: intrinsics.height,
            });
        }
        let mut any = false;
        let mut points = Vec::with_capacity(depth.depth_mm.len());
        for v in 0..depth.height {
            for u in 0..depth.width {
                let z = depth.depth_mm[v * depth.width + u];
                if z.is_finite() {
                    any = true;
                    let p = intrinsics.backproject(u as f64, v as f64, z as f64);
                    points.push([p.x, p.y, p.z]);
                } else {
                    points.push([f64::NAN; 3]);
                }
            }
        }
        if !any {
            return Err(VisionError::AllInvalid);
        }
        Ok(Self {
            width: depth.width,
            height: depth.height,
            points,
        })
    }

    /// From raw points (row-major, `NaN` = invalid).
    pub fn from_points(width: usize, height: usize, points: Vec<[f64; 3]>) -> Result<Self> {
        check_len("organized cloud", points.len(), width, height)?;
        Ok(Self {
            width,
            height,
            points,
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    /// Row-major points in mm (camera frame), `NaN` for invalid pixels.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }
    /// Point at `(u, v)` if valid.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> Option<Point3<f64>> {
        let p = self.points[v * self.width + u];
        p[2].is_finite().then(|| Point3::from(p))
    }
    /// True when pixel index `i` holds a valid point.
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        self.points[i][2].is_finite()
    }
    /// Valid points (and their pixel indices) as an unorganized list.
    pub fn valid_points(&self) -> (Vec<[f64; 3]>, Vec<usize>) {
        let mut pts = Vec::new();
        let mut idx = Vec::new();
        for (i, p) in self.points.iter().enumerate() {
            if p[2].is_finite() {
                pts.push(*p);
                idx.push(i);
            }
        }
        (pts, idx)
    }
    /// The same cloud expressed in the robot frame.
    pub fn transformed(&self, extrinsics: &Extrinsics) -> Self {
        let points = self
            .points
            .iter()
            .map(|p| {
                if p[2].is_finite() {
                    let q = extrinsics.to_robot(&Point3::from(*p));
                    [q.x, q.y, q.z]
                } else {
                    [f64::NAN; 3]
                }
            })
            .collect();
        Self {
            width: self.width,
            height: self.height,
            points,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backprojection_inverts_projection_and_marks_invalid() {
        let k = Intrinsics {
            width: 4,
            height: 3,
            fx: 100.0,
            fy: 110.0,
            cx: 1.5,
            cy: 1.0,
        };
        let d = DepthImage::from_u16_mm(
            4,
            3,
            &[
                1000, 0, 1200, 900, 800, 700, 0, 1000, 1000, 1000, 1000, 1000,
            ],
        )
        .unwrap();
        let c = OrganizedCloud::from_depth(&d, &k).unwrap();
        assert!(c.get(1, 0).is_none());
        let p = c.get(3, 2).unwrap();
        let (u, v) = k.project(&p).unwrap();
        assert!((u - 3.0).abs() < 1e-12 && (v - 2.0).abs() < 1e-12);
        assert_eq!(p.z, 1000.0);
    }

    #[test]
    fn wrong_size_and_all_invalid_are_errors() {
        let k = Intrinsics::kinect2();
        let d = DepthImage::from_u16_mm(4, 3, &[1000; 12]).unwrap();
        assert!(matches!(
            OrganizedCloud::from_depth(&d, &k),
            Err(VisionError::FrameSize { .. })
        ));
        let d = DepthImage::from_u16_mm(512, 424, &vec![0; 512 * 424]).unwrap();
        assert!(matches!(
            OrganizedCloud::from_depth(&d, &k),
            Err(VisionError::AllInvalid)
        ));
        assert!(DepthImage::from_u16_mm(4, 3, &[1; 11]).is_err());
        let f = DepthImage::from_f32_mm(2, 1, vec![f32::NAN, -3.0]).unwrap();
        assert_eq!(f.valid_count(), 0);
        assert_eq!(f.to_u16_mm(), vec![0, 0]);
    }
}
