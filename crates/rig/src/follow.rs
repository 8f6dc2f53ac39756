//! `follow` as one rig: [`FollowRigConfig`] (every value resolved and checked), then
//! [`FollowRig::open`] (model, perceiver, policy, vision prior, robot, sensor, approach, safety
//! envelope), then [`FollowRig::run`] and the typed run log [`FollowReport`].
//!
//! The production defaults of the follower live in [`crate::defaults`]
//! ([`production_follow_config`]): the papers' loop settings plus the two guards a general
//! follower needs (backtracking after overshooting a sharp convex corner, and the bound on one
//! episode's radial excursion).

use crate::config::FollowOptions;
pub use crate::defaults::production_follow_config;
use crate::defaults::{self, exploration, BASE_SEED};
use crate::prior;
use crate::robots::{FrameSupport, LinkMonitor, OpenContext, RobotRegistry, RobotUrl};
use crate::sensor::{self, SensorKind};
use crate::{approach, object, PolicyKind, RigError, RunWrappers};
use activetouch_control::follow::PriorFn;
use activetouch_control::{
    follow_edge, BayesPerceiver, ControlError, DecisionRecord, EdgePolicy, FollowConfig,
    FollowHooks, FollowRun, FollowStep, RunStatus,
};
use activetouch_devices::{Robot, TactileSensor, Tapper};
use activetouch_perception::HistogramModel;
use activetouch_sim::{EdgeSetup, GenerateOptions, Object, SimWorld, Split};
use activetouch_vision::{DepthImage, Extrinsics, Intrinsics, PipelineStats, VisualContour};
use serde::Serialize;
use std::path::PathBuf;

/// The default seed of a run without a setup.
pub const DEFAULT_SEED: u64 = 1;
/// Margin of the safety box around the outline's bounding box (mm).
pub const DEFAULT_ENVELOPE_MARGIN_MM: f64 = 60.0;
/// The largest single move the follow envelope admits (mm).
pub const DEFAULT_MAX_STEP_MM: f64 = 40.0;
/// Steps of the approach to the start (mm, deg).
pub const APPROACH_STEP_MM: f64 = 10.0;
pub const APPROACH_ROTATION_DEG: f64 = 10.0;
/// The work object of a real robot when none is given (mm): reachable by an IRB 120 with the
/// tool pointing down.
pub const DEFAULT_WORK_OBJECT_MM: [f64; 3] = [400.0, 0.0, 100.0];

/// The visual prior's settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VisionConfig {
    /// `sim`, `kinect2[:SERIAL]` or a depth PNG path, as given.
    pub source: String,
    pub sigma: f64,
    pub intrinsics: Option<String>,
    pub extrinsics: Option<PathBuf>,
}

/// Every setting of a follow run, resolved from options (defaults, setup, flags) and checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FollowRigConfig {
    pub object: String,
    pub robot: String,
    /// The sensor kind: simulated, or a device with `sensor_device`.
    pub sensor: SensorKind,
    pub sensor_device: Option<String>,
    pub sensor_elements: Option<usize>,
    pub policy: PolicyKind,
    pub gain: f64,
    pub threshold: Option<f64>,
    pub alpha: Option<f64>,
    pub start_mm: Option<[f64; 2]>,
    pub model: Option<PathBuf>,
    pub max_taps: usize,
    pub robot_noise_mm: f64,
    pub work_object_mm: [f64; 3],
    pub envelope_margin_mm: f64,
    pub max_step_mm: f64,
    pub vision: Option<VisionConfig>,
    pub seed: u64,
}

impl Serialize for PolicyKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

fn positive(name: &str, x: f64) -> Result<f64, RigError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(RigError::config(format!(
            "{name} must be a positive number, got {x}"
        )))
    }
}

