//! The three paper setups: sensor model + training grid + the convention that maps a sensor pose
//! relative to the object onto the grid.
//!
//! ## Edge conventions (TacTip edge and iCub edge)
//! For the sensor centre `p` (pad axis) and the object's outline, with `q` the nearest outline
//! point (see [`crate::geometry`]):
//! - `distance_mm` r: signed distance of `p` from the edge, **positive on the object**, negative
//!   over free space. The grid's location value is `location_origin_mm + r`
//!   (TacTip: origin 0 → locations −10..9 mm, edge at class 10 (0 mm);
//!   iCub: origin 9 → locations 0..17 mm, the edge at the paper's centre class 9 mm).
//!   Increasing location = moving along the inward normal, into the object.
//! - `edge_angle_deg` θ: direction of the edge tangent at `q` with the object on its left
//!   (counter-clockwise traversal), measured in the **sensor frame** (world tangent angle minus
//!   the sensor's yaw), in [0, 360). Moving the sensor along world angle `θ + yaw + 90°`
//!   increases r; moving along `θ + yaw` follows the edge counter-clockwise.
//!
//! The sensor frame's yaw is the world angle of the tool x axis projected on the table
//! ([`PlanarPose::from_pose`]), so identity and flipped (z-down) tool orientations both work.

use crate::geometry::{wrap_deg_360, BoundaryQuery};
use crate::icub::IcubFingertip;
use crate::roller::RollerSensor;
use crate::tactip::TactipEdgeSensor;
use crate::{Object, SimError};
use activetouch_devices::Pose;
use activetouch_perception::{ClassGrid, HistogramConfig, Tap};
use nalgebra::{Point2, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Which simulated sensor (and paper setup).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// TacTip (127 pins) on edges — exploration paper.
    TactipEdge,
    /// iCub fingertip (12 taxels) on edges — angle/position paper.
    IcubEdge,
    /// TacTip (18 pins) rolling a 40 mm cylinder — manipulation paper.
    TactipRoller,
}

impl SensorKind {
    pub const ALL: [SensorKind; 3] = [Self::TactipEdge, Self::IcubEdge, Self::TactipRoller];

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::TactipEdge => "tactip-edge",
            Self::IcubEdge => "icub-edge",
            Self::TactipRoller => "tactip-roller",
        }
    }
}

impl std::fmt::Display for SensorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SensorKind {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                SimError::InvalidArgument(format!(
                    "unknown sensor {s:?}; expected tactip-edge, icub-edge or tactip-roller"
                ))
            })
    }
}

/// A sensor pose on the table: pad axis at (x, y) mm, yaw of the sensor frame in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanarPose {
    pub x_mm: f64,
    pub y_mm: f64,
    pub yaw_deg: f64,
}

impl PlanarPose {
    pub fn new(x_mm: f64, y_mm: f64, yaw_deg: f64) -> Self {
        Self {
            x_mm,
            y_mm,
            yaw_deg,
        }
    }

    /// Position and yaw (angle of the tool x axis projected on the table) of a robot pose.
    pub fn from_pose(pose: &Pose) -> Self {
        let x_axis = pose.orientation * Vector3::x();
        let yaw_deg = if x_axis.x.hypot(x_axis.y) > 1e-9 {
            x_axis.y.atan2(x_axis.x).to_degrees()
        } else {
            // Tool x axis vertical: fall back to the y axis.
            let y_axis = pose.orientation * Vector3::y();
            y_axis.y.atan2(y_axis.x).to_degrees() - 90.0
        };
        Self {
            x_mm: pose.position_mm.x,
            y_mm: pose.position_mm.y,
            yaw_deg,
        }
    }

