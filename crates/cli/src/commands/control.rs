//! `follow`, `manipulate` and `reproduce`: each parses its flags, merges them over the setup
//! into the rig's typed configuration (`activetouch_rig`), runs, and writes its typed log.

use super::exit::{failure, ExitKind, WithExitKind};
use super::record::Recording;
use activetouch_control::RunStatus;
use activetouch_rig::config::{self, FollowOptions, LoadedSetup, ManipulateOptions};
use activetouch_rig::manipulate::{self as manipulation_rig, ManipulateRigConfig};
use activetouch_rig::{FollowRig, FollowRigConfig, RigError, VisionInput};
use activetouch_workflow::progress::{Progress, Reporter};
use anyhow::{Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};

const FOLLOW_EXAMPLES: &str = "Examples:
  activetouch follow --object disk:radius=20 --out run.json
  activetouch follow --object disk:radius=50 --vision sim --sigma 0.3 --out run.json
  activetouch follow --object disk:radius=50 --alpha 0.5 --out run.json
  activetouch follow --object disk:radius=20 --out run.json --record run.mcap
  activetouch follow --setup fixtures/setups/tactip-exploration-sim.toml --object tape --out run.json
  activetouch follow --object disk:radius=20 --robot rapid://127.0.0.1:5000 --work-object-mm 400,0,100 --out run.json

Exit status: 0 closed, 3 lost or budget spent, 4 device failure, 5 stopped (Ctrl-C), 2 bad input.";

const MANIPULATE_EXAMPLES: &str = "Examples:
  activetouch manipulate --alpha 0.95 --disturbance 20@50 --out run.json
  activetouch manipulate --setup fixtures/setups/tactip-roller-sim.toml --duration-s 20 --out run.json
  activetouch manipulate --robot replay --alpha 0.5 --out run.json
  activetouch manipulate --duration-s 20 --out run.json --record run.mcap

Exit status: 0 tracked (and recovered from a disturbance), 3 never recovered, 2 bad input.";

/// Edge following around an object outline.
#[derive(Args, Debug)]
#[command(after_help = FOLLOW_EXAMPLES)]
pub struct FollowArgs {
    /// A setup file (TOML): its [robot], [sensor] and seed, and its [follow] table, whose keys
    /// are these flags' snake_case names (`max_taps = 200`); the command line wins.
    #[arg(long, value_name = "FILE")]
    pub setup: Option<PathBuf>,
    /// Also record the run as MCAP (ROS 2 messages, CDR; read by Foxglove, rosbag2, `mcap`):
    /// every tap, commanded and measured pose and belief as they happen, and the run log. With --run-dir a relative path is inside the run directory.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// A Zenoh peer to connect to (`tcp/HOST:PORT`) for `--robot zenoh/NAME` and
    /// `--sensor-device zenoh/NAME`; repeatable.
    #[cfg(feature = "zenoh")]
    #[arg(long = "zenoh-connect", value_name = "LOCATOR")]
    pub zenoh_connect: Vec<String>,
    #[command(flatten)]
    pub options: FollowOptions,
}

/// Trajectory-following manipulation of the rolling cylinder.
#[derive(Args, Debug)]
#[command(after_help = MANIPULATE_EXAMPLES)]
pub struct ManipulateArgs {
    /// A setup file (TOML) of the roller rig: its seed and its [manipulate] table, whose keys
    /// are these flags' snake_case names (`duration_s = 20`); the command line wins.
    #[arg(long, value_name = "FILE")]
    pub setup: Option<PathBuf>,
    /// Also record the run as MCAP (ROS 2 messages, CDR; read by Foxglove, rosbag2, `mcap`):
    /// the trajectory steps, and the run log. With --run-dir a relative path is inside the run directory.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub options: ManipulateOptions,
}

/// Reproduce every paper's figures and write REPORT.md.
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Fewer Monte Carlo iterations and repeats (CI).
    #[arg(long)]
    pub quick: bool,
    #[arg(long, default_value = "target/reproduce")]
    pub out: PathBuf,
}