impl FollowRigConfig {
    /// Fills the defaults under `options` — the setup's rig description ([robot] address,
    /// [sensor], seed) where a setup is given — and checks every value.
    pub fn resolve(
        options: FollowOptions,
        setup: Option<&activetouch_workflow::Setup>,
    ) -> Result<Self, RigError> {
        let o = options;
        let object = o.object.ok_or_else(|| {
            RigError::config("--object is required (or `object` in the setup's [follow])")
        })?;
        let robot = match (o.robot, setup) {
            (Some(r), _) => r,
            (None, Some(s)) => s.robot.url().unwrap_or_else(|| "sim".into()),
            (None, None) => "sim".into(),
        };
        let (mut sensor, mut sensor_device, mut sensor_elements) = match setup {
            Some(s) if o.sensor.is_none() && o.sensor_device.is_none() => (
                s.sensor.kind,
                s.sensor
                    .device
                    .clone()
                    .filter(|_| s.sensor.kind.is_hardware()),
                s.sensor.elements.filter(|_| s.sensor.kind.is_hardware()),
            ),
            _ => (SensorKind::TactipEdge, None, None),
        };
        if let Some(name) = &o.sensor {
            if name.starts_with("zenoh/") {
                return Err(RigError::config(format!(
                    "--sensor {name}: --sensor is the sensor's kind; a sensor node is a device: \
                     give --sensor KIND --sensor-device {name}"
                )));
            }
            sensor = name
                .parse()
                .map_err(|e: String| RigError::config(format!("--sensor: {e}")))?;
        }
        let device_flag = o.sensor_device.is_some();
        if device_flag {
            sensor_device = o.sensor_device;
        }
        if o.sensor_elements.is_some() {
            sensor_elements = o.sensor_elements;
        }
        sensor::edge_setup(sensor)?;
        let simulated_robot = RobotRegistry::standard().is_simulated(&RobotUrl::parse(&robot)?)?;
        if simulated_robot && !device_flag {
            // A setup's device with a simulated robot: its simulated counterpart.
            sensor_device = None;
        }
        match (&sensor_device, sensor.is_hardware()) {
            (Some(device), _) => {
                if simulated_robot {
                    return Err(RigError::config(format!(
                        "--sensor-device {device}: a real sensor needs a real robot \
                         (--robot rapid://… or egm://…)"
                    )));
                }
                if o.model.is_none() {
                    return Err(RigError::config(format!(
                        "--sensor-device {device}: give the --model trained on this sensor's \
                         taps (`activetouch collect`, then `activetouch train`); the default \
                         model is trained on simulated taps"
                    )));
                }
                sensor = sensor::device_kind(sensor)?;
            }
            (None, true) if simulated_robot => {
                sensor = sensor.simulated();
                sensor_elements = None;
            }
            (None, true) => {
                return Err(RigError::config(format!(
                    "sensor {sensor} is a device: give --sensor-device"
                )))
            }
            (None, false) if sensor_elements.is_some() => {
                return Err(RigError::config("--sensor-elements needs --sensor-device"))
            }
            (None, false) => {}
        }
        let gain = positive("--gain", o.gain.unwrap_or(1.0))?;
        if let Some(t) = o.threshold {
            if !(t > 0.0 && t <= 1.0) {
                return Err(RigError::config(format!(
                    "--threshold must be in (0, 1], got {t}"
                )));
            }
        }
        if let Some(a) = o.alpha {
            if !(0.0..=1.0).contains(&a) {
                return Err(RigError::config(format!(
                    "--alpha (the power-law prior across episodes) must be in [0, 1], got {a}"
                )));
            }
        }
        let max_taps = o.max_taps.unwrap_or(4000);
        if max_taps == 0 {
            return Err(RigError::config("--max-taps must be at least 1"));
        }
        let robot_noise_mm = o.robot_noise_mm.unwrap_or(0.0);
        if !(robot_noise_mm.is_finite() && robot_noise_mm >= 0.0) {
            return Err(RigError::config(format!(
                "--robot-noise-mm is a standard deviation in mm: it must be a finite number ≥ 0, got {robot_noise_mm}"
            )));
        }
        let vision = match o.vision {
            None => {
                if o.sigma.is_some() || o.intrinsics.is_some() || o.extrinsics.is_some() {
                    return Err(RigError::config(
                        "--sigma, --intrinsics and --extrinsics need --vision sim|depth.png|kinect2",
                    ));
                }
                None
            }
            Some(source) => {
                let sigma = o.sigma.unwrap_or(exploration::SWEEP_SIGMA);
                if !(sigma.is_finite() && sigma > 0.0) {
                    return Err(RigError::config(format!(
                        "--sigma must be a positive number, got {sigma}"
                    )));
                }
                if source == "sim" && (o.intrinsics.is_some() || o.extrinsics.is_some()) {
                    return Err(RigError::config(
                        "--intrinsics/--extrinsics describe a real camera; --vision sim uses the simulated Kinect V2's own",
                    ));
                }
                Some(VisionConfig {
                    source,
                    sigma,
                    intrinsics: o.intrinsics,
                    extrinsics: o.extrinsics,
                })
            }
        };
        Ok(Self {
            object,
            robot,
            policy: match &o.policy {
                Some(name) => PolicyKind::parse(name)?,
                None => PolicyKind::default_for(sensor),
            },
            sensor,
            sensor_device,
            sensor_elements,
            gain,
            threshold: o.threshold,
            alpha: o.alpha,
            start_mm: o.start_mm,
            model: o.model,
            max_taps,
            robot_noise_mm,
            work_object_mm: o.work_object_mm.unwrap_or(DEFAULT_WORK_OBJECT_MM),
            envelope_margin_mm: {
                let m = o.envelope_margin_mm.unwrap_or(DEFAULT_ENVELOPE_MARGIN_MM);
                if !(m.is_finite() && m >= 0.0) {
                    return Err(RigError::config(format!(
                        "--envelope-margin-mm must be ≥ 0, got {m}"
                    )));
                }
                m
            },
            max_step_mm: positive(
                "--max-step-mm",
                o.max_step_mm.unwrap_or(DEFAULT_MAX_STEP_MM),
            )?,
            vision,
            seed: o.seed.or(setup.map(|s| s.seed)).unwrap_or(DEFAULT_SEED),
        })
    }
}

