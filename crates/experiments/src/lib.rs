//! One runner per figure and table of the reproduced papers, with plots and the report.
//!
//! Each runner simulates the paper's protocol on `activetouch-sim` (one calibration per sensor),
//! runs the perception and control crates on it, and writes JSON + CSV + SVG + PNG into an output
//! directory; [`reproduce`] runs them all and writes `REPORT.md` with, per paper, the table
//! "claim · paper value · ours · holds" computed from the runs.

pub mod angle_position;
pub mod beyond;
pub mod common;
mod error;
pub mod examples;
pub mod exploration;
pub mod manipulation;
pub mod output;
pub mod plot;
pub mod progress;
pub mod report;
mod reproduce;
pub mod run_figures;

pub use error::ExperimentError;
pub use reproduce::{reproduce, reproduce_with_progress};
