//! `collect` as one rig: the setup with the command's overrides, the robot (simulated, or opened
//! through the registry) with its tool, work object and speed, the sensor, the safety envelope
//! of the setup — and the safe approach to the first tap the run records, so that a robot
//! starting anywhere reaches the rig's envelope in small steps rather than in one refused move.

use crate::approach::{approach, explain_refusal};
use crate::config::{CollectOptions, LoadedSetup};
use crate::follow::{APPROACH_ROTATION_DEG, APPROACH_STEP_MM};
use crate::robots::{FrameSupport, LinkMonitor, OpenContext, RobotRegistry, RobotUrl};
use crate::{sensor, RigError, RunWrappers, SensorKind};
use activetouch_devices::{
    DeviceError, LocalWorkObject, Pose, Robot, SafeRobot, TactileSensor, Tapper,
};
use activetouch_perception::Tap;
use activetouch_sim::{Object, SimWorld};
use activetouch_workflow::setup::RobotKind;
use activetouch_workflow::{PlannedTap, Setup};
use std::path::PathBuf;

/// A collection's settings: the setup after the command's overrides, validated.
pub struct CollectRigConfig {
    pub setup: Setup,
    /// The setup file, for messages.
    pub origin: String,
    pub simulate: bool,
    pub max_taps: Option<u64>,
    pub out: PathBuf,
}

