//! A blocking TCP client for the RAPID socket server, and [`RapidRobot`], the [`Robot`] built on
//! it.

use super::protocol::{
    decode_ack, decode_reply, RapidCommand, RapidReply, RapidRequest, ReplyDecodeError, ReplyLen,
    WirePose,
};
use activetouch_devices::{DeviceError, Pose, Robot, Speed};
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// Timeouts and start-up settings of a [`RapidClient`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RapidClientConfig {
    /// Time allowed for the TCP connection to be established.
    pub connect_timeout_ms: u64,
    /// Time allowed for the reply to a command that does not move the robot.
    pub reply_timeout_ms: u64,
    /// Time allowed for the reply to a motion command (with fine points the server acks only
    /// once the move has finished, so this bounds the duration of one move).
    pub motion_timeout_ms: u64,
    /// After a get info reply's ack, how long to wait for more text before taking it as complete
    /// (the text has no terminator: it is "the rest of the server's send").
    pub info_idle_ms: u64,
    /// On connect, apply the lab's usual start-up settings: identity TCP and work object,
    /// 20 mm/s and 20 deg/s, fine points.
    pub lab_defaults: bool,
}

impl Default for RapidClientConfig {
    fn default() -> Self {
        Self {
            connect_timeout_ms: 3_000,
            reply_timeout_ms: 2_000,
            motion_timeout_ms: 120_000,
            info_idle_ms: 50,
            lab_defaults: true,
        }
    }
}

/// The settings the client has sent, re-applied by [`RapidClient::reconnect`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct SentSettings {
    tool: Option<WirePose>,
    work_object: Option<WirePose>,
    speed: Option<(f32, f32)>,
    zone: Option<Zone>,
}

/// A RAPID zone setting (`set_zone`): fine points, or a blending zone.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Zone {
    pub fine: bool,
    pub pzone_tcp_mm: f32,
    pub pzone_ori_mm: f32,
    pub zone_ori_deg: f32,
}

impl Zone {
    /// Fine points: each move's ack arrives after the move has finished.
    pub const FINE: Zone = Zone {
        fine: true,
        pzone_tcp_mm: 0.0,
        pzone_ori_mm: 0.0,
        zone_ori_deg: 0.0,
    };

    /// A standard RAPID zone preset `z0`, `z1`, `z5`, `z10`, `z15`, `z20`, `z30`, `z50`, `z100`,
    /// `z200` (values from the protocol description), or `fine`.
    pub fn preset(name: &str) -> Option<Zone> {
        let (tcp, ori, ori_deg) = match name {
            "fine" => return Some(Zone::FINE),
            "z0" => (0.3, 0.3, 0.03),
            "z1" => (1.0, 1.0, 0.1),
            "z5" => (5.0, 8.0, 0.8),
            "z10" => (10.0, 15.0, 1.5),
            "z15" => (15.0, 23.0, 2.3),
            "z20" => (20.0, 30.0, 3.0),
            "z30" => (30.0, 45.0, 4.5),
            "z50" => (50.0, 75.0, 7.5),
            "z100" => (100.0, 150.0, 15.0),
            "z200" => (200.0, 300.0, 30.0),
            _ => return None,
        };
        Some(Zone {
            fine: false,
            pzone_tcp_mm: tcp,
            pzone_ori_mm: ori,
            zone_ori_deg: ori_deg,
        })
    }
}

/// A connection to the RAPID socket server.
///
/// Each call writes one whole request and reads exactly the reply it expects, within a timeout.
/// An ack 0 is returned as [`DeviceError::CommandFailed`] naming the command. Any transport
/// failure (timeout, reset, truncated or malformed reply) closes the connection, because the
/// byte stream can no longer be trusted to be in step; every later call then fails with
/// [`DeviceError::Disconnected`] until [`RapidClient::reconnect`] is called.
pub struct RapidClient {
    addr: SocketAddr,
    name: String,
    config: RapidClientConfig,
    stream: Option<TcpStream>,
    settings: SentSettings,
}