/// A depth frame for the visual prior, read by the caller (a PNG, or a live camera).
pub enum VisionInput {
    /// The simulated Kinect V2 frame of the object.
    Sim,
    Frame {
        depth: DepthImage,
        intrinsics: Intrinsics,
        extrinsics: Extrinsics,
    },
}

/// What vision gave: a contour, or why not (then the run follows by touch alone).
#[derive(Debug, Serialize)]
pub struct VisionReport {
    pub source: String,
    pub used: bool,
    pub sigma: f64,
    pub warning: Option<String>,
    pub episodes_with_visual_prior: usize,
    pub episodes_with_uniform_prior: usize,
    pub pipeline: Option<PipelineStats>,
    pub contour_mm: Option<Vec<[f64; 2]>>,
}

/// A visual contour and the pipeline's statistics.
type Contour = (VisualContour, PipelineStats);

type DynTapper = Tapper<Box<dyn Robot + Send>, Box<dyn TactileSensor>>;

/// A follow run's rig, brought up once.
pub struct FollowRig {
    pub config: FollowRigConfig,
    pub setup: EdgeSetup,
    pub object: Object,
    pub model: HistogramModel,
    pub policy: Box<dyn EdgePolicy>,
    pub loop_config: FollowConfig,
    pub start_mm: [f64; 2],
    contour: Option<Contour>,
    vision_warning: Option<String>,
    tapper: DynTapper,
    link: Option<Box<dyn LinkMonitor>>,
    prior_use: prior::PriorUse,
    wrappers: Option<std::sync::Arc<dyn RunWrappers>>,
}

/// How a run ended: its log, and the device failure that interrupted it, if one did.
pub struct FollowOutcome {
    pub report: FollowReport,
    pub failure: Option<ControlError>,
}

