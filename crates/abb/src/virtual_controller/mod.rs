//! A virtual ABB IRC5 controller with an IRB 120: the RAPID socket server (same bytes as the
//! lab's server program, so existing tooling connects unchanged) and the EGM robot side
//! (`EgmRobot` at 250 Hz to a configured address, following `EgmSensor` targets with a speed-
//! and acceleration-limited motion model), sharing one simulated arm. Fault injection for both.
//!
//! It is a development stand-in for RobotStudio: `activetouch abb serve` runs it from the CLI,
//! tests spawn it in-process on port 0 and read the bound addresses from the handle.
//!
//! ```no_run
//! use activetouch_abb::{VirtualController, VirtualControllerConfig};
//! let handle = VirtualController::spawn(VirtualControllerConfig {
//!     rapid: Some("127.0.0.1:0".into()),
//!     ..Default::default()
//! })?;
//! let addr = handle.rapid_addr().expect("RAPID server requested");
//! println!("RAPID server on {addr}, TCP at {:?}", handle.tcp_pose().position_mm);
//! # Ok::<(), activetouch_abb::VirtualControllerError>(())
//! ```

mod arm;
mod egm_side;
mod faults;
pub mod kinematics;
mod rapid_server;

pub use arm::violates_world_zones;
pub use faults::{EgmFaults, RapidFaults};

use crate::egm::LatencyHistogram;
use crate::rapid::Zone;
use activetouch_devices::Pose;
use arm::Arm;
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, TcpListener, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the RAPID server does when a move would enter a world zone.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZoneViolation {
    /// The robot stops at the zone and the server drops the connection (the real behaviour:
    /// a motion error ends the RAPID server's session).
    #[default]
    Drop,
    /// The robot stops at the zone and the server answers ack 0.
    AckZero,
}

/// Controller states reported in every `EgmRobot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgmStates {
    pub motors_on: bool,
    pub mci_running: bool,
    pub rapid_running: bool,
}

impl Default for EgmStates {
    fn default() -> Self {
        Self {
            motors_on: true,
            mci_running: true,
            rapid_running: true,
        }
    }
}

impl EgmStates {
    pub fn ready(&self) -> bool {
        self.motors_on && self.mci_running && self.rapid_running
    }
}

/// Configuration of a [`VirtualController`]; every field is also a TOML key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VirtualControllerConfig {
    /// Address the RAPID server listens on (`127.0.0.1:5000`; port 0 picks one). `None`: no
    /// RAPID server.
    pub rapid: Option<String>,
    /// Where the EGM side sends `EgmRobot` (the sensor, e.g. `127.0.0.1:6510`). `None`: no EGM.
    pub egm_to: Option<String>,
    /// Local address of the EGM socket.
    pub egm_bind: String,
    /// EGM cycle (ms); 4 = 250 Hz.
    pub egm_period_ms: f64,
    pub egm_max_speed_mm_s: f64,
    pub egm_max_accel_mm_s2: f64,
    pub egm_max_angular_speed_deg_s: f64,
    /// With no answer for this long the EGM side stops following (holds position).
    pub egm_comm_timeout_ms: u64,
    pub egm_states: EgmStates,
    /// Joint angles at start-up (degrees). The default puts the TCP at about (369, 0, 331) mm,
    /// pointing down.
    pub start_joints_deg: [f64; 6],
    /// RAPID moves run this many times faster than real time (1 = real time; tests use more).
    pub time_scale: f64,
    /// Enforce the server's world zones.
    pub world_zones: bool,
    pub zone_violation: ZoneViolation,
    /// Get info reply fields.
    pub serial: String,
    pub software_version: String,
    pub robot_type: String,
    pub rapid_faults: RapidFaults,
    pub egm_faults: EgmFaults,
}

impl Default for VirtualControllerConfig {
    fn default() -> Self {
        Self {
            rapid: None,
            egm_to: None,
            egm_bind: "0.0.0.0:0".into(),
            egm_period_ms: 4.0,
            egm_max_speed_mm_s: 250.0,
            egm_max_accel_mm_s2: 2500.0,
            egm_max_angular_speed_deg_s: 90.0,
            egm_comm_timeout_ms: 1000,
            egm_states: EgmStates::default(),
            start_joints_deg: [0.0, 20.0, 20.0, 0.0, 50.0, 0.0],
            time_scale: 1.0,
            world_zones: true,
            zone_violation: ZoneViolation::Drop,
            serial: "VC-120-0001".into(),
            software_version: "6.08.00.00".into(),
            robot_type: "IRB 120-3/0.6".into(),
            rapid_faults: RapidFaults::default(),
            egm_faults: EgmFaults::default(),
        }
    }
}

