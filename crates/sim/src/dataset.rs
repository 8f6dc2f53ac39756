//! Dataset generation as the papers collected their data: every class of the training grid
//! tapped on a straight edge (or every increment of the roller sweep), twice — once per split,
//! from independent noise. Deterministic per seed and independent of the thread count: tap `i`
//! draws from its own stream derived from (seed, split, i) ([`crate::rng::stream`]).

use crate::rng::stream;
use crate::roller::offset_of_location_mm;
use crate::setup::{EdgeSetup, RollerSetup, SensorKind};
use crate::SimError;
use activetouch_perception::{ClassGrid, Dataset, DatasetMetadata, Tap};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::Ordering;

/// Which of the two data collections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Test,
}

impl Split {
    fn id(self) -> u64 {
        match self {
            Split::Train => 1,
            Split::Test => 2,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
        }
    }
}

impl std::str::FromStr for Split {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s {
            "train" => Ok(Split::Train),
            "test" => Ok(Split::Test),
            _ => Err(SimError::InvalidArgument(format!(
                "unknown split {s:?}; expected train or test"
            ))),
        }
    }
}

const PURPOSE_TAP: u64 = 1;

/// What to generate. `None` fields take the paper's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerateOptions {
    pub seed: u64,
    pub split: Split,
    /// Taps per class and tap position (edge setups) or sweeps (roller).
    pub repeats: Option<usize>,
    /// Number of identity classes, evenly spaced over 360° (edge setups only).
    pub n_angles: Option<usize>,
    /// Keep every `location_stride`-th location class (1 = all).
    pub location_stride: usize,
    /// Samples per tap.
    pub n_samples: Option<usize>,
}

impl GenerateOptions {
    pub fn new(seed: u64, split: Split) -> Self {
        Self {
            seed,
            split,
            repeats: None,
            n_angles: None,
            location_stride: 1,
            n_samples: None,
        }
    }

