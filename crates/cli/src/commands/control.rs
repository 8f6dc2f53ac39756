//! `follow`, `manipulate` and `reproduce`: the perceive–act loops and the papers' reproduction.

use activetouch_control::{
    follow_edge, BayesPerceiver, ControlError, EdgePolicy, EdgeServo, Fixation, FollowHooks,
    RunStatus,
};
use activetouch_devices::{
    LocalWorkObject, Pose, Robot, SafeRobot, SafetyEnvelope, TactileSensor, Tapper, ViolationPolicy,
};
use activetouch_experiments::common::{self, BASE_SEED};
use activetouch_experiments::{angle_position, exploration, manipulation};
use activetouch_perception::HistogramModel;
use activetouch_sim::{EdgeSetup, Object, RollerSetup, SensorKind, ShapeSpec, SimWorld};
use activetouch_workflow::setup::SensorKind as HardwareSensor;
use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// Edge following around an object outline.
#[derive(Args, Debug)]
pub struct FollowArgs {
    /// `disk:radius=20`, `ellipse:a=40,b=25[,rot=30]`, `rect:w=80,h=40[,r=5]`, `tape`, or a JSON
    /// shape file (disk, ellipse, rounded_rectangle, tape_dispenser, or a closed mm polygon).
    #[arg(long)]
    pub object: String,
    /// `sim`, or a real controller `rapid://host:port` / `egm://addr:port` (the simulated sensor
    /// then taps at the pose the controller reports; the object sits at the work-object origin).
    #[arg(long, default_value = "sim")]
    pub robot: String,
    /// Sensor: `tactip-edge` (exploration paper) or `icub-edge` (angle/position paper);
    /// simulated unless `--sensor-device` names a real one.
    #[arg(long, default_value = "tactip-edge")]
    pub sensor: String,
    /// A real sensor of that kind, with a real robot and a `--model` trained on its taps
    /// (`collect`, then `train`): for `tactip-edge` a camera (`/dev/video0`; a build with
    /// `--features opencv`) or a directory of PNG frames; for `icub-edge` a SocketCAN
    /// interface (`can0`; `--features socketcan`) or a candump log.
    #[arg(long)]
    pub sensor_device: Option<String>,
    /// With `--sensor-device`: how many TacTip pins to track (default: all that are found).
    #[arg(long)]
    pub sensor_elements: Option<usize>,
    /// Policy: `edge-servo` (gain g, step 3g mm) or `fixation` (2g mm steps, Δ = target − x_MAP);
    /// default: edge-servo for the TacTip, fixation for the iCub.
    #[arg(long)]
    pub policy: Option<String>,
    /// Gain g of the policy.
    #[arg(long, default_value_t = 1.0)]
    pub gain: f64,
    /// Decision threshold; default 2/N_θ for the TacTip, 0.8 for the iCub.
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Start position `x,y` in mm (default: the outline's rightmost point).
    #[arg(long, value_parser = parse_xy)]
    pub start_mm: Option<[f64; 2]>,
    /// A trained model (`activetouch train`); default: train on simulated data of the sensor.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Tap budget.
    #[arg(long, default_value_t = 4000)]
    pub max_taps: usize,
    /// Robot placement noise of the simulated robot (sd, mm).
    #[arg(long, default_value_t = 0.0)]
    pub robot_noise_mm: f64,
    /// Real robots: the work object (object frame) `x,y,z` in mm in the robot base frame; the
    /// object's top face is its origin. The default is a point an IRB 120 reaches with the tool
    /// pointing down.
    #[arg(long, value_delimiter = ',', num_args = 3, default_values_t = [400.0, 0.0, 100.0])]
    pub work_object_mm: Vec<f64>,
    /// Visual prior (exploration paper §III-B, eq. 9): `sim` renders the simulated Kinect V2
    /// frame of the object (oblique camera, object extruded 20 mm); `kinect2` or
    /// `kinect2:SERIAL` captures a live frame from a Kinect V2 (a build with `--features
    /// kinect2`), read with the camera's own intrinsics and `--extrinsics`; anything else is a
    /// 16-bit depth PNG (mm, 0 = invalid) of the object, read with `--intrinsics` / `--extrinsics`.
    /// Every decision episode then starts from the visual prior at the sensor position; when
    /// vision gives no contour the run falls back to touch alone with a warning.
    #[arg(long)]
    pub vision: Option<String>,
    /// Precision σ of the visual prior (paper optimum 0.3; small = trust vision); needs --vision.
    #[arg(long)]
    pub sigma: Option<f64>,
    /// With `--vision depth.png`: `kinect2` (default) or a TOML/JSON file with width, height,
    /// fx, fy, cx, cy (pixels), as for `vision contour`.
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// With `--vision depth.png` or `kinect2`: camera-to-robot extrinsics TOML (as written by `vision render
    /// --write-extrinsics`); the robot frame is the frame of the follow positions (the object
    /// frame). Identity if omitted.
    #[arg(long)]
    pub extrinsics: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long)]
    pub out: PathBuf,
}