/// The exit kind of a rig error: the user's input, a device, or anything else.
pub(crate) fn rig_failure(error: RigError) -> anyhow::Error {
    let kind = match &error {
        RigError::Config(_) => ExitKind::BadInput,
        RigError::Device(_) => ExitKind::DeviceFailure,
        RigError::Sim(_)
        | RigError::Geometry(_)
        | RigError::Perception(_)
        | RigError::Vision(_)
        | RigError::Control(_) => ExitKind::Error,
    };
    Err::<(), _>(error).exit_kind(kind).unwrap_err()
}

/// The setup (if any) and the command's options merged over it.
pub(crate) fn load_options<O>(
    setup: Option<&Path>,
    command: &str,
    flags: O,
) -> Result<(Option<LoadedSetup>, O)>
where
    O: config::CommandOptions + config::Overlay,
{
    let setup = setup
        .map(LoadedSetup::load)
        .transpose()
        .map_err(rig_failure)?;
    let options = config::merged(setup.as_ref(), command, flags).map_err(rig_failure)?;
    Ok((setup, options))
}

fn required_out(out: Option<PathBuf>, command: &str) -> Result<PathBuf> {
    out.ok_or_else(|| {
        failure(
            ExitKind::BadInput,
            format!(
                "{command}: --out is required (or `out` in the setup's [{command}], or --run-dir)"
            ),
        )
    })
}

/// `x` with `decimals` decimals, or `n/a` where a run has no value (no decisions yet).
fn or_na(x: Option<f64>, decimals: usize) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.decimals$}"))
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    super::write_output(path, serde_json::to_string_pretty(value)?)
}

pub fn follow(args: &FollowArgs) -> Result<()> {
    #[allow(unused_mut)]
    let mut flags = args.options.clone();
    #[cfg(feature = "zenoh")]
    {
        let add = |u: &Option<String>| {
            u.as_deref()
                .map(|u| super::node::with_endpoints(u, &args.zenoh_connect))
        };
        flags.robot = add(&flags.robot);
        flags.sensor_device = add(&flags.sensor_device);
    }
    let (setup, options) = load_options(args.setup.as_deref(), "follow", flags)?;
    let out = required_out(options.out.clone(), "follow")?;
    let config =
        FollowRigConfig::resolve(options, setup.as_ref().map(|s| &s.setup)).map_err(rig_failure)?;
    let vision = vision_input(&config)?;
    let recording = args
        .record
        .as_deref()
        .map(|path| Recording::create(path, Some(&out)))
        .transpose()?;
    let wrappers = recording
        .clone()
        .map(|r| std::sync::Arc::new(r) as std::sync::Arc<dyn activetouch_rig::RunWrappers>);
    let abandon = |e: anyhow::Error| {
        if let Some(r) = &recording {
            r.abandon("follow", &e);
        }
        e
    };
    let progress = Reporter::stderr("follow", None, "taps");
    progress
        .set_message("opening the rig (the edge model is trained first unless --model is given)");
    let mut rig = FollowRig::open_wrapped(&config, vision, wrappers)
        .map_err(rig_failure)
        .map_err(abandon)?;
    progress.set_message(&format!(
        "following the edge, budget {} taps",
        config.max_taps
    ));
    // Ctrl-C stops the run between taps (a real robot is left above the object) and keeps its log.
    let stop_flag = super::stop_on_signal().map_err(abandon)?;
    // The loop polls `stop` before every tap: each poll after the first follows a tap.
    let (polls, counted) = (std::cell::Cell::new(0u64), std::cell::Cell::new(0u64));
    let stop = || {
        if polls.replace(polls.get() + 1) > 0 {
            progress.inc(1);
            counted.set(counted.get() + 1);
        }
        stop_flag.load(std::sync::atomic::Ordering::Relaxed)
    };
    let outcome = rig.run(Some(&stop)).map_err(rig_failure).map_err(abandon)?;
    let failed = outcome.failure.is_some();
    // Shared with the recording's writer, which turns it into its messages meanwhile.
    let report = std::sync::Arc::new(outcome.report);
    let log = &report;
    let report = &**log;
    // The last tap of a run that ended after it (closed, lost) is followed by no poll.
    progress.inc((report.steps.len() as u64).saturating_sub(counted.get()));
    progress.set_message(&format!(
        "{} decisions, {}",
        report.summary.n_decisions,
        format!("{:?}", report.status).to_lowercase()
    ));
    progress.finish();
    if let Some(warning) = report.vision.as_ref().and_then(|v| v.warning.as_ref()) {
        eprintln!("warning: {warning}");
    }
    let s = &report.summary;
    println!(
        "{}: {} ({}); {} taps, {} decisions, {} taps/decision, angle error {}°, position error {} mm",
        report.object,
        format!("{:?}", report.status).to_lowercase(),
        report.reason,
        s.n_taps,
        s.n_decisions,
        or_na(s.mean_taps_per_decision, 1),
        or_na(s.mean_angle_error_deg, 1),
        or_na(s.mean_position_error_mm, 2),
    );
    if let Some(v) = report.vision.as_ref().filter(|v| v.used) {
        println!(
            "vision: visual prior σ = {} at {} of {} decision episodes",
            v.sigma,
            v.episodes_with_visual_prior,
            v.episodes_with_visual_prior + v.episodes_with_uniform_prior
        );
    }
    let written = match &recording {
        Some(r) => r.finish_while("follow", log, || write_json(&out, report)),
        None => write_json(&out, report),
    };
    written?;
    if let Some(digest) = &report.link_digest {
        println!("egm: {digest}");
    }
    follow_exit(report, failed, &out)
}

