//! The loop settings of the exploration paper (TacTip edge + Kinect V2 depth vision):
//! exploratory edge servoing with threshold 2/N_θ (eq. 3), eq. 6's belief shift keeping the
//! angle belief, and σ = 0.3 for the visual prior.

use activetouch_control::{Fill, FollowConfig};
use activetouch_sim::EdgeSetup;

/// σ of the visual prior by default (paper: 0.3, the optimum of Fig. 10A and the σ of the gain
/// sweep).
pub const SWEEP_SIGMA: f64 = 0.3;

/// The paper's decision threshold, 2 / N_θ.
pub fn threshold(setup: &EdgeSetup) -> f64 {
    2.0 / setup.grid().n_identities() as f64
}

/// The loop settings of the exploration paper shared by the runners and `activetouch follow`:
/// threshold 2/N_θ (eq. 3), the setup's radial axis, and eq. 6's belief shift with the beliefs
/// shifted in from outside the location range uniform over location, keeping the angle belief
/// ([`Fill::UniformLocation`]).
pub fn follow_config(setup: &EdgeSetup) -> FollowConfig {
    FollowConfig {
        threshold: threshold(setup),
        radial: super::radial_axis(setup),
        shift_fill: Fill::UniformLocation,
        ..FollowConfig::default()
    }
}

/// The paper's algorithm as the runners use it: [`follow_config`] without the follower's bound on
/// the radial excursion of one decision episode (`max_episode_excursion_mm`, not in the paper;
/// `activetouch follow` keeps it). Every eq. 5 correction `[g (r_fix − r_est)]_l` is applied in
/// full, which at g = 2 is what loses touch alone (docs/reproduction.md).
pub fn paper_config(setup: &EdgeSetup) -> FollowConfig {
    FollowConfig {
        max_episode_excursion_mm: Some(f64::INFINITY),
        ..follow_config(setup)
    }
}
