//! The sensor side of EGM position guidance: a UDP answering loop on its own thread
//! ([`EgmClient`]) and the [`Robot`] built on it ([`EgmRobot`]).

use super::realtime::{self, RealtimeStatus};
use super::session::{Readiness, SessionEvent, SessionTracker, SessionVerdict};
use super::stats::LatencyHistogram;
use super::{decode_robot, pose_from_egm, pose_to_egm, proto};
use activetouch_devices::{DeviceError, Pose, Robot, Speed};
use prost::Message;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Settings of an [`EgmClient`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgmConfig {
    /// The controller's cycle (ms); an answer sent later than this after its `EgmRobot` arrived
    /// counts as late.
    pub cycle_ms: f64,
    /// With no accepted `EgmRobot` for this long the link is declared lost (detection happens
    /// within this time plus one receive poll of at most 10 ms).
    pub link_timeout_ms: u64,
    /// Repeated controller seqnos tolerated in a row.
    pub max_repeated_seqno: u32,
    /// Missing controller seqnos tolerated between two messages.
    pub max_skipped_seqno: u32,
    /// Largest tolerated gap of the controller's `tm` between two messages (ms).
    pub max_tm_gap_ms: u32,
    /// Rate limit of the streamed set-point (mm/s).
    pub max_speed_mm_s: f64,
    /// Rate limit of the streamed set-point's orientation (deg/s).
    pub max_angular_speed_deg_s: f64,
    /// `move_linear` is done when the measured pose is this close (mm)...
    pub position_tolerance_mm: f64,
    /// ...and this close in orientation (degrees).
    pub orientation_tolerance_deg: f64,
    /// Extra time a `move_linear` may take beyond distance / speed.
    pub move_slack_ms: u64,
    /// How long `pose` and `reconnect` wait for a live link.
    pub link_wait_ms: u64,
    /// Run the answering thread under `SCHED_FIFO` at this priority (1–99), so that a loaded
    /// sensor computer still answers within the cycle. Needs `CAP_SYS_NICE` or an rtprio
    /// limit; a refusal is logged and reported by [`EgmClient::realtime`], and the client runs
    /// on time-shared. `None` (the default): time-shared.
    pub realtime_priority: Option<u8>,
}

impl Default for EgmConfig {
    fn default() -> Self {
        Self {
            cycle_ms: 4.0,
            link_timeout_ms: 200,
            max_repeated_seqno: 3,
            max_skipped_seqno: 10,
            max_tm_gap_ms: 200,
            max_speed_mm_s: 50.0,
            max_angular_speed_deg_s: 30.0,
            position_tolerance_mm: 0.5,
            orientation_tolerance_deg: 0.5,
            move_slack_ms: 3_000,
            link_wait_ms: 2_000,
            realtime_priority: None,
        }
    }
}

/// Counters of the answering loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct EgmCounters {
    /// Datagrams received.
    pub received: u64,
    /// `EgmSensor` answers sent.
    pub answered: u64,
    /// Answers sent later than one cycle after their `EgmRobot` arrived.
    pub late: u64,
    /// Datagrams that did not decode as an `EgmRobot` (ignored, not answered).
    pub malformed: u64,
    /// Decoded messages refused because seqno or tm went backwards (not answered).
    pub rejected: u64,
    /// Sessions started (controller seqno 0, or the first message seen).
    pub sessions: u64,
    /// Times the link was declared lost.
    pub link_losses: u64,
    /// Repeated / skipped controller seqnos (tolerated).
    pub repeated_seqnos: u64,
    pub skipped_seqnos: u64,
}

/// What an EGM session did, for a run log: the loop's counters, its receive-to-send latency,
/// the link's state and the answering thread's scheduling ([`EgmMonitor::report`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EgmLinkReport {
    pub counters: EgmCounters,
    pub link: LinkState,
    /// Receive-to-send latency of the answers (ms; `None` before the first answer).
    pub answer_latency_p50_ms: Option<f64>,
    pub answer_latency_p99_ms: Option<f64>,
    pub answer_latency_max_ms: Option<f64>,
    pub scheduling: RealtimeStatus,
}

