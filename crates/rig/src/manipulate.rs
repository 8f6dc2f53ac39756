//! `manipulate` as one rig: the roller setup, its trained model, the trajectory policy with the
//! power-law prior α (manipulation eqs. 6, 9, 10), the world (physics or replay) and the
//! disturbance, then the run and its typed log. On a controller (`rapid://`, `egm://`) the arm
//! moves for real and the cylinder under the fingertip is simulated at the poses it reports
//! ([`RollingTwin`]).

use crate::config::{parse_disturbance, ManipulateOptions};
use crate::defaults::{self, manipulation, BASE_SEED};
use crate::follow::{DEFAULT_ENVELOPE_MARGIN_MM, DEFAULT_MAX_STEP_MM, DEFAULT_WORK_OBJECT_MM};
use crate::robots::{OpenContext, RobotRegistry, RobotUrl};
use crate::{approach, RigError};
use activetouch_control::{
    manipulate, BayesPerceiver, ManipulateConfig, ManipulateHooks, ManipulateRun,
};
use activetouch_devices::{DeviceError, Pose, Robot, Speed, Tapper};
use activetouch_perception::{Dataset, HistogramModel};
use activetouch_sim::{RollerSetup, SimRobot, SimSensor, SimWorld};
use serde::Serialize;

/// Every setting of a manipulation run, resolved and checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManipulateRigConfig {
    /// `sim`, `replay` or a controller URL.
    pub robot: String,
    pub alpha: f64,
    /// `(mm, at_s)` as asked.
    pub disturbance: Option<(f64, f64)>,
    pub replay: bool,
    pub duration_s: f64,
    pub robot_noise_mm: f64,
    pub seed: u64,
    /// On a controller: the work object (the roller rig's frame) in the robot base frame, mm.
    pub work_object_mm: [f64; 3],
    /// On a controller: the safety box is the trajectory's x range (and y ± 0) grown by this.
    pub envelope_margin_mm: f64,
    /// On a controller: the largest single move the safety envelope admits (mm).
    pub max_step_mm: f64,
}

impl ManipulateRigConfig {
    pub fn resolve(
        o: ManipulateOptions,
        setup: Option<&activetouch_workflow::Setup>,
    ) -> Result<Self, RigError> {
        let robot = o.robot.unwrap_or_else(|| "sim".into());
        let url = RobotUrl::parse(&robot)?;
        let on_controller = !RobotRegistry::standard().is_simulated(&url)?;
        if on_controller && o.replay == Some(true) {
            return Err(RigError::config(format!(
                "--replay replays the simulated test set; it cannot drive the controller \
                 --robot {robot} (drop one of them)"
            )));
        }
        if on_controller && o.robot_noise_mm.is_some() {
            return Err(RigError::config(format!(
                "--robot-noise-mm is the simulated robot's placement noise; --robot {robot} is \
                 a real controller, whose placement is its own"
            )));
        }
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(RigError::config(format!(
                    "--{name} must be a positive number of mm, got {v}"
                )))
            }
        };
        let envelope_margin_mm = positive(
            "envelope-margin-mm",
            o.envelope_margin_mm.unwrap_or(DEFAULT_ENVELOPE_MARGIN_MM),
        )?;
        let max_step_mm = positive("max-step-mm", o.max_step_mm.unwrap_or(DEFAULT_MAX_STEP_MM))?;
        let work_object_mm = o.work_object_mm.unwrap_or(DEFAULT_WORK_OBJECT_MM);
        if work_object_mm.iter().any(|v| !v.is_finite()) {
            return Err(RigError::config(format!(
                "--work-object-mm must be three finite numbers (mm), got {work_object_mm:?}"
            )));
        }
        if let Some(s) = setup {
            if s.sensor.kind != crate::SensorKind::TactipRoller {
                return Err(RigError::config(format!(
                    "the setup's sensor is {}; `manipulate` runs the tactip-roller rig",
                    s.sensor.kind
                )));
            }
        }
        let replay = o.replay.unwrap_or(false) || url.scheme == "replay";
        let alpha = o.alpha.unwrap_or(1.0);
        if !(0.0..=1.0).contains(&alpha) {
            return Err(RigError::config(format!(
                "--alpha must be in [0, 1], got {alpha}"
            )));
        }
        let duration_s = o.duration_s.unwrap_or(100.0);
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(RigError::config(format!(
                "--duration-s must be positive, got {duration_s}"
            )));
        }
        let robot_noise_mm = o.robot_noise_mm.unwrap_or(if replay || on_controller {
            0.0
        } else {
            manipulation::ONLINE_ROBOT_NOISE_SD_MM
        });
        if !(robot_noise_mm.is_finite() && robot_noise_mm >= 0.0) {
            return Err(RigError::config(format!(
                "--robot-noise-mm is a standard deviation in mm: it must be a finite number ≥ 0, got {robot_noise_mm}"
            )));
        }
        let disturbance = o
            .disturbance
            .as_deref()
            .map(|d| {
                parse_disturbance(d).map_err(|e| RigError::config(format!("--disturbance: {e}")))
            })
            .transpose()?;
        if let Some((mm, at_s)) = disturbance {
            let locations = RollerSetup::tactip_roller().grid().locations_mm().to_vec();
            let span = locations[locations.len() - 1] - locations[0];
            if mm.abs() > span {
                return Err(RigError::config(format!(
                    "--disturbance {mm}@{at_s}: a jump of {mm} mm is larger than the sensor's \
                     whole location range ({span} mm): the cylinder would leave the model's classes"
                )));
            }
        }
        Ok(Self {
            robot,
            alpha,
            disturbance,
            replay,
            duration_s,
            robot_noise_mm,
            seed: o
                .seed
                .or(setup.map(|s| s.seed))
                .unwrap_or(crate::follow::DEFAULT_SEED),
            work_object_mm,
            envelope_margin_mm,
            max_step_mm,
        })
    }

    /// Whether the run drives a controller (not `sim` or `replay`).
    pub fn on_controller(&self) -> Result<bool, RigError> {
        let url = RobotUrl::parse(&self.robot)?;
        Ok(!RobotRegistry::standard().is_simulated(&url)?)
    }

    /// The disturbance the run applies, `(at_s, mm)`: none when it is set for a later time
    /// than the run reaches (a setup's 20@50 with a quick `--duration-s 10`).
    pub fn applied_disturbance(&self) -> Option<(f64, f64)> {
        self.disturbance
            .filter(|(_, at_s)| *at_s < self.duration_s)
            .map(|(mm, at_s)| (at_s, mm))
    }
}