impl std::fmt::Debug for RapidClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapidClient")
            .field("addr", &self.addr)
            .field("connected", &self.stream.is_some())
            .finish()
    }
}

fn resolve(addr: impl ToSocketAddrs + std::fmt::Debug) -> Result<SocketAddr, DeviceError> {
    let shown = format!("{addr:?}");
    addr.to_socket_addrs()
        .map_err(|e| DeviceError::InvalidArgument {
            command: "connect".into(),
            reason: format!("cannot resolve RAPID server address {shown}: {e}"),
        })?
        .next()
        .ok_or_else(|| DeviceError::InvalidArgument {
            command: "connect".into(),
            reason: format!("RAPID server address {shown} resolves to nothing"),
        })
}

impl RapidClient {
    /// Connects to the server (default port 5000) and, if configured, applies the lab defaults.
    pub fn connect(
        addr: impl ToSocketAddrs + std::fmt::Debug,
        config: RapidClientConfig,
    ) -> Result<Self, DeviceError> {
        let addr = resolve(addr)?;
        let mut client = Self {
            addr,
            name: format!("rapid://{addr}"),
            config,
            stream: None,
            settings: SentSettings {
                tool: None,
                work_object: None,
                speed: None,
                zone: None,
            },
        };
        client.open()?;
        if client.config.lab_defaults {
            let identity = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
            client.set_tool(identity)?;
            client.set_work_object(identity)?;
            client.set_speed(20.0, 20.0)?;
            client.set_zone(Zone::FINE)?;
        }
        Ok(client)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn server_addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn is_connected(&self) -> bool {
        self.stream.is_some()
    }

    fn open(&mut self) -> Result<(), DeviceError> {
        let timeout = Duration::from_millis(self.config.connect_timeout_ms.max(1));
        let stream = TcpStream::connect_timeout(&self.addr, timeout).map_err(|e| {
            if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) {
                DeviceError::Timeout {
                    device: self.name.clone(),
                    command: "connect".into(),
                    timeout,
                }
            } else {
                DeviceError::Io {
                    device: self.name.clone(),
                    source: e,
                }
            }
        })?;
        // One small request per write: do not let Nagle hold it back.
        stream.set_nodelay(true).map_err(|e| self.io(e))?;
        self.stream = Some(stream);
        Ok(())
    }

    fn io(&self, source: std::io::Error) -> DeviceError {
        DeviceError::Io {
            device: self.name.clone(),
            source,
        }
    }

    /// Drops the current connection (if any), connects again and re-applies the tool, work
    /// object, speed and zone this client last set.
    pub fn reconnect(&mut self) -> Result<(), DeviceError> {
        self.stream = None;
        self.open()?;
        let s = self.settings;
        if let Some(tool) = s.tool {
            self.set_tool(tool)?;
        }
        if let Some(wobj) = s.work_object {
            self.set_work_object(wobj)?;
        }
        if let Some((lin, ang)) = s.speed {
            self.set_speed(lin, ang)?;
        }
        if let Some(zone) = s.zone {
            self.set_zone(zone)?;
        }
        Ok(())
    }

    /// Sends close (code 99) and drops the connection. The server listens again.
    pub fn close(&mut self) -> Result<(), DeviceError> {
        if self.stream.is_some() {
            let result = self.write_request(RapidCommand::Close, &RapidRequest::Close.encode());
            self.stream = None;
            result?;
        }
        Ok(())
    }

    fn broken(&mut self, command: RapidCommand, reason: String) -> DeviceError {
        self.stream = None;
        DeviceError::Disconnected {
            device: self.name.clone(),
            reason: format!(
                "during `{}`: {reason}; reconnect the robot before the next command",
                command.name()
            ),
        }
    }

