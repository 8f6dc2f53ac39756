//! The whole visual pipeline in one call: depth frame → contour in the robot frame, with the
//! statistics a user needs to judge it.

use crate::camera::{Extrinsics, Intrinsics};
use crate::cloud::{DepthImage, OrganizedCloud};
use crate::contour::Contour;
use crate::error::Result;
use crate::normals::{estimate_normals, NormalParams, SurfaceNormals};
use crate::prior::VisualContour;
use crate::region::{grow_region, Region, RegionParams, Seeds};
use serde::{Deserialize, Serialize};

/// Parameters of [`extract_contour`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineParams {
    pub normals: NormalParams,
    pub region: RegionParams,
    pub seeds: Seeds,
}

impl Default for PipelineParams {
    /// Default normals and Algorithm-1 criteria, automatic seed in the central half of the image.
    fn default() -> Self {
        Self {
            normals: NormalParams::default(),
            region: RegionParams::default(),
            seeds: Seeds::Auto { roi: None },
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