/// Frames a live camera drops before `follow --vision kinect2` keeps one (its first frames
/// after opening can be incomplete).
const LIVE_SKIP: usize = 5;

/// Where `follow --vision` takes its frame from, checked before the run.
enum VisionSource {
    Sim,
    /// A recorded (PNG) or live (camera) frame.
    Frame {
        depth: activetouch_vision::DepthImage,
        intrinsics: activetouch_vision::Intrinsics,
        extrinsics: activetouch_vision::Extrinsics,
    },
}

/// The visual side of a `follow --vision` run, as recorded in run.json.
struct VisionOutcome {
    contour: Option<activetouch_vision::VisualContour>,
    stats: Option<activetouch_vision::PipelineStats>,
    warning: Option<String>,
}

/// Reads and checks the `--vision` input; bad input (unreadable file, frame size that does not
/// match the intrinsics, bad intrinsics/extrinsics files, σ out of range) is an error here.
fn vision_source(args: &FollowArgs) -> Result<Option<(VisionSource, f64)>> {
    let Some(spec) = &args.vision else {
        if args.sigma.is_some() || args.intrinsics.is_some() || args.extrinsics.is_some() {
            bail!("--sigma, --intrinsics and --extrinsics need --vision sim|depth.png");
        }
        return Ok(None);
    };
    let sigma = args.sigma.unwrap_or(exploration::SWEEP_SIGMA);
    if !(sigma.is_finite() && sigma > 0.0) {
        bail!("--sigma must be a positive number, got {sigma}");
    }
    if spec == "sim" {
        if args.intrinsics.is_some() || args.extrinsics.is_some() {
            bail!("--intrinsics/--extrinsics describe a real camera; --vision sim uses the simulated Kinect V2's own");
        }
        return Ok(Some((VisionSource::Sim, sigma)));
    }
    let extrinsics = match &args.extrinsics {
        Some(p) => super::vision::load_extrinsics(p)?,
        None => activetouch_vision::Extrinsics::identity(),
    };
    if super::vision::is_live_camera(spec) {
        if args.intrinsics.is_some() {
            bail!("--intrinsics describes a recorded frame; --vision {spec} uses the camera's own");
        }
        let mut camera =
            super::vision::open_camera(spec, "").with_context(|| format!("--vision {spec}"))?;
        let (frame, intrinsics) = super::vision::capture_frame(camera.as_mut(), LIVE_SKIP)
            .with_context(|| format!("--vision {spec}"))?;
        let depth = activetouch_vision::DepthImage::from_u16_mm(
            intrinsics.width,
            intrinsics.height,
            &frame.depth_mm,
        )?;
        let source = VisionSource::Frame {
            depth,
            intrinsics,
            extrinsics,
        };
        return Ok(Some((source, sigma)));
    }
    let path = std::path::Path::new(spec);
    let depth = activetouch_vision::io::read_depth_png(path).with_context(|| {
        format!("--vision {spec}: expected `sim`, `kinect2[:SERIAL]` or a 16-bit depth PNG (mm)")
    })?;
    let intrinsics =
        super::vision::load_intrinsics(args.intrinsics.as_deref().unwrap_or("kinect2"))?;
    if (depth.width(), depth.height()) != (intrinsics.width, intrinsics.height) {
        bail!(
            "--vision {spec}: the depth frame is {}x{} pixels but the intrinsics are for {}x{} (give the camera's --intrinsics)",
            depth.width(),
            depth.height(),
            intrinsics.width,
            intrinsics.height
        );
    }
    Ok(Some((
        VisionSource::Frame {
            depth,
            intrinsics,
            extrinsics,
        },
        sigma,
    )))
}

