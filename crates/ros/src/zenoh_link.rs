//! A rig split across processes over Zenoh (feature `zenoh`): a device node owns a robot or a
//! tactile sensor and answers commands as a Zenoh *queryable*; the loop's [`ZenohRobot`] and
//! [`ZenohSensor`] implement the device traits by *querying* it, with a timeout per command.
//! The robot node also *publishes* the pose after every command as `geometry_msgs/PoseStamped`.
//!
//! Key expressions follow rmw_zenoh's layout, `<domain>/<name>/<type>/<type hash>` — the ROS
//! name without its leading slash, the DDS-mangled type name (`geometry_msgs::msg::dds_::
//! PoseStamped_`), the type's REP-2011 hash ([`crate::type_hash`]) — and payloads are CDR with
//! the 4-byte encapsulation header, as rmw_zenoh sends them. Each pose publication carries
//! rmw_zenoh's attachment (sequence number, source timestamp, publisher GID), so a ROS 2 node
//! on rmw_zenoh that subscribes to the topic receives it. The command and tap services are
//! activetouch's own (no `.srv` files): their hash segment is [`SERVICE_TYPE_HASH`].
//! docs/distributed.md has the mapping and what is not covered.
//!
//! Sessions are peers with explicit endpoints (`connect`, `listen`) and multicast scouting off,
//! so a rig works on networks without multicast. A node that does not answer — it stopped,
//! its machine went away — is [`DeviceError::Disconnected`]: the loop stops with status
//! `failed` and keeps its log, as for any device failure.

use crate::cdr::{CdrError, CdrReader, CdrWriter};
use crate::convert::{self, WORK_OBJECT_FRAME};
use crate::msg::{self, RosMessage};
use activetouch_devices::{DeviceError, Pose, Robot, Speed, TactileSensor, TapContext};
use activetouch_perception::Tap;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use zenoh::Wait;

/// The ROS 2 domain id of the key expressions (`ROS_DOMAIN_ID`'s default).
pub const DOMAIN: u32 = 0;
/// The type-hash segment of the project's own services (see the module docs).
pub const SERVICE_TYPE_HASH: &str = "TypeHashNotSupported";
/// How long the loop waits for a robot command's reply (a move blocks until it is done).
pub const ROBOT_TIMEOUT: Duration = Duration::from_secs(30);
/// How long the loop waits for a tap.
pub const SENSOR_TIMEOUT: Duration = Duration::from_secs(10);

/// The key expressions of the device named `name` (`arm`, `probe`).
pub mod keys {
    use super::{DOMAIN, SERVICE_TYPE_HASH};
    use crate::msg::{PoseStamped, RosMessage};
    use crate::type_hash::{dds_type_name, rihs01};

    /// The ROS 2 name (without its leading slash) of the device `name`'s topic or service
    /// `leaf`.
    fn ros_name(name: &str, leaf: &str) -> String {
        format!("activetouch/{name}/{leaf}")
    }
    fn key(name: &str, leaf: &str, type_name: &str, hash: &str) -> String {
        format!("{DOMAIN}/{}/{type_name}/{hash}", ros_name(name, leaf))
    }
    /// The pose topic's DDS type name and type hash.
    fn pose_type() -> (String, String) {
        let def = PoseStamped::DEFINITION;
        let hash = rihs01(&def).expect("geometry_msgs/msg/PoseStamped has a type hash");
        (dds_type_name(&def), hash)
    }
    /// The robot's pose after every command (`geometry_msgs/msg/PoseStamped`, m, REP-103), on
    /// the ROS 2 topic `/activetouch/NAME/pose`.
    pub fn pose(name: &str) -> String {
        let (type_name, hash) = pose_type();
        key(name, "pose", &type_name, &hash)
    }
    /// rmw_zenoh's liveliness tokens (its graph discovery, what `ros2 node list` and `ros2
    /// topic list` read) of the robot node `name` in the session `zid`: the node
    /// `/activetouch_NAME` (node id 0), and its publisher of [`pose`] (entity id 1) with the
    /// default QoS (reliable, volatile, keep last 10: every QoS field empty). Names are
    /// mangled with `%` for `/`.
    pub fn robot_liveliness(zid: &str, name: &str) -> [String; 2] {
        // entity `id` of kind `kind` of node 0 (enclave and namespace `/`)
        let entity = |id: u32, kind: &str| {
            format!("@ros2_lv/{DOMAIN}/{zid}/0/{id}/{kind}/%/%/activetouch_{name}")
        };
        let (type_name, hash) = pose_type();
        let topic = format!("/{}", ros_name(name, "pose")).replace('/', "%");
        let publisher = format!(
            "{}/{topic}/{type_name}/{hash}/{DEFAULT_QOS}",
            entity(1, "MP")
        );
        [entity(0, "NN"), publisher]
    }
    /// rmw_zenoh's QoS segment when every policy is the default one.
    const DEFAULT_QOS: &str = "::,:,:,:,,";
    /// The robot's command service.
    pub fn robot_command(name: &str) -> String {
        key(
            name,
            "command",
            "activetouch_msgs::srv::dds_::RobotCommand_",
            SERVICE_TYPE_HASH,
        )
    }
    /// The sensor's tap service.
    pub fn sensor_command(name: &str) -> String {
        key(
            name,
            "tap",
            "activetouch_msgs::srv::dds_::SensorCommand_",
            SERVICE_TYPE_HASH,
        )
    }
}

