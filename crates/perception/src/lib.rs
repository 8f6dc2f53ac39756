//! The perception core of activetouch: class grids, tap data and datasets, the histogram
//! likelihood model, Bayesian beliefs and priors, and the evidence accumulator.

mod error;
mod tap;

pub use error::PerceptionError;
pub use tap::Tap;