/// The run log `follow` writes (run.json), serialised once.
#[derive(Debug, Serialize)]
pub struct FollowReport {
    pub object: String,
    pub sensor: &'static str,
    pub sensor_device: Option<String>,
    pub robot: String,
    pub policy: &'static str,
    pub gain: f64,
    pub config: FollowConfig,
    pub seed: u64,
    pub status: RunStatus,
    pub reason: String,
    pub summary: activetouch_control::FollowSummary,
    pub outline_mm: Vec<[f64; 2]>,
    pub vision: Option<VisionReport>,
    pub decisions: Vec<activetouch_control::DecisionRecord>,
    pub steps: Vec<activetouch_control::FollowStep>,
    pub error: Option<String>,
    pub egm: Option<serde_json::Value>,
    /// One line for people about the link (EGM), when there is one.
    #[serde(skip)]
    pub link_digest: Option<String>,
}

impl FollowRig {
    /// Brings the rig up: the object, the visual prior, the model (loaded, or trained on the
    /// sensor's simulated data), the policy and loop settings, then the sensor (a real one
    /// calibrates in the air first) and the robot — which, if real, gets its work object, is
    /// brought above the start in small steps and is then wrapped in the safety envelope.
    pub fn open(config: &FollowRigConfig, vision: Option<VisionInput>) -> Result<Self, RigError> {
        Self::open_parts(config, vision, None, None)
    }

    /// [`FollowRig::open`], with the robot and sensor (once brought to the start) and every
    /// run's perceiver wrapped by `wrappers`.
    pub fn open_wrapped(
        config: &FollowRigConfig,
        vision: Option<VisionInput>,
        wrappers: Option<std::sync::Arc<dyn RunWrappers>>,
    ) -> Result<Self, RigError> {
        Self::open_parts(config, vision, None, wrappers)
    }

    /// [`FollowRig::open`] with a model already in memory (a library caller's, e.g. the
    /// Python package's), which then takes the place of `config.model`.
    pub fn open_with_model(
        config: &FollowRigConfig,
        vision: Option<VisionInput>,
        model: Option<HistogramModel>,
    ) -> Result<Self, RigError> {
        Self::open_parts(config, vision, model, None)
    }

    fn open_parts(
        config: &FollowRigConfig,
        vision: Option<VisionInput>,
        model: Option<HistogramModel>,
        wrappers: Option<std::sync::Arc<dyn RunWrappers>>,
    ) -> Result<Self, RigError> {
        let setup = sensor::edge_setup(config.sensor)?;
        let object = object::load(&config.object)?;
        let (contour, vision_warning) = match (&vision, &config.vision) {
            (Some(input), Some(_)) => run_vision(input, &object, config.seed)?,
            _ => (None, None),
        };
        let model = match (model, &config.model) {
            (Some(m), _) => m,
            (None, Some(p)) => HistogramModel::load(p)
                .map_err(|e| RigError::config(format!("--model {}: {e}", p.display())))?,
            (None, None) => defaults::train_edge(&setup, BASE_SEED)?.model,
        };
        if model.grid() != setup.grid() {
            let fits = sensor::kind_of_grid(model.grid())
                .map_or("no shipped sensor".to_string(), |k| {
                    format!("the {k} sensor")
                });
            return Err(RigError::config(format!(
                "the model's class grid ({}, fits {fits}) does not match --sensor {} ({})",
                sensor::grid_size(model.grid()),
                config.sensor,
                sensor::grid_size(setup.grid()),
            )));
        }
        let policy = config.policy.build(config.gain, &model)?;
        let mut loop_config = production_follow_config(config.sensor, &setup);
        if let Some(t) = config.threshold {
            loop_config.threshold = t;
        }
        loop_config.max_taps = config.max_taps;
        loop_config.episode_prior_alpha = config.alpha;
        let start_mm = match config.start_mm {
            Some(p) => p,
            None => {
                // At an outline's rightmost point the counter-clockwise tangent points along +y.
                loop_config.start_angle_deg.get_or_insert(90.0);
                defaults::rightmost_point(&object).0
            }
        };
        let registry = RobotRegistry::standard();
        let url = RobotUrl::parse(&config.robot)?;
        let (tapper, link) = if registry.is_simulated(&url)? {
            let world = match url.scheme.as_str() {
                "replay" => {
                    let test = activetouch_sim::generate_edge(
                        &setup,
                        &GenerateOptions::new(BASE_SEED, Split::Test),
                    )?;
                    SimWorld::replay_edge(setup.clone(), object.clone(), test, config.seed)?
                }
                _ => SimWorld::following_edge(setup.clone(), object.clone(), config.seed),
            }
            .with_robot_noise(config.robot_noise_mm);
            sim_tapper(&registry, &url, world, &setup)?
        } else {
            // The sensor first: a real one calibrates in the air, before the robot moves.
            let sensor = open_sensor(config, &setup, &object, &model)?;
            let opened = registry.open(&url, &OpenContext::default())?;
            let robot = bring_to_start(
                config,
                &setup,
                &object,
                opened.robot,
                opened.frame,
                start_mm,
            )?;
            (
                Tapper::new(robot, sensor, defaults::edge_motion(&setup))?,
                opened.link,
            )
        };
        let tapper = match &wrappers {
            Some(w) => Tapper {
                robot: w.robot(tapper.robot),
                sensor: w.sensor(tapper.sensor),
                motion: tapper.motion,
            },
            None => tapper,
        };
        Ok(Self {
            config: config.clone(),
            setup,
            object,
            model,
            policy,
            loop_config,
            start_mm,
            contour,
            vision_warning,
            tapper,
            link,
            prior_use: prior::PriorUse::default(),
            wrappers,
        })
    }

