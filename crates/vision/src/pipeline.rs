//! The whole visual pipeline in one call: depth frame → contour in the robot frame, with the
//! statistics a user needs to judge it.

use crate::camera::{Extrinsics, Intrinsics};
use crate::cloud::{DepthImage, OrganizedCloud};
use crate::contour::Contour;
use crate::error::Result;
use crate::normals::{estimate_normals, NormalParams, SurfaceNormals};
use crate::prior::VisualContour;
use crate::region::{grow_region, PixelRect, Region, RegionParams, Seeds};
use serde::{Deserialize, Serialize};

/// Parameters of [`extract_contour`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineParams {
    pub normals: NormalParams,
    pub region: RegionParams,
    pub seeds: Seeds,
}

impl Default for PipelineParams {
    /// Default normals and Algorithm-1 criteria, automatic seed in the central quarter of a
    /// Kinect V2 image (a camera aimed at the object).
    fn default() -> Self {
        let k = Intrinsics::kinect2();
        Self {
            normals: NormalParams::default(),
            region: RegionParams::default(),
            seeds: Seeds::Auto {
                roi: Some(PixelRect::central(k.width, k.height, 0.25)),
            },
        }
    }
}

/// Summary statistics of a set of curvatures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvatureStats {
    pub count: usize,
    pub mean: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
}

impl CurvatureStats {
    fn of(mut v: Vec<f64>) -> Self {
        v.retain(|c| c.is_finite());
        if v.is_empty() {
            return Self {
                count: 0,
                mean: f64::NAN,
                median: f64::NAN,
                p90: f64::NAN,
                max: f64::NAN,
            };
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Self {
            count: n,
            mean: v.iter().sum::<f64>() / n as f64,
            median: v[n / 2],
            p90: v[(n * 9 / 10).min(n - 1)],
            max: v[n - 1],
        }
    }
}

/// Statistics of one run of the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineStats {
    pub valid_pixels: usize,
    /// Curvature over every pixel with a normal.
    pub curvature_all: CurvatureStats,
    /// Curvature over the segmented region.
    pub curvature_region: CurvatureStats,
    pub region_pixels: usize,
    pub seeds: Vec<(usize, usize)>,
    /// Mean unit normal of the region in the robot frame.
    pub region_normal_robot: [f64; 3],
    /// Angle between the region's mean normal and robot +z, degrees (0 for a level surface).
    pub region_tilt_deg: f64,
    /// Spread of the region normals around their mean: RMS angle, degrees.
    pub region_normal_rms_deg: f64,
    pub contour_points: usize,
    /// Centroid of the contour in the robot frame, mm.
    pub contour_centroid_mm: [f64; 3],
    /// Mean distance of the contour points from their xy centroid, mm (the radius for a disk).
    pub contour_mean_radius_mm: f64,
}

/// Everything the pipeline produced.
#[derive(Debug, Clone)]
pub struct PipelineOutput {
    pub cloud: OrganizedCloud,
    pub normals: SurfaceNormals,
    pub region: Region,
    pub contour: Contour,
    pub stats: PipelineStats,
}

impl PipelineOutput {
    /// The contour prepared for visual estimates at sensor positions.
    pub fn visual_contour(&self) -> Result<VisualContour> {
        VisualContour::from_contour(&self.contour)
    }
}

/// The pixel `(u, v)` a robot-frame point projects to (nearest pixel centre), if it lies in
/// front of the camera and inside the image — e.g. to seed region growing at a known object
/// position.
pub fn pixel_of_robot_point(
    intrinsics: &Intrinsics,
    extrinsics: &Extrinsics,
    p_robot_mm: [f64; 3],
) -> Option<(usize, usize)> {
    let c = extrinsics.to_camera(&nalgebra::Point3::from(p_robot_mm));
    let (u, v) = intrinsics.project(&c)?;
    let (u, v) = (u.round(), v.round());
    (u >= 0.0 && v >= 0.0 && (u as usize) < intrinsics.width && (v as usize) < intrinsics.height)
        .then_some((u as usize, v as usize))
}

