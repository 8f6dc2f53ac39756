//! The perception core of activetouch: class grids, tap data and datasets, the histogram
//! likelihood model, Bayesian beliefs and priors, and the evidence accumulator.

mod accumulator;
mod belief;
mod dataset;
mod error;
mod grid;
mod model;
pub mod npy;
mod prior;
mod tap;

pub use accumulator::{check_threshold, EvidenceAccumulator, Step};
pub use belief::{Belief, Decision, ShiftFill};
pub use dataset::{Dataset, DatasetMetadata};
pub use error::PerceptionError;
pub use grid::{wrap_angle_deg, ClassGrid};
pub use model::{
    HistogramConfig, HistogramModel, BATCH_TOLERANCE, DEFAULT_EPSILON, DEFAULT_N_BINS,
    MODEL_FORMAT_VERSION, MODEL_MAGIC,
};
pub use prior::Prior;
pub use tap::Tap;