    /// Runs the loop until the contour closes, the edge is lost, the budget is spent or `stop`
    /// says so. A device failing mid-run is the outcome's `failure`, with the log so far.
    pub fn run(&mut self, stop: Option<&dyn Fn() -> bool>) -> Result<FollowOutcome, RigError> {
        let bayes = BayesPerceiver::new(self.model.clone());
        let mut perceiver: Box<dyn activetouch_control::Perceiver> = match &self.wrappers {
            Some(w) => w.perceiver(bayes),
            None => Box::new(bayes),
        };
        let object = &self.object;
        let truth = |p: [f64; 2]| Some(defaults::true_edge(object, p));
        let prior = match (&self.contour, &self.config.vision) {
            (Some((c, _)), Some(v)) => Some(prior::visual_prior(
                &self.setup,
                c,
                v.sigma,
                Some(&self.prior_use),
            )),
            _ => None,
        };
        let wrappers = self.wrappers.clone();
        let on_step = |s: &FollowStep, d: Option<&DecisionRecord>| {
            if let Some(w) = &wrappers {
                w.follow_step(s, d)
            }
        };
        let result = follow_edge(
            &mut self.tapper,
            perceiver.as_mut(),
            self.policy.as_ref(),
            &self.loop_config,
            self.start_mm,
            FollowHooks {
                truth: Some(&truth),
                prior,
                stop,
                on_step: Some(&on_step),
            },
        );
        let (run, failure) = match result {
            Ok(run) => (run, None),
            Err(ControlError::Interrupted { source, run }) => (*run, Some(*source)),
            Err(e) => return Err(e.into()),
        };
        let report = self.report(run, failure.as_ref());
        Ok(FollowOutcome { report, failure })
    }