/// Why a session could not be opened or a node could not be declared.
#[derive(Debug, thiserror::Error)]
#[error("zenoh: {0}")]
pub struct LinkError(pub String);

fn link_err(e: impl std::fmt::Display) -> LinkError {
    LinkError(e.to_string())
}

/// A session's endpoints: `tcp/HOST:PORT` locators to connect to and to listen on.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LinkConfig {
    pub connect: Vec<String>,
    pub listen: Vec<String>,
}

impl LinkConfig {
    /// Opens a peer session: explicit endpoints, multicast scouting off.
    pub fn open(&self) -> Result<zenoh::Session, LinkError> {
        for e in self.connect.iter().chain(&self.listen) {
            if !e.contains('/') {
                return Err(LinkError(format!(
                    "endpoint `{e}`: expected a locator such as tcp/127.0.0.1:7447"
                )));
            }
        }
        let mut config = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).expect("strings");
        let settings = [
            ("mode", "\"peer\"".to_string()),
            ("scouting/multicast/enabled", "false".to_string()),
            ("connect/endpoints", json(&self.connect)),
            ("listen/endpoints", json(&self.listen)),
        ];
        for (key, value) in settings {
            config
                .insert_json5(key, &value)
                .map_err(|e| LinkError(format!("{key} = {value}: {e}")))?;
        }
        zenoh::open(config).wait().map_err(link_err)
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

// ---- the wire form of commands and replies (CDR, ROS units) ----

const OP_NAME: u8 = 0;
const OP_POSE: u8 = 1;
const OP_MOVE_LINEAR: u8 = 2;
const OP_MOVE_JOINTS: u8 = 3;
const OP_SET_SPEED: u8 = 4;
const OP_SET_TCP: u8 = 5;
const OP_SET_WORK_OBJECT: u8 = 6;
const OP_STOP: u8 = 7;
const OP_BEGIN_TAP: u8 = 8;
const OP_RECORD_TAP: u8 = 9;

/// One command: the operation and its arguments (a pose in m and a quaternion, joints and
/// speeds in rad, m/s, rad/s); unused arguments are zero.
#[derive(Debug, Clone, Default, PartialEq)]
struct Request {
    op: u8,
    pose: msg::Pose,
    joints: [f64; 6],
    linear_m_s: f64,
    angular_rad_s: f64,
    n_samples: u32,
}

impl Request {
    fn op(op: u8) -> Self {
        Self {
            op,
            ..Default::default()
        }
    }
    fn with_pose(op: u8, pose: &Pose) -> Self {
        Self {
            op,
            pose: convert::pose(pose),
            ..Default::default()
        }
    }
    fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.u8(self.op);
        self.pose.write(&mut w);
        for j in self.joints {
            w.f64(j);
        }
        w.f64(self.linear_m_s);
        w.f64(self.angular_rad_s);
        w.u32(self.n_samples);
        w.finish()
    }
    fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        let op = r.u8("op")?;
        let pose = msg::Pose::read(&mut r)?;
        let mut joints = [0.0; 6];
        for j in &mut joints {
            *j = r.f64("joints")?;
        }
        let request = Self {
            op,
            pose,
            joints,
            linear_m_s: r.f64("linear_m_s")?,
            angular_rad_s: r.f64("angular_rad_s")?,
            n_samples: r.u32("n_samples")?,
        };
        r.finish()?;
        Ok(request)
    }
    fn device_pose(&self) -> Result<Pose, DeviceError> {
        convert::device_pose(&self.pose).ok_or_else(|| DeviceError::InvalidArgument {
            command: "zenoh request".into(),
            reason: "the pose's orientation is not a unit quaternion".into(),
        })
    }
}

