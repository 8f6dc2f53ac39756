//! Shared pieces of the runners: the effort of a run, and the rig's defaults
//! (`activetouch_rig::defaults`: base seed, trained models per simulated sensor, tap motion,
//! ground truth from the object geometry) under the names the runners use. Edge following and
//! manipulation runs go through the rig's simulated path (`activetouch_rig::SimFollow`,
//! `activetouch_rig::manipulate::run_once`).
//!
//! Everything a runner uses comes from one calibration per sensor in `activetouch-sim`
//! (`EdgeSetup::icub_edge`, `EdgeSetup::tactip_edge`, `RollerSetup::tactip_roller`); no runner
//! changes a sensor parameter.

use crate::ExperimentError;
pub use activetouch_rig::defaults::{
    edge_motion, radial_axis, rightmost_point, true_edge, Trained, BASE_SEED,
};
use activetouch_sim::{EdgeSetup, RollerSetup, SensorKind};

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

/// [`activetouch_rig::defaults::train_edge`]: the train/test datasets of an edge setup and its
/// trained histogram model.
pub fn train_edge(setup: &EdgeSetup, seed: u64) -> Result<Trained, ExperimentError> {
    Ok(activetouch_rig::defaults::train_edge(setup, seed)?)
}

/// [`activetouch_rig::defaults::train_roller`]: the roller's train/test sweeps and its trained
/// histogram model.
pub fn train_roller(setup: &RollerSetup, seed: u64) -> Result<Trained, ExperimentError> {
    Ok(activetouch_rig::defaults::train_roller(setup, seed)?)
}

/// The edge setup of a sensor kind.
pub fn edge_setup(kind: SensorKind) -> EdgeSetup {
    match kind {
        SensorKind::IcubEdge => EdgeSetup::icub_edge(),
        _ => EdgeSetup::tactip_edge(),
    }
}