/// The exit status of a finished follow run (the manifest's status follows it).
fn follow_exit(report: &activetouch_rig::FollowReport, failed: bool, out: &Path) -> Result<()> {
    let taps = report.steps.len();
    let log = out.display();
    if failed {
        let error = report.error.as_deref().unwrap_or("device failure");
        return Err(failure(
            ExitKind::DeviceFailure,
            format!("{error}; the run stopped after {taps} taps; what it recorded is in {log}"),
        ));
    }
    match report.status {
        RunStatus::Closed | RunStatus::Finished => Ok(()),
        RunStatus::Stopped => Err(failure(
            ExitKind::Stopped,
            format!("stop requested after {taps} taps; what the run recorded is in {log}"),
        )),
        RunStatus::Budget => Err(failure(
            ExitKind::RunLost,
            format!(
                "the tap budget ran out after {taps} taps before the contour closed (raise \
                 --max-taps); the run log is in {log}"
            ),
        )),
        RunStatus::Lost | RunStatus::Failed => Err(failure(
            ExitKind::RunLost,
            format!(
                "the edge was lost ({}); the run log is in {log}",
                report.reason
            ),
        )),
    }
}

/// Frames a live camera drops before `follow --vision kinect2` keeps one (its first frames
/// after opening can be incomplete).
const LIVE_SKIP: usize = 5;

/// Reads the `--vision` frame: the simulated Kinect, a depth PNG (checked against the
/// intrinsics), or a live camera.
fn vision_input(config: &FollowRigConfig) -> Result<Option<VisionInput>> {
    let Some(v) = &config.vision else {
        return Ok(None);
    };
    let spec = v.source.as_str();
    if spec == "sim" {
        return Ok(Some(VisionInput::Sim));
    }
    let bad = |e: anyhow::Error| Err::<(), _>(e).exit_kind(ExitKind::BadInput).unwrap_err();
    let extrinsics = match &v.extrinsics {
        Some(p) => super::vision::load_extrinsics(p).map_err(bad)?,
        None => activetouch_vision::Extrinsics::identity(),
    };
    if super::vision::is_live_camera(spec) {
        if v.intrinsics.is_some() {
            return Err(failure(
                ExitKind::BadInput,
                format!("--intrinsics describes a recorded frame; --vision {spec} uses the camera's own"),
            ));
        }
        let mut camera = super::vision::open_camera(spec, "")
            .with_context(|| format!("--vision {spec}"))
            .exit_kind(ExitKind::DeviceFailure)?;
        let (frame, intrinsics) = super::vision::capture_frame(camera.as_mut(), LIVE_SKIP)
            .with_context(|| format!("--vision {spec}"))
            .exit_kind(ExitKind::DeviceFailure)?;
        let depth = activetouch_vision::DepthImage::from_u16_mm(
            intrinsics.width,
            intrinsics.height,
            &frame.depth_mm,
        )?;
        return Ok(Some(VisionInput::Frame {
            depth,
            intrinsics,
            extrinsics,
        }));
    }
    let depth = activetouch_vision::io::read_depth_png(Path::new(spec))
        .with_context(|| {
            format!(
                "--vision {spec}: expected `sim`, `kinect2[:SERIAL]` or a 16-bit depth PNG (mm)"
            )
        })
        .exit_kind(ExitKind::BadInput)?;
    let intrinsics = super::vision::load_intrinsics(v.intrinsics.as_deref().unwrap_or("kinect2"))
        .map_err(bad)?;
    if (depth.width(), depth.height()) != (intrinsics.width, intrinsics.height) {
        return Err(failure(
            ExitKind::BadInput,
            format!(
                "--vision {spec}: the depth frame is {}x{} pixels but the intrinsics are for {}x{} (give the camera's --intrinsics)",
                depth.width(),
                depth.height(),
                intrinsics.width,
                intrinsics.height
            ),
        ));
    }
    Ok(Some(VisionInput::Frame {
        depth,
        intrinsics,
        extrinsics,
    }))
}