impl CollectRigConfig {
    /// The setup overlaid by its `[collect]` table and the flags (already merged in `options`).
    pub fn resolve(loaded: &LoadedSetup, options: CollectOptions) -> Result<Self, RigError> {
        let mut setup = loaded.setup.clone();
        let origin = loaded.path.display().to_string();
        if let Some(seed) = options.seed {
            setup.seed = seed;
        }
        if let Some(name) = &options.sensor {
            let kind: SensorKind = name
                .parse()
                .map_err(|e: String| RigError::config(format!("--sensor: {e}")))?;
            setup.sensor.kind = kind;
            if !kind.is_hardware() {
                setup.sensor.device = None;
                setup.sensor.elements = None;
            }
        }
        let simulate = match options.robot.as_deref() {
            Some(text) => {
                let url = RobotUrl::parse(text)?;
                if RobotRegistry::standard().is_simulated(&url)? {
                    true
                } else {
                    setup.robot.kind = match url.scheme.as_str() {
                        "rapid" => RobotKind::Rapid,
                        "egm" => RobotKind::Egm,
                        other => {
                            return Err(RigError::config(format!(
                                "--robot {text}: collect drives sim, rapid:// or egm:// robots, not {other}://"
                            )))
                        }
                    };
                    setup.robot.address = Some(text.to_string());
                    false
                }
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
            .validate(&origin)
            .map_err(|e| RigError::config(format!("setup after command-line overrides: {e}")))?;
        if setup.sensor.kind == SensorKind::TactipRoller {
            return Err(RigError::config(
                "sensor.kind = \"tactip-roller\": the rolling-cylinder data are swept in contact, \
                 not tapped on a rig; generate them with `activetouch simulate dataset --sensor \
                 tactip-roller`",
            ));
        }
        let out = options.out.ok_or_else(|| {
            RigError::config("collect: --out is required (or `out` in the setup's [collect])")
        })?;
        Ok(Self {
            setup,
            origin,
            simulate,
            max_taps: options.max_taps,
            out,
        })
    }
}

type CollectTapper = Tapper<SafeRobot<Box<dyn Robot + Send>>, Box<dyn TactileSensor>>;

/// A collection rig, brought up once.
pub struct CollectRig {
    tapper: CollectTapper,
    /// The simulated world (its tap counter is restored per tap, so a resumed collection is
    /// byte-identical to an uninterrupted one).
    world: Option<SimWorld>,
    link: Option<Box<dyn LinkMonitor>>,
    approached: bool,
    pub n_dims: usize,
}

impl CollectRig {
    pub fn open(config: &CollectRigConfig) -> Result<Self, RigError> {
        Self::open_wrapped(config, None)
    }

    /// [`CollectRig::open`], with the robot (in the work object's frame, inside the safety
    /// envelope) and the sensor wrapped by `wrappers`.
    pub fn open_wrapped(
        config: &CollectRigConfig,
        wrappers: Option<&dyn RunWrappers>,
    ) -> Result<Self, RigError> {
        let setup = &config.setup;
        let registry = RobotRegistry::standard();
        let (robot, sensor, world, frame, link): (
            Box<dyn Robot + Send>,
            Box<dyn TactileSensor>,
            _,
            _,
            _,
        ) = if config.simulate {
            let world = simulated_world(setup)?;
            let url = RobotUrl::parse("sim")?;
            let context = OpenContext {
                world: Some(world.clone()),
            };
            let opened = registry.open(&url, &context)?;
            let sensor = Box::new(world.sensor());
            (opened.robot, sensor, Some(world), opened.frame, None)
        } else {
            let url = setup
                .robot
                .url()
                .ok_or_else(|| RigError::config("the setup's robot has no address"))?;
            // The sensor first: a real one calibrates in the air, before the robot moves; a
            // simulated one taps the rig's straight edge where the robot says it is.
            let sensor: Box<dyn TactileSensor> = if setup.sensor.kind.is_hardware() {
                let device = setup.sensor.device.clone().unwrap_or_default();
                crate::hardware::open_sensor(setup.sensor.kind, &device, setup.sensor.elements)?
            } else {
                Box::new(simulated_world(setup)?.sensor())
            };
            let opened = registry
                .open(&RobotUrl::parse(&url)?, &OpenContext::default())
                .map_err(|e| match e {
                    RigError::Device(m) => {
                        RigError::Device(format!("connecting to the robot: {m}"))
                    }
                    other => other,
                })?;
            (opened.robot, sensor, None, opened.frame, opened.link)
        };
        let n_dims = sensor.n_dims();
        let sensor = match wrappers {
            Some(w) => w.sensor(sensor),
            None => sensor,
        };
        let tapper = make_tapper(setup, robot, frame, sensor, wrappers)?;
        Ok(Self {
            tapper,
            world,
            link,
            approached: false,
            n_dims,
        })
    }

    /// Records the planned tap at `pose`; before the first tap of this run the robot is brought
    /// above it (lift, travel in ≤ 10 mm steps, at the tap's approach height).
    pub fn tap(&mut self, planned: &PlannedTap, pose: &Pose) -> Result<Tap, DeviceError> {
        if let Some(world) = &self.world {
            world.set_tap_count(planned.index);
        }
        if !self.approached {
            let mut above = *pose;
            above.position_mm.z = self.tapper.motion.approach_height_mm;
            approach(
                self.tapper.robot.inner_mut(),
                &above,
                APPROACH_STEP_MM,
                APPROACH_ROTATION_DEG,
            )
            .map_err(|e| DeviceError::Refused {
                command: "approach".into(),
                reason: format!("approaching the first tap from the robot's current pose: {e}"),
            })?;
            self.approached = true;
        }
        self.tapper.tap_at_pose(pose)
    }

    /// An envelope refusal in the user's words: which limit, and where it is set.
    pub fn explain(error: &DeviceError) -> Option<String> {
        explain_refusal(
            error,
            "robot.safety.min_mm / max_mm / z_floor_mm in the setup",
            "robot.safety.max_step_mm in the setup",
        )
    }

    /// The link's report (EGM), for the summary; and one line for people.
    pub fn link_report(&self) -> Option<(serde_json::Value, String)> {
        self.link.as_ref().map(|l| (l.report(), l.digest()))
    }
}

/// The setup's rig in the simulator: the straight training edge through the rig origin, with its
/// tangent at `edge_normal − 90°` so the object lies on the side the location axis grows into.
fn simulated_world(setup: &Setup) -> Result<SimWorld, RigError> {
    let edge_setup = sensor::edge_setup(setup.sensor.kind)?;
    let object = Object::straight_edge(setup.rig.edge_origin_mm, setup.rig.edge_normal_deg - 90.0)
        .map_err(|e| RigError::config(format!("building the rig's straight edge: {e}")))?;
    Ok(SimWorld::physics_edge(edge_setup, object, setup.seed))
}

fn make_tapper(
    setup: &Setup,
    robot: Box<dyn Robot + Send>,
    frame: FrameSupport,
    sensor: Box<dyn TactileSensor>,
    wrappers: Option<&dyn RunWrappers>,
) -> Result<CollectTapper, RigError> {
    let tool = Pose::from_wire(setup.robot.tool).expect("validated");
    let work_object = Pose::from_wire(setup.robot.work_object).expect("validated");
    let mut robot: Box<dyn Robot + Send> = match frame {
        FrameSupport::Fixed => {
            // EGM streams the pose of the tool that EGMActPose names; it cannot be changed here.
            if tool != Pose::identity() {
                eprintln!(
                    "warning: over EGM the tool is the one EGMActPose sets on the controller; \
                     robot.tool = {:?} is not sent (it must describe that same tool)",
                    setup.robot.tool
                );
            }
            Box::new(LocalWorkObject::new(robot))
        }
        FrameSupport::Controller => {
            let mut robot = robot;
            robot.set_tcp(&tool)?;
            robot
        }
    };
    robot.set_work_object(&work_object)?;
    robot.set_speed(setup.robot.speed)?;
    if let Some(w) = wrappers {
        robot = w.robot(robot);
    }
    let safe = SafeRobot::try_new(robot, setup.robot.safety)?;
    Ok(Tapper::new(safe, sensor, setup.tap)?)
}