    fn report(&self, run: FollowRun, failure: Option<&ControlError>) -> FollowReport {
        let c = &self.config;
        let error = failure.map(|e| match e {
            ControlError::Device(d) => match approach::explain_refusal(
                d,
                "--envelope-margin-mm (or `envelope_margin_mm` in the setup's [follow])",
                "--max-step-mm (or `max_step_mm` in the setup's [follow])",
            ) {
                Some(hint) => format!("{e}; {hint}"),
                None => e.to_string(),
            },
            _ => e.to_string(),
        });
        FollowReport {
            object: self.object.name().to_string(),
            sensor: c.sensor.simulated().name(),
            sensor_device: c.sensor_device.clone(),
            robot: c.robot.clone(),
            policy: c.policy.name(),
            gain: c.gain,
            config: self.loop_config.clone(),
            seed: c.seed,
            status: run.status,
            reason: run.reason,
            summary: run.summary,
            outline_mm: self.object.outline_mm(),
            vision: c.vision.as_ref().map(|v| VisionReport {
                source: v.source.clone(),
                used: self.contour.is_some(),
                sigma: v.sigma,
                warning: self.vision_warning.clone(),
                episodes_with_visual_prior: self.prior_use.visual.get(),
                episodes_with_uniform_prior: self.prior_use.uniform.get(),
                pipeline: self.contour.as_ref().map(|(_, s)| s.clone()),
                contour_mm: self.contour.as_ref().map(|(c, _)| c.points_mm().to_vec()),
            }),
            decisions: run.decisions,
            steps: run.steps,
            error,
            egm: self.link.as_ref().map(|l| l.report()),
            link_digest: self.link.as_ref().map(|l| l.digest()),
        }
    }
}

/// The tapper of a simulated robot: the world's sensor, and the robot the registry opens on
/// the world for `url` (`sim`, `replay`), with the setup's tap motion.
fn sim_tapper(
    registry: &RobotRegistry,
    url: &RobotUrl,
    world: SimWorld,
    setup: &EdgeSetup,
) -> Result<(DynTapper, Option<Box<dyn LinkMonitor>>), RigError> {
    let sensor: Box<dyn TactileSensor> = Box::new(world.sensor());
    let context = OpenContext { world: Some(world) };
    let opened = registry.open(url, &context)?;
    let tapper = Tapper::new(opened.robot, sensor, defaults::edge_motion(setup))?;
    Ok((tapper, opened.link))
}

/// One edge-following run of the simulated rig for a caller that already holds the parts — a
/// trained model, an object, a policy and the loop settings (the paper runners, which sweep
/// gains, thresholds and priors): the physics world of `object` with world seed `seed` and robot
/// noise `robot_noise_sd_mm`, the `sim` robot from the registry, the Bayesian perceiver of
/// `model` and ground truth from the geometry. Without `start_mm` it starts at the outline's
/// rightmost point heading counter-clockwise (+y), as [`FollowRig::open`] does.
pub struct SimFollow<'a> {
    pub setup: &'a EdgeSetup,
    pub model: &'a HistogramModel,
    pub object: &'a Object,
    pub policy: &'a dyn EdgePolicy,
    pub config: &'a FollowConfig,
    pub start_mm: Option<[f64; 2]>,
    pub robot_noise_sd_mm: f64,
    pub seed: u64,
}

impl<'a> SimFollow<'a> {
    /// A run from the rightmost point without robot noise.
    pub fn new(
        setup: &'a EdgeSetup,
        model: &'a HistogramModel,
        object: &'a Object,
        policy: &'a dyn EdgePolicy,
        config: &'a FollowConfig,
        seed: u64,
    ) -> Self {
        Self {
            setup,
            model,
            object,
            policy,
            config,
            start_mm: None,
            robot_noise_sd_mm: 0.0,
            seed,
        }
    }

    /// Runs the loop with `prior` (e.g. [`prior::visual_prior`]) re-initialising the belief of
    /// every decision episode, or the uniform prior without one.
    pub fn run(&self, prior: Option<Box<PriorFn<'_>>>) -> Result<FollowRun, RigError> {
        let world = SimWorld::following_edge(self.setup.clone(), self.object.clone(), self.seed)
            .with_robot_noise(self.robot_noise_sd_mm);
        let registry = RobotRegistry::standard();
        let (mut tapper, _) = sim_tapper(&registry, &RobotUrl::parse("sim")?, world, self.setup)?;
        let mut perceiver = BayesPerceiver::new(self.model.clone());
        let mut config = self.config.clone();
        let start = match self.start_mm {
            Some(p) => p,
            None => {
                // At an outline's rightmost point the counter-clockwise tangent points along +y.
                config.start_angle_deg.get_or_insert(90.0);
                defaults::rightmost_point(self.object).0
            }
        };
        let object = self.object;
        let truth = |p: [f64; 2]| Some(defaults::true_edge(object, p));
        Ok(follow_edge(
            &mut tapper,
            &mut perceiver,
            self.policy,
            &config,
            start,
            FollowHooks {
                truth: Some(&truth),
                prior,
                ..Default::default()
            },
        )?)
    }
}