    /// A robot pose at height `z_mm` with orientation = this yaw about world z.
    pub fn to_pose(&self, z_mm: f64) -> Pose {
        Pose {
            position_mm: Vector3::new(self.x_mm, self.y_mm, z_mm),
            orientation: UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                self.yaw_deg.to_radians(),
            ),
        }
    }

    pub fn point(&self) -> Point2<f64> {
        Point2::new(self.x_mm, self.y_mm)
    }

    /// Checks a tap request (at this pose, to `depth_mm`, with `n_samples`) that every sensor
    /// model refuses in the same way.
    pub(crate) fn check_tap_request(
        &self,
        depth_mm: f64,
        n_samples: usize,
    ) -> Result<(), SimError> {
        if n_samples == 0 {
            return Err(SimError::InvalidArgument(
                "a tap needs at least one sample".into(),
            ));
        }
        if !(self.is_finite() && depth_mm.is_finite()) {
            return Err(SimError::InvalidArgument(format!(
                "non-finite tap pose {self:?} / depth {depth_mm}"
            )));
        }
        Ok(())
    }

    pub fn is_finite(&self) -> bool {
        self.x_mm.is_finite() && self.y_mm.is_finite() && self.yaw_deg.is_finite()
    }
}

/// Where the sensor is relative to the object's edge, in the sensor's own convention
/// (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeRelative {
    /// Signed distance of the sensor centre from the edge, positive on the object (mm).
    pub distance_mm: f64,
    /// Edge tangent angle (object on the left) in the sensor frame, [0, 360) degrees.
    pub edge_angle_deg: f64,
    /// Edge tangent angle in the world frame, [0, 360) degrees.
    pub world_edge_angle_deg: f64,
    /// Signed curvature of the outline near the nearest point (1/mm).
    pub curvature_per_mm: f64,
    /// Nearest outline point (world, mm).
    pub nearest_mm: [f64; 2],
}

impl EdgeRelative {
    pub fn of(object: &Object, pose: &PlanarPose) -> Self {
        let q: BoundaryQuery = object.query(pose.point());
        Self {
            distance_mm: q.signed_distance_mm,
            edge_angle_deg: wrap_deg_360(q.tangent_angle_deg - pose.yaw_deg),
            world_edge_angle_deg: q.tangent_angle_deg,
            curvature_per_mm: q.curvature_per_mm,
            nearest_mm: [q.nearest_mm.x, q.nearest_mm.y],
        }
    }
}

/// Regularising count ε of the angle/position paper's measurement model (iCub edge).
///
/// That paper's eq. 1, `P_k(s|c) = h_k(s) / Σ_s h_k(s)`, has no regularisation: a value in an
/// empty bin of a class has probability zero. ε only keeps the logarithm of eq. 2 finite; it
/// must be negligible against one count (a class's histogram holds 5 taps × 100 samples = 500
/// values per taxel, so an empty bin gets ≈ 2·10⁻¹², i.e. ln P ≈ −27 against ≈ −2 for an
/// occupied bin). The exploration and manipulation papers' ε ≪ 1 (eq. 3 there) stays at
/// [`activetouch_perception::DEFAULT_EPSILON`]. See docs/simulation.md, "iCub reaction times".
pub const ICUB_EPSILON: f64 = 1e-9;

/// How much deeper the simulated TacTip presses on the objects it follows than on the straight
/// edge it was trained on (mm): the exploration paper trains on one stimulus and follows a
/// disk at another height, so its model is biased, not only noisy. The size is the one
/// calibration of this train/use mismatch, against Table I's touch-alone radial error
/// (docs/simulation.md, "Train/use depth mismatch").
pub const TACTIP_FOLLOW_DEPTH_OFFSET_MM: f64 = 1.0;

/// The physical model behind an edge setup.
#[derive(Debug, Clone)]
pub enum EdgeSensorModel {
    Tactip(TactipEdgeSensor),
    Icub(IcubFingertip),
}

