//! One module per area of the command line.
pub mod perception;
pub mod abb;
pub mod vision;
