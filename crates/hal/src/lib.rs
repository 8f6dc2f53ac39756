//! Hardware drivers of activetouch (see the crate README).

mod error;
pub mod icub;
pub mod npz;
pub mod tactip;

pub use error::HalError;
