//! Setup files: one TOML document describing a rig — robot, sensor, class grid, tap motion,
//! camera and (for simulation) the object — read with serde and validated with errors that name
//! the offending key.
//!
//! ```toml
//! name = "TacTip on an IRB 120, exploration paper"
//! seed = 1
//!
//! [robot]
//! kind = "sim"                 # sim | rapid | egm
//! address = "127.0.0.1:5000"   # rapid/egm only
//! tool = [0, 0, 101, 1, 0, 0, 0]          # x, y, z mm, qw, qx, qy, qz
//! work_object = [400, 0, 60, 0, 0, 1, 0]
//! speed = { linear_mm_s = 20, angular_deg_s = 20 }
//!
//! [robot.safety]              # activetouch_devices::SafetyEnvelope
//! min_mm = [-60, -60, -10]
//! max_mm = [60, 60, 30]
//! z_floor_mm = -6
//! max_step_mm = 10
//! max_rotation_deg = 360
//! max_linear_speed_mm_s = 50
//! policy = "refuse"            # refuse | clamp
//!
//! [sensor]
//! kind = "tactip-edge"         # tactip-edge | icub-edge | tactip-roller (simulated), tactip-camera, icub-can
//! device = "/dev/video0"       # hardware only
//!
//! [grid]
//! locations = { start_mm = -10, step_mm = 1, count = 20 }
//! identities = { start_deg = 0, step_deg = 20, count = 18 }
//! repeats = 5
//!
//! [tap]
//! approach_height_mm = 5
//! press_depth_mm = 3
//! n_samples = 25
//!
//! [rig]                        # where the training edge is, in the work object
//! edge_origin_mm = [0, 0]
//! edge_normal_deg = 90         # direction in which the location value grows (onto the object)
//! location_origin_mm = 0       # location value with the sensor centre on the edge
//! ```

use activetouch_devices::{Pose, SafetyEnvelope, Speed, TapMotion};
use activetouch_perception::ClassGrid;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("{path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: `{key}` {message}")]
    Invalid {
        path: String,
        key: String,
        message: String,
    },
}

/// A whole rig, as read from a setup file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setup {
    /// Free-form name written into run directories.
    #[serde(default)]
    pub name: String,
    /// Seed for everything random (simulated noise, Monte Carlo).
    #[serde(default)]
    pub seed: u64,
    pub robot: RobotSetup,
    pub sensor: SensorSetup,
    pub grid: GridSetup,
    #[serde(default)]
    pub tap: TapMotion,
    #[serde(default)]
    pub rig: RigSetup,
    #[serde(default)]
    pub camera: Option<CameraSetup>,
    /// Object under the sensor for simulated robots: `disk:radius=20`, `ellipse:a=30,b=20`, a JSON
    /// outline path, or `edge` (a straight edge, the training stimulus).
    #[serde(default)]
    pub object: Option<String>,
    /// Flags for `activetouch train --setup` (keys are the long flag names, e.g. `bins = 100`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train: Option<toml::Table>,
    /// Flags for `activetouch likelihood --setup`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub likelihood: Option<toml::Table>,
    /// Flags for `activetouch validate --setup` (e.g. `mode = "active"`, `thresholds = [0.5, 0.8]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validate: Option<toml::Table>,
    /// Flags for `activetouch follow --setup` (e.g. `gain = 1`, `object = "disk:radius=20"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub follow: Option<toml::Table>,
    /// Flags for `activetouch manipulate --setup` (e.g. `alpha = 0.95`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub manipulate: Option<toml::Table>,
    /// Flags for `activetouch collect --setup` (e.g. `max_taps = 50`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collect: Option<toml::Table>,
}

