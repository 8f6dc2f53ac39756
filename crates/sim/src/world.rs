//! Simulated environments behind the device traits, so the perceive–act loop cannot tell them
//! from hardware (docs/ARCHITECTURE.md).
//!
//! A [`SimWorld`] holds the scene (an object on the table, or the rolling cylinder), the true
//! sensor pose and a sensor backend; [`SimWorld::robot`] and [`SimWorld::sensor`] hand out a
//! [`SimRobot`] (`Robot`) and a [`SimSensor`] (`TactileSensor`) sharing that state, e.g. for
//! `Tapper::new(world.robot(), world.sensor(), motion)`.
//!
//! - **Physics** backend: each tap is generated from the contact geometry at the *true* pose.
//! - **Replay** backend (the papers' offline validation): each tap is drawn at random from a
//!   recorded test dataset, from the class nearest the true relative pose — (r, θ) for edges
//!   ([`EdgeSetup::nearest_class`]), the sweep location for the roller, which a replay keeps
//!   inside the recorded sweep (the sensor stops at its ends, as a class index would).
//!
//! Robot position noise (optional, for online experiments): every `move_linear` lands at the
//! target plus Gaussian x/y error; `pose()` reports the commanded target, as a robot that
//! believes its encoders would. The sensor sees the true pose when the tap context carries the
//! pose this robot reported; a context pose from any other robot is used as given.
//!
//! Roller physics: while the pad is pressed on the cylinder (z ≤ 0, indentation ≥ 1 mm), lateral
//! sensor motion rolls the cylinder by half as much (integrated in 0.05 mm steps); a lifted pad
//! leaves it where it is. Use `move_linear` at the pressed height and `record_tap` directly —
//! `Tapper::tap_at` lifts between taps and therefore does not roll the cylinder.

use crate::rng::{normal, stream};
use crate::roller::{location_of_offset_mm, offset_of_location_mm, rolls};
use crate::setup::{EdgeRelative, EdgeSetup, PlanarPose, RollerSetup};
use crate::{Object, SimError};
use activetouch_devices::{DeviceError, Pose, Robot, Speed, TactileSensor, TapContext};
use activetouch_perception::{Dataset, Tap};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex, MutexGuard};

const PURPOSE_SENSOR: u64 = 11;
const PURPOSE_ROBOT: u64 = 12;
const PURPOSE_REPLAY: u64 = 13;
/// Home position of the cylinder axis (world x, mm): with the sensor at x the sweep location
/// equals x until a disturbance or slip changes the relation.
pub const CYLINDER_HOME_X_MM: f64 = 20.0;

#[derive(Debug, Clone)]
enum Setup {
    Edge(Box<EdgeSetup>, Object),
    Roller(RollerSetup),
}

#[derive(Debug, Clone)]
enum Backend {
    Physics,
    Replay(Box<Dataset>),
}

#[derive(Debug)]
struct State {
    setup: Setup,
    backend: Backend,
    name: String,
    commanded: Pose,
    actual: Pose,
    cylinder_x_mm: f64,
    robot_noise_sd_mm: f64,
    speed: Speed,
    seed: u64,
    n_taps: u64,
    n_moves: u64,
    replay_rng: ChaCha8Rng,
    /// Extra press depth of every physics edge tap (mm), see [`SimWorld::with_press_offset_mm`].
    press_offset_mm: f64,
}

/// A simulated world; cheap to clone (shared state).
#[derive(Debug, Clone)]
pub struct SimWorld {
    state: Arc<Mutex<State>>,
}

/// The world's robot (implements [`Robot`]).
#[derive(Debug, Clone)]
pub struct SimRobot {
    state: Arc<Mutex<State>>,
    name: String,
}

/// The world's tactile sensor (implements [`TactileSensor`]).
#[derive(Debug, Clone)]
pub struct SimSensor {
    state: Arc<Mutex<State>>,
    name: String,
    n_dims: usize,
}

fn lock(state: &Arc<Mutex<State>>) -> MutexGuard<'_, State> {
    // A panic elsewhere while holding the lock leaves plain data behind; keep using it.
    state.lock().unwrap_or_else(|e| e.into_inner())
}

