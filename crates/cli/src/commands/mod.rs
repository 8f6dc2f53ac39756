//! One module per area of the command line.
pub mod abb;
pub mod control;
pub mod hardware;
pub mod perception;
pub mod run_config;
pub mod sensors;
pub mod simulate;
pub mod vision;
pub mod workflow;