/// One line for people: `1331 answers (0 late), 0 malformed, 0 rejected, 0 link losses;
/// answer p99 0.140 ms; SCHED_FIFO 20`.
impl std::fmt::Display for EgmLinkReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.counters;
        write!(
            f,
            "{} answers ({} late), {} malformed, {} rejected, {} link losses; answer p99 ",
            c.answered, c.late, c.malformed, c.rejected, c.link_losses
        )?;
        match self.answer_latency_p99_ms {
            Some(ms) => write!(f, "{ms:.3} ms")?,
            None => write!(f, "n/a")?,
        }
        write!(f, "; {}", self.scheduling)
    }
}

/// A handle that reads an [`EgmClient`]'s counters and link state from anywhere, also after
/// the client has been moved into a robot stack (decorators, `Box<dyn Robot>`). Cheap to
/// clone; reading it never blocks the answering thread for longer than a copy.
#[derive(Clone)]
pub struct EgmMonitor {
    shared: Arc<Shared>,
    realtime: RealtimeStatus,
}

impl std::fmt::Debug for EgmMonitor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EgmMonitor")
            .field("realtime", &self.realtime)
            .finish_non_exhaustive()
    }
}

impl EgmMonitor {
    pub fn report(&self) -> EgmLinkReport {
        // Copied under the lock, summarised outside it.
        let (latency, counters, link) = {
            let inner = self.shared.lock();
            (inner.latency.clone(), inner.counters, inner.link.clone())
        };
        let ms = |us: Option<u64>| us.map(|u| u as f64 / 1000.0);
        let answered = latency.count() > 0;
        EgmLinkReport {
            counters,
            link,
            answer_latency_p50_ms: ms(latency.quantile_us(0.5)),
            answer_latency_p99_ms: ms(latency.quantile_us(0.99)),
            answer_latency_max_ms: ms(answered.then(|| latency.max_us())),
            scheduling: self.realtime.clone(),
        }
    }
}

/// State of the link to the controller.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub enum LinkState {
    /// No `EgmRobot` accepted yet.
    Waiting,
    /// Messages arrive in sequence.
    Alive,
    /// Lost: no accepted message within the timeout, or continuity broke. Until
    /// [`EgmClient::rearm`] every answer holds the measured pose (nothing moves the robot).
    Lost { reason: String },
}

/// The last accepted `EgmRobot`, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct EgmRobotState {
    /// Measured TCP pose (feedBack.cartesian), if the controller sent one.
    pub feedback: Option<Pose>,
    pub feedback_joints_deg: Vec<f64>,
    /// The controller's planned pose, if sent.
    pub planned: Option<Pose>,
    pub readiness: Readiness,
    pub seqno: u32,
    pub tm_ms: Option<u32>,
    pub received_at: Instant,
}

struct Inner {
    goal: Option<Pose>,
    setpoint: Option<Pose>,
    latest: Option<EgmRobotState>,
    link: LinkState,
    /// Set when the link is lost; cleared only by `rearm`.
    hold: bool,
    /// Why the link was last lost.
    loss_reason: String,
    counters: EgmCounters,
    latency: LatencyHistogram,
    max_speed_mm_s: f64,
    max_angular_speed_deg_s: f64,
    peer: Option<SocketAddr>,
}

struct Shared {
    inner: Mutex<Inner>,
    changed: Condvar,
    shutdown: AtomicBool,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic while holding the lock cannot leave Inner inconsistent in a way that matters
        // more than stopping: keep serving.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The sensor side of EGM: binds a UDP port, answers every `EgmRobot` from its own thread and
/// streams a rate-limited set-point towards the goal the application sets.
///
/// The answering thread never waits for the application: each answer carries the current
/// set-point (the previous target re-sent when the goal has not changed). Commands take effect
/// only while motors are ON, MCI is RUNNING and RAPID is RUNNING/UNDEFINED; otherwise, and
/// after a link loss until [`EgmClient::rearm`], every answer holds the measured pose.
pub struct EgmClient {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    local_addr: SocketAddr,
    config: EgmConfig,
    name: String,
    realtime: RealtimeStatus,
}

impl std::fmt::Debug for EgmClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EgmClient")
            .field("local_addr", &self.local_addr)
            .finish()
    }
}