/// An edge-perception setup (TacTip edge or iCub edge): sensor model, training grid and the
/// pose ↔ class convention of the module docs.
#[derive(Debug, Clone)]
pub struct EdgeSetup {
    kind: SensorKind,
    model: EdgeSensorModel,
    grid: ClassGrid,
    location_origin_mm: f64,
    /// Positions of the taps collected for one location class, relative to its value (mm).
    class_offsets_mm: Vec<f64>,
    /// Taps per (class, offset) in a generated dataset.
    repeats: usize,
    n_samples: usize,
    press_depth_mm: f64,
    /// How much deeper than in the data collection the pad presses on an object it follows
    /// (mm): that object's top stands this much above the height the robot was taught.
    follow_depth_offset_mm: f64,
}

impl EdgeSetup {
    /// Exploration paper: 127-pin TacTip; 20 radial classes (−10..9 mm, 1 mm) × 18 angles
    /// (0..340°, 20°); 25 frames per tap; pressed 3 mm; 5 taps per class.
    pub fn tactip_edge() -> Self {
        Self::tactip_edge_with(TactipEdgeSensor::paper())
    }

    pub fn tactip_edge_with(sensor: TactipEdgeSensor) -> Self {
        Self {
            kind: SensorKind::TactipEdge,
            model: EdgeSensorModel::Tactip(sensor),
            grid: ClassGrid::regular(-10.0, 1.0, 20, 0.0, 20.0, 18).expect("static grid"),
            location_origin_mm: 0.0,
            class_offsets_mm: vec![0.0],
            repeats: 5,
            n_samples: 25,
            press_depth_mm: 3.0,
            follow_depth_offset_mm: TACTIP_FOLLOW_DEPTH_OFFSET_MM,
        }
    }

    /// Angle/position paper: iCub fingertip; 18 position classes (0..17 mm, edge at 9 mm) ×
    /// 72 angles (5°); taps every 0.2 mm grouped 5 per class (offsets −0.4..0.4 mm); J = 100;
    /// the z axis may travel 3 mm below the top but stops at the pressure threshold.
    pub fn icub_edge() -> Self {
        Self::icub_edge_with(IcubFingertip::paper())
    }

    pub fn icub_edge_with(sensor: IcubFingertip) -> Self {
        Self {
            kind: SensorKind::IcubEdge,
            model: EdgeSensorModel::Icub(sensor),
            grid: ClassGrid::regular(0.0, 1.0, 18, 0.0, 5.0, 72).expect("static grid"),
            location_origin_mm: 9.0,
            class_offsets_mm: vec![-0.4, -0.2, 0.0, 0.2, 0.4],
            repeats: 1,
            n_samples: IcubFingertip::N_SAMPLES,
            press_depth_mm: 3.0,
            follow_depth_offset_mm: 0.0,
        }
    }

    pub fn kind(&self) -> SensorKind {
        self.kind
    }

    pub fn model(&self) -> &EdgeSensorModel {
        &self.model
    }

    /// The paper's training grid.
    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn location_origin_mm(&self) -> f64 {
        self.location_origin_mm
    }

    pub fn class_offsets_mm(&self) -> &[f64] {
        &self.class_offsets_mm
    }

    pub fn repeats(&self) -> usize {
        self.repeats
    }

    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The paper's measurement model settings (100 bins; ε per paper): iCub edge — the
    /// angle/position paper's unregularised eq. 1, approximated by [`ICUB_EPSILON`]; TacTip
    /// edge — the exploration paper's ε ≪ 1 (the perception crate's default).
    pub fn histogram_config(&self) -> HistogramConfig {
        match self.kind {
            SensorKind::IcubEdge => HistogramConfig {
                epsilon: ICUB_EPSILON,
                ..HistogramConfig::default()
            },
            _ => HistogramConfig::default(),
        }
    }

    /// The same setup pressing `offset_mm` deeper on followed objects than in data collection
    /// (0 removes the train/use mismatch).
    pub fn with_follow_depth_offset_mm(mut self, offset_mm: f64) -> Self {
        self.follow_depth_offset_mm = offset_mm;
        self
    }

    /// How much deeper than in the data collection the pad presses on an object it follows
    /// (mm); applied by the worlds built for following ([`crate::SimWorld::following_edge`]).
    pub fn follow_depth_offset_mm(&self) -> f64 {
        self.follow_depth_offset_mm
    }