    fn write_request(&mut self, command: RapidCommand, bytes: &[u8]) -> Result<(), DeviceError> {
        let timeout = Duration::from_millis(self.config.reply_timeout_ms.max(1));
        let Some(stream) = self.stream.as_mut() else {
            return Err(DeviceError::Disconnected {
                device: self.name.clone(),
                reason: format!(
                    "not connected (`{}` not sent); reconnect the robot before the next command",
                    command.name()
                ),
            });
        };
        let result = stream
            .set_write_timeout(Some(timeout))
            .and_then(|_| stream.write_all(bytes))
            .and_then(|_| stream.flush());
        result.map_err(|e| self.broken(command, format!("write failed: {e}")))
    }

    /// Reads exactly `buf.len()` bytes before `deadline`.
    fn read_exact_until(
        &mut self,
        command: RapidCommand,
        buf: &mut [u8],
        deadline: Instant,
        timeout: Duration,
    ) -> Result<(), DeviceError> {
        let mut filled = 0;
        while filled < buf.len() {
            let now = Instant::now();
            if now >= deadline {
                self.stream = None;
                return Err(DeviceError::Timeout {
                    device: self.name.clone(),
                    command: command.name().into(),
                    timeout,
                });
            }
            let Some(stream) = self.stream.as_mut() else {
                return Err(self.broken(command, "not connected".into()));
            };
            let remaining = (deadline - now).max(Duration::from_millis(1));
            if let Err(e) = stream.set_read_timeout(Some(remaining)) {
                return Err(self.broken(command, format!("socket error: {e}")));
            }
            match stream.read(&mut buf[filled..]) {
                Ok(0) => {
                    return Err(self.broken(
                        command,
                        format!(
                            "server closed the connection after {filled} of {} reply bytes",
                            buf.len()
                        ),
                    ))
                }
                Ok(n) => filled += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(self.broken(command, format!("read failed: {e}"))),
            }
        }
        Ok(())
    }

    fn ack_error(&mut self, command: RapidCommand, error: ReplyDecodeError) -> DeviceError {
        match error {
            ReplyDecodeError::AckZero { .. } => DeviceError::CommandFailed {
                device: self.name.clone(),
                command: command.name().into(),
                reason: "the RAPID server answered ack 0 (ERROR)".into(),
            },
            other => {
                self.stream = None;
                DeviceError::Malformed {
                    device: self.name.clone(),
                    reason: format!(
                        "{other}; connection closed, reconnect the robot before the next command"
                    ),
                }
            }
        }
    }

    /// Sends one request and returns the decoded reply.
    pub fn request(&mut self, request: &RapidRequest) -> Result<RapidReply, DeviceError> {
        let Some(command) = request.command() else {
            return Err(DeviceError::InvalidArgument {
                command: "request".into(),
                reason: "unknown RAPID command code".into(),
            });
        };
        if command == RapidCommand::Close {
            self.close()?;
            return Ok(RapidReply::Ack);
        }
        self.write_request(command, &request.encode())?;
        let timeout = Duration::from_millis(if command.is_motion() {
            self.config.motion_timeout_ms.max(1)
        } else {
            self.config.reply_timeout_ms.max(1)
        });
        let deadline = Instant::now() + timeout;
        let mut ack = [0u8; 2];
        self.read_exact_until(command, &mut ack, deadline, timeout)?;
        if let Err(e) = decode_ack(command, &ack) {
            return Err(self.ack_error(command, e));
        }
        let mut reply = ack.to_vec();
        match command.reply_len() {
            ReplyLen::Exact(n) => {
                reply.resize(n, 0);
                self.read_exact_until(command, &mut reply[2..], deadline, timeout)?;
            }
            ReplyLen::AckThenText => self.read_text(command, &mut reply)?,
            ReplyLen::None => {}
        }
        decode_reply(command, &reply).map_err(|e| self.ack_error(command, e))
    }