impl SimWorld {
    fn build(setup: Setup, backend: Backend, seed: u64) -> Result<Self, SimError> {
        let (kind, n_dims) = match &setup {
            Setup::Edge(s, _) => (s.kind(), s.n_dims()),
            Setup::Roller(s) => (crate::SensorKind::TactipRoller, s.n_dims()),
        };
        if let Backend::Replay(data) = &backend {
            if data.n_dims() != n_dims {
                return Err(SimError::Replay(format!(
                    "dataset has {} dims but the {kind} sensor has {n_dims}",
                    data.n_dims()
                )));
            }
        }
        let mode = match backend {
            Backend::Physics => "physics",
            Backend::Replay(_) => "replay",
        };
        let start = Pose::from_xyz_mm(0.0, 0.0, 10.0);
        Ok(Self {
            state: Arc::new(Mutex::new(State {
                setup,
                backend,
                name: format!("sim-{kind}-{mode}"),
                commanded: start,
                actual: start,
                cylinder_x_mm: CYLINDER_HOME_X_MM,
                robot_noise_sd_mm: 0.0,
                speed: Speed {
                    linear_mm_s: 50.0,
                    angular_deg_s: 50.0,
                },
                seed,
                n_taps: 0,
                n_moves: 0,
                replay_rng: stream(seed, 0, PURPOSE_REPLAY, 0),
                press_offset_mm: 0.0,
            })),
        })
    }

    /// A physics world: taps generated from contact between `setup`'s sensor and `object`.
    pub fn physics_edge(setup: EdgeSetup, object: Object, seed: u64) -> Self {
        Self::build(Setup::Edge(Box::new(setup), object), Backend::Physics, seed)
            .expect("physics needs no checks")
    }

    /// The physics world of an object being *followed* (not a data collection): every tap is
    /// pressed [`EdgeSetup::follow_depth_offset_mm`] deeper than the robot commands, the
    /// setup's train/use mismatch.
    pub fn following_edge(setup: EdgeSetup, object: Object, seed: u64) -> Self {
        let offset = setup.follow_depth_offset_mm();
        Self::physics_edge(setup, object, seed).with_press_offset_mm(offset)
    }

    /// A replay world: taps drawn from `test` at the class nearest the true (r, θ).
    pub fn replay_edge(
        setup: EdgeSetup,
        object: Object,
        test: Dataset,
        seed: u64,
    ) -> Result<Self, SimError> {
        Self::build(
            Setup::Edge(Box::new(setup), object),
            Backend::Replay(Box::new(test)),
            seed,
        )
    }

    /// The rolling cylinder with physics taps (cylinder at its home position).
    pub fn physics_roller(setup: RollerSetup, seed: u64) -> Self {
        Self::build(Setup::Roller(setup), Backend::Physics, seed).expect("physics needs no checks")
    }

    /// The rolling cylinder, taps drawn from `test` at the nearest sweep location.
    pub fn replay_roller(setup: RollerSetup, test: Dataset, seed: u64) -> Result<Self, SimError> {
        Self::build(Setup::Roller(setup), Backend::Replay(Box::new(test)), seed)
    }

    /// Adds Gaussian x/y placement error (sd per axis, mm) to every move.
    pub fn with_robot_noise(self, sd_mm: f64) -> Self {
        lock(&self.state).robot_noise_sd_mm = if sd_mm.is_finite() {
            sd_mm.max(0.0)
        } else {
            0.0
        };
        self
    }

    /// Presses every physics edge tap `offset_mm` deeper than the robot commands: the object's
    /// top stands that much above the height the robot was taught (an edge setup's
    /// [`EdgeSetup::follow_depth_offset_mm`] when following). Non-finite values are ignored.
    pub fn with_press_offset_mm(self, offset_mm: f64) -> Self {
        if offset_mm.is_finite() {
            lock(&self.state).press_offset_mm = offset_mm;
        }
        self
    }

    pub fn robot(&self) -> SimRobot {
        SimRobot {
            state: self.state.clone(),
            name: lock(&self.state).name.clone(),
        }
    }

    pub fn sensor(&self) -> SimSensor {
        let s = lock(&self.state);
        let n_dims = match &s.setup {
            Setup::Edge(e, _) => e.n_dims(),
            Setup::Roller(r) => r.n_dims(),
        };
        SimSensor {
            state: self.state.clone(),
            name: s.name.clone(),
            n_dims,
        }
    }

    /// Where the sensor really is (differs from `Robot::pose` by the robot noise).
    pub fn true_pose(&self) -> Pose {
        lock(&self.state).actual
    }

    /// Places the sensor exactly at `pose` (commanded = true), without rolling anything.
    pub fn teleport(&self, pose: Pose) {
        let mut s = lock(&self.state);
        s.commanded = pose;
        s.actual = pose;
    }

    /// The object of an edge world.
    pub fn object(&self) -> Option<Object> {
        match &lock(&self.state).setup {
            Setup::Edge(_, o) => Some(o.clone()),
            Setup::Roller(_) => None,
        }
    }

