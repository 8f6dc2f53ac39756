//! The perception core of activetouch: class grids, tap data and datasets, the histogram
//! likelihood model, Bayesian beliefs and priors, the evidence accumulator, and offline Monte
//! Carlo validation — the "biomimetic active touch" perception of the three papers in
//! `shared/papers/` (equation numbers are cited where they are implemented).
//!
//! Depends on nothing heavier than faer, serde, rayon, bincode and zip; no devices, no plotting.
//!
//! * [`ClassGrid`] — location (mm) × identity (deg, circular) classes; class order
//!   `location * n_identities + identity` everywhere.
//! * [`Tap`], [`Dataset`], [`DatasetMetadata`] — validated data; `.npz` files numpy loads.
//! * [`HistogramModel`] — the histogram likelihood (manipulation eq. 3, exploration eq. 7),
//!   single-tap and batch (cache-blocked; or as a faer matrix product) evaluation from compact
//!   f32 tables within [`HistogramModel::tolerance`] of the f64 definition, versioned bincode
//!   files.
//! * [`simd`] — the kernel's SIMD level (AVX-512, AVX2, portable, scalar), chosen once.
//! * [`Belief`], [`ShiftFill`], [`Decision`], [`Prior`] — recursive Bayes, marginals, decisions,
//!   belief shifting, uniform / visual Gaussian / power-law priors.
//! * [`EvidenceAccumulator`] — tap → update → decide, with reaction time.
//! * [`synthetic`] — small synthetic datasets for tests and benchmarks (not a sensor model).
//! * [`validation`] — passive/active Monte Carlo validation, per-class error tables.
//!
//! ```
//! use activetouch_perception::{Belief, ClassGrid, Prior, ShiftFill};
//! let grid = ClassGrid::regular(0.0, 1.0, 18, 0.0, 5.0, 72).unwrap();
//! let mut belief = Prior::VisualGaussian { location_mm: 9.0, angle_deg: 45.0, sigma: 0.1 }
//!     .belief(&grid)
//!     .unwrap();
//! belief.update(&vec![-3.0; grid.n_classes()]).unwrap();
//! belief.shift_locations(2, ShiftFill::Uniform);
//! assert!((belief.probabilities().iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! ```

mod accumulator;
pub mod atomic;
mod belief;
mod dataset;
mod error;
mod grid;
mod model;
pub mod npy;
mod prior;
pub mod synthetic;
mod tap;
pub mod validation;

pub use accumulator::{check_threshold, EvidenceAccumulator, Step};
pub use belief::{Belief, Decision, ShiftFill};
pub use dataset::{Dataset, DatasetMetadata};
pub use error::PerceptionError;
pub use grid::{wrap_angle_deg, ClassGrid};
pub use model::{
    HistogramConfig, HistogramModel, BATCH_TOLERANCE, DEFAULT_EPSILON, DEFAULT_N_BINS,
    DELTA_RELATIVE_ERROR, MODEL_FORMAT_VERSION, MODEL_MAGIC,
};
pub use prior::Prior;
pub use tap::{Tap, TapBatch, TapView};

/// The SIMD level of the likelihood kernel: which levels this CPU can run, which one models
/// are built for (chosen once per process; `ACTIVETOUCH_SIMD` forces it), and forcing one.
pub mod simd {
    pub use crate::model::arch::{current, force, Level, ENV_VAR};
}
