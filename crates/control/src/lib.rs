//! Active-touch control for activetouch: the policies that decide *where to move next* and the
//! perceive–act loop that runs them against any robot and tactile sensor.
//!
//! - Policies ([`policy`]): [`Fixation`] (angle/position paper eqs. 8–9), [`EdgeServo`]
//!   (exploration paper §III-B.2, eqs. 4–6), [`Trajectory`] (manipulation paper eq. 9, ±10 mm);
//!   beyond the papers, [`InfoGain`] ([`infogain`]): the move whose next tap is expected to
//!   reduce the entropy of the decided quantity most.
//! - Perception interface ([`perceiver`]): the loop needs a [`Perceiver`] — a belief over the
//!   class grid that taps update and moves shift; [`BayesPerceiver`] is the
//!   histogram model and belief of `activetouch-perception` behind it.
//! - Loops: [`follow_edge`] (contour following / edge servoing, until the contour closes, the
//!   edge is lost, or the budget ends) and [`manipulate`](mod@manipulate) (trajectory following with a power-law
//!   prior α), both logging every tap as serde-serialisable records.
//! - Geometry ([`geometry`]): the edge frame (angle, radial displacement) and
//!   [`ClosureTracker`], which recognises one full turn around any closed outline.
//!
//! The environment is a [`activetouch_devices::Tapper`] over any `Robot` + `TactileSensor`:
//! the simulated worlds of `activetouch-sim`, replayed datasets, or ABB hardware.

mod bayes;
mod error;
pub mod follow;
pub mod geometry;
pub mod infogain;
pub mod manipulate;
pub mod perceiver;
pub mod policy;

pub use bayes::BayesPerceiver;
pub use error::ControlError;
pub use follow::{
    follow_edge, DecisionRecord, FollowConfig, FollowHooks, FollowRun, FollowStep, FollowSummary,
    RunStatus, TrueEdge,
};
pub use geometry::{outward_normal, tangent, wrap_deg, ClosureTracker, RadialAxis};
pub use infogain::{CandidateScore, InfoGain, InfoGainConfig, InfoTarget};
pub use manipulate::{
    manipulate, ManipulateConfig, ManipulateHooks, ManipulateRun, ManipulateStep, ManipulateSummary,
};
pub use perceiver::{decide, estimate, Decision, Estimate, Fill, Perceiver};
pub use policy::{floor_to_class, EdgePolicy, EdgeServo, Fixation, SineRamp, Trajectory};
