//! `activetouch collect`: resumable data collection over a setup's class grid, on the simulator
//! or on a real rig, through the same tapper.

use activetouch_devices::{
    DeviceError, LocalWorkObject, Pose, Robot, SafeRobot, TactileSensor, Tapper,
};
use activetouch_perception::DatasetMetadata;
use activetouch_sim::{geometry::Object, EdgeSetup, SimWorld};
use activetouch_workflow::setup::{RobotKind, SensorKind};
use activetouch_workflow::{collect, CollectError, Setup, TapShape};
use anyhow::{bail, Context, Result};
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

#[derive(Args, Debug)]
pub struct CollectArgs {
    /// Setup file (TOML) describing robot, sensor, grid and tap motion.
    #[arg(long)]
    pub setup: PathBuf,
    /// Output directory: the journal, the resolved setup and, when complete, dataset.npz.
    /// Running the same command again resumes an interrupted collection.
    #[arg(long)]
    pub out: PathBuf,
    /// Override the setup's robot: `sim` simulates robot and sensor (hardware sensors are replaced
    /// by their simulated counterparts), or a robot URL (`rapid://host:port`, `egm://addr:port`).
    #[arg(long)]
    pub robot: Option<String>,
    /// Override the setup's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Record at most this many taps in this run, then stop cleanly (exit 0); run the command
    /// again to continue. Useful to check a rig before a long collection.
    #[arg(long)]
    pub max_taps: Option<u64>,
}

pub fn collect_command(args: &CollectArgs) -> Result<()> {
    let mut setup = Setup::load(&args.setup)?;
    if let Some(seed) = args.seed {
        setup.seed = seed;
    }
    let simulate = match args.robot.as_deref() {
        Some("sim") => true,
        Some(url) => {
            setup.robot.address = Some(url.to_string());
            setup.robot.kind = if url.starts_with("egm://") {
                RobotKind::Egm
            } else {
                RobotKind::Rapid
            };
            false
        }
        None => setup.robot.kind == RobotKind::Sim,
    };
    if simulate {
        setup.robot.kind = RobotKind::Sim;
        setup.robot.address = None;
        setup.sensor.kind = setup.sensor.kind.simulated();
        setup.sensor.device = None;
    }
    setup
        .validate(&args.setup.display().to_string())
        .context("setup after command-line overrides")?;

    let stop = super::stop_on_signal()?;
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} taps  {elapsed_precise} elapsed, ETA {eta_precise}",
        )
        .expect("static template"),
    );
    let mut progress = |done: u64, total: u64| {
        bar.set_length(total);
        bar.set_position(done);
    };
    let recorded = std::cell::Cell::new(0u64);
    let limit_reached = || args.max_taps.is_some_and(|limit| recorded.get() >= limit);
    let should_stop = || stop.load(Ordering::Relaxed) || limit_reached();
    let metadata = DatasetMetadata {
        sensor: setup.sensor.kind.name().into(),
        seed: Some(setup.seed),
        units: "pin displacements in mm (TacTip) or taxel pressures (iCub)".into(),
        generator: format!("activetouch collect {}", env!("CARGO_PKG_VERSION")),
        extra: serde_json::json!({ "setup": setup.name, "robot": format!("{:?}", setup.robot.kind) }),
    };

    let mut egm_link = None;
    let result = if simulate {
        let (world, n_dims) = simulated_world(&setup)?;
        let mut tapper = make_tapper(&setup, world.robot(), world.sensor())?;
        let n_samples = setup.tap.n_samples;
        let mut tap = |planned: &activetouch_workflow::PlannedTap, pose: &Pose| {
            // The simulator draws tap k's noise from (seed, k): restoring k makes a resumed
            // collection byte-identical to an uninterrupted one.
            world.set_tap_count(planned.index);
            recorded.set(recorded.get() + 1);
            tapper.tap_at_pose(pose)
        };
        collect(
            &setup,
            &args.out,
            TapShape { n_samples, n_dims },
            metadata,
            &mut tap,
            &mut progress,
            &should_stop,
        )
    } else {
        let url = setup
            .robot
            .url()
            .context("the setup's robot has no address")?;
        let (robot, monitor) = activetouch_abb::connect_robot_url_with_monitor(&url)
            .with_context(|| format!("connecting to the robot at {url}"))?;
        egm_link = monitor;
        // EGM's frame is fixed on the controller (EGMActPose): the work object is applied here.
        let robot: Box<dyn Robot + Send> = if setup.robot.kind == RobotKind::Egm {
            Box::new(LocalWorkObject::new(robot))
        } else {
            robot
        };
        let sensor = hardware_sensor(&setup)?;
        let n_dims = sensor.n_dims();
        let mut tapper = make_tapper(&setup, robot, sensor)?;
        let mut tap = |_: &activetouch_workflow::PlannedTap, pose: &Pose| {
            recorded.set(recorded.get() + 1);
            tapper.tap_at_pose(pose)
        };
        collect(
            &setup,
            &args.out,
            TapShape {
                n_samples: setup.tap.n_samples,
                n_dims,
            },
            metadata,
            &mut tap,
            &mut progress,
            &should_stop,
        )
    };
    bar.finish_and_clear();
    // The EGM link's report: a digest for people on stderr, the whole of it in the summary.
    let egm = egm_link.as_ref().map(|m| m.report());
    if let Some(report) = &egm {
        eprintln!("egm: {report}");
    }
    match result {
        Ok(summary) => {
            println!(
                "{}",
                serde_json::json!({
                    "dataset": summary.dataset,
                    "taps": summary.total,
                    "resumed_from": summary.resumed_from,
                    "recorded": summary.recorded,
                    "egm": egm,
                })
            );
            Ok(())
        }
        Err(CollectError::Interrupted { done, total })
            if limit_reached() && !stop.load(Ordering::Relaxed) =>
        {
            println!(
                "{}",
                serde_json::json!({ "paused": true, "taps_done": done, "taps": total, "egm": egm })
            );
            Ok(())
        }
        Err(e @ CollectError::Interrupted { .. }) => bail!("{e}"),
        Err(e) => Err(e.into()),
    }
}

