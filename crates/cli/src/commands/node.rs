//! `activetouch node robot|sensor` (feature `zenoh`): one device of a rig split across
//! machines, served on Zenoh until Ctrl-C (`activetouch_ros::zenoh_link`; docs/distributed.md).
//! The loop reaches it as `--robot zenoh/NAME` or `--sensor-device zenoh/NAME`.

use super::control::rig_failure;
use super::exit::{failure, ExitKind};
use activetouch_rig::robots::{OpenContext, RobotRegistry, RobotUrl};
use activetouch_rig::{object, sensor, SensorKind};
use activetouch_ros::zenoh_link::{self, LinkConfig};
use anyhow::Result;
use clap::{Args, Subcommand};
use std::io::Write;
use std::sync::atomic::Ordering;

const NODE_EXAMPLES: &str = "Examples (each in its own terminal, or on its own machine):
  activetouch node robot --robot sim --name arm --zenoh-listen tcp/0.0.0.0:7447
  activetouch node sensor --sensor tactip-edge --object disk:radius=20 --name probe --zenoh-listen tcp/0.0.0.0:7448
  activetouch follow --object disk:radius=20 --robot zenoh/arm --sensor tactip-edge --sensor-device zenoh/probe \\
      --model model.bin --zenoh-connect tcp/127.0.0.1:7447 --zenoh-connect tcp/127.0.0.1:7448 --out run.json";

#[derive(Args, Debug)]
#[command(after_help = NODE_EXAMPLES)]
pub struct NodeArgs {
    #[command(subcommand)]
    pub device: NodeDevice,
}

#[derive(Subcommand, Debug)]
pub enum NodeDevice {
    /// Serve a robot (any robot URL: sim, rapid://…, egm://…).
    Robot(RobotNodeArgs),
    /// Serve a tactile sensor: a device (--sensor-device), or the simulated one tapping the
    /// object at the pose each request carries.
    Sensor(SensorNodeArgs),
}

/// Where the node's session listens and connects.
#[derive(Args, Debug, Clone)]
pub struct LinkArgs {
    /// The node's name: its key expressions are `0/activetouch/NAME/…`.
    #[arg(long)]
    pub name: String,
    /// A locator to listen on (`tcp/0.0.0.0:7447`); repeatable.
    #[arg(long = "zenoh-listen", value_name = "LOCATOR")]
    pub listen: Vec<String>,
    /// A peer to connect to (`tcp/HOST:PORT`); repeatable.
    #[arg(long = "zenoh-connect", value_name = "LOCATOR")]
    pub connect: Vec<String>,
}

#[derive(Args, Debug)]
pub struct RobotNodeArgs {
    /// The robot URL (`sim`, `rapid://host:port`, `egm://addr:port`).
    #[arg(long, default_value = "sim")]
    pub robot: String,
    /// Seed of the simulated robot's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The simulated robot's position noise (mm, standard deviation).
    #[arg(long, default_value_t = 0.0)]
    pub robot_noise_mm: f64,
    #[command(flatten)]
    pub link: LinkArgs,
}

#[derive(Args, Debug)]
pub struct SensorNodeArgs {
    /// The sensor kind (`tactip-edge`, `icub-edge`, or a device kind with --sensor-device).
    #[arg(long, default_value = "tactip-edge")]
    pub sensor: String,
    /// A real sensor (camera, frame directory, CAN interface, candump log).
    #[arg(long)]
    pub sensor_device: Option<String>,
    /// The object the simulated sensor touches.
    #[arg(long, default_value = "disk:radius=20")]
    pub object: String,
    /// Seed of the simulated sensor's noise (tap k's noise comes from the seed and k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub link: LinkArgs,
}

fn open_session(link: &LinkArgs) -> Result<zenoh::Session> {
    LinkConfig {
        connect: link.connect.clone(),
        listen: link.listen.clone(),
    }
    .open()
    .map_err(|e| failure(ExitKind::DeviceFailure, e.to_string()))
}

/// One JSON line on stdout once the node answers: what it serves and where.
fn ready(kind: &str, device: &str, link: &LinkArgs, keys: &[String]) -> Result<()> {
    let line = serde_json::json!({
        "node": kind, "name": link.name, "device": device,
        "listen": link.listen, "connect": link.connect, "keys": keys,
    });
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")?;
    out.flush()?;
    Ok(())
}

pub fn run(args: &NodeArgs) -> Result<()> {
    let stop = super::stop_on_signal()?;
    let stop = || stop.load(Ordering::Relaxed);
    let serve_err = |e: zenoh_link::LinkError| failure(ExitKind::DeviceFailure, e.to_string());
    match &args.device {
        NodeDevice::Robot(a) => {
            let url = RobotUrl::parse(&a.robot).map_err(rig_failure)?;
            let registry = RobotRegistry::standard();
            let context = if registry.is_simulated(&url).map_err(rig_failure)? {
                let setup = sensor::edge_setup(SensorKind::TactipEdge).map_err(rig_failure)?;
                let object = object::load("disk:radius=20").map_err(rig_failure)?;
                let world = activetouch_sim::SimWorld::physics_edge(setup, object, a.seed)
                    .with_robot_noise(a.robot_noise_mm);
                OpenContext { world: Some(world) }
            } else {
                OpenContext::default()
            };
            let mut opened = registry.open(&url, &context).map_err(rig_failure)?;
            let session = open_session(&a.link)?;
            let keys = [
                zenoh_link::keys::robot_command(&a.link.name),
                zenoh_link::keys::pose(&a.link.name),
            ];
            ready("robot", &a.robot, &a.link, &keys)?;
            zenoh_link::serve_robot(&session, &a.link.name, opened.robot.as_mut(), &stop)
                .map_err(serve_err)
        }
        NodeDevice::Sensor(a) => {
            let kind: SensorKind = a
                .sensor
                .parse()
                .map_err(|e: String| failure(ExitKind::BadInput, format!("--sensor: {e}")))?;
            let mut device: Box<dyn activetouch_devices::TactileSensor> = match &a.sensor_device {
                Some(d) => activetouch_rig::hardware::open_sensor(kind, d, None)
                    .map_err(|e| rig_failure(activetouch_rig::RigError::Device(e.to_string())))?,
                None => {
                    let setup = sensor::edge_setup(kind.simulated()).map_err(rig_failure)?;
                    let object = object::load(&a.object).map_err(rig_failure)?;
                    Box::new(
                        activetouch_sim::SimWorld::following_edge(setup, object, a.seed).sensor(),
                    )
                }
            };
            let session = open_session(&a.link)?;
            let keys = [zenoh_link::keys::sensor_command(&a.link.name)];
            let shown = a.sensor_device.as_deref().unwrap_or(&a.sensor);
            ready("sensor", shown, &a.link, &keys)?;
            zenoh_link::serve_sensor(&session, &a.link.name, device.as_mut(), &stop)
                .map_err(serve_err)
        }
    }
}

/// `--zenoh-connect` of the loop: added to every `zenoh/NAME` robot or sensor device given.
pub fn with_endpoints(url: &str, connect: &[String]) -> String {
    if !url.starts_with("zenoh/") || connect.is_empty() {
        return url.to_string();
    }
    let mut out = url.to_string();
    for (k, c) in connect.iter().enumerate() {
        let sep = if k == 0 && !url.contains('?') {
            '?'
        } else {
            '&'
        };
        out.push(sep);
        out.push_str("connect=");
        out.push_str(c);
    }
    out
}
