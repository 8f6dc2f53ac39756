//! The visual prior of the follow loop (exploration paper §III-B/C): a simulated Kinect V2 frame
//! of the object, the depth pipeline that turns a frame into a contour, and the hook that
//! re-initialises every decision episode's belief from the eq. 9 prior at the sensor position.

use crate::RigError;
use activetouch_sim::kinect::{ExtrudedObject, KinectNoise, SimKinect};
use activetouch_sim::{EdgeSetup, Object};
use activetouch_vision::{
    extract_contour, visual_prior_weights, DepthImage, Extrinsics, Intrinsics, PipelineParams,
    PipelineStats, PixelRect, PriorParams, Seeds, VisionError, VisualContour,
};

/// The thickness an outline is extruded to for the simulated camera (mm): the disk of the
/// exploration paper.
pub const DISK_THICKNESS_MM: f64 = 20.0;
/// Distance of the exploration rig's simulated Kinect V2 from the object (mm), at the default
/// 40° elevation. The paper does not give it; it is the camera's one calibration, against
/// Table I's vision-only radial error of 6.9 mm: the contour lies inside the object by about
/// three pixel footprints (the PlanePCA window straddling the rim), 7.1 mm at 0.8 m against
/// 10.4 mm at 1.2 m (docs/simulation.md, "Kinect V2 distance").
pub const CAMERA_DISTANCE_MM: f64 = 800.0;
/// Nearest contour points of the visual estimate (paper: k = 5).
pub const K_NEAREST: usize = 5;

/// A simulated oblique Kinect V2 frame of `object` extruded to [`DISK_THICKNESS_MM`] on the
/// table (z = 0), seen from [`CAMERA_DISTANCE_MM`], with the camera-to-robot extrinsics of the
/// simulated camera (the robot frame is the object frame of the simulation).
pub fn sim_depth_frame(object: &Object, seed: u64) -> Result<(DepthImage, Extrinsics), RigError> {
    let kin = |e: activetouch_sim::kinect::KinectError| RigError::Vision(format!("kinect: {e}"));
    let extruded = ExtrudedObject::new(object.outline_mm(), DISK_THICKNESS_MM).map_err(kin)?;
    let mut cam = SimKinect::oblique_at(extruded, CAMERA_DISTANCE_MM, KinectNoise::default(), seed)
        .map_err(kin)?;
    let frame = cam.render();
    let pose = *cam.pose();
    let extrinsics = Extrinsics {
        rotation: nalgebra::Rotation3::from_matrix_unchecked(pose.rotation),
        translation_mm: pose.eye_mm,
    };
    let depth =
        DepthImage::from_u16_mm(frame.width as usize, frame.height as usize, &frame.depth_mm)
            .map_err(|e| RigError::Vision(format!("vision: {e}")))?;
    Ok((depth, extrinsics))
}

/// The exploration paper's visual pipeline on one depth frame (§III-C: PlanePCA normals,
/// region growing from the lowest-curvature pixel of the central quarter of the image,
/// perimeter → robot frame). Errors name what is wrong: a frame whose size does not match the
/// intrinsics, invalid intrinsics, an all-invalid frame, a region that never closes.
pub fn contour_from_depth(
    depth: &DepthImage,
    intrinsics: &Intrinsics,
    extrinsics: &Extrinsics,
) -> Result<(VisualContour, PipelineStats), VisionError> {
    intrinsics.validate()?;
    let params = PipelineParams {
        seeds: Seeds::Auto {
            roi: Some(PixelRect::central(
                intrinsics.width,
                intrinsics.height,
                0.25,
            )),
        },
        ..PipelineParams::default()
    };
    let out = extract_contour(depth, intrinsics, extrinsics, &params)?;
    Ok((out.visual_contour()?, out.stats))
}

/// Eq. 9 prior weights at a sensor position, on the tactile grid of `setup` (None when vision
/// has no estimate there — the loop then starts from the uniform prior).
pub fn prior_at(
    setup: &EdgeSetup,
    contour: &VisualContour,
    sigma: f64,
    p: [f64; 2],
) -> Option<Vec<f64>> {
    let est = contour.estimate_at(p, K_NEAREST).ok()?;
    // The vision estimate's radial axis is positive on the object, like the sim's r.
    let locs: Vec<f64> = setup
        .grid()
        .locations_mm()
        .iter()
        .map(|&l| setup.distance_mm(l))
        .collect();
    visual_prior_weights(
        &est,
        &locs,
        setup.grid().identities_deg(),
        &PriorParams::paper(sigma),
    )
    .ok()
}

/// How often a run's decision episodes started from the visual prior and how often vision had
/// no estimate (uniform prior instead).
#[derive(Debug, Default)]
pub struct PriorUse {
    pub visual: std::cell::Cell<usize>,
    pub uniform: std::cell::Cell<usize>,
}

/// The belief re-initialisation hook of §III-B for [`activetouch_control::follow_edge`]: at
/// every new decision episode, the eq. 9 visual prior (precision `sigma`) at the sensor
/// position, from `contour`; uniform where vision has no estimate. Counts the episodes of each
/// kind in `uses`. Used by `activetouch follow --vision` and the exploration runners.
pub fn visual_prior<'a>(
    setup: &'a EdgeSetup,
    contour: &'a VisualContour,
    sigma: f64,
    uses: Option<&'a PriorUse>,
) -> Box<activetouch_control::follow::PriorFn<'a>> {
    Box::new(move |p: [f64; 2], _| {
        let w = prior_at(setup, contour, sigma, p);
        if let Some(u) = uses {
            let c = if w.is_some() { &u.visual } else { &u.uniform };
            c.set(c.get() + 1);
        }
        w
    })
}
