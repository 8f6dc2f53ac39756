//! Small synthetic datasets for tests, examples and benchmarks of this crate and its users.
//!
//! Not a sensor model (the simulator lives in `activetouch-sim`): each class gets a smooth
//! per-dimension template, scaled over the tap by a press-and-release profile, plus uniform noise.
//! Neighbouring classes have similar templates, so perception is imperfect in a realistic way.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{ClassGrid, Dataset, DatasetMetadata, PerceptionError, Tap};

/// Shape of a synthetic dataset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticSpec {
    pub n_samples: usize,
    pub n_dims: usize,
    pub taps_per_class: usize,
    /// Half-width of the uniform noise, relative to a template amplitude of 1.
    pub noise: f64,
    pub seed: u64,
}

/// A dataset on `grid` (see the module docs).
pub fn synthetic_dataset(
    grid: &ClassGrid,
    spec: &SyntheticSpec,
) -> Result<Dataset, PerceptionError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let (mut taps, mut loc, mut id) = (vec![], vec![], vec![]);
    let loc_span = grid.location_range_mm().max(1e-9);
    for l in 0..grid.n_locations() {
        let x = (grid.locations_mm()[l] - grid.locations_mm()[0]) / loc_span;
        for i in 0..grid.n_identities() {
            let theta = grid.identities_deg()[i].to_radians();
            let template: Vec<f64> = (0..spec.n_dims)
                .map(|k| {
                    let phase = k as f64 * 0.37;
                    (3.0 * x + phase).sin() + 0.8 * (theta + phase * 1.7).cos()
                })
                .collect();
            for _ in 0..spec.taps_per_class {
                let mut v = Vec::with_capacity(spec.n_samples * spec.n_dims);
                for j in 0..spec.n_samples {
                    let s = if spec.n_samples > 1 {
                        (std::f64::consts::PI * j as f64 / (spec.n_samples - 1) as f64).sin()
                    } else {
                        1.0
                    };
                    for t in &template {
                        let noise = spec.noise * rng.random_range(-1.0..=1.0);
                        v.push((s * t + noise) as f32);
                    }
                }
                taps.push(Tap::new(spec.n_samples, spec.n_dims, v)?);
                loc.push(l);
                id.push(i);
            }
        }
    }
    let metadata = DatasetMetadata {
        sensor: "synthetic".into(),
        seed: Some(spec.seed),
        units: "arbitrary".into(),
        generator: format!(
            "activetouch-perception {} synthetic",
            env!("CARGO_PKG_VERSION")
        ),
        extra: serde_json::json!({ "noise": spec.noise }),
    };
    Dataset::new(grid.clone(), taps, loc, id, metadata)
}

/// Like [`synthetic_dataset`], but closer to real tactile taps: each class touches a localised
/// patch of the dimensions (pins/taxels near the contact move, the others stay at rest) and each
/// tap has rest phases before and after the press (the first and last 20% of samples), so most
/// dimensions of a tap fall into a few repeated bins. Used by the benchmarks.
pub fn synthetic_contact_dataset(
    grid: &ClassGrid,
    spec: &SyntheticSpec,
) -> Result<Dataset, PerceptionError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let (mut taps, mut loc, mut id) = (vec![], vec![], vec![]);
    let loc_span = grid.location_range_mm().max(1e-9);
    let n_s = spec.n_samples;
    for l in 0..grid.n_locations() {
        let x = (grid.locations_mm()[l] - grid.locations_mm()[0]) / loc_span;
        for i in 0..grid.n_identities() {
            let theta = grid.identities_deg()[i].to_radians();
            let centre = (0.5 * x + theta / std::f64::consts::TAU).fract();
            let template: Vec<f64> = (0..spec.n_dims)
                .map(|k| {
                    let pos = k as f64 / spec.n_dims as f64;
                    let d = (pos - centre).abs().min(1.0 - (pos - centre).abs());
                    let reach = (-(d * d) / (2.0 * 0.08 * 0.08)).exp();
                    reach
                        * ((3.0 * x + k as f64 * 0.37).sin()
                            + 0.8 * (theta + k as f64 * 0.63).cos())
                })
                .collect();
            for _ in 0..spec.taps_per_class {
                let mut v = Vec::with_capacity(n_s * spec.n_dims);
                for j in 0..n_s {
                    let u = (j as f64 + 0.5) / n_s as f64;
                    let s = if (0.2..0.8).contains(&u) {
                        (std::f64::consts::PI * (u - 0.2) / 0.6).sin()
                    } else {
                        0.0
                    };
                    for t in &template {
                        let noise = spec.noise * rng.random_range(-1.0..=1.0);
                        v.push((s * t + noise) as f32);
                    }
                }
                taps.push(Tap::new(n_s, spec.n_dims, v)?);
                loc.push(l);
                id.push(i);
            }
        }
    }
    let metadata = DatasetMetadata {
        sensor: "synthetic-contact".into(),
        seed: Some(spec.seed),
        units: "arbitrary".into(),
        generator: format!(
            "activetouch-perception {} synthetic contact",
            env!("CARGO_PKG_VERSION")
        ),
        extra: serde_json::json!({ "noise": spec.noise }),
    };
    Dataset::new(grid.clone(), taps, loc, id, metadata)
}