/// A reply: `ok`, or the device error's kind and message; the device's name, its pose (robot),
/// its dimensions and a tap (sensor).
#[derive(Debug, Clone, Default, PartialEq)]
struct Reply {
    error_kind: u8,
    error_command: String,
    error: String,
    name: String,
    pose: msg::Pose,
    n_dims: u32,
    tap: Option<msg::Tap>,
}

impl Reply {
    fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.u8(self.error_kind);
        w.string(&self.error_command);
        w.string(&self.error);
        w.string(&self.name);
        self.pose.write(&mut w);
        w.u32(self.n_dims);
        w.bool(self.tap.is_some());
        if let Some(tap) = &self.tap {
            tap.write(&mut w);
        }
        w.finish()
    }
    fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        let mut reply = Self {
            error_kind: r.u8("error_kind")?,
            error_command: r.string("error_command")?,
            error: r.string("error")?,
            name: r.string("name")?,
            pose: msg::Pose::read(&mut r)?,
            n_dims: r.u32("n_dims")?,
            tap: None,
        };
        if r.bool("has_tap")? {
            reply.tap = Some(msg::Tap::read(&mut r)?);
        }
        r.finish()?;
        Ok(reply)
    }
    fn failed(e: &DeviceError) -> Self {
        let (kind, command) = match e {
            DeviceError::CommandFailed { command, .. } => (1, command.clone()),
            DeviceError::Timeout { command, .. } => (2, command.clone()),
            DeviceError::Disconnected { .. } => (3, String::new()),
            DeviceError::Refused { command, .. } => (4, command.clone()),
            DeviceError::InvalidArgument { command, .. } => (5, command.clone()),
            DeviceError::Malformed { .. } => (6, String::new()),
            _ => (7, String::new()),
        };
        let reason = match e {
            DeviceError::CommandFailed { reason, .. }
            | DeviceError::Disconnected { reason, .. }
            | DeviceError::Refused { reason, .. }
            | DeviceError::InvalidArgument { reason, .. }
            | DeviceError::Malformed { reason, .. } => reason.clone(),
            other => other.to_string(),
        };
        Self {
            error_kind: kind,
            error_command: command,
            error: reason,
            ..Default::default()
        }
    }
    /// The device error the node reported, as the node's own driver would have returned it.
    fn into_result(self, device: &str) -> Result<Self, DeviceError> {
        let device = device.to_string();
        let (command, reason) = (self.error_command.clone(), self.error.clone());
        Err(match self.error_kind {
            0 => return Ok(self),
            1 => DeviceError::CommandFailed {
                device,
                command,
                reason,
            },
            2 => DeviceError::Timeout {
                device,
                command,
                timeout: Duration::ZERO,
            },
            3 => DeviceError::Disconnected { device, reason },
            4 => DeviceError::Refused { command, reason },
            5 => DeviceError::InvalidArgument { command, reason },
            6 => DeviceError::Malformed { device, reason },
            _ => DeviceError::Other(format!("{device}: {reason}")),
        })
    }
}

// ---- the loop's side: devices that query a node ----

/// The querier of one node's command key: declared once, so each command skips resolving the
/// key; `express` (not batched: a command is one small message waiting for its answer) and no
/// consolidation (the one reply is handed over when it arrives, not when the query closes).
fn querier(
    session: &zenoh::Session,
    key: &str,
    device: &str,
    timeout: Duration,
) -> Result<zenoh::query::Querier<'static>, DeviceError> {
    session
        .declare_querier(key.to_string())
        .consolidation(zenoh::query::ConsolidationMode::None)
        .express(true)
        .timeout(timeout)
        .wait()
        .map_err(|e| DeviceError::Disconnected {
            device: device.to_string(),
            reason: format!("declaring the querier of {key}: {e}"),
        })
}