    /// The true pose of the sensor relative to the edge (edge worlds).
    pub fn edge_relative(&self) -> Option<EdgeRelative> {
        let s = lock(&self.state);
        match &s.setup {
            Setup::Edge(setup, object) => {
                Some(setup.relative(object, &PlanarPose::from_pose(&s.actual)))
            }
            Setup::Roller(_) => None,
        }
    }

    /// Cylinder axis minus sensor axis along x (roller world, mm).
    pub fn roller_offset_mm(&self) -> Option<f64> {
        let s = lock(&self.state);
        matches!(s.setup, Setup::Roller(_)).then(|| s.cylinder_x_mm - s.actual.position_mm.x)
    }

    /// The true sweep location (the roller grid's location axis, mm) of the sensor relative to
    /// the cylinder.
    pub fn roller_location_mm(&self) -> Option<f64> {
        self.roller_offset_mm().map(location_of_offset_mm)
    }

    /// Moves the cylinder by `delta_mm` along x without the sensor knowing (the paper's unknown
    /// disturbance). While in contact this changes the sweep location by −2·delta.
    pub fn displace_cylinder_mm(&self, delta_mm: f64) {
        if delta_mm.is_finite() {
            lock(&self.state).cylinder_x_mm += delta_mm;
        }
    }

    /// Shifts the cylinder so that the sweep location changes by `delta_location_mm`
    /// (cylinder moves −delta/2 in contact).
    pub fn disturb_roller_location_mm(&self, delta_location_mm: f64) {
        if let Some(loc) = self.roller_location_mm() {
            let target = crate::roller::offset_of_location_mm(loc + delta_location_mm);
            let mut s = lock(&self.state);
            s.cylinder_x_mm = s.actual.position_mm.x + target;
        }
    }
}

fn invalid(command: &str, reason: impl Into<String>) -> DeviceError {
    DeviceError::InvalidArgument {
        command: command.into(),
        reason: reason.into(),
    }
}

impl Robot for SimRobot {
    fn name(&self) -> &str {
        &self.name
    }

    fn pose(&mut self) -> Result<Pose, DeviceError> {
        Ok(lock(&self.state).commanded)
    }

    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        if !target.is_finite() {
            return Err(invalid(
                "move_linear",
                format!("non-finite target {:?}", target.to_wire()),
            ));
        }
        let mut s = lock(&self.state);
        let mut actual = *target;
        if s.robot_noise_sd_mm > 0.0 {
            let mut rng = stream(s.seed, 0, PURPOSE_ROBOT, s.n_moves);
            actual.position_mm.x += s.robot_noise_sd_mm * normal(&mut rng);
            actual.position_mm.y += s.robot_noise_sd_mm * normal(&mut rng);
        }
        s.n_moves += 1;
        if let Setup::Roller(setup) = &s.setup {
            // Roll the cylinder along the straight path while the pad presses on it hard enough
            // (`roller::rolls`); glancing contact slides over it.
            let depth_of = |z: f64| -z;
            let (from, to) = (s.actual.position_mm, actual.position_mm);
            let steps = (((to.x - from.x).abs() / 0.05).ceil() as usize).max(1);
            let mut cyl = s.cylinder_x_mm;
            let nominal = setup.depth_mm();
            for k in 0..steps {
                let t0 = k as f64 / steps as f64;
                let t1 = (k + 1) as f64 / steps as f64;
                let x0 = from.x + t0 * (to.x - from.x);
                let x1 = from.x + t1 * (to.x - from.x);
                let z = from.z + t0 * (to.z - from.z);
                let depth = depth_of(z);
                if depth > 0.0 && rolls(cyl - x0, depth.min(nominal + 2.0)) {
                    cyl += (x1 - x0) / 2.0;
                }
            }
            // Replay: the sensor's simulated location is a class of the recorded test set (the
            // paper's offline validation draws "from the test set ... according to the
            // simulated location of the sensor", Sec. IV-C), so it stops at the ends of the
            // recorded sweep, and later moves carry on from there. The relative location is
            // kept in range by carrying the (untouched, replayed) cylinder along.
            if let Backend::Replay(data) = &s.backend {
                let l = data.grid().locations_mm();
                let (lo, hi) = (l[0], l[l.len() - 1]);
                let loc = location_of_offset_mm(cyl - actual.position_mm.x);
                if loc < lo || loc > hi {
                    cyl = actual.position_mm.x + offset_of_location_mm(loc.clamp(lo, hi));
                }
            }
            s.cylinder_x_mm = cyl;
        }
        s.commanded = *target;
        s.actual = actual;
        Ok(())
    }

    fn move_joints(&mut self, _joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        Err(DeviceError::CommandFailed {
            device: self.name.clone(),
            command: "move_joints".into(),
            reason: "the simulated planar robot has no joint space; use move_linear".into(),
        })
    }

    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        if !(speed.linear_mm_s.is_finite()
            && speed.linear_mm_s > 0.0
            && speed.angular_deg_s.is_finite()
            && speed.angular_deg_s > 0.0)
        {
            return Err(invalid(
                "set_speed",
                format!("speeds must be positive, got {speed:?}"),
            ));
        }
        lock(&self.state).speed = speed;
        Ok(())
    }

    /// The simulated tool frame is the sensor tip; a TCP change is accepted and ignored.
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        if !tool.is_finite() {
            return Err(invalid("set_tcp", "non-finite tool pose"));
        }
        Ok(())
    }

    /// The simulated world frame is the work object; a change is accepted and ignored.
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        if !work_object.is_finite() {
            return Err(invalid("set_work_object", "non-finite work object"));
        }
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        Ok(())
    }
}

