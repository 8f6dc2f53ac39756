//! `manipulate` as one rig: the roller setup, its trained model, the trajectory policy with the
//! power-law prior α (manipulation eqs. 6, 9, 10), the world (physics or replay) and the
//! disturbance, then the run and its typed log.

use crate::config::{parse_disturbance, ManipulateOptions};
use crate::defaults::{self, manipulation, BASE_SEED};
use crate::robots::{RobotRegistry, RobotUrl};
use crate::RigError;
use activetouch_control::{
    manipulate, BayesPerceiver, ManipulateConfig, ManipulateHooks, ManipulateRun,
};
use activetouch_devices::Tapper;
use activetouch_perception::{Dataset, HistogramModel};
use activetouch_sim::{RollerSetup, SimRobot, SimSensor, SimWorld};
use serde::Serialize;

/// Every setting of a manipulation run, resolved and checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManipulateRigConfig {
    pub alpha: f64,
    /// `(mm, at_s)` as asked.
    pub disturbance: Option<(f64, f64)>,
    pub replay: bool,
    pub duration_s: f64,
    pub robot_noise_mm: f64,
    pub seed: u64,
}

impl ManipulateRigConfig {
    pub fn resolve(
        o: ManipulateOptions,
        setup: Option<&activetouch_workflow::Setup>,
    ) -> Result<Self, RigError> {
        let robot = o.robot.unwrap_or_else(|| "sim".into());
        let url = RobotUrl::parse(&robot)?;
        if !RobotRegistry::standard().is_simulated(&url)? {
            return Err(RigError::config(format!(
                "--robot {robot}: manipulation runs on the simulated roller (`sim` or `replay`); \
                 hardware needs the roller rig"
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
        let robot_noise_mm = o.robot_noise_mm.unwrap_or(if replay {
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
            alpha,
            disturbance,
            replay,
            duration_s,
            robot_noise_mm,
            seed: o
                .seed
                .or(setup.map(|s| s.seed))
                .unwrap_or(crate::follow::DEFAULT_SEED),
        })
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
    let run = run_once(
        &setup,
        &trained.model,
        config.replay.then_some(&trained.test),
        &loop_config,
        applied,
        config.robot_noise_mm,
        config.seed,
    )?;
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
    let mut tapper: Tapper<SimRobot, SimSensor> =
        Tapper::new(world.robot(), world.sensor(), manipulation::motion(setup))?;
    let mut perceiver = BayesPerceiver::new(model.clone());
    let w1 = world.clone();
    let mut truth = move |_: &mut Tapper<SimRobot, SimSensor>| w1.roller_location_mm();
    let mut applied = false;
    let mut disturb = move |t: f64, _: &mut Tapper<SimRobot, SimSensor>| {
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