    /// Reads get-info text: the first chunk with the reply timeout, then whatever follows
    /// within `info_idle_ms` of silence.
    fn read_text(&mut self, command: RapidCommand, out: &mut Vec<u8>) -> Result<(), DeviceError> {
        let idle = Duration::from_millis(self.config.info_idle_ms.max(1));
        let mut chunk = [0u8; 4096];
        loop {
            let Some(stream) = self.stream.as_mut() else {
                return Err(self.broken(command, "not connected".into()));
            };
            if let Err(e) = stream.set_read_timeout(Some(idle)) {
                return Err(self.broken(command, format!("socket error: {e}")));
            }
            match stream.read(&mut chunk) {
                Ok(0) => return Err(self.broken(command, "server closed the connection".into())),
                Ok(n) => {
                    out.extend_from_slice(&chunk[..n]);
                    if out.len() > 64 * 1024 {
                        return Err(self.broken(command, "get info reply is over 64 KiB".into()));
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Ok(())
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(self.broken(command, format!("read failed: {e}"))),
            }
        }
    }

    fn expect_ack(&mut self, request: RapidRequest) -> Result<(), DeviceError> {
        self.request(&request).map(|_| ())
    }

    /// Get info (code 0): "serial, sw version, robot type, lan ip".
    pub fn info(&mut self) -> Result<String, DeviceError> {
        match self.request(&RapidRequest::GetInfo)? {
            RapidReply::Info(text) => Ok(text),
            other => Err(self.unexpected("get_info", other)),
        }
    }

    fn unexpected(&self, command: &str, reply: RapidReply) -> DeviceError {
        DeviceError::Malformed {
            device: self.name.clone(),
            reason: format!("unexpected reply to `{command}`: {reply:?}"),
        }
    }

    /// MoveAbsJ to six joint angles (degrees).
    pub fn move_joints(&mut self, joints_deg: [f32; 6]) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::MoveJoints { joints_deg })
    }

    /// MoveL to `x, y, z, qw, qx, qy, qz` in the current tool and work object.
    pub fn move_linear(&mut self, pose: WirePose) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::MoveLinear { pose })
    }

    /// MoveC through `via` to `end`.
    pub fn move_circular(&mut self, via: WirePose, end: WirePose) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::MoveCircular { via, end })
    }

    pub fn set_tool(&mut self, tool: WirePose) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::SetTool { tool })?;
        self.settings.tool = Some(tool);
        Ok(())
    }

    pub fn set_work_object(&mut self, work_object: WirePose) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::SetWorkObject { work_object })?;
        self.settings.work_object = Some(work_object);
        Ok(())
    }

    pub fn set_speed(&mut self, linear_mm_s: f32, angular_deg_s: f32) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::SetSpeed {
            linear_mm_s,
            angular_deg_s,
        })?;
        self.settings.speed = Some((linear_mm_s, angular_deg_s));
        Ok(())
    }

    pub fn set_zone(&mut self, zone: Zone) -> Result<(), DeviceError> {
        self.expect_ack(RapidRequest::SetZone {
            fine: zone.fine,
            pzone_tcp_mm: zone.pzone_tcp_mm,
            pzone_ori_mm: zone.pzone_ori_mm,
            zone_ori_deg: zone.zone_ori_deg,
        })?;
        self.settings.zone = Some(zone);
        Ok(())
    }

    /// The zone this client last set (`None` before any set zone: the server's start-up z0).
    pub fn zone(&self) -> Option<Zone> {
        self.settings.zone
    }

    pub fn joints(&mut self) -> Result<[f32; 6], DeviceError> {
        match self.request(&RapidRequest::GetJoints)? {
            RapidReply::Joints(j) => Ok(j),
            other => Err(self.unexpected("get_joints", other)),
        }
    }

    pub fn pose(&mut self) -> Result<WirePose, DeviceError> {
        match self.request(&RapidRequest::GetPose)? {
            RapidReply::Pose(p) => Ok(p),
            other => Err(self.unexpected("get_pose", other)),
        }
    }
}

impl Drop for RapidClient {
    fn drop(&mut self) {
        // Let the server listen again at once instead of waiting for a read error.
        let _ = self.close();
    }
}

