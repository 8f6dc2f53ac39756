//! Shared pieces of the runners: trained models per simulated sensor, simulated worlds, ground
//! truth from the object geometry, and edge following on the physics world.
//!
//! Everything a runner uses comes from one calibration per sensor in `activetouch-sim`
//! (`EdgeSetup::icub_edge`, `EdgeSetup::tactip_edge`, `RollerSetup::tactip_roller`); no runner
//! changes a sensor parameter.

use crate::ExperimentError;
use activetouch_control::{
    follow_edge, BayesPerceiver, EdgePolicy, FollowConfig, FollowHooks, FollowRun, RadialAxis,
    TrueEdge,
};
use activetouch_devices::{TapMotion, Tapper};
use activetouch_perception::{Dataset, HistogramConfig, HistogramModel};
use activetouch_sim::{
    generate_edge, generate_roller, EdgeSetup, GenerateOptions, Object, RollerSetup, SensorKind,
    SimRobot, SimSensor, SimWorld, Split,
};
use nalgebra::Point2;

/// How much work a run does: the full paper protocol or the reduced `--quick` one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Effort {
    pub quick: bool,
}

impl Effort {
    /// Monte Carlo iterations per point (10000 in the papers).
    pub fn iterations(&self) -> usize {
        if self.quick {
            1000
        } else {
            10000
        }
    }
    /// Repeated online runs per condition.
    pub fn online_repeats(&self) -> usize {
        if self.quick {
            1
        } else {
            3
        }
    }
}

/// Seeds: one base seed for the whole reproduction; runners derive theirs from it.
pub const BASE_SEED: u64 = 2024;

/// A trained model and the datasets it came from.
pub struct Trained {
    pub train: Dataset,
    pub test: Dataset,
    pub model: HistogramModel,
}

/// Generates the train/test datasets of an edge setup and trains the histogram model.
pub fn train_edge(setup: &EdgeSetup, seed: u64) -> Result<Trained, ExperimentError> {
    let train = generate_edge(setup, &GenerateOptions::new(seed, Split::Train))?;
    let test = generate_edge(setup, &GenerateOptions::new(seed, Split::Test))?;
    let model = HistogramModel::train(&train, &setup.histogram_config())?;
    Ok(Trained { train, test, model })
}

/// Generates the roller's train/test sweeps and trains the histogram model.
pub fn train_roller(setup: &RollerSetup, seed: u64) -> Result<Trained, ExperimentError> {
    let train = generate_roller(setup, &GenerateOptions::new(seed, Split::Train))?;
    let test = generate_roller(setup, &GenerateOptions::new(seed, Split::Test))?;
    let model = HistogramModel::train(&train, &HistogramConfig::default())?;
    Ok(Trained { train, test, model })
}

/// The edge setup of a sensor kind.
pub fn edge_setup(kind: SensorKind) -> EdgeSetup {
    match kind {
        SensorKind::IcubEdge => EdgeSetup::icub_edge(),
        _ => EdgeSetup::tactip_edge(),
    }
}

/// The radial axis of an edge setup: the sim's location is `origin + r_sim` with `r_sim`
/// positive on the object, i.e. the control frame's outward radial displacement is its negation.
pub fn radial_axis(setup: &EdgeSetup) -> RadialAxis {
    RadialAxis {
        edge_location_mm: setup.location_origin_mm(),
        outward_sign: -1.0,
    }
}

/// Ground truth of an object at a point, in the control crate's edge frame.
pub fn true_edge(object: &Object, p: [f64; 2]) -> TrueEdge {
    let q = object.query(Point2::new(p[0], p[1]));
    TrueEdge {
        signed_distance_mm: -q.signed_distance_mm,
        tangent_deg: q.tangent_angle_deg,
        nearest_mm: [q.nearest_mm.x, q.nearest_mm.y],
    }
}

/// The outline's rightmost point (the follower's default start) and the true tangent there.
pub fn rightmost_point(object: &Object) -> ([f64; 2], f64) {
    let outline = object.outline_mm();
    let p = outline
        .iter()
        .copied()
        .fold([f64::NEG_INFINITY, 0.0], |best, q| {
            if q[0] > best[0] {
                q
            } else {
                best
            }
        });
    let t = true_edge(object, p);
    (t.nearest_mm, t.tangent_deg)
}

/// The tap motion of an edge setup (press depth of its data collection).
pub fn edge_motion(setup: &EdgeSetup) -> TapMotion {
    TapMotion {
        approach_height_mm: 5.0,
        press_depth_mm: setup.press_depth_mm(),
        n_samples: setup.n_samples(),
    }
}

/// Edge following on a physics world around `object`, starting at `start` (default: the
/// rightmost outline point), with an optional prior per decision episode.
#[allow(clippy::too_many_arguments)]
pub fn follow_on_physics(
    setup: &EdgeSetup,
    model: &HistogramModel,
    object: &Object,
    policy: &dyn EdgePolicy,
    config: &FollowConfig,
    start: Option<[f64; 2]>,
    robot_noise_sd_mm: f64,
    seed: u64,
    prior: Option<Box<activetouch_control::follow::PriorFn<'_>>>,
) -> Result<FollowRun, ExperimentError> {
    let world = SimWorld::physics_edge(setup.clone(), object.clone(), seed)
        .with_robot_noise(robot_noise_sd_mm);
    let mut tapper: Tapper<SimRobot, SimSensor> =
        Tapper::new(world.robot(), world.sensor(), edge_motion(setup))?;
    let mut perceiver = BayesPerceiver::new(model.clone());
    let mut config = config.clone();
    let start = match start {
        Some(p) => p,
        None => {
            // At an outline's rightmost point the counter-clockwise tangent points along +y.
            if config.start_angle_deg.is_none() {
                config.start_angle_deg = Some(90.0);
            }
            rightmost_point(object).0
        }
    };
    let truth = |p: [f64; 2]| Some(true_edge(object, p));
    let run = follow_edge(
        &mut tapper,
        &mut perceiver,
        policy,
        &config,
        start,
        FollowHooks {
            truth: Some(&truth),
            prior,
            stop: None,
        },
    )?;
    Ok(run)
}
