//! `activetouch collect`: resumable data collection over a setup's class grid, on the simulator
//! or on a real rig, through the rig layer's one bring-up (`activetouch_rig::collect`).

use super::control::{load_options, rig_failure};
use super::exit::{failure, ExitKind};
use super::record::Recording;
use activetouch_perception::DatasetMetadata;
use activetouch_rig::collect::{CollectRig, CollectRigConfig};
use activetouch_rig::config::CollectOptions;
use activetouch_workflow::progress::{Progress, Reporter};
use activetouch_workflow::{collect, CollectError, TapShape};
use anyhow::Result;
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

const COLLECT_EXAMPLES: &str = "Examples:
  activetouch collect --setup fixtures/setups/tactip-exploration-sim.toml --out collection --max-taps 20
  activetouch collect --setup fixtures/setups/tactip-exploration-abb.toml --robot rapid://127.0.0.1:5000 --out collection

  activetouch collect --setup fixtures/setups/tactip-exploration-sim.toml --out collection --max-taps 20 --record collection.mcap

Running the same command again resumes an interrupted collection (a --record file holds the
taps of the latest run only).";

#[derive(Args, Debug)]
#[command(after_help = COLLECT_EXAMPLES)]
pub struct CollectArgs {
    /// Setup file (TOML) describing robot, sensor, grid and tap motion; its [collect] table may
    /// hold any of these flags (snake_case keys); the command line wins.
    #[arg(long, value_name = "FILE")]
    pub setup: PathBuf,
    /// Also record this run's taps and the robot's commanded and measured poses as MCAP (ROS 2
    /// messages, CDR), with the summary; a resumed collection records the taps it adds. With
    /// --run-dir a relative path is inside the run directory.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub options: CollectOptions,
}

/// What `collect` prints when it ends (one JSON line).
#[derive(Serialize)]
struct CollectReport {
    #[serde(skip_serializing_if = "Option::is_none")]
    dataset: Option<PathBuf>,
    taps: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed_from: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    recorded: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    paused: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    taps_done: Option<u64>,
    egm: Option<serde_json::Value>,
}

pub fn collect_command(args: &CollectArgs) -> Result<()> {
    let (setup, options) = load_options(Some(&args.setup), "collect", args.options.clone())?;
    let setup = setup.expect("collect always has a setup");
    let config = CollectRigConfig::resolve(&setup, options).map_err(rig_failure)?;
    let recording = args
        .record
        .as_deref()
        .map(|path| Recording::create(path, None))
        .transpose()?;
    let result = collect_run(&config, recording.as_ref());
    if let Some(r) = &recording {
        match &result {
            Ok(report) => {
                let mut log = serde_json::to_value(report)?;
                let status = if report.paused == Some(true) {
                    "paused"
                } else {
                    "finished"
                };
                log["status"] = status.into();
                r.finish("collect", &log)
            }
            Err(e) => r.abandon("collect", e),
        }
    }
    println!("{}", serde_json::to_string(&result?)?);
    Ok(())
}

fn collect_run(config: &CollectRigConfig, recording: Option<&Recording>) -> Result<CollectReport> {
    let wrappers = recording.map(|r| r as &dyn activetouch_rig::RunWrappers);
    let mut rig = CollectRig::open_wrapped(config, wrappers).map_err(rig_failure)?;

    let stop = super::stop_on_signal()?;
    // Counts this run's taps (the rate and ETA are this run's); a resumed journal's taps are
    // named in the message.
    let shown = Reporter::stderr("collect", None, "taps");
    let mut counted: Option<u64> = None;
    let mut progress = |done: u64, total: u64| match counted {
        None => {
            shown.set_length(total.saturating_sub(done));
            if done > 0 {
                shown.set_message(&format!("resumed after the journal's {done} taps"));
            }
            counted = Some(done);
        }
        Some(before) => {
            shown.inc(done.saturating_sub(before));
            counted = Some(done);
        }
    };
    let recorded = std::cell::Cell::new(0u64);
    let limit_reached = || config.max_taps.is_some_and(|limit| recorded.get() >= limit);
    let should_stop = || stop.load(Ordering::Relaxed) || limit_reached();
    let s = &config.setup;
    let metadata = collect_metadata(s);
    let shape = TapShape {
        n_samples: s.tap.n_samples,
        n_dims: rig.n_dims,
    };
    let mut refusal = None;
    let mut tap = |planned: &activetouch_workflow::PlannedTap, pose: &activetouch_devices::Pose| {
        recorded.set(recorded.get() + 1);
        rig.tap(planned, pose)
            .inspect_err(|e| refusal = CollectRig::explain(e))
    };
    let result = collect(
        s,
        &config.out,
        shape,
        metadata,
        &mut tap,
        &mut progress,
        &should_stop,
    );
    shown.finish();
    // The EGM link's report: a digest for people on stderr, the whole of it in the summary.
    let link = rig.link_report();
    if let Some((_, digest)) = &link {
        eprintln!("egm: {digest}");
    }
    let egm = link.map(|(report, _)| report);
    let paused = limit_reached() && !stop.load(Ordering::Relaxed);
    collect_report(result, paused, refusal, egm)
}

/// The dataset metadata of a collection with setup `s`.
fn collect_metadata(s: &activetouch_workflow::Setup) -> DatasetMetadata {
    DatasetMetadata {
        sensor: s.sensor.kind.name().into(),
        seed: Some(s.seed),
        units: "pin displacements in mm (TacTip) or taxel pressures (iCub)".into(),
        generator: format!("activetouch collect {}", env!("CARGO_PKG_VERSION")),
        extra: serde_json::json!({ "setup": s.name, "robot": format!("{:?}", s.robot.kind) }),
    }
}

/// The summary of a collection from its result: a finished dataset, a pause at `--max-taps`
/// (`paused`: the limit stopped it, not a signal), or the failure with its exit kind (a
/// refused move with `refusal`, the hint naming the limit).
fn collect_report(
    result: std::result::Result<activetouch_workflow::CollectSummary, CollectError>,
    paused: bool,
    refusal: Option<String>,
    egm: Option<serde_json::Value>,
) -> Result<CollectReport> {
    let report = match result {
        Ok(summary) => CollectReport {
            dataset: Some(summary.dataset),
            taps: summary.total,
            resumed_from: Some(summary.resumed_from),
            recorded: Some(summary.recorded),
            paused: None,
            taps_done: None,
            egm,
        },
        Err(CollectError::Interrupted { done, total }) if paused => CollectReport {
            dataset: None,
            taps: total,
            resumed_from: None,
            recorded: None,
            paused: Some(true),
            taps_done: Some(done),
            egm,
        },
        Err(e @ CollectError::Interrupted { .. }) => {
            return Err(failure(ExitKind::Stopped, e.to_string()))
        }
        Err(e @ CollectError::Device { .. }) => {
            let message = match refusal {
                Some(hint) => format!("{e}; {hint}"),
                None => e.to_string(),
            };
            return Err(failure(ExitKind::DeviceFailure, message));
        }
        Err(e) => return Err(e.into()),
    };
    Ok(report)
}