fn to_wire(command: &str, pose: &Pose) -> Result<WirePose, DeviceError> {
    if !pose.is_finite() {
        return Err(DeviceError::InvalidArgument {
            command: command.into(),
            reason: "pose has a non-finite value".into(),
        });
    }
    let w = pose.to_wire();
    let mut out = [0f32; 7];
    for (o, v) in out.iter_mut().zip(w) {
        if v.abs() > f32::MAX as f64 {
            return Err(DeviceError::InvalidArgument {
                command: command.into(),
                reason: format!("value {v} does not fit a 32-bit float"),
            });
        }
        *o = v as f32;
    }
    Ok(out)
}

fn from_wire(device: &str, wire: WirePose) -> Result<Pose, DeviceError> {
    let mut v = [0f64; 7];
    for (o, w) in v.iter_mut().zip(wire) {
        *o = f64::from(w);
    }
    Pose::from_wire(v).ok_or_else(|| DeviceError::Malformed {
        device: device.into(),
        reason: format!("get_pose returned an invalid pose {wire:?}"),
    })
}

/// A [`Robot`] driven through the RAPID socket server: one request per trait call, blocking
/// until the server acks (with fine points: until the move has finished).
///
/// `stop` cannot interrupt a move: the protocol has no stop command. With fine points (the
/// default after [`RapidClientConfig::lab_defaults`]) every move has finished when its call
/// returns, so `stop` only checks that the link is alive; with a blending zone it returns an
/// error saying so.
pub struct RapidRobot {
    client: RapidClient,
}

impl RapidRobot {
    pub fn connect(
        addr: impl ToSocketAddrs + std::fmt::Debug,
        config: RapidClientConfig,
    ) -> Result<Self, DeviceError> {
        Ok(Self {
            client: RapidClient::connect(addr, config)?,
        })
    }

    pub fn from_client(client: RapidClient) -> Self {
        Self { client }
    }

    /// The underlying client, for the commands the [`Robot`] trait does not cover (get info,
    /// move circular, set zone, get joints) and for [`RapidClient::reconnect`].
    pub fn client(&mut self) -> &mut RapidClient {
        &mut self.client
    }

    pub fn reconnect(&mut self) -> Result<(), DeviceError> {
        self.client.reconnect()
    }

    pub fn joints_deg(&mut self) -> Result<[f64; 6], DeviceError> {
        Ok(self.client.joints()?.map(f64::from))
    }
}

impl Robot for RapidRobot {
    fn name(&self) -> &str {
        self.client.name()
    }

    fn pose(&mut self) -> Result<Pose, DeviceError> {
        let wire = self.client.pose()?;
        from_wire(self.client.name(), wire)
    }

    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        let wire = to_wire("move_linear", target)?;
        self.client.move_linear(wire)
    }

    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        if joints_deg.iter().any(|j| !j.is_finite()) {
            return Err(DeviceError::InvalidArgument {
                command: "move_joints".into(),
                reason: "joint angle is not finite".into(),
            });
        }
        self.client.move_joints(joints_deg.map(|j| j as f32))
    }

    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        let ok = |v: f64| v.is_finite() && v > 0.0 && v < f32::MAX as f64;
        if !ok(speed.linear_mm_s) || !ok(speed.angular_deg_s) {
            return Err(DeviceError::InvalidArgument {
                command: "set_speed".into(),
                reason: format!("speeds must be positive numbers, got {speed:?}"),
            });
        }
        self.client
            .set_speed(speed.linear_mm_s as f32, speed.angular_deg_s as f32)
    }

    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        let wire = to_wire("set_tcp", tool)?;
        self.client.set_tool(wire)
    }

    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        let wire = to_wire("set_work_object", work_object)?;
        self.client.set_work_object(wire)
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        match self.client.zone() {
            Some(zone) if !zone.fine => Err(DeviceError::CommandFailed {
                device: self.client.name().into(),
                command: "stop".into(),
                reason: "the RAPID socket protocol has no stop command and moves are blended \
                         (zone set); use fine points or stop from the teach pendant"
                    .into(),
            }),
            _ => {
                // With fine points every acked move has finished; confirm the link is alive.
                self.client.pose().map(|_| ())
            }
        }
    }
}
