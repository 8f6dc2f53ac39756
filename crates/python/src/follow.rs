//! `activetouch.follow`: edge following around an object outline (exploration paper §III-C,
//! angle/position paper §III-D) on the simulated world or with a real ABB controller
//! (`rapid://host:port`, `egm://addr:port`) and the simulated sensor tapping where the
//! controller says the robot is — the CLI's `follow` without vision or a real sensor.
//!
//! [`bring_up_and_follow`] is the one place in this crate that brings a rig up (robot, work
//! object, approach, safety envelope, tapper); it follows `crates/cli/src/commands/control.rs`
//! step for step, so the run log equals `run.json` of the CLI for the same arguments.

use activetouch_control::{
    follow_edge, BayesPerceiver, ControlError, EdgePolicy, EdgeServo, Fixation, FollowConfig,
    FollowHooks, FollowRun,
};
use activetouch_devices::{
    LocalWorkObject, Pose, Robot, SafeRobot, SafetyEnvelope, TactileSensor, Tapper, ViolationPolicy,
};
use activetouch_experiments::common::{self, BASE_SEED};
use activetouch_experiments::{angle_position, exploration};
use activetouch_perception::HistogramModel as RustModel;
use activetouch_rig::robots::{FrameSupport, OpenContext, RobotRegistry, RobotUrl};
use activetouch_sim::{EdgeSetup, Object, SensorKind, ShapeSpec, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::path::PathBuf;

use crate::data::json_to_py;
use crate::errors::{chain, experiment, perception, value_error};
use crate::model::HistogramModel;

/// Everything a follow run needs, checked, without Python objects (so it can run with the GIL
/// released).
pub struct FollowRequest {
    pub object: Object,
    pub robot: String,
    pub kind: SensorKind,
    pub setup: EdgeSetup,
    pub policy_name: String,
    pub gain: f64,
    pub config: FollowConfig,
    pub start_mm: Option<[f64; 2]>,
    pub model: Option<RustModel>,
    pub robot_noise_mm: f64,
    pub work_object_mm: [f64; 3],
    pub seed: u64,
}

/// The outcome: the run, a failure that interrupted it (its log is kept), the EGM link report.
pub struct FollowOutcome {
    pub run: FollowRun,
    pub config: FollowConfig,
    pub failure: Option<String>,
    pub egm: Option<serde_json::Value>,
}

/// A shape from the CLI's short form (`disk:radius=20`, …) or a JSON shape file.
pub fn load_object(text: &str) -> PyResult<Object> {
    match ShapeSpec::parse_short(text)
        .map_err(|e| value_error(format!("object {text}: {}", chain(&e))))?
    {
        Some(spec) => spec
            .build()
            .map_err(|e| value_error(format!("object {text}: {}", chain(&e)))),
        None => Object::from_json_file(std::path::Path::new(text)).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "object {text}: not a short form and not a readable shape file: {}",
                chain(&e)
            ))
        }),
    }
}

/// The edge setup of an edge sensor name.
pub fn edge_setup(sensor: &str) -> PyResult<(SensorKind, EdgeSetup)> {
    let kind: SensorKind = sensor
        .parse()
        .map_err(|e: activetouch_sim::SimError| value_error(format!("sensor: {}", chain(&e))))?;
    match kind {
        SensorKind::TactipEdge => Ok((kind, EdgeSetup::tactip_edge())),
        SensorKind::IcubEdge => Ok((kind, EdgeSetup::icub_edge())),
        SensorKind::TactipRoller => Err(value_error(
            "sensor tactip-roller is for manipulation, not edge following",
        )),
    }
}