/// Queries the node once with `payload`; the node's reply, or `Disconnected` when no node
/// answers within `timeout`.
fn query(
    querier: &zenoh::query::Querier<'static>,
    device: &str,
    command: &str,
    payload: Vec<u8>,
    timeout: Duration,
) -> Result<Reply, DeviceError> {
    let key = querier.key_expr();
    let lost = |reason: String| DeviceError::Disconnected {
        device: device.to_string(),
        reason,
    };
    let replies = querier
        .get()
        .payload(payload)
        .wait()
        .map_err(|e| lost(format!("`{command}`: {e}")))?;
    let reply = replies.recv().map_err(|_| {
        lost(format!(
            "no node answered `{command}` on {key} within {timeout:?}"
        ))
    })?;
    let sample = reply
        .result()
        .map_err(|e| lost(format!("`{command}`: the node replied an error: {e:?}")))?;
    let bytes = sample.payload().to_bytes();
    let reply = Reply::decode(&bytes).map_err(|e| DeviceError::Malformed {
        device: device.to_string(),
        reason: format!("reply to `{command}`: {e}"),
    })?;
    reply.into_result(device)
}

/// How long `connect` keeps asking a node that does not answer yet: a session that has just
/// opened may not have learnt the node's queryable.
pub const CONNECT_WINDOW: Duration = Duration::from_secs(5);

/// The first query to a node (its name): repeated every 50 ms while no node answers, for at
/// most [`CONNECT_WINDOW`] (or `timeout`, if shorter); a node's own error is returned at once.
fn first_query(
    querier: &zenoh::query::Querier<'static>,
    device: &str,
    timeout: Duration,
) -> Result<Reply, DeviceError> {
    let deadline = std::time::Instant::now() + CONNECT_WINDOW.min(timeout);
    loop {
        match query(
            querier,
            device,
            "name",
            Request::op(OP_NAME).encode(),
            timeout,
        ) {
            Err(DeviceError::Disconnected { .. }) if std::time::Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(50))
            }
            other => return other,
        }
    }
}

/// A robot on another process: every command is a query to its node.
///
/// The node answers every command but `stop` with the pose it read once the command was done,
/// and the robot moves only when commanded, so [`Robot::pose`] answers from that pose while it
/// is the latest: a tap then costs its moves and the sensor's two queries, not three more pose
/// round trips. A failed command or `stop` forgets it (the arm may have moved part-way), and
/// the next `pose` asks the node.
pub struct ZenohRobot {
    /// Keeps the session open as long as the querier uses it.
    _session: zenoh::Session,
    querier: zenoh::query::Querier<'static>,
    name: String,
    timeout: Duration,
    /// The pose the node reported with the last command's reply, if it is still the robot's.
    last_pose: Option<Pose>,
    queries: u64,
}

impl ZenohRobot {
    /// Connects to the robot node `name` and asks its name (so a missing node fails here).
    pub fn connect(
        session: zenoh::Session,
        name: &str,
        timeout: Duration,
    ) -> Result<Self, DeviceError> {
        let device = format!("zenoh/{name}");
        let querier = querier(&session, &keys::robot_command(name), &device, timeout)?;
        let reply = first_query(&querier, &device, timeout)?;
        Ok(Self {
            _session: session,
            querier,
            name: format!("zenoh/{name} ({})", reply.name),
            timeout,
            last_pose: None,
            queries: 1,
        })
    }

    /// Queries sent to the node so far (the connection's first included).
    pub fn queries(&self) -> u64 {
        self.queries
    }

    fn call(&mut self, command: &str, request: Request) -> Result<Reply, DeviceError> {
        self.queries += 1;
        self.last_pose = None;
        let reply = query(
            &self.querier,
            &self.name,
            command,
            request.encode(),
            self.timeout,
        )?;
        if request.op != OP_NAME && request.op != OP_STOP {
            self.last_pose = convert::device_pose(&reply.pose);
        }
        Ok(reply)
    }
}

