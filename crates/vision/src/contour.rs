//! Perimeter of a segmented region → a 3D contour ordered around the loop (exploration paper
//! §III-C.2: "the perimeter of the 2D region is extracted and mapped to the 3D point cloud").
//!
//! The outer boundary is traced with Moore-neighbour tracing on the region mask (8-connected),
//! giving every perimeter pixel once per pass in loop order; each is mapped to its 3D point, then to
//! the robot frame. The loop is reoriented to run counter-clockwise seen from above the robot's
//! xy plane (positive signed area in xy) — the convention [`crate::prior`] relies on.

use crate::camera::Extrinsics;
use crate::cloud::OrganizedCloud;
use crate::error::{Result, VisionError};
use crate::region::Region;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Offsets in clockwise order on screen (image y points down): E, SE, S, SW, W, NW, N, NE.
const DIRS: [(isize, isize); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// Outer perimeter pixels `(u, v)` of the region's connected component containing its first
/// pixel in raster order, in tracing order (a closed loop; the first pixel is not repeated).
pub fn trace_perimeter(region: &Region) -> Result<Vec<(usize, usize)>> {
    let w = region.width;
    let start = region
        .mask
        .iter()
        .position(|&m| m)
        .ok_or_else(|| VisionError::RegionNotClosed("the region is empty".into()))?;
    let s = ((start % w) as isize, (start / w) as isize);
    let mut contour = vec![(s.0 as usize, s.1 as usize)];
    // The first pixel in raster order has background to its west.
    let mut back = (s.0 - 1, s.1);
    let mut cur = s;
    let mut first_move: Option<(isize, isize)> = None;
    let limit = 8 * region.pixel_count + 16;
    for _ in 0..limit {
        let k = DIRS
            .iter()
            .position(|&(du, dv)| (cur.0 + du, cur.1 + dv) == back)
            .expect("backtrack pixel is a neighbour");
        let mut next = None;
        for t in 1..=8 {
            let (du, dv) = DIRS[(k + t) % 8];
            let n = (cur.0 + du, cur.1 + dv);
            if region.contains(n.0, n.1) {
                let (bu, bv) = DIRS[(k + t - 1) % 8];
                back = (cur.0 + bu, cur.1 + bv);
                next = Some(n);
                break;
            }
        }
        let Some(n) = next else {
            return Ok(contour); // an isolated pixel
        };
        if cur == s {
            match first_move {
                None => first_move = Some(n),
                Some(f) if f == n => {
                    contour.pop(); // `s` was pushed again on arrival
                    return Ok(contour);
                }
                Some(_) => {}
            }
        }
        cur = n;
        contour.push((n.0 as usize, n.1 as usize));
    }
    Err(VisionError::RegionNotClosed(
        "perimeter tracing did not return to its start".into(),
    ))
}

/// The visual contour: perimeter points in the camera and robot frames, counter-clockwise in the
/// robot's xy plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contour {
    /// Perimeter pixels `(u, v)` in the same order as the points.
    pub pixels: Vec<(usize, usize)>,
    /// Points in the camera frame, mm.
    pub camera_mm: Vec<[f64; 3]>,
    /// Points in the robot frame, mm.
    pub robot_mm: Vec<[f64; 3]>,
}

impl Contour {
    /// Traces the region's perimeter and maps it through the cloud and the extrinsics.
    pub fn from_region(
        region: &Region,
        cloud: &OrganizedCloud,
        extrinsics: &Extrinsics,
    ) -> Result<Self> {
        let mut pixels = trace_perimeter(region)?;
        // Perimeter pixels of thin parts are visited twice; keep each pixel's first visit.
        let mut seen = vec![false; region.width * region.height];
        pixels.retain(|&(u, v)| !std::mem::replace(&mut seen[v * region.width + u], true));
        if pixels.len() < 3 {
            return Err(VisionError::ContourTooShort {
                got: pixels.len(),
                need: 3,
            });
        }
        let mut camera_mm = Vec::with_capacity(pixels.len());
        let mut robot_mm = Vec::with_capacity(pixels.len());
        for &(u, v) in &pixels {
            let p = cloud.get(u, v).ok_or_else(|| {
                VisionError::RegionNotClosed(format!("perimeter pixel ({u}, {v}) has no 3D point"))
            })?;
            let r = extrinsics.to_robot(&p);
            camera_mm.push([p.x, p.y, p.z]);
            robot_mm.push([r.x, r.y, r.z]);
        }
        let mut c = Self {
            pixels,
            camera_mm,
            robot_mm,
        };
        if signed_area_xy(&c.robot_mm) < 0.0 {
            c.pixels.reverse();
            c.camera_mm.reverse();
            c.robot_mm.reverse();
        }
        Ok(c)
    }

    pub fn len(&self) -> usize {
        self.robot_mm.len()
    }
    pub fn is_empty(&self) -> bool {
        self.robot_mm.is_empty()
    }
    /// Centroid of the robot-frame points.
    pub fn centroid_robot_mm(&self) -> [f64; 3] {
        let n = self.robot_mm.len().max(1) as f64;
        let s = self.robot_mm.iter().fold(Point3::origin().coords, |a, p| {
            a + nalgebra::Vector3::from(*p)
        });
        (s / n).into()
    }
}

/// Shoelace signed area of the xy projection (positive = counter-clockwise).
pub fn signed_area_xy(points: &[[f64; 3]]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn region_from(rows: &[&str]) -> Region {
        let h = rows.len();
        let w = rows[0].len();
        let mask: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '#'))
            .collect();
        let pixel_count = mask.iter().filter(|m| **m).count();
        Region {
            width: w,
            height: h,
            mask,
            pixel_count,
            seeds: vec![],
        }
    }

    #[test]
    fn traces_a_square_once_in_order() {
        let r = region_from(&["......", ".####.", ".####.", ".####.", "......"]);
        let c = trace_perimeter(&r).unwrap();
        assert_eq!(c.len(), 10);
        assert_eq!(c[0], (1, 1));
        assert_eq!(c[1], (2, 1)); // clockwise on screen: along the top row first
        for w in c.windows(2) {
            let d = (w[0].0 as isize - w[1].0 as isize)
                .abs()
                .max((w[0].1 as isize - w[1].1 as isize).abs());
            assert_eq!(d, 1, "consecutive perimeter pixels are 8-neighbours");
        }
    }

    #[test]
    fn traces_concave_and_thin_shapes_and_single_pixels() {
        let r = region_from(&[".......", ".#...#.", ".#...#.", ".#####.", "......."]);
        let c = trace_perimeter(&r).unwrap();
        // Every region pixel is on the perimeter of this U; the thin arms are walked both ways.
        let mut uniq = c.clone();
        uniq.sort();
        uniq.dedup();
        assert_eq!(uniq.len(), 9);
        let r = region_from(&["...", ".#.", "..."]);
        assert_eq!(trace_perimeter(&r).unwrap(), vec![(1, 1)]);
        let r = region_from(&["...", "..."]);
        assert!(trace_perimeter(&r).is_err());
    }

    #[test]
    fn signed_area_sign() {
        let ccw = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert!((signed_area_xy(&ccw) - 1.0).abs() < 1e-12);
    }
}