/// Why the virtual controller could not start.
#[derive(Debug, thiserror::Error)]
pub enum VirtualControllerError {
    #[error("invalid virtual controller configuration: {0}")]
    InvalidConfig(String),
    #[error("cannot use {what} address `{addr}`: {source}")]
    Address {
        what: &'static str,
        addr: String,
        #[source]
        source: std::io::Error,
    },
}

/// Counters of the RAPID server.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RapidServerStats {
    pub connections: u64,
    pub requests: u64,
    pub ack_zero: u64,
    pub dropped_connections: u64,
    pub truncated_requests: u64,
    pub unknown_codes: u64,
    /// Requests whose receive held more bytes than the request needs (ignored, as the real
    /// server does).
    pub trailing_bytes: u64,
}

/// Counters of the EGM side.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EgmServerStats {
    /// `EgmRobot` datagrams sent (duplicates counted once).
    pub sent: u64,
    pub dropped: u64,
    pub duplicated: u64,
    pub corrupted: u64,
    pub delayed: u64,
    /// Answers matched to a sent `EgmRobot` (the oldest unanswered one).
    pub answers: u64,
    /// Answers with no unanswered `EgmRobot` left to match.
    pub extra_answers: u64,
    /// Datagrams that did not decode as `EgmSensor`.
    pub bad_answers: u64,
    /// Answers whose header mtype is not CORRECTION.
    pub wrong_mtype: u64,
    /// Answers whose seqno did not increase (a restart at 0 is allowed).
    pub seqno_violations: u64,
    /// Matched answers that arrived within one cycle of their `EgmRobot`.
    pub answered_within_cycle: u64,
    #[serde(skip)]
    pub round_trip: LatencyHistogram,
    pub sessions: u64,
    /// Cycles in which the target was not followed because a step would enter a world zone.
    pub zone_stops: u64,
    /// Bursts of loss injected (their datagrams are counted in `dropped`).
    pub bursts: u64,
    /// Path length of the TCP (mm) after an injected silence ended: a sensor that detected the
    /// lost link during the silence must not move the robot any more.
    pub travel_after_silence_mm: f64,
}

pub(crate) struct Shared {
    arm: Mutex<Arm>,
    rapid_faults: Mutex<RapidFaults>,
    egm_faults: Mutex<EgmFaults>,
    egm_states: Mutex<EgmStates>,
    egm_stats: Mutex<EgmServerStats>,
    rapid_stats: Mutex<RapidServerStats>,
    egm_target: Mutex<Option<Pose>>,
    egm_pause_until: Mutex<Option<Instant>>,
    egm_restart: AtomicBool,
    egm_reseed: AtomicBool,
    disconnect_rapid: AtomicBool,
    shutdown: AtomicBool,
    config: VirtualControllerConfig,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    fn arm(&self) -> MutexGuard<'_, Arm> {
        lock(&self.arm)
    }
}

/// The virtual controller; see the module documentation.
pub struct VirtualController;