impl Robot for ZenohRobot {
    fn name(&self) -> &str {
        &self.name
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        if let Some(pose) = self.last_pose {
            return Ok(pose);
        }
        self.call("pose", Request::op(OP_POSE))?;
        self.last_pose.ok_or_else(|| DeviceError::Malformed {
            device: self.name.clone(),
            reason: "the reported orientation is not a unit quaternion".into(),
        })
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.call("move_linear", Request::with_pose(OP_MOVE_LINEAR, target))
            .map(drop)
    }
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        let mut request = Request::op(OP_MOVE_JOINTS);
        request.joints = joints_deg.map(convert::rad);
        self.call("move_joints", request).map(drop)
    }
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        let mut request = Request::op(OP_SET_SPEED);
        request.linear_m_s = convert::m(speed.linear_mm_s);
        request.angular_rad_s = convert::rad(speed.angular_deg_s);
        self.call("set_speed", request).map(drop)
    }
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        self.call("set_tcp", Request::with_pose(OP_SET_TCP, tool))
            .map(drop)
    }
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        self.call(
            "set_work_object",
            Request::with_pose(OP_SET_WORK_OBJECT, work_object),
        )
        .map(drop)
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        self.call("stop", Request::op(OP_STOP)).map(drop)
    }
}

/// A tactile sensor on another process: `begin_tap` and `record_tap` are queries to its node,
/// carrying the pose the robot reported (REP-103 units).
pub struct ZenohSensor {
    /// Keeps the session open as long as the querier uses it.
    _session: zenoh::Session,
    querier: zenoh::query::Querier<'static>,
    name: String,
    n_dims: usize,
    timeout: Duration,
    queries: u64,
}

impl ZenohSensor {
    /// Connects to the sensor node `name` and asks its name and tap width.
    pub fn connect(
        session: zenoh::Session,
        name: &str,
        timeout: Duration,
    ) -> Result<Self, DeviceError> {
        let device = format!("zenoh/{name}");
        let querier = querier(&session, &keys::sensor_command(name), &device, timeout)?;
        let reply = first_query(&querier, &device, timeout)?;
        Ok(Self {
            _session: session,
            querier,
            name: format!("zenoh/{name} ({})", reply.name),
            n_dims: reply.n_dims as usize,
            timeout,
            queries: 1,
        })
    }

    /// Queries sent to the node so far (the connection's first included).
    pub fn queries(&self) -> u64 {
        self.queries
    }

    fn call(&mut self, command: &str, op: u8, context: &TapContext) -> Result<Reply, DeviceError> {
        let mut request = Request::with_pose(op, &context.pose);
        request.n_samples = context.n_samples as u32;
        self.queries += 1;
        query(
            &self.querier,
            &self.name,
            command,
            request.encode(),
            self.timeout,
        )
    }
}

impl TactileSensor for ZenohSensor {
    fn name(&self) -> &str {
        &self.name
    }
    fn n_dims(&self) -> usize {
        self.n_dims
    }
    fn begin_tap(&mut self, context: &TapContext) -> Result<(), DeviceError> {
        self.call("begin_tap", OP_BEGIN_TAP, context).map(drop)
    }
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        let reply = self.call("record_tap", OP_RECORD_TAP, context)?;
        let malformed = |reason: String| DeviceError::Malformed {
            device: self.name.clone(),
            reason,
        };
        let tap = reply
            .tap
            .ok_or_else(|| malformed("the reply to `record_tap` has no tap".into()))?;
        let values =
            std::sync::Arc::try_unwrap(tap.values).unwrap_or_else(|shared| (*shared).clone());
        Tap::new(tap.n_samples as usize, tap.n_dims as usize, values)
            .map_err(|e| malformed(format!("the tap: {e}")))
    }
}

// ---- the node's side ----

/// What a node does with one request.
trait Serve {
    fn answer(&mut self, request: &Request) -> Result<Reply, DeviceError>;
}

struct RobotNode<'a> {
    robot: &'a mut dyn Robot,
    publisher: zenoh::pubsub::Publisher<'static>,
    /// The publisher's GID in rmw_zenoh's attachments (the session's id).
    gid: [u8; GID_BYTES],
    /// Pose publications so far.
    published: i64,
}

/// Bytes of a ROS 2 GID (`RMW_GID_STORAGE_SIZE`).
const GID_BYTES: usize = 16;

/// rmw_zenoh's attachment of a publication, as zenoh's serializer (`zenoh::ext`) writes the
/// tuple `(int64 sequence_number, int64 source_timestamp, std::array<uint8_t, 16> gid)`:
/// two little-endian i64, then the array as a sequence — its length as a LEB128 varint (16,
/// one byte), then its bytes.
pub fn rmw_attachment(
    sequence_number: i64,
    source_timestamp_ns: i64,
    gid: &[u8; GID_BYTES],
) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + 8 + 1 + GID_BYTES);
    out.extend_from_slice(&sequence_number.to_le_bytes());
    out.extend_from_slice(&source_timestamp_ns.to_le_bytes());
    out.push(GID_BYTES as u8);
    out.extend_from_slice(gid);
    out
}