impl Setup {
    /// The `[<command>]` table of flags, if the setup has one.
    pub fn command_table(&self, command: &str) -> Option<&toml::Table> {
        match command {
            "train" => self.train.as_ref(),
            "likelihood" => self.likelihood.as_ref(),
            "validate" => self.validate.as_ref(),
            "follow" => self.follow.as_ref(),
            "manipulate" => self.manipulate.as_ref(),
            "collect" => self.collect.as_ref(),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotKind {
    Sim,
    Rapid,
    Egm,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSetup {
    pub kind: RobotKind,
    /// `host:port` of the RAPID server or the EGM listening address, or a whole robot URL
    /// (`egm://0.0.0.0:6510?realtime=80`); see [`RobotSetup::url`].
    #[serde(default)]
    pub address: Option<String>,
    /// Tool frame `x, y, z, qw, qx, qy, qz` (mm, scalar-first quaternion).
    #[serde(default = "identity_wire")]
    pub tool: [f64; 7],
    /// Work object `x, y, z, qw, qx, qy, qz`.
    #[serde(default = "identity_wire")]
    pub work_object: [f64; 7],
    #[serde(default = "default_speed")]
    pub speed: Speed,
    /// The envelope every command is checked against (`activetouch_devices::SafetyEnvelope`).
    #[serde(default)]
    pub safety: SafetyEnvelope,
}

impl RobotSetup {
    /// The robot URL of a hardware robot (`rapid://…`, `egm://…`), from `address` given as
    /// `host:port` (the scheme from `kind`) or as a whole URL (kept, options such as
    /// `?realtime=80` included); `None` for the simulated robot or without an address.
    pub fn url(&self) -> Option<String> {
        let scheme = match self.kind {
            RobotKind::Sim => return None,
            RobotKind::Rapid => "rapid",
            RobotKind::Egm => "egm",
        };
        let address = self.address.as_deref()?;
        Some(if address.contains("://") {
            address.to_string()
        } else {
            format!("{scheme}://{address}")
        })
    }
}

fn identity_wire() -> [f64; 7] {
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
}

fn default_speed() -> Speed {
    Speed {
        linear_mm_s: 20.0,
        angular_deg_s: 20.0,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// Simulated 127-pin TacTip (exploration paper).
    TactipEdge,
    /// Simulated 12-taxel iCub fingertip (angle/position paper).
    IcubEdge,
    /// Simulated 18-pin TacTip over a rolling cylinder (manipulation paper).
    TactipRoller,
    /// A real TacTip camera (needs the `opencv` feature, or a PNG frame directory as `device`).
    TactipCamera,
    /// A real iCub fingertip on SocketCAN (needs the `socketcan` feature).
    IcubCan,
}

impl SensorKind {
    /// Every kind, in the order messages list them.
    pub const ALL: [SensorKind; 5] = [
        SensorKind::TactipEdge,
        SensorKind::IcubEdge,
        SensorKind::TactipRoller,
        SensorKind::TactipCamera,
        SensorKind::IcubCan,
    ];

    /// The name setup files use (`tactip-edge`, …, `icub-can`).
    pub fn name(self) -> &'static str {
        match self {
            SensorKind::TactipEdge => "tactip-edge",
            SensorKind::IcubEdge => "icub-edge",
            SensorKind::TactipRoller => "tactip-roller",
            SensorKind::TactipCamera => "tactip-camera",
            SensorKind::IcubCan => "icub-can",
        }
    }

    /// A device rather than a simulated sensor.
    pub fn is_hardware(self) -> bool {
        matches!(self, SensorKind::TactipCamera | SensorKind::IcubCan)
    }

    /// The simulated sensor of the same kind: a device's simulated counterpart, a simulated
    /// sensor itself.
    pub fn simulated(self) -> SensorKind {
        match self {
            SensorKind::TactipCamera => SensorKind::TactipEdge,
            SensorKind::IcubCan => SensorKind::IcubEdge,
            other => other,
        }
    }
}

impl std::fmt::Display for SensorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SensorKind {
    type Err = String;
    /// A name as setup files and `--sensor` write it; an unknown one lists them all.
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
                format!(
                    "unknown sensor `{s}` (expected one of {})",
                    names.join(", ")
                )
            })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSetup {
    pub kind: SensorKind,
    #[serde(default)]
    pub device: Option<String>,
    /// Pins (TacTip) or taxels (iCub) expected from the device.
    #[serde(default)]
    pub elements: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocationAxis {
    pub start_mm: f64,
    pub step_mm: f64,
    pub count: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentityAxis {
    pub start_deg: f64,
    pub step_deg: f64,
    pub count: usize,
}

impl Default for IdentityAxis {
    fn default() -> Self {
        Self {
            start_deg: 0.0,
            step_deg: 0.0,
            count: 1,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSetup {
    pub locations: LocationAxis,
    #[serde(default)]
    pub identities: IdentityAxis,
    /// Taps per class (the angle/position paper: 5 taps at 0.2 mm steps per 1 mm class).
    #[serde(default = "one")]
    pub repeats: usize,
    /// Spread the repeats of a class evenly over its width instead of tapping one point
    /// (the angle/position paper's 0.2 mm sub-steps).
    #[serde(default)]
    pub substeps: bool,
}

fn one() -> usize {
    1
}

/// Where the training stimulus is: a straight edge through `edge_origin_mm`. A tap of location
/// value v puts the sensor at `edge_origin + (v − location_origin_mm)·n`, with n the unit vector
/// at `edge_normal_deg` (pointing onto the object for edge grids); an identity class θ turns the
/// sensor so the edge is seen at angle θ in the sensor frame (see `collect::rig_pose`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigSetup {
    #[serde(default)]
    pub edge_origin_mm: [f64; 2],
    #[serde(default = "ninety")]
    pub edge_normal_deg: f64,
    /// The location value at which the sensor centre is on the edge (mm).
    #[serde(default)]
    pub location_origin_mm: f64,
}

fn ninety() -> f64 {
    90.0
}

impl Default for RigSetup {
    fn default() -> Self {
        Self {
            edge_origin_mm: [0.0, 0.0],
            edge_normal_deg: 90.0,
            location_origin_mm: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSetup {
    /// `kinect2` or explicit `{ width, height, fx, fy, cx, cy }`.
    pub intrinsics: IntrinsicsSetup,
    /// Camera pose in the work object: `x, y, z, qw, qx, qy, qz`.
    pub extrinsics: [f64; 7],
    /// Depth source: `sim`, a 16-bit PNG path, or `kinect2` (feature `kinect2`).
    #[serde(default)]
    pub source: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum IntrinsicsSetup {
    Named(String),
    Explicit {
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    },
}

impl Setup {
    /// Reads and validates a setup file.
    pub fn load(path: &Path) -> Result<Self, SetupError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SetupError::Read {
            path: shown.clone(),
            source,
        })?;
        Self::parse(&text, &shown)
    }

    /// Parses and validates setup text; `origin` names the source in error messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, SetupError> {
        let setup: Setup = toml::from_str(text).map_err(|e| {
            let mut message = e.to_string();
            // a file of command tables alone, say: name what a setup is
            if let Some(table) = ["robot", "sensor", "grid"]
                .into_iter()
                .find(|t| message.contains(&format!("missing field `{t}`")))
            {
                message.push_str(&format!(
                    "\na setup describes the whole rig — [robot], [sensor], [grid] and so on — \
                     besides any command tables; this one has no [{table}] (examples: \
                     fixtures/setups/)"
                ));
            }
            SetupError::Parse {
                path: origin.to_string(),
                message,
            }
        })?;
        setup.validate(origin)?;
        Ok(setup)
    }

    /// Checks every value that serde cannot: finite numbers, positive sizes, consistent boxes.
    pub fn validate(&self, origin: &str) -> Result<(), SetupError> {
        let invalid = |key: &str, message: String| SetupError::Invalid {
            path: origin.to_string(),
            key: key.to_string(),
            message,
        };
        let r = &self.robot;
        if matches!(r.kind, RobotKind::Rapid | RobotKind::Egm) && r.address.is_none() {
            return Err(invalid(
                "robot.address",
                "is required for rapid and egm robots (e.g. \"192.168.125.1:5000\")".into(),
            ));
        }
        if Pose::from_wire(r.tool).is_none() {
            return Err(invalid(
                "robot.tool",
                "must be 7 finite numbers with a non-zero quaternion".into(),
            ));
        }
        if Pose::from_wire(r.work_object).is_none() {
            return Err(invalid(
                "robot.work_object",
                "must be 7 finite numbers with a non-zero quaternion".into(),
            ));
        }
        if !(r.speed.linear_mm_s > 0.0 && r.speed.linear_mm_s.is_finite()) {
            return Err(invalid(
                "robot.speed.linear_mm_s",
                "must be positive".into(),
            ));
        }
        if !(r.speed.angular_deg_s > 0.0 && r.speed.angular_deg_s.is_finite()) {
            return Err(invalid(
                "robot.speed.angular_deg_s",
                "must be positive".into(),
            ));
        }
        let s = &r.safety;
        s.validate()
            .map_err(|e| invalid("robot.safety", e.to_string()))?;
        if r.speed.linear_mm_s > s.max_linear_speed_mm_s {
            return Err(invalid(
                "robot.speed.linear_mm_s",
                format!(
                    "{} exceeds robot.safety.max_linear_speed_mm_s = {}",
                    r.speed.linear_mm_s, s.max_linear_speed_mm_s
                ),
            ));
        }
        if matches!(
            self.sensor.kind,
            SensorKind::TactipCamera | SensorKind::IcubCan
        ) && self.sensor.device.is_none()
        {
            return Err(invalid(
                "sensor.device",
                "is required for hardware sensors".into(),
            ));
        }
        let g = &self.grid;
        if g.locations.count == 0 {
            return Err(invalid("grid.locations.count", "must be at least 1".into()));
        }
        if !(g.locations.step_mm.is_finite() && g.locations.start_mm.is_finite())
            || (g.locations.count > 1 && g.locations.step_mm <= 0.0)
        {
            return Err(invalid(
                "grid.locations.step_mm",
                "must be finite and positive".into(),
            ));
        }
        if g.identities.count == 0 {
            return Err(invalid(
                "grid.identities.count",
                "must be at least 1".into(),
            ));
        }
        if !(g.identities.step_deg.is_finite() && g.identities.start_deg.is_finite())
            || (g.identities.count > 1 && g.identities.step_deg <= 0.0)
        {
            return Err(invalid(
                "grid.identities.step_deg",
                "must be finite and positive".into(),
            ));
        }
        if g.repeats == 0 {
            return Err(invalid("grid.repeats", "must be at least 1".into()));
        }
        // counts are the file's claims: refuse a grid too large to plan before allocating it
        const MAX_PLANNED_TAPS: usize = 1 << 26;
        let taps = g
            .locations
            .count
            .checked_mul(g.identities.count)
            .and_then(|c| c.checked_mul(g.repeats));
        if taps.is_none_or(|t| t > MAX_PLANNED_TAPS) {
            return Err(invalid(
                "grid",
                format!(
                    "{} locations × {} identities × {} repeats is more than the {MAX_PLANNED_TAPS} \
                     taps a collection can plan",
                    g.locations.count, g.identities.count, g.repeats
                ),
            ));
        }
        self.tap
            .validate()
            .map_err(|e| invalid("tap", e.to_string()))?;
        if !(self.rig.edge_origin_mm.iter().all(|v| v.is_finite())
            && self.rig.edge_normal_deg.is_finite()
            && self.rig.location_origin_mm.is_finite())
        {
            return Err(invalid(
                "rig",
                "edge_origin_mm, edge_normal_deg and location_origin_mm must be finite".into(),
            ));
        }
        if let Some(camera) = &self.camera {
            if let IntrinsicsSetup::Named(name) = &camera.intrinsics {
                if name != "kinect2" {
                    return Err(invalid(
                        "camera.intrinsics",
                        format!("unknown preset `{name}` (known: kinect2, or give width/height/fx/fy/cx/cy)"),
                    ));
                }
            }
            if Pose::from_wire(camera.extrinsics).is_none() {
                return Err(invalid(
                    "camera.extrinsics",
                    "must be 7 finite numbers with a non-zero quaternion".into(),
                ));
            }
        }
        self.class_grid()
            .map_err(|e| invalid("grid", e.to_string()))?;
        Ok(())
    }

    /// The perceptual class grid the setup describes.
    pub fn class_grid(&self) -> Result<ClassGrid, activetouch_perception::PerceptionError> {
        let l = self.grid.locations;
        let i = self.grid.identities;
        ClassGrid::new(
            (0..l.count)
                .map(|k| l.start_mm + k as f64 * l.step_mm)
                .collect(),
            (0..i.count)
                .map(|k| i.start_deg + k as f64 * i.step_deg)
                .collect(),
        )
    }

    /// A stable fingerprint of everything that determines the collected data.
    pub fn fingerprint(&self) -> String {
        let json = serde_json::to_vec(self).expect("setup serialises");
        format!("{:08x}-{}", crate::journal::crc32(&json), json.len())
    }
}