fn sim_err(name: &str, e: SimError) -> DeviceError {
    DeviceError::CommandFailed {
        device: name.into(),
        command: "record_tap".into(),
        reason: e.to_string(),
    }
}

impl State {
    fn sensing_pose(&self, context: &TapContext) -> Pose {
        let same = (context.pose.position_mm - self.commanded.position_mm).norm() < 1e-9
            && context
                .pose
                .orientation
                .angle_to(&self.commanded.orientation)
                < 1e-9;
        if same {
            self.actual
        } else {
            context.pose
        }
    }

    fn draw_replay(&mut self, location: usize, identity: usize) -> Result<Tap, SimError> {
        let Backend::Replay(data) = &self.backend else {
            return Err(SimError::Replay("not a replay world".into()));
        };
        let members = data.indices_of_class(location, identity);
        if members.is_empty() {
            return Err(SimError::Replay(format!(
                "the test dataset has no taps for class (location {location}, identity {identity})"
            )));
        }
        let pick = members[self.replay_rng.random_range(0..members.len())];
        Ok(data.taps()[pick].clone())
    }
}

impl TactileSensor for SimSensor {
    fn name(&self) -> &str {
        &self.name
    }

    fn n_dims(&self) -> usize {
        self.n_dims
    }

    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        if context.n_samples == 0 {
            return Err(invalid("record_tap", "n_samples must be at least 1"));
        }
        if !context.pose.is_finite() {
            return Err(invalid("record_tap", "non-finite pose"));
        }
        let mut s = lock(&self.state);
        let pose = s.sensing_pose(context);
        let planar = PlanarPose::from_pose(&pose);
        let depth = -pose.position_mm.z;
        let index = s.n_taps;
        s.n_taps += 1;
        let mut rng = stream(s.seed, 0, PURPOSE_SENSOR, index);
        let name = self.name.clone();
        let result = match (&s.setup, &s.backend) {
            (Setup::Edge(setup, object), Backend::Physics) => {
                let depth = depth + s.press_offset_mm;
                setup.tap(object, &planar, depth, context.n_samples, &mut rng)
            }
            (Setup::Roller(setup), Backend::Physics) => {
                let u = s.cylinder_x_mm - pose.position_mm.x;
                setup
                    .sensor()
                    .increment(u, u, depth, context.n_samples, &mut rng)
            }
            (Setup::Edge(setup, object), Backend::Replay(data)) => {
                let rel = setup.relative(object, &planar);
                let grid = data.grid();
                let l = grid.nearest_location(setup.location_mm(rel.distance_mm));
                let i = grid.nearest_identity(rel.edge_angle_deg);
                s.draw_replay(l, i)
            }
            (Setup::Roller(_), Backend::Replay(data)) => {
                let loc = location_of_offset_mm(s.cylinder_x_mm - pose.position_mm.x);
                let l = data.grid().nearest_location(loc);
                s.draw_replay(l, 0)
            }
        };
        result.map_err(|e| sim_err(&name, e))
    }
}

impl SimWorld {
    /// Number of taps recorded so far. Tap `k`'s noise is drawn from a stream derived from
    /// (seed, k), so a collection resumed after a crash continues the exact noise sequence of an
    /// uninterrupted run once the count is restored with [`SimWorld::set_tap_count`].
    pub fn tap_count(&self) -> u64 {
        lock(&self.state).n_taps
    }

    /// Restores the tap counter (see [`SimWorld::tap_count`]).
    pub fn set_tap_count(&self, n_taps: u64) {
        lock(&self.state).n_taps = n_taps;
    }
}
