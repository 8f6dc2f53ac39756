//! One module per area of the command line.
pub mod perception;
pub mod abb;
pub mod vision;
pub mod simulate;
pub mod hardware;
pub mod workflow;
pub mod sensors;
pub mod control;
pub mod run_config;
