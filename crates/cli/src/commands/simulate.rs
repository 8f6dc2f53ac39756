//! `activetouch simulate dataset | examples | tap`: the simulated sensors from the command line.

use std::path::{Path, PathBuf};

use super::bad_input;
use activetouch_sim::{
    examples, EdgeSetup, GenerateOptions, Object, PlanarPose, SensorKind, ShapeSpec, Split,
};
use activetouch_workflow::progress::{Progress, Reporter};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};

/// Simulated tactile sensors.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(subcommand)]
    pub command: SimulateCommand,
}

#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// Generate a training or test dataset of a paper setup (.npz); prints a JSON summary.
    #[command(
        after_help = "Example:\n  activetouch simulate dataset --sensor icub-edge --split train --seed 1 --out train.npz"
    )]
    Dataset(DatasetArgs),
    /// Example taps like Fig. 5 of each paper, as JSON `[{label, n_samples, n_dims, values}]`.
    #[command(
        after_help = "Example:\n  activetouch simulate examples --sensor tactip-edge --out examples.json"
    )]
    Examples(ExamplesArgs),
    /// One physics tap on an object at a pose, as JSON.
    #[command(
        after_help = "Example:\n  activetouch simulate tap --sensor tactip-edge --object disk:radius=20 --x-mm 20 --y-mm 0 --out tap.json"
    )]
    Tap(TapArgs),
}

#[derive(Args, Debug)]
pub struct DatasetArgs {
    /// tactip-edge | icub-edge | tactip-roller
    #[arg(long)]
    pub sensor: String,
    /// train | test (independent noise, as the papers collected their data twice)
    #[arg(long)]
    pub split: String,
    /// Seed of the simulated noise: the same seed gives the same dataset.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output dataset (.npz: taps, location_index, identity_index, locations_mm, identities_deg).
    #[arg(long)]
    pub out: PathBuf,
    /// Taps per class (and per 0.2 mm step for the iCub) or sweeps for the roller (paper values by default).
    #[arg(long)]
    pub repeats: Option<usize>,
    /// Number of angle classes evenly spaced over 360° (edge sensors; paper: 18 TacTip, 72 iCub).
    #[arg(long)]
    pub angles: Option<usize>,
    /// Keep every N-th location class.
    #[arg(long, default_value_t = 1)]
    pub location_stride: usize,
    /// Samples per tap (paper: 25 TacTip, 100 iCub, 15 roller).
    #[arg(long)]
    pub samples: Option<usize>,
}

#[derive(Args, Debug)]
pub struct ExamplesArgs {
    /// tactip-edge | icub-edge | tactip-roller
    #[arg(long)]
    pub sensor: String,
    /// Seed of the simulated noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output JSON file.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct TapArgs {
    /// tactip-edge | icub-edge
    #[arg(long)]
    pub sensor: String,
    /// `disk:radius=20`, `ellipse:a=40,b=25`, `rect:w=80,h=40,r=5`, `tape`, or a JSON shape file.
    #[arg(long)]
    pub object: String,
    /// Sensor centre x in the object's frame (mm).
    #[arg(long, allow_hyphen_values = true)]
    pub x_mm: f64,
    /// Sensor centre y in the object's frame (mm).
    #[arg(long, allow_hyphen_values = true)]
    pub y_mm: f64,
    /// Sensor yaw (degrees).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub yaw_deg: f64,
    /// Press depth below the object's top (mm).
    #[arg(long, default_value_t = 3.0)]
    pub depth_mm: f64,
    /// Seed of the simulated noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output JSON file.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    match &args.command {
        SimulateCommand::Dataset(a) => dataset(a),
        SimulateCommand::Examples(a) => examples_cmd(a),
        SimulateCommand::Tap(a) => tap(a),
    }
}

fn dataset(a: &DatasetArgs) -> Result<()> {
    let kind: SensorKind = a.sensor.parse()?;
    let split: Split = a.split.parse()?;
    let options = GenerateOptions {
        repeats: a.repeats,
        n_angles: a.angles,
        location_stride: a.location_stride,
        n_samples: a.samples,
        ..GenerateOptions::new(a.seed, split)
    };
    super::warn_on_extension("--out", &a.out, &["npz"], "a .npz archive");
    let progress = Reporter::stderr("simulate dataset", None, "taps");
    let total_known = std::sync::Once::new();
    let data = activetouch_sim::generate_with_progress(kind, &options, &|_, total| {
        total_known.call_once(|| progress.set_length(total as u64));
        progress.inc(1);
    })
    .with_context(|| format!("generating the {kind} {} dataset", split.as_str()))?;
    progress.finish();
    data.save_npz(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    let summary = serde_json::json!({
        "out": a.out.display().to_string(),
        "sensor": kind.as_str(),
        "split": split.as_str(),
        "seed": a.seed,
        "n_taps": data.len(),
        "n_samples": data.n_samples(),
        "n_dims": data.n_dims(),
        "n_locations": data.grid().n_locations(),
        "n_identities": data.grid().n_identities(),
    });
    println!("{summary}");
    Ok(())
}

fn tap_json(label: &str, tap: &activetouch_perception::Tap) -> serde_json::Value {
    serde_json::json!({
        "label": label,
        "n_samples": tap.n_samples(),
        "n_dims": tap.n_dims(),
        "values": tap.values(),
    })
}

fn examples_cmd(a: &ExamplesArgs) -> Result<()> {
    let kind: SensorKind = a.sensor.parse()?;
    let taps = examples::fig5_taps(kind, a.seed)?;
    let json: Vec<_> = taps.iter().map(|(l, t)| tap_json(l, t)).collect();
    super::write_output(&a.out, serde_json::to_string(&json)?)
}

fn load_object(text: &str) -> Result<Object> {
    Ok(match ShapeSpec::parse_short(text)? {
        Some(spec) => spec.build()?,
        None => Object::from_json_file(std::path::Path::new(text))?,
    })
}

fn tap(a: &TapArgs) -> Result<()> {
    let kind: SensorKind = a.sensor.parse()?;
    let setup = match kind {
        SensorKind::TactipEdge => EdgeSetup::tactip_edge(),
        SensorKind::IcubEdge => EdgeSetup::icub_edge(),
        SensorKind::TactipRoller => {
            bad_input!("`simulate tap` takes an edge sensor; the roller has no object")
        }
    };
    let object = load_object(&a.object)?;
    super::refuse_same_path("--out", &a.out, &[("--object", Path::new(&a.object))])?;
    let pose = PlanarPose::new(a.x_mm, a.y_mm, a.yaw_deg);
    let mut rng = activetouch_sim::rng::stream(a.seed, 0, 0, 0);
    let tap = setup.tap(&object, &pose, a.depth_mm, setup.n_samples(), &mut rng)?;
    let rel = setup.relative(&object, &pose);
    let mut json = tap_json(object.name(), &tap);
    json["relative"] = serde_json::to_value(rel)?;
    json["class"] = serde_json::to_value(setup.nearest_class(&rel))?;
    super::write_output(&a.out, serde_json::to_string(&json)?)
}