impl VirtualController {
    /// Binds the configured addresses and starts the RAPID server and EGM threads.
    pub fn spawn(
        config: VirtualControllerConfig,
    ) -> Result<VirtualControllerHandle, VirtualControllerError> {
        validate(&config)?;
        let shared = Arc::new(Shared {
            arm: Mutex::new(Arm::new(
                config.start_joints_deg,
                config.time_scale,
                config.world_zones,
            )),
            rapid_faults: Mutex::new(config.rapid_faults.clone()),
            egm_faults: Mutex::new(config.egm_faults.clone()),
            egm_states: Mutex::new(config.egm_states),
            egm_stats: Mutex::new(EgmServerStats::default()),
            rapid_stats: Mutex::new(RapidServerStats::default()),
            egm_target: Mutex::new(None),
            egm_pause_until: Mutex::new(None),
            egm_restart: AtomicBool::new(false),
            egm_reseed: AtomicBool::new(false),
            disconnect_rapid: AtomicBool::new(false),
            shutdown: AtomicBool::new(false),
            config: config.clone(),
        });
        let mut handle = VirtualControllerHandle {
            shared: Arc::clone(&shared),
            rapid_addr: None,
            egm_local_addr: None,
            egm_to: None,
            threads: Vec::new(),
        };
        if let Some(addr) = &config.rapid {
            let listener = TcpListener::bind(addr.as_str()).map_err(|source| {
                VirtualControllerError::Address {
                    what: "RAPID server",
                    addr: addr.clone(),
                    source,
                }
            })?;
            let local =
                listener
                    .local_addr()
                    .map_err(|source| VirtualControllerError::Address {
                        what: "RAPID server",
                        addr: addr.clone(),
                        source,
                    })?;
            handle.rapid_addr = Some(local);
            let s = Arc::clone(&shared);
            let t = std::thread::Builder::new()
                .name("vc-rapid".into())
                .spawn(move || rapid_server::serve(listener, s))
                .map_err(|source| VirtualControllerError::Address {
                    what: "RAPID server thread for",
                    addr: addr.clone(),
                    source,
                })?;
            handle.threads.push(t);
        }
        if let Some(to) = &config.egm_to {
            let target = to
                .as_str()
                .to_socket_addrs()
                .map_err(|source| VirtualControllerError::Address {
                    what: "EGM sensor",
                    addr: to.clone(),
                    source,
                })?
                .next()
                .ok_or_else(|| {
                    VirtualControllerError::InvalidConfig(format!(
                        "egm_to `{to}` resolves to nothing"
                    ))
                })?;
            let socket = UdpSocket::bind(config.egm_bind.as_str()).map_err(|source| {
                VirtualControllerError::Address {
                    what: "EGM local",
                    addr: config.egm_bind.clone(),
                    source,
                }
            })?;
            handle.egm_local_addr = socket.local_addr().ok();
            handle.egm_to = Some(target);
            let s = Arc::clone(&shared);
            let t = std::thread::Builder::new()
                .name("vc-egm".into())
                .spawn(move || egm_side::run(socket, target, s))
                .map_err(|source| VirtualControllerError::Address {
                    what: "EGM thread for",
                    addr: to.clone(),
                    source,
                })?;
            handle.threads.push(t);
        }
        Ok(handle)
    }
}

fn validate(c: &VirtualControllerConfig) -> Result<(), VirtualControllerError> {
    let bad = |m: String| Err(VirtualControllerError::InvalidConfig(m));
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(c.egm_period_ms) {
        return bad(format!(
            "egm_period_ms must be positive, got {}",
            c.egm_period_ms
        ));
    }
    for (name, v) in [
        ("egm_max_speed_mm_s", c.egm_max_speed_mm_s),
        ("egm_max_accel_mm_s2", c.egm_max_accel_mm_s2),
        ("egm_max_angular_speed_deg_s", c.egm_max_angular_speed_deg_s),
        ("time_scale", c.time_scale),
    ] {
        if !positive(v) {
            return bad(format!("{name} must be a positive number, got {v}"));
        }
    }
    if !kinematics::within_limits(&c.start_joints_deg) {
        return bad(format!(
            "start_joints_deg {:?} is outside the IRB 120 joint limits",
            c.start_joints_deg
        ));
    }
    c.egm_faults
        .validate()
        .map_err(|m| VirtualControllerError::InvalidConfig(format!("egm_faults: {m}")))
}

/// A cheap, cloneable view of the controller's TCP pose, for a simulated sensor that taps
/// where the virtual robot is.
#[derive(Clone)]
pub struct PoseTap {
    shared: Arc<Shared>,
}

impl PoseTap {
    /// TCP in the current work object, at this instant (mid-move poses included).
    pub fn tcp_pose(&self) -> Pose {
        let mut arm = self.shared.arm();
        arm.update(Instant::now());
        arm.tcp()
    }

    /// TCP in the robot base frame.
    pub fn tcp_pose_base(&self) -> Pose {
        let mut arm = self.shared.arm();
        arm.update(Instant::now());
        arm.tcp_base()
    }
}

/// A running virtual controller. Dropping it (or [`VirtualControllerHandle::shutdown`]) stops
/// the threads and closes the sockets.
pub struct VirtualControllerHandle {
    shared: Arc<Shared>,
    rapid_addr: Option<SocketAddr>,
    egm_local_addr: Option<SocketAddr>,
    egm_to: Option<SocketAddr>,
    threads: Vec<JoinHandle<()>>,
}

