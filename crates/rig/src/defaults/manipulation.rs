//! The loop settings of the manipulation paper (TacTip rolling a 40 mm cylinder): the
//! trajectory `x_traj(t) = 0.4 t sin(2πt/20)` centred on the sensor's location range, moves of
//! up to ±10 mm, one tap a second for 100 s.

use activetouch_control::{ManipulateConfig, SineRamp, Trajectory};
use activetouch_devices::TapMotion;
use activetouch_sim::RollerSetup;

/// Robot x/y placement noise of the online (physics) runs (sd, mm): the world's, not the
/// sensor's, so it is the same for every online run.
pub const ONLINE_ROBOT_NOISE_SD_MM: f64 = 0.1;
/// Tracking tolerance (mm) that counts as "back on the trajectory".
pub const RECOVERY_TOLERANCE_MM: f64 = 3.0;

/// The paper's manipulation settings on a roller grid (trajectory centred on the range).
pub fn config(setup: &RollerSetup, alpha: f64) -> ManipulateConfig {
    let l = setup.grid().locations_mm();
    let centre = (l[0] + l[l.len() - 1]) / 2.0;
    ManipulateConfig {
        policy: Trajectory {
            target: SineRamp::paper(centre),
            max_move_mm: 10.0,
        },
        alpha,
        duration_s: 100.0,
        dt_s: 1.0,
        // Robot x of location 0, so that the sensor starts at the centre location with the
        // cylinder at its home position (in contact the location moves 1:1 with the sensor).
        origin_mm: [
            activetouch_sim::world::CYLINDER_HOME_X_MM
                - activetouch_sim::roller::offset_of_location_mm(centre)
                - centre,
            0.0,
        ],
        start_location_mm: centre,
        keep_contact: true,
    }
}

/// The tap motion of the roller (press depth of its data collection).
pub fn motion(setup: &RollerSetup) -> TapMotion {
    TapMotion {
        approach_height_mm: 5.0,
        press_depth_mm: setup.depth_mm(),
        n_samples: setup.n_samples(),
    }
}