#[derive(Debug, Serialize)]
pub struct DisturbanceReport {
    pub mm: f64,
    pub at_s: f64,
    pub applied: bool,
}

/// The run log `manipulate` writes, serialised once.
#[derive(Debug, Serialize)]
pub struct ManipulateReport {
    pub alpha: f64,
    pub replay: bool,
    pub disturbance: Option<DisturbanceReport>,
    pub robot_noise_sd_mm: f64,
    pub seed: u64,
    pub config: ManipulateConfig,
    pub status: activetouch_control::RunStatus,
    pub summary: activetouch_control::ManipulateSummary,
    /// Seconds from the disturbance until the tracking error stays within tolerance; `None`
    /// without a disturbance or when it never recovered.
    pub recovery_time_s: Option<f64>,
    /// With an applied disturbance: whether the run recovered from it.
    #[serde(skip)]
    pub recovered: Option<bool>,
    pub steps: Vec<activetouch_control::ManipulateStep>,
}

/// Trains the roller model on simulated data and runs the trajectory loop.
pub fn run(config: &ManipulateRigConfig) -> Result<ManipulateReport, RigError> {
    let setup = RollerSetup::tactip_roller();
    let trained = defaults::train_roller(&setup, BASE_SEED)?;
    let mut loop_config = manipulation::config(&setup, config.alpha);
    loop_config.duration_s = config.duration_s;
    let applied = config.applied_disturbance();
    let run = if config.on_controller()? {
        run_on_controller(config, &setup, &trained.model, &loop_config, applied)?
    } else {
        run_once(
            &setup,
            &trained.model,
            config.replay.then_some(&trained.test),
            &loop_config,
            applied,
            config.robot_noise_mm,
            config.seed,
        )?
    };
    let recovery =
        applied.map(|(t, _)| run.recovery_time_s(t, manipulation::RECOVERY_TOLERANCE_MM, 5));
    Ok(ManipulateReport {
        alpha: config.alpha,
        replay: config.replay,
        disturbance: config.disturbance.map(|(mm, at_s)| DisturbanceReport {
            mm,
            at_s,
            applied: applied.is_some(),
        }),
        robot_noise_sd_mm: config.robot_noise_mm,
        seed: config.seed,
        config: loop_config,
        status: run.status,
        summary: run.summary,
        recovery_time_s: recovery.flatten(),
        recovered: recovery.map(|r| r.is_some()),
        steps: run.steps,
    })
}