impl Serve for RobotNode<'_> {
    fn answer(&mut self, request: &Request) -> Result<Reply, DeviceError> {
        let r = &mut *self.robot;
        match request.op {
            OP_NAME => {}
            OP_POSE => {}
            OP_MOVE_LINEAR => r.move_linear(&request.device_pose()?)?,
            OP_MOVE_JOINTS => r.move_joints(&request.joints.map(convert::deg))?,
            OP_SET_SPEED => r.set_speed(Speed {
                linear_mm_s: convert::mm(request.linear_m_s),
                angular_deg_s: convert::deg(request.angular_rad_s),
            })?,
            OP_SET_TCP => r.set_tcp(&request.device_pose()?)?,
            OP_SET_WORK_OBJECT => r.set_work_object(&request.device_pose()?)?,
            OP_STOP => r.stop()?,
            other => {
                return Err(DeviceError::InvalidArgument {
                    command: "zenoh request".into(),
                    reason: format!("unknown robot operation {other}"),
                })
            }
        }
        let mut reply = Reply {
            name: r.name().to_string(),
            ..Default::default()
        };
        if request.op != OP_NAME && request.op != OP_STOP {
            let pose = convert::pose(&r.pose()?);
            let t = now_ns();
            let stamped = msg::PoseStamped {
                header: convert::header(t, WORK_OBJECT_FRAME),
                pose,
            };
            self.published += 1;
            let attachment = rmw_attachment(self.published, t as i64, &self.gid);
            // A publication nobody receives is not a failure of the command.
            let _ = self
                .publisher
                .put(stamped.to_cdr())
                .attachment(attachment)
                .wait();
            reply.pose = pose;
        }
        Ok(reply)
    }
}

struct SensorNode<'a> {
    sensor: &'a mut dyn TactileSensor,
    taps: u32,
}

impl Serve for SensorNode<'_> {
    fn answer(&mut self, request: &Request) -> Result<Reply, DeviceError> {
        let s = &mut *self.sensor;
        let mut reply = Reply {
            name: s.name().to_string(),
            n_dims: s.n_dims() as u32,
            ..Default::default()
        };
        let context = || -> Result<TapContext, DeviceError> {
            Ok(TapContext {
                pose: request.device_pose()?,
                n_samples: request.n_samples as usize,
            })
        };
        match request.op {
            OP_NAME => {}
            OP_BEGIN_TAP => s.begin_tap(&context()?)?,
            OP_RECORD_TAP => {
                let tap = s.record_tap(&context()?)?;
                reply.tap = Some(msg::Tap {
                    header: convert::header(now_ns(), WORK_OBJECT_FRAME),
                    index: self.taps,
                    sensor: reply.name.clone(),
                    pose: request.pose,
                    n_samples: tap.n_samples() as u32,
                    n_dims: tap.n_dims() as u32,
                    values: tap.shared_values(),
                });
                self.taps += 1;
            }
            other => {
                return Err(DeviceError::InvalidArgument {
                    command: "zenoh request".into(),
                    reason: format!("unknown sensor operation {other}"),
                })
            }
        }
        Ok(reply)
    }
}

/// Answers queries on `key` one at a time, in arrival order, until `stop` says so (checked
/// every 100 ms) — the device is driven from this one thread.
fn serve_loop(
    session: &zenoh::Session,
    key: &str,
    node: &mut dyn Serve,
    stop: &dyn Fn() -> bool,
) -> Result<(), LinkError> {
    let queryable = session.declare_queryable(key).wait().map_err(link_err)?;
    while !stop() {
        let query = match queryable.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(query)) => query,
            Ok(None) => continue,
            Err(e) => return Err(link_err(e)),
        };
        let reply = match query.payload().map(|p| p.to_bytes()) {
            Some(bytes) => match Request::decode(&bytes) {
                Ok(request) => node.answer(&request).unwrap_or_else(|e| Reply::failed(&e)),
                Err(e) => Reply::failed(&DeviceError::Malformed {
                    device: "request".into(),
                    reason: e.to_string(),
                }),
            },
            None => Reply::failed(&DeviceError::Malformed {
                device: "request".into(),
                reason: "no payload".into(),
            }),
        };
        query
            .reply(query.key_expr().clone(), reply.encode())
            .wait()
            .map_err(link_err)?;
    }
    Ok(())
}