/// Runs the vision pipeline; when it gives nothing (no valid pixel, no closed region, too short
/// a contour) the outcome carries the reason and the run goes on with touch alone.
fn run_vision(source: &VisionSource, object: &Object, seed: u64) -> Result<VisionOutcome> {
    let result = match source {
        VisionSource::Sim => {
            let (depth, extrinsics) = exploration::sim_depth_frame(object, seed)?;
            exploration::contour_from_depth(
                &depth,
                &activetouch_vision::Intrinsics::kinect2(),
                &extrinsics,
            )
        }
        VisionSource::Frame {
            depth,
            intrinsics,
            extrinsics,
        } => exploration::contour_from_depth(depth, intrinsics, extrinsics),
    };
    use activetouch_vision::VisionError as V;
    match result {
        Ok((contour, stats)) => Ok(VisionOutcome {
            contour: Some(contour),
            stats: Some(stats),
            warning: None,
        }),
        Err(
            e @ (V::AllInvalid | V::RegionNotClosed(_) | V::Seed(_) | V::ContourTooShort { .. }),
        ) => {
            let warning = format!("vision gave no contour ({e}); following by touch alone");
            eprintln!("warning: {warning}");
            Ok(VisionOutcome {
                contour: None,
                stats: None,
                warning: Some(warning),
            })
        }
        Err(e) => Err(anyhow::Error::new(e).context("--vision")),
    }
}

/// Trajectory-following manipulation of the rolling cylinder.
#[derive(Args, Debug)]
pub struct ManipulateArgs {
    /// Power-law prior exponent α (1 = recursive Bayes, 0 = maximum likelihood).
    #[arg(long, default_value_t = 1.0)]
    pub alpha: f64,
    /// Unknown disturbance `MM@SECONDS` (e.g. `20@50`: the sweep location jumps by 20 mm at 50 s).
    #[arg(long, value_parser = parse_disturbance)]
    pub disturbance: Option<(f64, f64)>,
    /// Only `sim` (the physics world); add `--replay` for the papers' offline replay.
    #[arg(long, default_value = "sim")]
    pub robot: String,
    /// Draw taps from the simulated test set instead of the physics (offline validation).
    #[arg(long)]
    pub replay: bool,
    #[arg(long, default_value_t = 100.0)]
    pub duration_s: f64,
    /// Robot placement noise (sd, mm); default: the online runs' value.
    #[arg(long)]
    pub robot_noise_mm: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long)]
    pub out: PathBuf,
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

fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected `x,y` in mm, got {s:?}"))?;
    let x: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("x = {a:?} is not a number"))?;
    let y: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("y = {b:?} is not a number"))?;
    if !(x.is_finite() && y.is_finite()) {
        return Err(format!("start position {s:?} must be finite"));
    }
    Ok([x, y])
}

fn parse_disturbance(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once('@')
        .ok_or_else(|| format!("expected `MM@SECONDS`, e.g. 20@50, got {s:?}"))?;
    let mm: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("{a:?} is not a number of mm"))?;
    let t: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("{b:?} is not a number of seconds"))?;
    if !(mm.is_finite() && t.is_finite() && t >= 0.0) {
        return Err(format!(
            "disturbance {s:?} must be finite with a non-negative time"
        ));
    }
    Ok((mm, t))
}

fn load_object(text: &str) -> Result<Object> {
    match ShapeSpec::parse_short(text).with_context(|| format!("--object {text}"))? {
        Some(spec) => Ok(spec.build().with_context(|| format!("--object {text}"))?),
        None => Ok(
            Object::from_json_file(std::path::Path::new(text)).with_context(|| {
                format!("--object {text}: not a short form and not a readable shape file")
            })?,
        ),
    }
}

/// `x` with `decimals` decimals, or `n/a` where a run has no value (no decisions yet).
fn or_na(x: Option<f64>, decimals: usize) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.decimals$}"))
}

/// `--robot-noise-mm` is a standard deviation: finite and not negative.
fn check_noise_sd(sd: f64) -> Result<()> {
    if !(sd.is_finite() && sd >= 0.0) {
        bail!("--robot-noise-mm is a standard deviation in mm: it must be a finite number ≥ 0, got {sd}");
    }
    Ok(())
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    super::write_output(path, serde_json::to_string_pretty(value)?)
}

