//! The researcher's workflow on hardware and in simulation: TOML [`setup`] files that describe a
//! rig, resumable data [`collect`](mod@collect)ion through an append-and-sync [`journal`], and self-describing
//! [`run_dir`]ectories for every training, validation and experiment run.
//!
//! The device side is whatever implements the `activetouch-devices` traits — the simulated world
//! or the ABB/TacTip/iCub drivers — so `collect --robot sim` and a real rig share this code.

pub mod collect;
pub mod journal;
pub mod progress;
pub mod run_dir;
pub mod setup;

pub use collect::{collect, plan, rig_pose, CollectError, CollectSummary, PlannedTap, TapShape};
pub use journal::{Journal, JournalError, JournalHeader, JournalRecord};
pub use run_dir::RunDir;
pub use setup::{Setup, SetupError};