/// One manipulation run of the simulated rig: the roller world (a replay of `test` when given,
/// else physics) with robot noise `robot_noise_sd_mm` and world seed `seed`, the tapper with the
/// roller's tap motion, the Bayesian perceiver of `model`, the trajectory loop of `config`, and
/// the disturbance `(at_s, mm)` applied once at the first step at or after `at_s`. `manipulate`
/// and the manipulation paper's runners both run through here.
pub fn run_once(
    setup: &RollerSetup,
    model: &HistogramModel,
    test: Option<&Dataset>,
    config: &ManipulateConfig,
    disturbance: Option<(f64, f64)>,
    robot_noise_sd_mm: f64,
    seed: u64,
) -> Result<ManipulateRun, RigError> {
    let world = match test {
        Some(t) => SimWorld::replay_roller(setup.clone(), t.clone(), seed)?,
        None => SimWorld::physics_roller(setup.clone(), seed),
    }
    .with_robot_noise(robot_noise_sd_mm);
    let tapper: Tapper<SimRobot, SimSensor> =
        Tapper::new(world.robot(), world.sensor(), manipulation::motion(setup))?;
    run_loop(tapper, world, model, config, disturbance)
}

/// The trajectory loop on `tapper`, with the truth and the disturbance taken from `world`.
fn run_loop<R: Robot>(
    mut tapper: Tapper<R, SimSensor>,
    world: SimWorld,
    model: &HistogramModel,
    config: &ManipulateConfig,
    disturbance: Option<(f64, f64)>,
) -> Result<ManipulateRun, RigError> {
    let mut perceiver = BayesPerceiver::new(model.clone());
    let w1 = world.clone();
    let mut truth = move |_: &mut Tapper<R, SimSensor>| w1.roller_location_mm();
    let mut applied = false;
    let mut disturb = move |t: f64, _: &mut Tapper<R, SimSensor>| {
        if let Some((at, mm)) = disturbance {
            if !applied && t >= at {
                world.disturb_roller_location_mm(mm);
                applied = true;
            }
        }
    };
    Ok(manipulate(
        &mut tapper,
        &mut perceiver,
        config,
        ManipulateHooks {
            truth: Some(&mut truth),
            disturbance: Some(&mut disturb),
        },
    )?)
}

/// A manipulation run on a controller: the work object set, the arm brought above the start in
/// small steps, then every move inside the safety envelope (the trajectory's x range at the
/// loop's y, grown by the margin, from below the press depth to above the approach height),
/// the simulated cylinder rolling under the poses the controller reports.
fn run_on_controller(
    config: &ManipulateRigConfig,
    setup: &RollerSetup,
    model: &HistogramModel,
    loop_config: &ManipulateConfig,
    disturbance: Option<(f64, f64)>,
) -> Result<ManipulateRun, RigError> {
    let url = RobotUrl::parse(&config.robot)?;
    let opened = RobotRegistry::standard().open(&url, &OpenContext::default())?;
    // kept open for the run (an EGM link's monitor)
    let _link = opened.link;
    let motion = manipulation::motion(setup);
    let [ox, oy] = loop_config.origin_mm;
    let locations = setup.grid().locations_mm();
    let place = approach::TaskPlacement {
        work_object_mm: config.work_object_mm,
        start_xy_mm: [ox + loop_config.start_location_mm, oy],
        xy_lo_mm: [ox + locations[0], oy],
        xy_hi_mm: [ox + locations[locations.len() - 1], oy],
        margin_mm: config.envelope_margin_mm,
        max_step_mm: config.max_step_mm,
        motion,
        start_name: "the start of the trajectory",
    };
    let robot = approach::place_for_task(opened.robot, opened.frame, &place)?;
    let world = SimWorld::physics_roller(setup.clone(), config.seed);
    let mut twin = RollingTwin {
        robot,
        twin: world.robot(),
    };
    // the cylinder's twin starts where the arm is
    let at = twin.robot.pose()?;
    twin.twin.move_linear(&at)?;
    let tapper = Tapper::new(twin, world.sensor(), motion)?;
    run_loop(tapper, world, model, loop_config, disturbance)
}

/// A controller's arm whose linear moves also move the simulated roller world's robot to the
/// pose the controller then reports, so that the simulated cylinder rolls under the real
/// trajectory (a roller rig's physics where there is no roller: `abb serve`, or an arm tried
/// out before the cylinder is mounted).
struct RollingTwin {
    robot: Box<dyn Robot + Send>,
    twin: SimRobot,
}

impl Robot for RollingTwin {
    fn name(&self) -> &str {
        self.robot.name()
    }

    fn pose(&mut self) -> Result<Pose, DeviceError> {
        self.robot.pose()
    }

    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.robot.move_linear(target)?;
        let reached = self.robot.pose()?;
        self.twin.move_linear(&reached)
    }

    fn move_joints(&mut self, _joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        Err(DeviceError::CommandFailed {
            device: self.robot.name().to_string(),
            command: "move_joints".into(),
            reason: "the rolling cylinder follows linear moves only".into(),
        })
    }

    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        self.robot.set_speed(speed)
    }

    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        self.robot.set_tcp(tool)
    }

    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        self.robot.set_work_object(work_object)
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.robot.stop()
    }
}
