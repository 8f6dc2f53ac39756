//! The production defaults of the simulated rig, shared by `follow`, `manipulate` and the paper
//! runners of `activetouch-experiments`: the base seed, the trained model per simulated sensor,
//! the tap motion, ground truth from the object geometry, and each paper's loop settings
//! ([`exploration`], [`angle_position`], [`manipulation`]).
//!
//! Everything here comes from one calibration per sensor in `activetouch-sim`
//! (`EdgeSetup::icub_edge`, `EdgeSetup::tactip_edge`, `RollerSetup::tactip_roller`); nothing
//! changes a sensor parameter.

pub mod angle_position;
pub mod exploration;
pub mod manipulation;

use crate::{RigError, SensorKind};
use activetouch_control::{FollowConfig, RadialAxis, TrueEdge};
use activetouch_devices::TapMotion;
use activetouch_perception::{Dataset, HistogramConfig, HistogramModel};
use activetouch_sim::{
    generate_edge, generate_roller, EdgeSetup, GenerateOptions, Object, RollerSetup, Split,
};
use nalgebra::Point2;

/// Seeds: one base seed for the default models and the whole reproduction; runners derive
/// theirs from it.
pub const BASE_SEED: u64 = 2024;

/// A trained model and the datasets it came from.
pub struct Trained {
    pub train: Dataset,
    pub test: Dataset,
    pub model: HistogramModel,
}

/// Generates the train/test datasets of an edge setup and trains the histogram model.
pub fn train_edge(setup: &EdgeSetup, seed: u64) -> Result<Trained, RigError> {
    let train = generate_edge(setup, &GenerateOptions::new(seed, Split::Train))?;
    let test = generate_edge(setup, &GenerateOptions::new(seed, Split::Test))?;
    let model = HistogramModel::train(&train, &setup.histogram_config())?;
    Ok(Trained { train, test, model })
}

/// Generates the roller's train/test sweeps and trains the histogram model.
pub fn train_roller(setup: &RollerSetup, seed: u64) -> Result<Trained, RigError> {
    let train = generate_roller(setup, &GenerateOptions::new(seed, Split::Train))?;
    let test = generate_roller(setup, &GenerateOptions::new(seed, Split::Test))?;
    let model = HistogramModel::train(&train, &HistogramConfig::default())?;
    Ok(Trained { train, test, model })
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

/// The loop settings `follow` runs with: the paper of the sensor (exploration eqs. 3 and 6 for
/// the TacTip, the angle/position paper's threshold 0.8 for the iCub) plus backtracking to the
/// last contact after two free taps (docs/reproduction.md) and the default bound on an
/// episode's excursion, which the paper runners lift.
pub fn production_follow_config(kind: SensorKind, setup: &EdgeSetup) -> FollowConfig {
    let mut config = match kind {
        SensorKind::IcubEdge | SensorKind::IcubCan => angle_position::follow_config(setup),
        SensorKind::TactipEdge | SensorKind::TactipCamera | SensorKind::TactipRoller => {
            FollowConfig {
                max_episode_excursion_mm: None,
                ..exploration::paper_config(setup)
            }
        }
    };
    config.backtrack_after = Some(2);
    config
}
