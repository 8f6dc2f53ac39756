//! Resumable data collection over a class grid: plan the taps in the papers' order, record each
//! through any tap function (a [`activetouch_devices::Tapper`] over a real or simulated robot), append it to the
//! [`Journal`] and sync, and write the finished dataset atomically.

use crate::journal::{Journal, JournalError, JournalHeader, JournalRecord};
use crate::setup::Setup;
use activetouch_devices::{DeviceError, Pose};
use activetouch_perception::{Dataset, DatasetMetadata, PerceptionError, Tap};
use nalgebra::{UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// File names inside a collection directory.
pub const JOURNAL_FILE: &str = "collection.journal";
pub const DATASET_FILE: &str = "dataset.npz";
pub const SETUP_FILE: &str = "setup.resolved.toml";

/// One tap of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedTap {
    /// Position in the collection order (0-based); also the tap's journal index.
    pub index: u64,
    pub location: usize,
    pub identity: usize,
    pub repeat: usize,
    /// Radial position of this tap (mm): the class value, or a sub-step inside the class.
    pub radial_mm: f64,
    /// Edge angle of this tap in the sensor frame (deg).
    pub angle_deg: f64,
}

/// The papers' order: for each angle, sweep the positions across the edge, `repeats` taps per
/// position class (at sub-steps across the class when `grid.substeps` is set, as the
/// angle/position paper's 0.2 mm steps grouped five to a 1 mm class).
pub fn plan(setup: &Setup) -> Vec<PlannedTap> {
    let g = &setup.grid;
    let mut taps = Vec::with_capacity(g.locations.count * g.identities.count * g.repeats);
    for identity in 0..g.identities.count {
        let angle_deg = g.identities.start_deg + identity as f64 * g.identities.step_deg;
        for location in 0..g.locations.count {
            let centre = g.locations.start_mm + location as f64 * g.locations.step_mm;
            for repeat in 0..g.repeats {
                let radial_mm = if g.substeps && g.repeats > 1 {
                    // Evenly spread over [centre - step/2, centre + step/2).
                    centre - g.locations.step_mm / 2.0
                        + (repeat as f64 + 0.5) * g.locations.step_mm / g.repeats as f64
                } else {
                    centre
                };
                taps.push(PlannedTap {
                    index: taps.len() as u64,
                    location,
                    identity,
                    repeat,
                    radial_mm,
                    angle_deg,
                });
            }
        }
    }
    taps
}

/// Pose of the sensor (work-object frame) for a planned tap on the rig's straight edge: displaced
/// from the edge origin by `radial_mm − location_origin_mm` along `edge_normal_deg` (the direction
/// in which the location value grows), and — for grids with an identity axis — turned about the
/// vertical to yaw = (edge tangent − angle), so the edge is seen at `angle_deg` in the sensor
/// frame. The edge tangent is the normal turned by −90° (the object on the tangent's left, as in
/// the simulator). z is left at 0; the tapper sets the heights.
pub fn rig_pose(setup: &Setup, tap: &PlannedTap) -> Pose {
    let normal_deg = setup.rig.edge_normal_deg;
    let normal = normal_deg.to_radians();
    let [ox, oy] = setup.rig.edge_origin_mm;
    let r = tap.radial_mm - setup.rig.location_origin_mm;
    let yaw_deg = if setup.grid.identities.count > 1 {
        (normal_deg - 90.0) - tap.angle_deg
    } else {
        0.0
    };
    Pose {
        position_mm: Vector3::new(ox + r * normal.cos(), oy + r * normal.sin(), 0.0),
        orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("tap {index} (location {location}, identity {identity}): {source}")]
    Device {
        index: u64,
        location: usize,
        identity: usize,
        #[source]
        source: DeviceError,
    },
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "collection interrupted after {done} of {total} taps; run the same command again to resume"
    )]
    Interrupted { done: u64, total: u64 },
}

/// Shape of every tap of a collection: samples per tap × data dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TapShape {
    pub n_samples: usize,
    pub n_dims: usize,
}

/// What a collection run did.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectSummary {
    pub total: u64,
    /// Taps found in the journal when the run started.
    pub resumed_from: u64,
    /// Taps recorded by this run.
    pub recorded: u64,
    pub dataset: PathBuf,
}

/// Runs (or resumes) a collection into `out_dir`.
///
/// `tap` records one planned tap at a pose; `progress(done, total)` is called after every tap;
/// `should_stop()` is polled between taps (Ctrl-C) and stops with [`CollectError::Interrupted`]
/// after the current tap is safely on disk.
pub fn collect(
    setup: &Setup,
    out_dir: &Path,
    tap_shape: TapShape,
    metadata: DatasetMetadata,
    tap: &mut dyn FnMut(&PlannedTap, &Pose) -> Result<Tap, DeviceError>,
    progress: &mut dyn FnMut(u64, u64),
    should_stop: &dyn Fn() -> bool,
) -> Result<CollectSummary, CollectError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CollectError::Io { path, source }
    };
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let resolved = out_dir.join(SETUP_FILE);
    if !resolved.exists() {
        let text = toml::to_string_pretty(setup).expect("setup serialises");
        activetouch_perception::atomic::write_bytes(&resolved, text.as_bytes())
            .map_err(io(&resolved))?;
    }
    let planned = plan(setup);
    let total = planned.len() as u64;
    let header = JournalHeader {
        n_samples: tap_shape.n_samples,
        n_dims: tap_shape.n_dims,
        planned_taps: total,
        setup_fingerprint: setup.fingerprint(),
    };
    let journal_path = out_dir.join(JOURNAL_FILE);
    let (mut journal, existing) = Journal::open_or_create(&journal_path, &header)?;
    let resumed_from = existing.len() as u64;
    let mut records = existing;
    progress(resumed_from, total);
    for planned_tap in &planned[resumed_from as usize..] {
        if should_stop() {
            return Err(CollectError::Interrupted {
                done: journal.next_index(),
                total,
            });
        }
        let pose = rig_pose(setup, planned_tap);
        let recorded = tap(planned_tap, &pose).map_err(|source| CollectError::Device {
            index: planned_tap.index,
            location: planned_tap.location,
            identity: planned_tap.identity,
            source,
        })?;
        let record = JournalRecord {
            index: planned_tap.index,
            location: planned_tap.location as u32,
            identity: planned_tap.identity as u32,
            tap: recorded,
        };
        journal.append(&record)?;
        records.push(record);
        progress(journal.next_index(), total);
    }
    let dataset_path = out_dir.join(DATASET_FILE);
    let dataset = records_to_dataset(setup, records, metadata)?;
    // an atomic write: a killed run never leaves half a dataset under its final name
    dataset.save_npz(&dataset_path)?;
    Ok(CollectSummary {
        total,
        resumed_from,
        recorded: total - resumed_from,
        dataset: dataset_path,
    })
}

fn records_to_dataset(
    setup: &Setup,
    records: Vec<JournalRecord>,
    metadata: DatasetMetadata,
) -> Result<Dataset, PerceptionError> {
    let mut taps = Vec::with_capacity(records.len());
    let mut locations = Vec::with_capacity(records.len());
    let mut identities = Vec::with_capacity(records.len());
    for record in records {
        locations.push(record.location as usize);
        identities.push(record.identity as usize);
        taps.push(record.tap);
    }
    Dataset::new(setup.class_grid()?, taps, locations, identities, metadata)
}