    fn validate(&self) -> Result<(), SimError> {
        if self.repeats == Some(0) {
            return Err(SimError::InvalidArgument(
                "repeats must be at least 1".into(),
            ));
        }
        if self.n_angles == Some(0) {
            return Err(SimError::InvalidArgument(
                "the grid needs at least one angle class".into(),
            ));
        }
        if self.location_stride == 0 {
            return Err(SimError::InvalidArgument(
                "location_stride must be at least 1".into(),
            ));
        }
        if self.n_samples == Some(0) {
            return Err(SimError::InvalidArgument(
                "n_samples must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

fn strided(values: &[f64], stride: usize) -> Vec<f64> {
    values.iter().step_by(stride).copied().collect()
}

fn metadata(
    kind: SensorKind,
    options: &GenerateOptions,
    extra: serde_json::Value,
) -> DatasetMetadata {
    DatasetMetadata {
        sensor: kind.as_str().to_string(),
        seed: Some(options.seed),
        units: "mm".to_string(),
        generator: format!("activetouch-sim {}", env!("CARGO_PKG_VERSION")),
        extra: serde_json::json!({
            "split": options.split.as_str(),
            "options": options,
            "model": extra,
        }),
    }
}

/// Generates the named paper setup.
pub fn generate(kind: SensorKind, options: &GenerateOptions) -> Result<Dataset, SimError> {
    generate_with_progress(kind, options, &|_, _| {})
}

/// As [`generate`], calling `on_tap(done, total)` after each tap (from the worker threads, in
/// no particular order), for a progress display.
pub fn generate_with_progress(
    kind: SensorKind,
    options: &GenerateOptions,
    on_tap: &(dyn Fn(usize, usize) + Sync),
) -> Result<Dataset, SimError> {
    match kind {
        SensorKind::TactipEdge => edge(&EdgeSetup::tactip_edge(), options, on_tap),
        SensorKind::IcubEdge => edge(&EdgeSetup::icub_edge(), options, on_tap),
        SensorKind::TactipRoller => roller(&RollerSetup::tactip_roller(), options, on_tap),
    }
}

/// Edge data: for every angle class the straight edge is turned to that angle, and the sensor
/// taps at every location class (at each of the setup's tap offsets), `repeats` times.
pub fn generate_edge(setup: &EdgeSetup, options: &GenerateOptions) -> Result<Dataset, SimError> {
    edge(setup, options, &|_, _| {})
}

fn edge(
    setup: &EdgeSetup,
    options: &GenerateOptions,
    on_tap: &(dyn Fn(usize, usize) + Sync),
) -> Result<Dataset, SimError> {
    options.validate()?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let identities = match options.n_angles {
        Some(n) => (0..n).map(|i| 360.0 * i as f64 / n as f64).collect(),
        None => setup.grid().identities_deg().to_vec(),
    };
    let locations = strided(setup.grid().locations_mm(), options.location_stride);
    let grid = ClassGrid::new(locations, identities)?;
    let offsets = setup.class_offsets_mm();
    let repeats = options.repeats.unwrap_or(setup.repeats());
    let n_samples = options.n_samples.unwrap_or(setup.n_samples());
    let per_class = offsets.len() * repeats;
    let n_taps = grid.n_classes() * per_class;
    let taps: Vec<(Tap, usize, usize)> = (0..n_taps)
        .into_par_iter()
        .map(|index| {
            let class = index / per_class;
            let k = (index % per_class) / repeats;
            let (l, i) = grid.class_labels(class);
            let location = grid.locations_mm()[l] + offsets[k];
            let (object, pose) = setup.training_scene(location, grid.identities_deg()[i])?;
            let mut rng = stream(options.seed, options.split.id(), PURPOSE_TAP, index as u64);
            let tap = setup.tap(&object, &pose, setup.press_depth_mm(), n_samples, &mut rng)?;
            on_tap(done.fetch_add(1, Ordering::Relaxed) + 1, n_taps);
            Ok((tap, l, i))
        })
        .collect::<Result<_, SimError>>()?;
    let (mut t, mut li, mut ii) = (Vec::with_capacity(n_taps), Vec::new(), Vec::new());
    for (tap, l, i) in taps {
        t.push(tap);
        li.push(l);
        ii.push(i);
    }
    let extra = match setup.model() {
        crate::setup::EdgeSensorModel::Tactip(s) => serde_json::json!({"tactip_noise": s.noise(),
            "location": "signed distance from the edge, positive on the object", "press_depth_mm": setup.press_depth_mm(),
            "dims": "pin x displacements (0..127) then y (127..254), mm"}),
        crate::setup::EdgeSensorModel::Icub(s) => serde_json::json!({"icub_noise": s.noise(),
            "location": "9 mm + signed distance from the edge (positive on the object)",
            "dims": "12 taxel readings, counts"}),
    };
    let mut meta = metadata(setup.kind(), options, extra);
    if setup.kind() == SensorKind::IcubEdge {
        meta.units = "counts".into();
    }
    Ok(Dataset::new(grid, t, li, ii, meta)?)
}

/// Roller data: `repeats` sweeps over the 800 increments (0.1 mm each); each increment's
/// samples span the cylinder offsets of its 0.1 mm of sensor travel.
pub fn generate_roller(
    setup: &RollerSetup,
    options: &GenerateOptions,
) -> Result<Dataset, SimError> {
    roller(setup, options, &|_, _| {})
}

fn roller(
    setup: &RollerSetup,
    options: &GenerateOptions,
    on_tap: &(dyn Fn(usize, usize) + Sync),
) -> Result<Dataset, SimError> {
    options.validate()?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    if options.n_angles.is_some_and(|n| n != 1) {
        return Err(SimError::InvalidArgument(
            "the roller grid is location-only; --angles does not apply".into(),
        ));
    }
    let locations = strided(setup.grid().locations_mm(), options.location_stride);
    let grid = ClassGrid::locations_only(locations)?;
    let repeats = options.repeats.unwrap_or(1);
    let n_samples = options.n_samples.unwrap_or(setup.n_samples());
    let step = setup.grid().location_step_mm();
    let n_taps = grid.n_locations() * repeats;
    let taps: Vec<Tap> = (0..n_taps)
        .into_par_iter()
        .map(|index| {
            let l = index / repeats;
            let x = grid.locations_mm()[l];
            let mut rng = stream(options.seed, options.split.id(), PURPOSE_TAP, index as u64);
            let tap = setup.sensor().increment(
                offset_of_location_mm(x),
                offset_of_location_mm(x + step),
                setup.depth_mm(),
                n_samples,
                &mut rng,
            );
            on_tap(done.fetch_add(1, Ordering::Relaxed) + 1, n_taps);
            tap
        })
        .collect::<Result<_, SimError>>()?;
    let li: Vec<usize> = (0..n_taps).map(|i| i / repeats).collect();
    let ii = vec![0; n_taps];
    let extra = serde_json::json!({"roller_noise": setup.sensor().noise(),
        "location": "sensor position along the 80 mm sweep; contact 5..65 mm",
        "depth_mm": setup.depth_mm(),
        "dims": "pin x displacements (0..18) then y (18..36), mm"});
    Ok(Dataset::new(
        grid,
        taps,
        li,
        ii,
        metadata(SensorKind::TactipRoller, options, extra),
    )?)
}