/// The sensor of a run on a real robot: the device, or the simulated sensor tapping at the pose
/// the controller reports.
fn open_sensor(
    config: &FollowRigConfig,
    setup: &EdgeSetup,
    object: &Object,
    model: &HistogramModel,
) -> Result<Box<dyn TactileSensor>, RigError> {
    let Some(device) = &config.sensor_device else {
        return Ok(Box::new(
            SimWorld::following_edge(setup.clone(), object.clone(), config.seed).sensor(),
        ));
    };
    let sensor = crate::hardware::open_sensor(config.sensor, device, config.sensor_elements)
        .map_err(|e| RigError::Device(format!("--sensor-device {device}: {e}")))?;
    if sensor.n_dims() != model.n_dims() {
        return Err(RigError::config(format!(
            "--sensor-device {device} gives taps of {} dims, but the model was trained on {} \
             (another sensor, or another --sensor-elements?)",
            sensor.n_dims(),
            model.n_dims()
        )));
    }
    Ok(sensor)
}

/// A real robot: the work object set (on this side where the controller's frame is fixed),
/// brought above the start in small steps, then wrapped in the follow envelope (the outline's
/// bounding box grown by the margin, from below the press depth to above the approach height).
fn bring_to_start(
    config: &FollowRigConfig,
    setup: &EdgeSetup,
    object: &Object,
    robot: Box<dyn Robot + Send>,
    frame: FrameSupport,
    start: [f64; 2],
) -> Result<Box<dyn Robot + Send>, RigError> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in object.outline_mm() {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let place = approach::TaskPlacement {
        work_object_mm: config.work_object_mm,
        start_xy_mm: start,
        xy_lo_mm: lo,
        xy_hi_mm: hi,
        margin_mm: config.envelope_margin_mm,
        max_step_mm: config.max_step_mm,
        motion: defaults::edge_motion(setup),
        start_name: "the start point",
    };
    approach::place_for_task(robot, frame, &place)
}