/// The setup's rig in the simulator: the straight training edge through the rig origin, with its
/// tangent at `edge_normal − 90°` so the object lies on the side the location axis grows into.
fn simulated_world(setup: &Setup) -> Result<(SimWorld, usize)> {
    let edge_setup = match setup.sensor.kind {
        SensorKind::TactipEdge => EdgeSetup::tactip_edge(),
        SensorKind::IcubEdge => EdgeSetup::icub_edge(),
        SensorKind::TactipRoller => bail!(
            "sensor.kind = \"tactip-roller\": the rolling-cylinder data are swept in contact, not \
             tapped on a rig; generate them with `activetouch simulate dataset --sensor tactip-roller`"
        ),
        SensorKind::TactipCamera | SensorKind::IcubCan => unreachable!("replaced when simulating"),
    };
    let n_dims = edge_setup.n_dims();
    let object = Object::straight_edge(setup.rig.edge_origin_mm, setup.rig.edge_normal_deg - 90.0)
        .context("building the rig's straight edge")?;
    Ok((
        SimWorld::physics_edge(edge_setup, object, setup.seed),
        n_dims,
    ))
}

fn make_tapper<R: Robot, S: TactileSensor>(
    setup: &Setup,
    mut robot: R,
    sensor: S,
) -> Result<Tapper<SafeRobot<R>, S>> {
    let tool = Pose::from_wire(setup.robot.tool).expect("validated");
    let work_object = Pose::from_wire(setup.robot.work_object).expect("validated");
    if setup.robot.kind == RobotKind::Egm {
        // EGM streams the pose of the tool that EGMActPose names; it cannot be changed here.
        if tool != Pose::identity() {
            eprintln!(
                "warning: over EGM the tool is the one EGMActPose sets on the controller; \
                 robot.tool = {:?} is not sent (it must describe that same tool)",
                setup.robot.tool
            );
        }
    } else {
        robot.set_tcp(&tool)?;
    }
    robot.set_work_object(&work_object)?;
    robot.set_speed(setup.robot.speed)?;
    let safe = SafeRobot::try_new(robot, setup.robot.safety)?;
    Ok(Tapper::new(safe, sensor, setup.tap)?)
}

fn hardware_sensor(setup: &Setup) -> Result<Box<dyn TactileSensor>> {
    let device = setup.sensor.device.clone().unwrap_or_default();
    match setup.sensor.kind {
        SensorKind::TactipCamera | SensorKind::IcubCan => crate::commands::hardware::open_sensor(
            setup.sensor.kind,
            &device,
            setup.sensor.elements,
        ),
        other => Err(DeviceError::InvalidArgument {
            command: "collect".into(),
            reason: format!(
                "sensor.kind = \"{}\" is simulated; use --robot sim, or a hardware sensor kind",
                other.name()
            ),
        }
        .into()),
    }
}