/// Serves `robot` as the node `name` until `stop`: commands on [`keys::robot_command`], the
/// pose after each on [`keys::pose`].
pub fn serve_robot(
    session: &zenoh::Session,
    name: &str,
    robot: &mut dyn Robot,
    stop: &dyn Fn() -> bool,
) -> Result<(), LinkError> {
    let publisher = session
        .declare_publisher(keys::pose(name))
        .wait()
        .map_err(link_err)?;
    // Kept while the node serves: rmw_zenoh's graph sees the node and its pose publisher.
    let mut tokens = Vec::new();
    for key in keys::robot_liveliness(&session.zid().to_string(), name) {
        tokens.push(
            session
                .liveliness()
                .declare_token(key)
                .wait()
                .map_err(link_err)?,
        );
    }
    let mut node = RobotNode {
        robot,
        publisher,
        gid: session.zid().to_le_bytes(),
        published: 0,
    };
    let served = serve_loop(session, &keys::robot_command(name), &mut node, stop);
    drop(tokens);
    served
}

/// Serves `sensor` as the node `name` until `stop`, taps on [`keys::sensor_command`].
pub fn serve_sensor(
    session: &zenoh::Session,
    name: &str,
    sensor: &mut dyn TactileSensor,
    stop: &dyn Fn() -> bool,
) -> Result<(), LinkError> {
    let mut node = SensorNode { sensor, taps: 0 };
    serve_loop(session, &keys::sensor_command(name), &mut node, stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_and_replies_round_trip_in_cdr() {
        let mut request = Request::with_pose(OP_MOVE_LINEAR, &Pose::from_xyz_mm(10.0, -2.0, 5.0));
        request.n_samples = 30;
        assert_eq!(Request::decode(&request.encode()).unwrap(), request);
        let reply = Reply {
            name: "sim".into(),
            n_dims: 2,
            tap: Some(msg::Tap {
                n_samples: 1,
                n_dims: 2,
                values: std::sync::Arc::new(vec![0.5, -1.0]),
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(Reply::decode(&reply.encode()).unwrap(), reply);
        assert!(Request::decode(&reply.encode()).is_err());
    }

    #[test]
    fn a_node_s_device_error_comes_back_as_the_same_kind() {
        let refused = DeviceError::Refused {
            command: "move_linear".into(),
            reason: "z below the floor".into(),
        };
        let back = Reply::failed(&refused)
            .into_result("zenoh/arm")
            .unwrap_err();
        assert_eq!(back.to_string(), refused.to_string());
    }

    /// A sensor whose tap is the pose it was recorded at (mm), so the test sees which pose the
    /// loop sent.
    struct PoseSensor;

    impl TactileSensor for PoseSensor {
        fn name(&self) -> &str {
            "pose sensor"
        }
        fn n_dims(&self) -> usize {
            3
        }
        fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
            let p = context.pose.position_mm;
            let values = [p.x, p.y, p.z].map(|v| v as f32).repeat(context.n_samples);
            Tap::new(context.n_samples, 3, values).map_err(|e| DeviceError::Other(e.to_string()))
        }
    }

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    }

    #[test]
    fn a_tap_costs_five_queries_and_is_recorded_at_the_pose_the_press_reported() {
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::sync::Arc;
        let stop = Arc::new(AtomicBool::new(false));
        let (robot_port, sensor_port) = (free_port(), free_port());
        let node = |port: u16, robot: bool| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let session = LinkConfig {
                    listen: vec![format!("tcp/127.0.0.1:{port}")],
                    ..Default::default()
                }
                .open()
                .unwrap();
                let done = || stop.load(Ordering::Relaxed);
                if robot {
                    let mut arm = activetouch_devices::RecordingRobot::default();
                    serve_robot(&session, "arm", &mut arm, &done).unwrap();
                } else {
                    serve_sensor(&session, "probe", &mut PoseSensor, &done).unwrap();
                }
            })
        };
        let nodes = [node(robot_port, true), node(sensor_port, false)];
        let session = LinkConfig {
            connect: vec![
                format!("tcp/127.0.0.1:{robot_port}"),
                format!("tcp/127.0.0.1:{sensor_port}"),
            ],
            ..Default::default()
        }
        .open()
        .unwrap();
        let timeout = Duration::from_secs(5);
        let robot = ZenohRobot::connect(session.clone(), "arm", timeout).unwrap();
        let sensor = ZenohSensor::connect(session, "probe", timeout).unwrap();
        let motion = activetouch_devices::TapMotion {
            approach_height_mm: 5.0,
            press_depth_mm: 2.0,
            n_samples: 3,
        };
        let mut tapper = activetouch_devices::Tapper::new(robot, sensor, motion).unwrap();
        let queries = |t: &activetouch_devices::Tapper<ZenohRobot, ZenohSensor>| {
            t.robot.queries() + t.sensor.queries()
        };
        // The first tap asks where the arm is and lifts it; later ones do not.
        tapper.tap_at(10.0, -4.0).unwrap();
        let before = queries(&tapper);
        let tap = tapper.tap_at(12.0, -4.0).unwrap();
        // Travel, begin, press, record, lift.
        assert_eq!(queries(&tapper) - before, 5);
        assert_eq!(&tap.values()[..3], &[12.0, -4.0, -2.0]);
        // The pose that came with the lift is the arm's.
        let pose = tapper.robot.pose().unwrap().position_mm;
        assert_eq!((pose.x, pose.y, pose.z), (12.0, -4.0, 5.0));
        assert_eq!(queries(&tapper) - before, 5);
        // After a stop, or a command the node refused, the pose is asked for again.
        tapper.robot.stop().unwrap();
        tapper.robot.pose().unwrap();
        assert_eq!(queries(&tapper) - before, 7);
        let mut bad = Request::with_pose(OP_MOVE_LINEAR, &Pose::from_xyz_mm(0.0, 0.0, 5.0));
        bad.pose.orientation.w = 0.0;
        assert!(tapper.robot.call("move_linear", bad).is_err());
        let again = tapper.robot.pose().unwrap().position_mm;
        assert_eq!((again.x, again.y, again.z), (12.0, -4.0, 5.0));
        assert_eq!(queries(&tapper) - before, 9);
        stop.store(true, Ordering::Relaxed);
        for n in nodes {
            n.join().unwrap();
        }
    }

    #[test]
    fn key_expressions_follow_rmw_zenoh() {
        assert_eq!(
            keys::pose("arm"),
            "0/activetouch/arm/pose/geometry_msgs::msg::dds_::PoseStamped_/\
             RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
        assert_eq!(
            keys::robot_command("arm"),
            "0/activetouch/arm/command/activetouch_msgs::srv::dds_::RobotCommand_/\
             TypeHashNotSupported"
        );
    }

    #[test]
    fn liveliness_tokens_are_laid_out_as_rmw_zenoh_parses_them() {
        let [node, publisher] = keys::robot_liveliness("a1b2", "arm");
        assert_eq!(node, "@ros2_lv/0/a1b2/0/0/NN/%/%/activetouch_arm");
        let parts: Vec<&str> = publisher.split('/').collect();
        assert_eq!(parts.len(), 13, "{publisher}");
        assert_eq!(
            parts[..10],
            [
                "@ros2_lv",
                "0",
                "a1b2",
                "0",
                "1",
                "MP",
                "%",
                "%",
                "activetouch_arm",
                "%activetouch%arm%pose"
            ]
        );
        assert_eq!(parts[10], "geometry_msgs::msg::dds_::PoseStamped_");
        assert!(keys::pose("arm").ends_with(parts[11]));
        // six QoS fields split by ':', history, deadline and lifespan with two parts, liveliness with three
        let qos: Vec<Vec<&str>> = parts[12]
            .split(':')
            .map(|f| f.split(',').collect())
            .collect();
        assert_eq!(
            qos.iter().map(Vec::len).collect::<Vec<_>>(),
            [1, 1, 2, 2, 2, 3]
        );
    }

    #[test]
    fn attachments_are_laid_out_as_rmw_zenoh_reads_them() {
        let gid: [u8; 16] = std::array::from_fn(|i| i as u8 + 1);
        let a = rmw_attachment(7, 1_700_000_000_000_000_001, &gid);
        assert_eq!(a.len(), 33);
        assert_eq!(a[..8], 7i64.to_le_bytes());
        assert_eq!(a[8..16], 1_700_000_000_000_000_001i64.to_le_bytes());
        assert_eq!(a[16], 16);
        assert_eq!(a[17..], gid);
    }
}