pub fn manipulate(args: &ManipulateArgs) -> Result<()> {
    let (setup, options) = load_options(args.setup.as_deref(), "manipulate", args.options.clone())?;
    let out = required_out(options.out.clone(), "manipulate")?;
    let config = ManipulateRigConfig::resolve(options, setup.as_ref().map(|s| &s.setup))
        .map_err(rig_failure)?;
    if let Some((mm, at_s)) = config
        .disturbance
        .filter(|_| config.applied_disturbance().is_none())
    {
        eprintln!(
            "warning: the run ends at {} s (--duration-s), before the disturbance {mm}@{at_s}: \
             it is not applied",
            config.duration_s
        );
    }
    let recording = args
        .record
        .as_deref()
        .map(|path| Recording::create(path, Some(&out)))
        .transpose()?;
    let report = manipulation_rig::run(&config)
        .map_err(rig_failure)
        .inspect_err(|e| {
            if let Some(r) = &recording {
                r.abandon("manipulate", e);
            }
        })?;
    println!(
        "alpha {}: {} steps, mean tracking error {} mm, mean perception error {} mm{}",
        report.alpha,
        report.summary.n_steps,
        or_na(report.summary.mean_tracking_error_mm, 2),
        or_na(report.summary.mean_perception_error_mm, 2),
        match (report.recovered, report.recovery_time_s) {
            (Some(true), Some(r)) => format!(", recovered {r:.0} s after the disturbance"),
            (Some(_), _) => ", never recovered from the disturbance".to_string(),
            (None, _) => String::new(),
        }
    );
    // Shared with the recording's writer, which turns it into its messages meanwhile.
    let log = std::sync::Arc::new(report);
    let report = &*log;
    let written = match &recording {
        Some(r) => r.finish_while("manipulate", &log, || write_json(&out, report)),
        None => write_json(&out, report),
    };
    written?;
    if report.recovered == Some(false) {
        return Err(failure(
            ExitKind::RunLost,
            format!(
                "the run never recovered from the disturbance; the run log is in {}",
                out.display()
            ),
        ));
    }
    Ok(())
}

pub fn reproduce(args: &ReproduceArgs) -> Result<()> {
    use activetouch_experiments::progress::ReproduceProgress;
    let progress = std::sync::Arc::new(Reporter::stderr("reproduce", None, "papers"));
    let shown = std::sync::Arc::clone(&progress);
    let observer = move |p: &ReproduceProgress<'_>| {
        if p.papers_done == p.paper {
            shown.inc(1);
            return;
        }
        if p.paper == 1 && p.stage.is_none() {
            shown.set_length(p.papers as u64);
        }
        let paper = format!("paper {}/{}: {}", p.paper, p.papers, p.paper_name);
        match p.stage {
            Some(stage) => shown.set_message(&format!("{paper} · {stage}")),
            None => shown.set_message(&paper),
        }
    };
    let sections = activetouch_experiments::reproduce_with_progress(
        &args.out,
        args.quick,
        std::sync::Arc::new(observer),
    )?;
    progress.finish();
    let total: usize = sections.iter().map(|s| s.claims.len()).sum();
    let holds: usize = sections
        .iter()
        .map(|s| s.claims.iter().filter(|c| c.holds).count())
        .sum();
    println!(
        "wrote {} ({holds} of {total} claims hold)",
        args.out.join("REPORT.md").display()
    );
    Ok(())
}