impl VirtualControllerHandle {
    /// The bound RAPID server address (with the real port when 0 was asked).
    pub fn rapid_addr(&self) -> Option<SocketAddr> {
        self.rapid_addr
    }

    /// The local address the EGM datagrams come from.
    pub fn egm_local_addr(&self) -> Option<SocketAddr> {
        self.egm_local_addr
    }

    /// Where the EGM datagrams go.
    pub fn egm_to(&self) -> Option<SocketAddr> {
        self.egm_to
    }

    pub fn config(&self) -> &VirtualControllerConfig {
        &self.shared.config
    }

    /// TCP pose in the current work object.
    pub fn tcp_pose(&self) -> Pose {
        self.pose_tap().tcp_pose()
    }

    pub fn pose_tap(&self) -> PoseTap {
        PoseTap {
            shared: Arc::clone(&self.shared),
        }
    }

    pub fn joints_deg(&self) -> [f64; 6] {
        let mut arm = self.shared.arm();
        arm.update(Instant::now());
        arm.joints()
    }

    pub fn is_moving(&self) -> bool {
        let mut arm = self.shared.arm();
        arm.update(Instant::now());
        arm.is_moving()
    }

    /// Current (linear mm/s, angular deg/s) speed setting.
    pub fn speed(&self) -> (f64, f64) {
        let arm = self.shared.arm();
        (arm.linear_speed_mm_s, arm.angular_speed_deg_s)
    }

    pub fn zone(&self) -> Zone {
        self.shared.arm().zone
    }

    pub fn tool(&self) -> Pose {
        self.shared.arm().tool
    }

    pub fn work_object(&self) -> Pose {
        self.shared.arm().work_object
    }

    /// The last target received over EGM.
    pub fn egm_target(&self) -> Option<Pose> {
        *lock(&self.shared.egm_target)
    }

    pub fn rapid_faults(&self) -> RapidFaults {
        lock(&self.shared.rapid_faults).clone()
    }

    pub fn set_rapid_faults(&self, faults: RapidFaults) {
        *lock(&self.shared.rapid_faults) = faults;
    }

    pub fn egm_faults(&self) -> EgmFaults {
        lock(&self.shared.egm_faults).clone()
    }

    /// Replaces the EGM faults. Out-of-range probabilities are refused.
    pub fn set_egm_faults(&self, faults: EgmFaults) -> Result<(), VirtualControllerError> {
        faults
            .validate()
            .map_err(|m| VirtualControllerError::InvalidConfig(format!("egm_faults: {m}")))?;
        *lock(&self.shared.egm_faults) = faults;
        egm_side::reseed(&self.shared);
        Ok(())
    }

    pub fn set_egm_states(&self, states: EgmStates) {
        *lock(&self.shared.egm_states) = states;
    }

    /// Sends no EGM datagram for `duration` (a link outage).
    pub fn pause_egm(&self, duration: Duration) {
        *lock(&self.shared.egm_pause_until) = Some(Instant::now() + duration);
    }

    /// Starts a new EGM session (seqno back to 0).
    pub fn restart_egm_session(&self) {
        self.shared.egm_restart.store(true, Ordering::SeqCst);
    }

    /// Closes the current RAPID client connection (the server listens again).
    pub fn disconnect_rapid_client(&self) {
        self.shared.disconnect_rapid.store(true, Ordering::SeqCst);
    }

    pub fn egm_stats(&self) -> EgmServerStats {
        let mut stats = lock(&self.shared.egm_stats).clone();
        stats.zone_stops = self.shared.arm().egm_zone_stops;
        stats
    }

    pub fn rapid_stats(&self) -> RapidServerStats {
        lock(&self.shared.rapid_stats).clone()
    }

    /// Stops the threads and waits for them.
    pub fn shutdown(mut self) {
        self.stop_threads();
    }

    /// Blocks until the controller stops (for the CLI: forever, unless `stop` is set).
    pub fn run_until(self, stop: &AtomicBool) {
        while !stop.load(Ordering::SeqCst) && !self.shared.shutdown.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn stop_threads(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for VirtualControllerHandle {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

/// Sleeps up to `d`, waking early on shutdown. Returns false on shutdown.
fn sleep_unless_shutdown(shared: &Shared, d: Duration) -> bool {
    let end = Instant::now() + d;
    loop {
        if shared.shutdown.load(Ordering::SeqCst) {
            return false;
        }
        let now = Instant::now();
        if now >= end {
            return true;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(20)));
    }
}
