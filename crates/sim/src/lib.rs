//! Simulated tactile sensors and worlds: TacTip, iCub fingertip, rolling cylinder, Kinect V2, replay.
//!
//! The embedded default every experiment runs on. Taps come from contact geometry and mechanics,
//! not from per-class templates (docs/simulation.md):
//! - [`geometry`]: objects on the table (straight edges, disks, ellipses, rounded rectangles,
//!   JSON polygons, the tape dispenser) with nearest-point / signed-distance / tangent /
//!   curvature queries on parry2d.
//! - [`tactip`] (127-pin TacTip on edges), [`icub`] (12-taxel iCub fingertip), [`roller`]
//!   (18-pin TacTip rolling a 40 mm cylinder), sharing the pin [`membrane`] model.
//! - [`setup`]: the three paper setups (`EdgeSetup::tactip_edge`, `EdgeSetup::icub_edge`,
//!   `RollerSetup::tactip_roller`) with their training grids and the pose → (r, θ) class
//!   convention.
//! - [`dataset`]: deterministic, parallel train/test dataset generation.
//! - [`world`]: [`SimWorld`], implementing the device traits `Robot` and `TactileSensor` both
//!   as a physics world and as the papers' replay of a recorded test set.
//! - [`examples`]: example taps per sensor like Fig. 5 of each paper.
//!
//! Units: mm and degrees. Randomness: ChaCha8 streams derived from explicit seeds.

pub mod dataset;
pub mod examples;
pub mod geometry;
pub mod icub;
pub mod kinect;
pub mod membrane;
pub mod rng;
pub mod roller;
pub mod setup;
pub mod tactip;
pub mod world;

pub use dataset::{
    generate, generate_edge, generate_roller, generate_with_progress, GenerateOptions, Split,
};
pub use geometry::{BoundaryQuery, GeometryError, Object, ShapeSpec};
pub use setup::{EdgeRelative, EdgeSetup, PlanarPose, RollerSetup, SensorKind};
pub use world::{SimRobot, SimSensor, SimWorld};

/// Why a simulation request failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    #[error(transparent)]
    Perception(#[from] activetouch_perception::PerceptionError),
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    #[error("replay: {0}")]
    Replay(String),
}
