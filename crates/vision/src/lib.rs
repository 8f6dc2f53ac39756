//! Depth image to contour: point clouds, PlanePCA normals and curvature, region growing, visual
//! prior — the visual half of the visuo-tactile exploration paper (§III-C).
//!
//! The pipeline, one module per step:
//!
//! 1. [`cloud`]: a depth image (mm, `u16` or `f32`, 0/NaN invalid) and pinhole [`Intrinsics`]
//!    → an [`OrganizedCloud`] (one camera-frame point per pixel; conventions in [`camera`]);
//! 2. [`normals`]: PlanePCA normals and curvature `λ₀/(λ₀+λ₁+λ₂)` (eq. 8) from an image window
//!    (organized) or the k nearest neighbours in a kd-tree, flipped towards the viewpoint, using
//!    the closed-form symmetric 3 × 3 solver of [`eigen`];
//! 3. [`region`]: region growing with the distance, curvature and normal criteria of Algorithm 1,
//!    from given seeds or the lowest-curvature pixel in a region of interest;
//! 4. [`contour`]: the region's perimeter as a loop of 3D points, mapped to the robot frame by
//!    the camera [`Extrinsics`] and ordered counter-clockwise in the robot's xy plane;
//! 5. [`prior`]: the visual estimate at a sensor position (k = 5 nearest contour points, tangent
//!    fit, edge angle θ and signed radial distance r) and the eq. 9 Gaussian weights over a
//!    tactile grid, returned as plain numbers for the Bayesian side (`activetouch-perception`).
//!
//! [`pipeline::extract_contour`] runs steps 1–4 at once; [`io`] reads and writes 16-bit PNG depth
//! frames and PLY clouds so real captures can be fed in.
//!
//! ```
//! use activetouch_vision::{prior::{PriorParams, VisualContour, visual_prior_weights}};
//! // A visual contour (robot xy, mm) — here a 50 mm disk — and the prior at a sensor position.
//! let disk: Vec<[f64; 2]> = (0..200)
//!     .map(|i| { let a = i as f64 * std::f64::consts::TAU / 200.0; [50.0 * a.cos(), 50.0 * a.sin()] })
//!     .collect();
//! let contour = VisualContour::new(disk).unwrap();
//! let est = contour.estimate_at([52.0, 0.0], 5).unwrap();
//! // 2 mm outside the rightmost point: edge angle 90°, radial distance −2 mm (positive = on the object).
//! assert!((est.angle_deg - 90.0).abs() < 1.0 && (est.radial_mm + 2.0).abs() < 0.1);
//! let locations: Vec<f64> = (0..20).map(|l| -9.5 + l as f64).collect();
//! let angles: Vec<f64> = (0..18).map(|i| 20.0 * i as f64).collect();
//! let w = visual_prior_weights(&est, &locations, &angles, &PriorParams::paper(0.3)).unwrap();
//! assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! ```

pub mod camera;
pub mod cloud;
pub mod contour;
pub mod eigen;
pub mod error;
pub mod io;
pub mod normals;
pub mod pipeline;
pub mod prior;
pub mod region;

/// The linear-algebra crate of this API (`Extrinsics` holds nalgebra types).
pub use nalgebra;

pub use camera::{Extrinsics, ExtrinsicsConfig, Intrinsics};
pub use cloud::{DepthImage, OrganizedCloud};
pub use contour::Contour;
pub use error::{Result, VisionError};
pub use normals::{estimate_normals, NeighbourSearch, NormalParams, SurfaceNormals};
pub use pipeline::{extract_contour, PipelineOutput, PipelineParams, PipelineStats};
pub use prior::{visual_prior_weights, PriorParams, VisualContour, VisualEstimate};
pub use region::{grow_region, PixelRect, Region, RegionParams, Seeds};