/// Runs the request: the physics world for `sim`, otherwise the controller at the URL.
pub fn bring_up_and_follow(req: FollowRequest) -> Result<FollowOutcome, PyErr> {
    let model = match req.model {
        Some(m) => m,
        None => {
            common::train_edge(&req.setup, BASE_SEED)
                .map_err(experiment)?
                .model
        }
    };
    if model.grid() != req.setup.grid() {
        return Err(value_error(format!(
            "the model's class grid does not match the {} setup's grid",
            req.kind
        )));
    }
    let policy: Box<dyn EdgePolicy> = match req.policy_name.as_str() {
        "edge-servo" => Box::new(EdgeServo::paper(req.gain)),
        "fixation" => Box::new(Fixation {
            target_mm: 0.0,
            exploratory_step_mm: angle_position::FOLLOW_STEP_MM * req.gain,
        }),
        other => {
            return Err(value_error(format!(
                "policy {other:?}: expected edge-servo or fixation"
            )))
        }
    };
    let mut config = req.config;
    if req.start_mm.is_none() {
        // At an outline's rightmost point the counter-clockwise tangent points along +y; the
        // rig records this start angle in the run log's config, and so does this run.
        config.start_angle_deg.get_or_insert(90.0);
    }
    if req.robot == "sim" {
        let run = common::follow_on_physics(
            &req.setup,
            &model,
            &req.object,
            policy.as_ref(),
            &config,
            req.start_mm,
            req.robot_noise_mm,
            req.seed,
            None,
        )
        .map_err(experiment)?;
        return Ok(FollowOutcome {
            run,
            config,
            failure: None,
            egm: None,
        });
    }
    let device = |e: &dyn std::error::Error| {
        PyRuntimeError::new_err(format!("robot {}: {}", req.robot, chain(e)))
    };
    let sensor: Box<dyn TactileSensor> =
        Box::new(SimWorld::physics_edge(req.setup.clone(), req.object.clone(), req.seed).sensor());
    // The robot comes from the rig's registry of URL schemes, as on the CLI.
    let url = RobotUrl::parse(&req.robot).map_err(|e| device(&e))?;
    let opened = RobotRegistry::standard()
        .open(&url, &OpenContext::default())
        .map_err(|e| device(&e))?;
    let monitor = opened.link;
    let [wx, wy, wz] = req.work_object_mm;
    // RAPID sets the work object on the controller; EGM's frame is fixed by EGMActPose in
    // RAPID, so there it is applied on this side.
    let mut robot: Box<dyn Robot + Send> = match opened.frame {
        FrameSupport::Fixed => Box::new(LocalWorkObject::new(opened.robot)),
        FrameSupport::Controller => opened.robot,
    };
    robot
        .set_work_object(&Pose::from_xyz_mm(wx, wy, wz))
        .map_err(|e| device(&e))?;
    let start = match req.start_mm {
        Some(p) => p,
        None => {
            config.start_angle_deg.get_or_insert(90.0);
            common::rightmost_point(&req.object).0
        }
    };
    let motion = common::edge_motion(&req.setup);
    // Tool pointing down (180° about x keeps the tool x axis, hence the sensor yaw, at 0).
    let above_start = Pose {
        position_mm: Vector3::new(start[0], start[1], motion.approach_height_mm),
        orientation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    };
    approach(robot.as_mut(), &above_start, 10.0, 10.0).map_err(|e| device(&e))?;
    let outline = req.object.outline_mm();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &outline {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let mut envelope = SafetyEnvelope::with_box(
        [lo[0] - 60.0, lo[1] - 60.0, -motion.press_depth_mm - 1.0],
        [hi[0] + 60.0, hi[1] + 60.0, motion.approach_height_mm + 50.0],
    );
    envelope.max_step_mm = 40.0;
    envelope.policy = ViolationPolicy::Refuse;
    let robot: SafeRobot<Box<dyn Robot + Send>> =
        SafeRobot::try_new(robot, envelope).map_err(|e| device(&e))?;
    let mut tapper = Tapper::new(robot, sensor, motion).map_err(|e| device(&e))?;
    let mut perceiver = BayesPerceiver::new(model);
    let object = &req.object;
    let truth = |p: [f64; 2]| Some(common::true_edge(object, p));
    let result = follow_edge(
        &mut tapper,
        &mut perceiver,
        policy.as_ref(),
        &config,
        start,
        FollowHooks {
            truth: Some(&truth),
            prior: None,
            stop: None,
        },
    );
    let (run, failure) = match result {
        Ok(run) => (run, None),
        Err(ControlError::Interrupted { source, run }) => (*run, Some(source.to_string())),
        Err(e) => return Err(device(&e)),
    };
    let egm = monitor.as_ref().map(|m| m.report());
    Ok(FollowOutcome {
        run,
        config,
        failure,
        egm,
    })
}

/// Brings a real robot to `target`: straight up to its height if lower, then in steps of at
/// most `max_step_mm` and `max_rotation_deg` (as the CLI's follow does).
fn approach(
    robot: &mut dyn Robot,
    target: &Pose,
    max_step_mm: f64,
    max_rotation_deg: f64,
) -> Result<(), activetouch_devices::DeviceError> {
    let mut current = robot.pose()?;
    if current.position_mm.z < target.position_mm.z {
        let mut up = current;
        up.position_mm.z = target.position_mm.z;
        robot.move_linear(&up)?;
        current = up;
    }
    let distance = (target.position_mm - current.position_mm).norm();
    let rotation = current
        .orientation
        .angle_to(&target.orientation)
        .to_degrees();
    let steps = ((distance / max_step_mm)
        .max(rotation / max_rotation_deg)
        .ceil() as usize)
        .max(1);
    for k in 1..=steps {
        let t = k as f64 / steps as f64;
        let orientation = current
            .orientation
            .try_slerp(&target.orientation, t, 1e-9)
            .unwrap_or(target.orientation);
        robot.move_linear(&Pose {
            position_mm: current.position_mm + (target.position_mm - current.position_mm) * t,
            orientation,
        })?;
    }
    Ok(())
}

/// Follows the outline of `object` (`disk:radius=20`, `ellipse:a=40,b=25[,rot=30]`,
/// `rect:w=80,h=40[,r=5]`, `tape`, or a JSON shape file) with the `sensor` ("tactip-edge" or
/// "icub-edge", simulated) on `robot` ("sim", or a controller `rapid://host:port` /
/// `egm://addr:port`). Keywords as the CLI's `follow`: policy ("edge-servo" | "fixation"),
/// gain, threshold, start_mm (x, y), model (a HistogramModel or a path; default: trained on
/// simulated data of the sensor), max_taps, robot_noise_mm, work_object_mm (x, y, z).
/// Returns what `run.json` holds, as a dict; a run that a device failure interrupted still
/// returns its log, with `error` set and `status` "failed".
#[pyfunction]
#[pyo3(signature = (object, robot="sim", sensor="tactip-edge", seed=0, *, policy=None, gain=1.0, threshold=None, start_mm=None, model=None, max_taps=4000, robot_noise_mm=0.0, work_object_mm=[400.0, 0.0, 100.0]))]
#[allow(clippy::too_many_arguments)]
pub fn follow<'py>(
    py: Python<'py>,
    object: &str,
    robot: &str,
    sensor: &str,
    seed: u64,
    policy: Option<String>,
    gain: f64,
    threshold: Option<f64>,
    start_mm: Option<[f64; 2]>,
    model: Option<&Bound<'py, PyAny>>,
    max_taps: usize,
    robot_noise_mm: f64,
    work_object_mm: [f64; 3],
) -> PyResult<Bound<'py, PyAny>> {
    let (kind, setup) = edge_setup(sensor)?;
    if !(gain.is_finite() && gain > 0.0) {
        return Err(value_error(format!(
            "gain must be a positive number, got {gain}"
        )));
    }
    if max_taps == 0 {
        return Err(value_error("max_taps must be at least 1"));
    }
    if !(robot_noise_mm.is_finite() && robot_noise_mm >= 0.0) {
        return Err(value_error(format!(
            "robot_noise_mm is a standard deviation in mm: it must be a finite number ≥ 0, got {robot_noise_mm}"
        )));
    }
    if let Some(p) = start_mm {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(value_error("start_mm must be finite"));
        }
    }
    if !(robot == "sim" || robot.starts_with("rapid://") || robot.starts_with("egm://")) {
        return Err(value_error(format!(
            "robot {robot:?}: expected \"sim\", rapid://host:port or egm://addr:port"
        )));
    }
    let object = load_object(object)?;
    let model = match model {
        None => None,
        Some(m) => Some(match m.cast::<HistogramModel>() {
            Ok(m) => m.get().inner.clone(),
            Err(_) => {
                let path: PathBuf = m.extract().map_err(|_| {
                    value_error("model must be a HistogramModel or a path to a model file")
                })?;
                RustModel::load(&path).map_err(perception)?
            }
        }),
    };
    let policy_name = policy.unwrap_or_else(|| {
        if kind == SensorKind::IcubEdge {
            "fixation"
        } else {
            "edge-servo"
        }
        .to_string()
    });
    let mut config = if kind == SensorKind::IcubEdge {
        angle_position::follow_config(&setup)
    } else {
        exploration::follow_config(&setup)
    };
    if let Some(t) = threshold {
        if !(t > 0.0 && t <= 1.0) {
            return Err(value_error(format!("threshold must be in (0, 1], got {t}")));
        }
        config.threshold = t;
    }
    config.max_taps = max_taps;
    // The general follower recovers from overshooting sharp convex corners (docs/reproduction.md).
    config.backtrack_after = Some(2);
    let request = FollowRequest {
        object: object.clone(),
        robot: robot.to_string(),
        kind,
        setup,
        policy_name: policy_name.clone(),
        gain,
        config,
        start_mm,
        model,
        robot_noise_mm,
        work_object_mm,
        seed,
    };
    let outcome = py.detach(|| bring_up_and_follow(request))?;
    let run = &outcome.run;
    let value = serde_json::json!({
        "object": object.name(),
        "sensor": kind.as_str(),
        "sensor_device": serde_json::Value::Null,
        "robot": robot,
        "policy": policy_name,
        "gain": gain,
        "config": outcome.config,
        "seed": seed,
        "status": run.status,
        "reason": run.reason,
        "summary": run.summary,
        "outline_mm": object.outline_mm(),
        "vision": serde_json::Value::Null,
        "decisions": run.decisions,
        "steps": run.steps,
        "error": outcome.failure,
        "egm": outcome.egm,
    });
    json_to_py(py, &value)
}