pub fn follow(args: &FollowArgs) -> Result<()> {
    let kind: SensorKind = args.sensor.parse().context("--sensor")?;
    let setup = match kind {
        SensorKind::TactipEdge => EdgeSetup::tactip_edge(),
        SensorKind::IcubEdge => EdgeSetup::icub_edge(),
        SensorKind::TactipRoller => {
            bail!("--sensor tactip-roller is for `manipulate`, not `follow`")
        }
    };
    if !(args.gain.is_finite() && args.gain > 0.0) {
        bail!("--gain must be a positive number, got {}", args.gain);
    }
    if let Some(device) = &args.sensor_device {
        if args.robot == "sim" {
            bail!(
                "--sensor-device {device}: a real sensor needs a real robot \
                 (--robot rapid://… or egm://…)"
            );
        }
        if args.model.is_none() {
            bail!(
                "--sensor-device {device}: give the --model trained on this sensor's taps \
                 (`activetouch collect`, then `activetouch train`); the default model is \
                 trained on simulated taps"
            );
        }
    } else if args.sensor_elements.is_some() {
        bail!("--sensor-elements needs --sensor-device");
    }
    if args.max_taps == 0 {
        bail!("--max-taps must be at least 1");
    }
    check_noise_sd(args.robot_noise_mm)?;
    let object = load_object(&args.object)?;
    let vision = vision_source(args)?;
    let model = match &args.model {
        Some(p) => HistogramModel::load(p).with_context(|| format!("--model {}", p.display()))?,
        None => common::train_edge(&setup, BASE_SEED)?.model,
    };
    if model.grid() != setup.grid() {
        bail!("the model's class grid does not match the {kind} setup's grid");
    }
    let policy_name = args.policy.clone().unwrap_or_else(|| {
        if kind == SensorKind::IcubEdge {
            "fixation"
        } else {
            "edge-servo"
        }
        .to_string()
    });
    let policy: Box<dyn EdgePolicy> = match policy_name.as_str() {
        "edge-servo" => Box::new(EdgeServo::paper(args.gain)),
        "fixation" => Box::new(Fixation {
            target_mm: 0.0,
            exploratory_step_mm: angle_position::FOLLOW_STEP_MM * args.gain,
        }),
        other => bail!("--policy {other:?}: expected edge-servo or fixation"),
    };
    let mut config = if kind == SensorKind::IcubEdge {
        angle_position::follow_config(&setup)
    } else {
        exploration::follow_config(&setup)
    };
    if let Some(t) = args.threshold {
        if !(t > 0.0 && t <= 1.0) {
            bail!("--threshold must be in (0, 1], got {t}");
        }
        config.threshold = t;
    }
    config.max_taps = args.max_taps;
    // The general follower recovers from overshooting sharp convex corners (docs/reproduction.md).
    config.backtrack_after = Some(2);
    let vision = match &vision {
        Some((source, sigma)) => Some((run_vision(source, &object, args.seed)?, *sigma)),
        None => None,
    };
    let prior_use = exploration::PriorUse::default();
    let prior = || match &vision {
        Some((
            VisionOutcome {
                contour: Some(c), ..
            },
            sigma,
        )) => Some(exploration::visual_prior(
            &setup,
            c,
            *sigma,
            Some(&prior_use),
        )),
        _ => None,
    };
    let mut egm_link = None;
    let (run, failure) = if args.robot == "sim" {
        let run = common::follow_on_physics(
            &setup,
            &model,
            &object,
            policy.as_ref(),
            &config,
            args.start_mm,
            args.robot_noise_mm,
            args.seed,
            prior(),
        )?;
        (run, None)
    } else {
        // The sensor first: a real one calibrates in the air, before the robot moves.
        let sensor: Box<dyn TactileSensor> = match &args.sensor_device {
            Some(device) => {
                let hardware = match kind {
                    SensorKind::IcubEdge => HardwareSensor::IcubCan,
                    _ => HardwareSensor::TactipCamera,
                };
                let sensor = super::hardware::open_sensor(hardware, device, args.sensor_elements)
                    .with_context(|| format!("--sensor-device {device}"))?;
                if sensor.n_dims() != model.n_dims() {
                    bail!(
                        "--sensor-device {device} gives taps of {} dims, but the model was \
                         trained on {} (another sensor, or another --sensor-elements?)",
                        sensor.n_dims(),
                        model.n_dims()
                    );
                }
                sensor
            }
            None => {
                Box::new(SimWorld::physics_edge(setup.clone(), object.clone(), args.seed).sensor())
            }
        };
        let (robot, monitor) = activetouch_abb::connect_robot_url_with_monitor(&args.robot)
            .with_context(|| format!("--robot {}", args.robot))?;
        egm_link = monitor;
        let [wx, wy, wz] = [
            args.work_object_mm[0],
            args.work_object_mm[1],
            args.work_object_mm[2],
        ];
        // RAPID sets the work object on the controller; EGM's frame is fixed by EGMActPose in
        // RAPID, so there it is applied on this side.
        let mut robot: Box<dyn Robot + Send> = if args.robot.starts_with("egm://") {
            Box::new(LocalWorkObject::new(robot))
        } else {
            robot
        };
        robot
            .set_work_object(&Pose::from_xyz_mm(wx, wy, wz))
            .context("setting the work object")?;
        let start = match args.start_mm {
            Some(p) => p,
            None => {
                config.start_angle_deg.get_or_insert(90.0);
                common::rightmost_point(&object).0
            }
        };
        let motion = common::edge_motion(&setup);
        // Tool pointing down (180° about x keeps the tool x axis, hence the sensor yaw, at 0).
        let above_start = Pose {
            position_mm: Vector3::new(start[0], start[1], motion.approach_height_mm),
            orientation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        };
        approach(robot.as_mut(), &above_start, 10.0, 10.0)
            .context("approaching the start point from the robot's current pose")?;
        let outline = object.outline_mm();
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
        let robot: SafeRobot<Box<dyn Robot + Send>> = SafeRobot::try_new(robot, envelope)?;
        let mut tapper = Tapper::new(robot, sensor, motion)?;
        let mut perceiver = BayesPerceiver::new(model.clone());
        let truth = |p: [f64; 2]| Some(common::true_edge(&object, p));
        // Ctrl-C stops the run between taps (the robot above the object) and keeps its log.
        let stop_flag = super::stop_on_signal()?;
        let stop = || stop_flag.load(std::sync::atomic::Ordering::Relaxed);
        let result = follow_edge(
            &mut tapper,
            &mut perceiver,
            policy.as_ref(),
            &config,
            start,
            FollowHooks {
                truth: Some(&truth),
                prior: prior(),
                stop: Some(&stop),
            },
        );
        // A robot or sensor failing mid-run still leaves its run log: the steps up to the
        // failure, the error, and the link's counters.
        match result {
            Ok(run) => (run, None),
            Err(ControlError::Interrupted { source, run }) => (*run, Some(*source)),
            Err(e) => return Err(e.into()),
        }
    };
    let s = &run.summary;
    println!(
        "{}: {} ({}); {} taps, {} decisions, {} taps/decision, angle error {}°, position error {} mm",
        object.name(),
        format!("{:?}", run.status).to_lowercase(),
        run.reason,
        s.n_taps,
        s.n_decisions,
        or_na(s.mean_taps_per_decision, 1),
        or_na(s.mean_angle_error_deg, 1),
        or_na(s.mean_position_error_mm, 2),
    );
    if let Some((v, sigma)) = &vision {
        if v.contour.is_some() {
            println!(
                "vision: visual prior σ = {sigma} at {} of {} decision episodes",
                prior_use.visual.get(),
                prior_use.visual.get() + prior_use.uniform.get()
            );
        }
    }
    let egm = egm_link.as_ref().map(|m| m.report());
    let value = serde_json::json!({
        "object": object.name(),
        "sensor": kind.as_str(),
        "sensor_device": args.sensor_device,
        "robot": args.robot,
        "policy": policy_name,
        "gain": args.gain,
        "config": config,
        "seed": args.seed,
        "status": run.status,
        "reason": run.reason,
        "summary": run.summary,
        "outline_mm": object.outline_mm(),
        "vision": vision.as_ref().map(|(v, sigma)| serde_json::json!({
            "source": args.vision,
            "used": v.contour.is_some(),
            "sigma": sigma,
            "warning": v.warning,
            "episodes_with_visual_prior": prior_use.visual.get(),
            "episodes_with_uniform_prior": prior_use.uniform.get(),
            "pipeline": v.stats,
            "contour_mm": v.contour.as_ref().map(|c| c.points_mm()),
        })),
        "decisions": run.decisions,
        "steps": run.steps,
        "error": failure.as_ref().map(|e| e.to_string()),
        "egm": egm,
    });
    write_json(&args.out, &value)?;
    if let Some(report) = &egm {
        println!("egm: {report}");
    }
    if let Some(e) = failure {
        return Err(anyhow::Error::new(e).context(format!(
            "the run stopped after {} taps; what it recorded is in {}",
            run.steps.len(),
            args.out.display()
        )));
    }
    if run.status == RunStatus::Stopped {
        bail!(
            "stop requested after {} taps; what the run recorded is in {}",
            run.steps.len(),
            args.out.display()
        );
    }
    if run.status == RunStatus::Budget {
        eprintln!("warning: the tap budget ran out before the contour closed (raise --max-taps)");
    }
    Ok(())
}

