//! The one sensor vocabulary ([`SensorKind`] of the setup files) and what each kind means for
//! the rig: its simulated setup and grid, its device counterpart.

use crate::RigError;
use activetouch_sim::EdgeSetup;
pub use activetouch_workflow::setup::SensorKind;

/// The simulated sensor of the simulator's vocabulary for a kind (a device maps to the
/// simulated sensor of the same paper).
pub fn sim_kind(kind: SensorKind) -> activetouch_sim::SensorKind {
    match kind {
        SensorKind::TactipEdge | SensorKind::TactipCamera => {
            activetouch_sim::SensorKind::TactipEdge
        }
        SensorKind::IcubEdge | SensorKind::IcubCan => activetouch_sim::SensorKind::IcubEdge,
        SensorKind::TactipRoller => activetouch_sim::SensorKind::TactipRoller,
    }
}

/// The device of the same paper's kind (a device itself stays; the roller has none).
pub fn device_kind(kind: SensorKind) -> Result<SensorKind, RigError> {
    match kind {
        SensorKind::TactipEdge | SensorKind::TactipCamera => Ok(SensorKind::TactipCamera),
        SensorKind::IcubEdge | SensorKind::IcubCan => Ok(SensorKind::IcubCan),
        SensorKind::TactipRoller => Err(RigError::config(
            "sensor tactip-roller has no device driver (the roller rig is simulated only)",
        )),
    }
}

/// The edge setup (grid, tap, calibration) of an edge sensor kind, simulated or real.
pub fn edge_setup(kind: SensorKind) -> Result<EdgeSetup, RigError> {
    match kind {
        SensorKind::TactipEdge | SensorKind::TactipCamera => Ok(EdgeSetup::tactip_edge()),
        SensorKind::IcubEdge | SensorKind::IcubCan => Ok(EdgeSetup::icub_edge()),
        SensorKind::TactipRoller => Err(RigError::config(
            "sensor tactip-roller is the rolling-cylinder rig of `manipulate`; `follow` needs an \
             edge sensor (tactip-edge, icub-edge, tactip-camera, icub-can)",
        )),
    }
}

/// "`a`×`b` (n_loc × n_id)" of a grid, for messages.
pub fn grid_size(grid: &activetouch_perception::ClassGrid) -> String {
    format!(
        "{} locations × {} identities",
        grid.n_locations(),
        grid.n_identities()
    )
}

/// Which shipped sensor kind a grid belongs to, if any (for messages).
pub fn kind_of_grid(grid: &activetouch_perception::ClassGrid) -> Option<SensorKind> {
    [SensorKind::TactipEdge, SensorKind::IcubEdge]
        .into_iter()
        .find(|k| edge_setup(*k).is_ok_and(|s| s.grid() == grid))
        .or_else(|| {
            (activetouch_sim::RollerSetup::tactip_roller().grid() == grid)
                .then_some(SensorKind::TactipRoller)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_maps_without_a_default() {
        for kind in SensorKind::ALL {
            let sim = sim_kind(kind);
            assert_eq!(sim.as_str(), kind.simulated().name());
            if kind != SensorKind::TactipRoller {
                let setup = edge_setup(kind).unwrap();
                assert_eq!(kind_of_grid(setup.grid()), Some(kind.simulated()));
                assert!(device_kind(kind).unwrap().is_hardware());
            }
        }
    }
}