impl EgmClient {
    /// Binds `addr` (e.g. `0.0.0.0:6510`, or port 0 for tests) and starts the answering thread.
    pub fn bind(
        addr: impl ToSocketAddrs + std::fmt::Debug,
        config: EgmConfig,
    ) -> Result<Self, DeviceError> {
        let shown = format!("{addr:?}");
        if let Some(p) = config.realtime_priority {
            if !realtime::PRIORITIES.contains(&p) {
                return Err(DeviceError::InvalidArgument {
                    command: "egm realtime priority".into(),
                    reason: format!(
                        "{p} is outside the SCHED_FIFO priorities {}..={}",
                        realtime::PRIORITIES.start(),
                        realtime::PRIORITIES.end()
                    ),
                });
            }
        }
        let socket = UdpSocket::bind(addr).map_err(|e| DeviceError::Io {
            device: format!("egm://{shown}"),
            source: e,
        })?;
        let local_addr = socket.local_addr().map_err(|e| DeviceError::Io {
            device: format!("egm://{shown}"),
            source: e,
        })?;
        let name = format!("egm://{local_addr}");
        let poll = Duration::from_millis((config.link_timeout_ms / 4).clamp(1, 10));
        socket
            .set_read_timeout(Some(poll))
            .map_err(|e| DeviceError::Io {
                device: name.clone(),
                source: e,
            })?;
        let shared = Arc::new(Shared {
            inner: Mutex::new(Inner {
                goal: None,
                setpoint: None,
                latest: None,
                link: LinkState::Waiting,
                hold: false,
                loss_reason: String::new(),
                counters: EgmCounters::default(),
                latency: LatencyHistogram::default(),
                max_speed_mm_s: config.max_speed_mm_s,
                max_angular_speed_deg_s: config.max_angular_speed_deg_s,
                peer: None,
            }),
            changed: Condvar::new(),
            shutdown: AtomicBool::new(false),
        });
        let thread_shared = Arc::clone(&shared);
        let thread_config = config.clone();
        let (report, reported) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("egm-answer".into())
            .spawn(move || {
                // The policy is the thread's own, so it is set from inside; bind waits for
                // the outcome.
                let _ = report.send(realtime::apply(thread_config.realtime_priority));
                answer_loop(socket, thread_shared, thread_config)
            })
            .map_err(|e| DeviceError::Io {
                device: name.clone(),
                source: e,
            })?;
        let realtime = reported.recv().unwrap_or_else(|_| RealtimeStatus::Refused {
            priority: config.realtime_priority.unwrap_or(0),
            reason: "the answering thread ended before reporting its policy".into(),
        });
        if let RealtimeStatus::Refused { reason, .. } = &realtime {
            tracing::warn!("{name}: answering time-shared, real-time scheduling refused: {reason}");
        }
        Ok(Self {
            shared,
            thread: Some(thread),
            local_addr,
            config,
            name,
            realtime,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn config(&self) -> &EgmConfig {
        &self.config
    }

    /// Whether the answering thread runs under the real-time policy the config asked for.
    pub fn realtime(&self) -> &RealtimeStatus {
        &self.realtime
    }

    /// A handle on this client's counters and link state that outlives moving the client.
    pub fn monitor(&self) -> EgmMonitor {
        EgmMonitor {
            shared: Arc::clone(&self.shared),
            realtime: self.realtime.clone(),
        }
    }

    pub fn counters(&self) -> EgmCounters {
        self.shared.lock().counters
    }

    /// Receive-to-send latency of every answer so far.
    pub fn answer_latency(&self) -> LatencyHistogram {
        self.shared.lock().latency.clone()
    }

    pub fn link(&self) -> LinkState {
        self.shared.lock().link.clone()
    }

    /// The last accepted controller message.
    pub fn state(&self) -> Option<EgmRobotState> {
        self.shared.lock().latest.clone()
    }

    /// The controller's address (source of the last accepted message).
    pub fn peer(&self) -> Option<SocketAddr> {
        self.shared.lock().peer
    }

    /// The goal the set-point moves towards (`None` = hold the measured pose).
    pub fn set_goal(&self, goal: Option<Pose>) {
        self.shared.lock().goal = goal;
    }

    pub fn goal(&self) -> Option<Pose> {
        self.shared.lock().goal
    }

    /// The set-point sent in the last answer.
    pub fn setpoint(&self) -> Option<Pose> {
        self.shared.lock().setpoint
    }

    /// Changes the set-point rate limits.
    pub fn set_rate_limits(&self, max_speed_mm_s: f64, max_angular_speed_deg_s: f64) {
        let mut inner = self.shared.lock();
        inner.max_speed_mm_s = max_speed_mm_s;
        inner.max_angular_speed_deg_s = max_angular_speed_deg_s;
    }

    /// Clears the goal so that answers hold the measured pose.
    pub fn hold(&self) {
        let mut inner = self.shared.lock();
        inner.goal = None;
        if let Some(fb) = inner.latest.as_ref().and_then(|l| l.feedback) {
            inner.setpoint = Some(fb);
        }
    }

    /// After a link loss: waits (up to `link_wait_ms`) for the link to be alive again, then
    /// allows commanding again. The goal stays cleared.
    pub fn rearm(&self) -> Result<(), DeviceError> {
        let deadline = Instant::now() + Duration::from_millis(self.config.link_wait_ms);
        let mut inner = self.shared.lock();
        loop {
            if inner.link == LinkState::Alive {
                inner.hold = false;
                inner.goal = None;
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(DeviceError::Timeout {
                    device: self.name.clone(),
                    command: "reconnect".into(),
                    timeout: Duration::from_millis(self.config.link_wait_ms),
                });
            }
            inner = self
                .shared
                .changed
                .wait_timeout(inner, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// Waits until `predicate` holds for the shared state, or the timeout passes; returns the
    /// state at the end. Wakes on every received message and link change.
    fn wait_for<T>(
        &self,
        timeout: Duration,
        mut f: impl FnMut(&mut Inner) -> Option<T>,
    ) -> Result<T, ()> {
        let deadline = Instant::now() + timeout;
        let mut inner = self.shared.lock();
        loop {
            if let Some(t) = f(&mut inner) {
                return Ok(t);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(());
            }
            inner = self
                .shared
                .changed
                .wait_timeout(inner, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

impl Drop for EgmClient {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Moves `from` towards `to` by at most `max_mm` and `max_rad`.
fn step_towards(from: &Pose, to: &Pose, max_mm: f64, max_rad: f64) -> Pose {
    let delta = to.position_mm - from.position_mm;
    let dist = delta.norm();
    let position_mm = if dist <= max_mm {
        to.position_mm
    } else {
        from.position_mm + delta * (max_mm / dist)
    };
    let angle = from.orientation.angle_to(&to.orientation);
    let orientation = if angle <= max_rad {
        to.orientation
    } else {
        from.orientation
            .try_slerp(&to.orientation, max_rad / angle, 1e-9)
            .unwrap_or(to.orientation)
    };
    Pose {
        position_mm,
        orientation,
    }
}

fn answer_loop(socket: UdpSocket, shared: Arc<Shared>, config: EgmConfig) {
    let started = Instant::now();
    let cycle = Duration::from_secs_f64(config.cycle_ms.max(0.1) / 1000.0);
    let link_timeout = Duration::from_millis(config.link_timeout_ms.max(1));
    let mut session = SessionTracker::new(
        config.max_repeated_seqno,
        config.max_skipped_seqno,
        config.max_tm_gap_ms,
    );
    let mut last_accepted: Option<Instant> = None;
    let mut own_seqno: u32 = 0;
    let mut buf = vec![0u8; 65_536];
    let mut out = Vec::with_capacity(256);
    while !shared.shutdown.load(Ordering::SeqCst) {
        let (n, src) = match socket.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                check_link_timeout(&shared, last_accepted, link_timeout);
                continue;
            }
            Err(e) => {
                // ICMP port-unreachable from a previous send surfaces here on Linux; keep going.
                tracing::debug!("egm receive error: {e}");
                check_link_timeout(&shared, last_accepted, link_timeout);
                continue;
            }
        };
        let t_recv = Instant::now();
        let msg = decode_robot(&buf[..n]);
        let mut inner = shared.lock();
        // `received` is counted in the same locked section as the datagram's outcome
        // (malformed, rejected, answered), so that a snapshot of the counters never sees a
        // datagram received and not yet classified: received = answered + malformed + rejected.
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                inner.counters.received += 1;
                inner.counters.malformed += 1;
                tracing::debug!("egm: ignored malformed datagram from {src}: {e}");
                drop(inner);
                check_link_timeout(&shared, last_accepted, link_timeout);
                continue;
            }
        };
        let header = msg.header.unwrap_or_default();
        let previous_tm = inner.latest.as_ref().and_then(|l| l.tm_ms);
        match session.observe(&header) {
            SessionVerdict::Reject { reason } => {
                inner.counters.received += 1;
                inner.counters.rejected += 1;
                tracing::debug!("egm: refused message from {src}: {reason:?}");
                drop(inner);
                check_link_timeout(&shared, last_accepted, link_timeout);
                continue;
            }
            SessionVerdict::Accept { event } => match event {
                SessionEvent::NewSession => {
                    inner.counters.sessions += 1;
                    own_seqno = 0;
                    inner.setpoint = None;
                }
                SessionEvent::Discontinuity => {
                    declare_lost(&mut inner, "controller seqno/tm continuity broke".into());
                }
                SessionEvent::Continue => {}
            },
        }
        inner.counters.repeated_seqnos = session.repeated;
        inner.counters.skipped_seqnos = session.skipped;
        last_accepted = Some(t_recv);
        if matches!(inner.link, LinkState::Waiting | LinkState::Lost { .. }) {
            inner.link = LinkState::Alive;
        }
        inner.peer = Some(src);
        let readiness = Readiness::of(&msg);
        let feedback = msg
            .feed_back
            .as_ref()
            .and_then(|f| f.cartesian.as_ref())
            .and_then(pose_from_egm);
        let planned = msg
            .planned
            .as_ref()
            .and_then(|p| p.cartesian.as_ref())
            .and_then(pose_from_egm);
        inner.latest = Some(EgmRobotState {
            feedback,
            feedback_joints_deg: msg
                .feed_back
                .as_ref()
                .and_then(|f| f.joints.as_ref())
                .map(|j| j.joints.clone())
                .unwrap_or_default(),
            planned,
            readiness,
            seqno: header.seqno.unwrap_or(0),
            tm_ms: header.tm,
            received_at: t_recv,
        });

        // The set-point for this answer.
        let dt_s = match (previous_tm, header.tm) {
            (Some(a), Some(b)) if b > a => f64::from(b - a) / 1000.0,
            _ => cycle.as_secs_f64(),
        }
        .clamp(cycle.as_secs_f64() * 0.5, cycle.as_secs_f64() * 3.0);
        let commanding = readiness.ready() && !inner.hold && inner.goal.is_some();
        let next = match (commanding, inner.goal, inner.setpoint, feedback) {
            (true, Some(goal), Some(sp), _) => Some(step_towards(
                &sp,
                &goal,
                inner.max_speed_mm_s * dt_s,
                inner.max_angular_speed_deg_s.to_radians() * dt_s,
            )),
            (true, Some(goal), None, Some(fb)) => Some(step_towards(
                &fb,
                &goal,
                inner.max_speed_mm_s * dt_s,
                inner.max_angular_speed_deg_s.to_radians() * dt_s,
            )),
            // Not commanding: hold where the robot is.
            (_, _, sp, fb) => fb.or(sp),
        };
        inner.setpoint = next;
        let Some(target) = next else {
            // No feedback and no set-point yet: nothing sensible to send.
            inner.counters.received += 1;
            drop(inner);
            shared.changed.notify_all();
            continue;
        };
        let answer = proto::EgmSensor {
            header: Some(proto::EgmHeader {
                seqno: Some(own_seqno),
                tm: Some(started.elapsed().as_millis() as u32),
                mtype: Some(proto::egm_header::MessageType::MsgtypeCorrection as i32),
            }),
            planned: Some(proto::EgmPlanned {
                joints: None,
                cartesian: Some(pose_to_egm(&target)),
                external_joints: None,
                time: None,
            }),
            speed_ref: None,
        };
        drop(inner);
        out.clear();
        // Encoding into a Vec cannot fail for lack of space.
        let _ = answer.encode(&mut out);
        let sent = socket.send_to(&out, src);
        let latency = t_recv.elapsed();
        let mut inner = shared.lock();
        inner.counters.received += 1;
        match sent {
            Ok(_) => {
                own_seqno = own_seqno.wrapping_add(1);
                inner.counters.answered += 1;
                inner.latency.record(latency);
                if latency > cycle {
                    inner.counters.late += 1;
                }
            }
            Err(e) => tracing::warn!("egm: could not answer {src}: {e}"),
        }
        drop(inner);
        shared.changed.notify_all();
    }
}

fn declare_lost(inner: &mut Inner, reason: String) {
    if !matches!(inner.link, LinkState::Lost { .. }) {
        tracing::warn!("egm: link lost: {reason}");
        inner.counters.link_losses += 1;
    }
    inner.loss_reason.clone_from(&reason);
    inner.link = LinkState::Lost { reason };
    inner.hold = true;
    inner.goal = None;
    inner.setpoint = None;
}

fn check_link_timeout(shared: &Shared, last_accepted: Option<Instant>, timeout: Duration) {
    let Some(last) = last_accepted else { return };
    let silent = last.elapsed();
    if silent > timeout {
        let mut inner = shared.lock();
        if inner.link == LinkState::Alive {
            declare_lost(
                &mut inner,
                format!("no valid EgmRobot for {} ms", silent.as_millis()),
            );
            drop(inner);
            shared.changed.notify_all();
        }
    }
}

/// A [`Robot`] over EGM Cartesian position guidance.
///
/// `move_linear` sets the goal and waits until the measured pose is within tolerance (or the
/// time distance / speed + slack passes, or the link is lost). `set_speed` sets the set-point
/// rate limits. `move_joints`, `set_tcp` and `set_work_object` are not available over EGM
/// position guidance (the tool and correction frame are fixed by RAPID `EGMActPose`) and return
/// [`DeviceError::CommandFailed`] saying so. After a link loss every call fails until
/// [`EgmRobot::reconnect`].
pub struct EgmRobot {
    client: EgmClient,
}

impl EgmRobot {
    pub fn bind(
        addr: impl ToSocketAddrs + std::fmt::Debug,
        config: EgmConfig,
    ) -> Result<Self, DeviceError> {
        Ok(Self {
            client: EgmClient::bind(addr, config)?,
        })
    }

    pub fn from_client(client: EgmClient) -> Self {
        Self { client }
    }

    pub fn client(&self) -> &EgmClient {
        &self.client
    }

    /// After a link loss: waits for a live link and allows commanding again.
    pub fn reconnect(&mut self) -> Result<(), DeviceError> {
        self.client.rearm()
    }

    fn not_available(&self, command: &str) -> DeviceError {
        DeviceError::CommandFailed {
            device: self.client.name.clone(),
            command: command.into(),
            reason: "not available over EGM position guidance (tool and correction frame are \
                     set in RAPID by EGMActPose; joint moves need RAPID); use the RAPID client"
                .into(),
        }
    }

    fn lost(&self, command: &str, reason: &str) -> DeviceError {
        DeviceError::Disconnected {
            device: self.client.name.clone(),
            reason: format!("EGM link lost during `{command}`: {reason}; reconnect the robot before the next command"),
        }
    }

    /// The client's view for a timeout message: the measured pose (and how far from `goal`, when
    /// moving), the target and the set-point sent, the link, readiness, and the messages
    /// received, answered and refused.
    fn last_seen(&self, goal: Option<&Pose>) -> String {
        let inner = self.client.shared.lock();
        let xyz = |p: &Pose| {
            format!(
                "({:.1}, {:.1}, {:.1}) mm",
                p.position_mm.x, p.position_mm.y, p.position_mm.z
            )
        };
        let c = &inner.counters;
        let (measured, readiness, age) = match &inner.latest {
            Some(state) => (
                state.feedback.as_ref().map_or("no pose".into(), xyz),
                state.readiness.describe(),
                format!("{:.2} s ago", state.received_at.elapsed().as_secs_f64()),
            ),
            None => ("nothing".into(), "unknown".into(), "never".into()),
        };
        let distance = match (goal, inner.latest.as_ref().and_then(|s| s.feedback)) {
            (Some(goal), Some(fb)) => format!(
                ", {:.1} mm away",
                (fb.position_mm - goal.position_mm).norm()
            ),
            _ => String::new(),
        };
        let link = match &inner.link {
            LinkState::Waiting => "waiting for the first message".to_string(),
            LinkState::Alive => "alive".to_string(),
            LinkState::Lost { reason } => format!("lost ({reason})"),
        };
        format!(
            "measured pose {measured}{distance}; target {}; set-point {}; link {link}; \
             readiness {readiness}; last message {age}; {} received, {} answered, {} malformed, \
             {} rejected",
            goal.map_or("none".into(), xyz),
            inner.setpoint.as_ref().map_or("none".into(), xyz),
            c.received,
            c.answered,
            c.malformed,
            c.rejected,
        )
    }

    /// Waits for a live link and returns the last state.
    fn live_state(&self, command: &str) -> Result<EgmRobotState, DeviceError> {
        let wait = Duration::from_millis(self.client.config.link_wait_ms);
        let result = self.client.wait_for(wait, |inner| match &inner.link {
            _ if inner.hold => Some(Err(format!("{} (not yet acknowledged)", inner.loss_reason))),
            LinkState::Alive => inner.latest.clone().map(Ok),
            LinkState::Waiting | LinkState::Lost { .. } => None,
        });
        match result {
            Ok(Ok(state)) => Ok(state),
            Ok(Err(reason)) => Err(self.lost(command, &reason)),
            Err(()) => Err(DeviceError::CommandFailed {
                device: self.client.name.clone(),
                command: command.into(),
                reason: format!(
                    "timed out after {:.1} s waiting for a live EGM link (is the controller \
                     sending to {}?); last seen: {}",
                    wait.as_secs_f64(),
                    self.client.local_addr(),
                    self.last_seen(None)
                ),
            }),
        }
    }
}

impl Robot for EgmRobot {
    fn name(&self) -> &str {
        &self.client.name
    }

    fn pose(&mut self) -> Result<Pose, DeviceError> {
        let state = self.live_state("pose")?;
        state.feedback.ok_or_else(|| DeviceError::Malformed {
            device: self.client.name.clone(),
            reason: "the controller sends no feedBack.cartesian pose".into(),
        })
    }

    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        if !target.is_finite() {
            return Err(DeviceError::InvalidArgument {
                command: "move_linear".into(),
                reason: "target pose has a non-finite value".into(),
            });
        }
        let state = self.live_state("move_linear")?;
        if !state.readiness.ready() {
            return Err(DeviceError::CommandFailed {
                device: self.client.name.clone(),
                command: "move_linear".into(),
                reason: format!("controller not ready: {}", state.readiness.describe()),
            });
        }
        let start = state.feedback.ok_or_else(|| DeviceError::Malformed {
            device: self.client.name.clone(),
            reason: "the controller sends no feedBack.cartesian pose".into(),
        })?;
        let (speed, angular) = {
            let inner = self.client.shared.lock();
            (inner.max_speed_mm_s, inner.max_angular_speed_deg_s)
        };
        let travel_s = ((target.position_mm - start.position_mm).norm() / speed.max(1e-6))
            .max(start.orientation.angle_to(&target.orientation).to_degrees() / angular.max(1e-6));
        let timeout = Duration::from_secs_f64(travel_s.min(3600.0))
            + Duration::from_millis(self.client.config.move_slack_ms);
        self.client.set_goal(Some(*target));
        let tol_mm = self.client.config.position_tolerance_mm;
        let tol_rad = self.client.config.orientation_tolerance_deg.to_radians();
        let goal = *target;
        let result = self.client.wait_for(timeout, |inner| {
            if inner.hold {
                return Some(Err(Err(inner.loss_reason.clone())));
            }
            let latest = inner.latest.as_ref()?;
            if !latest.readiness.ready() {
                return Some(Err(Ok(latest.readiness.describe())));
            }
            let fb = latest.feedback?;
            let close = (fb.position_mm - goal.position_mm).norm() <= tol_mm
                && fb.orientation.angle_to(&goal.orientation) <= tol_rad;
            close.then_some(Ok(()))
        });
        match result {
            Ok(Ok(())) => Ok(()),
            Ok(Err(Err(reason))) => Err(self.lost("move_linear", &reason)),
            Ok(Err(Ok(why))) => {
                self.client.hold();
                Err(DeviceError::CommandFailed {
                    device: self.client.name.clone(),
                    command: "move_linear".into(),
                    reason: format!("controller stopped being ready: {why}"),
                })
            }
            Err(()) => {
                // What the client last saw, read before holding (which changes the set-point).
                let seen = self.last_seen(Some(&goal));
                self.client.hold();
                Err(DeviceError::CommandFailed {
                    device: self.client.name.clone(),
                    command: "move_linear".into(),
                    reason: format!(
                        "timed out after {:.1} s without reaching the target; last seen: {seen}",
                        timeout.as_secs_f64()
                    ),
                })
            }
        }
    }

    fn move_joints(&mut self, _joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        Err(self.not_available("move_joints"))
    }

    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(speed.linear_mm_s) || !ok(speed.angular_deg_s) {
            return Err(DeviceError::InvalidArgument {
                command: "set_speed".into(),
                reason: format!("speeds must be positive numbers, got {speed:?}"),
            });
        }
        self.client
            .set_rate_limits(speed.linear_mm_s, speed.angular_deg_s);
        Ok(())
    }

    fn set_tcp(&mut self, _tool: &Pose) -> Result<(), DeviceError> {
        Err(self.not_available("set_tcp"))
    }

    fn set_work_object(&mut self, _work_object: &Pose) -> Result<(), DeviceError> {
        Err(self.not_available("set_work_object"))
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.client.hold();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn step_towards_is_rate_limited_and_reaches_the_goal() {
        let from = Pose::from_xyz_mm(0.0, 0.0, 0.0);
        let to = Pose {
            position_mm: Vector3::new(10.0, 0.0, 0.0),
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0),
        };
        let s = step_towards(&from, &to, 1.0, 0.1);
        assert!((s.position_mm.x - 1.0).abs() < 1e-12);
        assert!((s.orientation.angle() - 0.1).abs() < 1e-9);
        let mut p = from;
        for _ in 0..20 {
            p = step_towards(&p, &to, 1.0, 0.1);
        }
        assert_eq!(p.position_mm, to.position_mm);
        assert!(p.orientation.angle_to(&to.orientation) < 1e-12);
    }
}