/// Brings a real robot from wherever it is to `target`: first straight up to the target's
/// height if it is lower, then along a straight line in steps of at most `max_step_mm` and
/// `max_rotation_deg`, so that no single command is a long blind move. The follow loop's safety
/// envelope takes over once the robot is above the object.
fn approach(
    robot: &mut dyn Robot,
    target: &Pose,
    max_step_mm: f64,
    max_rotation_deg: f64,
) -> Result<()> {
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

pub fn manipulate(args: &ManipulateArgs) -> Result<()> {
    if args.robot != "sim" {
        bail!(
            "--robot {}: manipulation runs on the simulated roller (`sim`); hardware needs the roller rig",
            args.robot
        );
    }
    if !(0.0..=1.0).contains(&args.alpha) {
        bail!("--alpha must be in [0, 1], got {}", args.alpha);
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!("--duration-s must be positive");
    }
    if let Some(sd) = args.robot_noise_mm {
        check_noise_sd(sd)?;
    }
    let setup = RollerSetup::tactip_roller();
    // `(at_s, mm)` of the disturbance the run applies. One set for a later time than a
    // shortened run reaches (a setup's 20@50 with a quick --duration-s 10) is not applied, and
    // no recovery is reported for it.
    let disturbance = match args.disturbance {
        None => None,
        Some((mm, at_s)) => {
            let locations = setup.grid().locations_mm();
            let span = locations[locations.len() - 1] - locations[0];
            if mm.abs() > span {
                bail!(
                    "--disturbance {mm}@{at_s}: a jump of {mm} mm is larger than the sensor's \
                     whole location range ({span} mm): the cylinder would leave the model's classes"
                );
            }
            if at_s >= args.duration_s {
                eprintln!(
                    "warning: the run ends at {} s (--duration-s), before the disturbance \
                     {mm}@{at_s}: it is not applied",
                    args.duration_s
                );
                None
            } else {
                Some((at_s, mm))
            }
        }
    };
    let trained = common::train_roller(&setup, BASE_SEED)?;
    let mut config = manipulation::config(&setup, args.alpha);
    config.duration_s = args.duration_s;
    let noise = args.robot_noise_mm.unwrap_or(if args.replay {
        0.0
    } else {
        manipulation::ONLINE_ROBOT_NOISE_SD_MM
    });
    let run = manipulation::run_once(
        &setup,
        &trained.model,
        args.replay.then_some(&trained.test),
        &config,
        disturbance,
        noise,
        args.seed,
    )?;
    let recovery =
        disturbance.map(|(t, _)| run.recovery_time_s(t, manipulation::RECOVERY_TOLERANCE_MM, 5));
    println!(
        "alpha {}: {} steps, mean tracking error {} mm, mean perception error {} mm{}",
        args.alpha,
        run.summary.n_steps,
        or_na(run.summary.mean_tracking_error_mm, 2),
        or_na(run.summary.mean_perception_error_mm, 2),
        match recovery {
            Some(Some(r)) => format!(", recovered {r:.0} s after the disturbance"),
            Some(None) => ", never recovered from the disturbance".to_string(),
            None => String::new(),
        }
    );
    let value = serde_json::json!({
        "alpha": args.alpha,
        "replay": args.replay,
        "disturbance": args.disturbance.map(|(mm, t)| serde_json::json!({
            "mm": mm, "at_s": t, "applied": disturbance.is_some()
        })),
        "robot_noise_sd_mm": noise,
        "seed": args.seed,
        "config": config,
        "status": run.status,
        "summary": run.summary,
        "recovery_time_s": recovery.flatten(),
        "steps": run.steps,
    });
    write_json(&args.out, &value)
}

pub fn reproduce(args: &ReproduceArgs) -> Result<()> {
    let sections = activetouch_experiments::reproduce(&args.out, args.quick)?;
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