/// Depth frame → organized cloud → PlanePCA normals (eq. 8) → region growing (Algorithm 1) →
/// perimeter → contour in the robot frame.
pub fn extract_contour(
    depth: &DepthImage,
    intrinsics: &Intrinsics,
    extrinsics: &Extrinsics,
    params: &PipelineParams,
) -> Result<PipelineOutput> {
    let cloud = OrganizedCloud::from_depth(depth, intrinsics)?;
    let normals = estimate_normals(&cloud, &params.normals)?;
    let region = grow_region(&cloud, &normals, &params.region, &params.seeds)?;
    let contour = Contour::from_region(&region, &cloud, extrinsics)?;

    let region_curv: Vec<f64> = (0..region.mask.len())
        .filter(|&i| region.mask[i])
        .map(|i| normals.curvature[i])
        .collect();
    let mut mean_n = nalgebra::Vector3::zeros();
    let region_normals: Vec<nalgebra::Vector3<f64>> = (0..region.mask.len())
        .filter(|&i| region.mask[i])
        .map(|i| extrinsics.rotation * nalgebra::Vector3::from(normals.normals[i]))
        .collect();
    for n in &region_normals {
        mean_n += n;
    }
    let mean_n = mean_n.normalize();
    let rms = (region_normals
        .iter()
        .map(|n| n.dot(&mean_n).clamp(-1.0, 1.0).acos().powi(2))
        .sum::<f64>()
        / region_normals.len().max(1) as f64)
        .sqrt()
        .to_degrees();
    let centroid = contour.centroid_robot_mm();
    let mean_radius = contour
        .robot_mm
        .iter()
        .map(|p| (p[0] - centroid[0]).hypot(p[1] - centroid[1]))
        .sum::<f64>()
        / contour.len() as f64;
    let stats = PipelineStats {
        valid_pixels: depth.valid_count(),
        curvature_all: CurvatureStats::of(normals.curvature.clone()),
        curvature_region: CurvatureStats::of(region_curv),
        region_pixels: region.pixel_count,
        seeds: region.seeds.clone(),
        region_normal_robot: mean_n.into(),
        region_tilt_deg: mean_n.z.clamp(-1.0, 1.0).acos().to_degrees(),
        region_normal_rms_deg: rms,
        contour_points: contour.len(),
        contour_centroid_mm: centroid,
        contour_mean_radius_mm: mean_radius,
    };
    Ok(PipelineOutput {
        cloud,
        normals,
        region,
        contour,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::VisionError;

    /// Noise-free depth of a 10 mm thick disk of radius 50 mm on the table z = 0, from a camera
    /// 1.2 m away at 40° elevation: table, top and cylinder wall ray-cast analytically.
    fn disk_scene() -> (DepthImage, Intrinsics, Extrinsics) {
        let k = Intrinsics::kinect2();
        let (el, d) = (40f64.to_radians(), 1200.0);
        let e = Extrinsics::look_at(
            [0.0, -d * el.cos(), 10.0 + d * el.sin()],
            [0.0, 0.0, 10.0],
            [0.0, 0.0, 1.0],
        )
        .unwrap();
        let eye = e.translation_mm;
        let mut depth = Vec::with_capacity(k.width * k.height);
        for v in 0..k.height {
            for u in 0..k.width {
                let c =
                    nalgebra::Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
                let dir = e.rotation * c; // camera z = 1 → t is the depth directly
                let mut best = f64::INFINITY;
                if dir.z < 0.0 {
                    let t_table = -eye.z / dir.z;
                    best = t_table;
                    let t_top = (10.0 - eye.z) / dir.z;
                    let p = eye + dir * t_top;
                    if p.x.hypot(p.y) <= 50.0 {
                        best = best.min(t_top);
                    }
                    // Cylinder wall x² + y² = 50², 0 ≤ z ≤ 10.
                    let (a, b, cc) = (
                        dir.x * dir.x + dir.y * dir.y,
                        2.0 * (eye.x * dir.x + eye.y * dir.y),
                        eye.x * eye.x + eye.y * eye.y - 2500.0,
                    );
                    let disc = b * b - 4.0 * a * cc;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / (2.0 * a);
                        let z = eye.z + dir.z * t;
                        if t > 0.0 && (0.0..=10.0).contains(&z) {
                            best = best.min(t);
                        }
                    }
                }
                depth.push(if best.is_finite() {
                    best.round() as f32
                } else {
                    0.0
                });
            }
        }
        (
            DepthImage::from_f32_mm(k.width, k.height, depth).unwrap(),
            k,
            e,
        )
    }

    #[test]
    fn disk_top_is_segmented_and_its_contour_lies_just_inside_the_rim() {
        let (depth, k, e) = disk_scene();
        let seed = pixel_of_robot_point(&k, &e, [0.0, 0.0, 10.0]).unwrap();
        for seeds in [Seeds::Pixels(vec![seed]), PipelineParams::default().seeds] {
            let params = PipelineParams {
                seeds,
                ..Default::default()
            };
            let out = extract_contour(&depth, &k, &e, &params).unwrap();
            let s = &out.stats;
            assert!(s.region_tilt_deg < 1.0, "{s:?}");
            // The window smooths across the rim: the noise-free contour sits ≈ 10 mm inside, most
            // of it on the far side (the centroid shifts towards the camera, −y).
            assert!(
                s.contour_centroid_mm[0].abs() < 3.0 && s.contour_centroid_mm[1].abs() < 8.0,
                "{s:?}"
            );
            assert!(
                s.contour_mean_radius_mm > 37.0 && s.contour_mean_radius_mm < 50.0,
                "{s:?}"
            );
            for p in &out.contour.robot_mm {
                assert!(
                    (p[2] - 10.0).abs() < 2.0,
                    "contour point off the top: {p:?}"
                );
                assert!(
                    p[0].hypot(p[1]) < 51.0,
                    "contour point outside the disk: {p:?}"
                );
            }
            assert!(crate::contour::signed_area_xy(&out.contour.robot_mm) > 0.0);
            let vc = out.visual_contour().unwrap();
            let est = vc.estimate_at([60.0, 0.0], 5).unwrap();
            assert!((est.angle_deg - 90.0).abs() < 20.0, "{est:?}");
            assert!(
                est.radial_mm < -5.0,
                "sensor outside the visual contour: {est:?}"
            );
        }
    }

    #[test]
    fn a_seed_on_the_table_never_closes_and_bad_frames_are_refused() {
        let (depth, k, e) = disk_scene();
        let seed = pixel_of_robot_point(&k, &e, [0.0, -150.0, 0.0]).unwrap();
        let params = PipelineParams {
            seeds: Seeds::Pixels(vec![seed]),
            ..Default::default()
        };
        assert!(matches!(
            extract_contour(&depth, &k, &e, &params),
            Err(VisionError::RegionNotClosed(_))
        ));
        let small = DepthImage::from_u16_mm(4, 4, &[1000; 16]).unwrap();
        assert!(matches!(
            extract_contour(&small, &k, &e, &PipelineParams::default()),
            Err(VisionError::FrameSize { .. })
        ));
        let empty = DepthImage::from_u16_mm(512, 424, &vec![0; 512 * 424]).unwrap();
        assert!(matches!(
            extract_contour(&empty, &k, &e, &PipelineParams::default()),
            Err(VisionError::AllInvalid)
        ));
        let mut bad_k = k;
        bad_k.fy = f64::NAN;
        assert!(matches!(
            extract_contour(&depth, &bad_k, &e, &PipelineParams::default()),
            Err(VisionError::Intrinsics(_))
        ));
    }
}