/// Runs the vision pipeline; when it gives nothing (no valid pixel, no closed region, too short
/// a contour) the warning says why and the run goes on with touch alone.
fn run_vision(
    input: &VisionInput,
    object: &Object,
    seed: u64,
) -> Result<(Option<Contour>, Option<String>), RigError> {
    let result = match input {
        VisionInput::Sim => {
            let (depth, extrinsics) = prior::sim_depth_frame(object, seed)?;
            prior::contour_from_depth(&depth, &Intrinsics::kinect2(), &extrinsics)
        }
        VisionInput::Frame {
            depth,
            intrinsics,
            extrinsics,
        } => prior::contour_from_depth(depth, intrinsics, extrinsics),
    };
    use activetouch_vision::VisionError as V;
    match result {
        Ok(found) => Ok((Some(found), None)),
        Err(
            e @ (V::AllInvalid | V::RegionNotClosed(_) | V::Seed(_) | V::ContourTooShort { .. }),
        ) => Ok((
            None,
            Some(format!(
                "vision gave no contour ({e}); following by touch alone"
            )),
        )),
        Err(e) => Err(RigError::config(format!("--vision: {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(o: FollowOptions) -> Result<FollowRigConfig, RigError> {
        FollowRigConfig::resolve(o, None)
    }

    fn disk() -> FollowOptions {
        FollowOptions {
            object: Some("disk:radius=20".into()),
            ..Default::default()
        }
    }

    #[test]
    fn defaults_follow_the_sensor_s_paper() {
        let c = resolve(disk()).unwrap();
        assert_eq!(
            (c.sensor, c.policy, c.seed),
            (SensorKind::TactipEdge, PolicyKind::EdgeServo, 1)
        );
        let icub = resolve(FollowOptions {
            sensor: Some("icub-edge".into()),
            ..disk()
        })
        .unwrap();
        assert_eq!(icub.policy, PolicyKind::Fixation);
        let e = resolve(FollowOptions {
            sensor: Some("tactip-roller".into()),
            ..disk()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("manipulate"), "{e}");
        let e = resolve(FollowOptions {
            sensor: Some("zenoh/probe".into()),
            ..disk()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("--sensor-device zenoh/probe"), "{e}");
    }

    #[test]
    fn priors_and_policies_are_settings() {
        let c = resolve(FollowOptions {
            alpha: Some(0.95),
            vision: Some("sim".into()),
            sigma: Some(0.3),
            policy: Some("fixation".into()),
            ..disk()
        })
        .unwrap();
        assert_eq!(c.alpha, Some(0.95));
        assert_eq!(c.vision.as_ref().unwrap().sigma, 0.3);
        assert_eq!(c.policy, PolicyKind::Fixation);
        for (o, says) in [
            (
                FollowOptions {
                    sigma: Some(-1.0),
                    vision: Some("sim".into()),
                    ..disk()
                },
                "--sigma must be a positive",
            ),
            (
                FollowOptions {
                    sigma: Some(0.3),
                    ..disk()
                },
                "need --vision",
            ),
            (
                FollowOptions {
                    alpha: Some(1.5),
                    ..disk()
                },
                "--alpha",
            ),
            (
                FollowOptions {
                    gain: Some(0.0),
                    ..disk()
                },
                "--gain",
            ),
            (
                FollowOptions {
                    policy: Some("x".into()),
                    ..disk()
                },
                "edge-servo, fixation",
            ),
            (
                FollowOptions {
                    robot: Some("ftp://a".into()),
                    ..disk()
                },
                "unknown scheme",
            ),
        ] {
            let e = resolve(o).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn sim_follow_is_the_rig_s_simulated_path() {
        // A runner's SimFollow with the parts FollowRig::open chose gives the command's run,
        // tap for tap; another seed gives another run.
        let model = defaults::train_edge(&EdgeSetup::icub_edge(), 5)
            .unwrap()
            .model;
        let c = resolve(FollowOptions {
            sensor: Some("icub-edge".into()),
            max_taps: Some(60),
            seed: Some(7),
            ..disk()
        })
        .unwrap();
        let mut rig = FollowRig::open_with_model(&c, None, Some(model.clone())).unwrap();
        let command = rig.run(None).unwrap().report;
        let policy = c.policy.build(c.gain, &model).unwrap();
        let runner = |seed| {
            SimFollow::new(
                &rig.setup,
                &model,
                &rig.object,
                policy.as_ref(),
                &rig.loop_config,
                seed,
            )
            .run(None)
            .unwrap()
        };
        let same = runner(7);
        assert!(command.summary.n_taps > 0);
        let positions =
            |steps: &[activetouch_control::FollowStep]| serde_json::to_string(steps).unwrap();
        assert_eq!(positions(&same.steps), positions(&command.steps));
        assert_eq!(same.summary.n_taps, command.summary.n_taps);
        assert_ne!(positions(&runner(8).steps), positions(&command.steps));
    }

    #[test]
    fn a_model_for_another_grid_names_both_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("icub.bin");
        let icub = defaults::train_edge(&EdgeSetup::icub_edge(), 3)
            .unwrap()
            .model;
        icub.save(&path).unwrap();
        let c = resolve(FollowOptions {
            model: Some(path),
            max_taps: Some(1),
            ..disk()
        })
        .unwrap();
        let e = FollowRig::open(&c, None).err().unwrap().to_string();
        let tactip = EdgeSetup::tactip_edge();
        assert!(e.contains(&sensor::grid_size(icub.grid())), "{e}");
        assert!(e.contains(&sensor::grid_size(tactip.grid())), "{e}");
        assert!(e.contains("fits the icub-edge sensor"), "{e}");
    }
}
