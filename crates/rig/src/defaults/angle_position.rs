//! The loop settings of the angle/position paper (iCub fingertip): active fixation on the edge
//! with decision threshold 0.8 and a 2 mm exploratory step.

use activetouch_control::{Fixation, FollowConfig};
use activetouch_sim::EdgeSetup;

/// Decision threshold of the paper's contour following.
pub const FOLLOW_THRESHOLD: f64 = 0.8;
/// Exploratory step of the paper's contour following (mm).
pub const FOLLOW_STEP_MM: f64 = 2.0;

/// The contour-following policy of the paper: active fixation on the edge (the sensor's centre
/// class, r = 0) during perception, 2 mm along the decided edge after each decision.
pub fn follow_policy() -> Fixation {
    Fixation {
        target_mm: 0.0,
        exploratory_step_mm: FOLLOW_STEP_MM,
    }
}

/// The paper's loop settings: threshold 0.8 on the setup's radial axis.
pub fn follow_config(setup: &EdgeSetup) -> FollowConfig {
    FollowConfig {
        threshold: FOLLOW_THRESHOLD,
        radial: super::radial_axis(setup),
        ..FollowConfig::default()
    }
}