    /// Nominal press depth (mm below the object's top) of the data collection.
    pub fn press_depth_mm(&self) -> f64 {
        self.press_depth_mm
    }

    pub fn n_dims(&self) -> usize {
        match &self.model {
            EdgeSensorModel::Tactip(s) => s.n_dims(),
            EdgeSensorModel::Icub(s) => s.n_dims(),
        }
    }

    /// Grid location value (mm) for a signed edge distance r: `origin + r`.
    pub fn location_mm(&self, distance_mm: f64) -> f64 {
        self.location_origin_mm + distance_mm
    }

    /// Signed edge distance r for a grid location value.
    pub fn distance_mm(&self, location_mm: f64) -> f64 {
        location_mm - self.location_origin_mm
    }

    /// The sensor's pose relative to the object's edge.
    pub fn relative(&self, object: &Object, pose: &PlanarPose) -> EdgeRelative {
        EdgeRelative::of(object, pose)
    }

    /// The grid class (location index, identity index) nearest a relative pose.
    pub fn nearest_class(&self, relative: &EdgeRelative) -> (usize, usize) {
        (
            self.grid
                .nearest_location(self.location_mm(relative.distance_mm)),
            self.grid.nearest_identity(relative.edge_angle_deg),
        )
    }

    /// The training stimulus for a class: a straight edge through the origin with tangent
    /// `angle_deg` (object on its left) and the sensor (yaw 0) at signed distance r from it.
    pub fn training_scene(
        &self,
        location_mm: f64,
        angle_deg: f64,
    ) -> Result<(Object, PlanarPose), SimError> {
        let edge = Object::straight_edge([0.0, 0.0], angle_deg)?;
        let r = self.distance_mm(location_mm);
        let n = (angle_deg + 90.0).to_radians();
        Ok((edge, PlanarPose::new(r * n.cos(), r * n.sin(), 0.0)))
    }

    /// One simulated tap at `pose`, pressed to `depth_mm` below the top (the iCub's z axis may
    /// stop earlier at its pressure threshold).
    pub fn tap<R: Rng + ?Sized>(
        &self,
        object: &Object,
        pose: &PlanarPose,
        depth_mm: f64,
        n_samples: usize,
        rng: &mut R,
    ) -> Result<Tap, SimError> {
        match &self.model {
            EdgeSensorModel::Tactip(s) => s.tap(object, pose, depth_mm, n_samples, rng),
            EdgeSensorModel::Icub(s) => s.tap(object, pose, depth_mm, n_samples, rng),
        }
    }
}

/// The rolling-cylinder setup of the manipulation paper: 800 locations at 0.1 mm over 80 mm
/// (location-only grid), 15 samples per increment, pad pressed to the nominal depth.
#[derive(Debug, Clone)]
pub struct RollerSetup {
    sensor: RollerSensor,
    grid: ClassGrid,
    depth_mm: f64,
}

impl RollerSetup {
    pub fn tactip_roller() -> Self {
        Self::with_sensor(RollerSensor::paper())
    }

    pub fn with_sensor(sensor: RollerSensor) -> Self {
        Self {
            sensor,
            grid: ClassGrid::regular(0.0, 0.1, crate::roller::N_LOCATIONS, 0.0, 1.0, 1)
                .expect("static grid"),
            depth_mm: crate::roller::NOMINAL_DEPTH_MM,
        }
    }

    pub fn sensor(&self) -> &RollerSensor {
        &self.sensor
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn depth_mm(&self) -> f64 {
        self.depth_mm
    }

    pub fn n_samples(&self) -> usize {
        crate::roller::N_SAMPLES
    }

    pub fn n_dims(&self) -> usize {
        self.sensor.n_dims()
    }

    /// Nearest location class for a sweep location (mm).
    pub fn nearest_location(&self, location_mm: f64) -> usize {
        self.grid.nearest_location(location_mm)
    }
}
