//! ROS 2 message types, their `.msg` definitions and their CDR encoding.
//!
//! The standard types (`builtin_interfaces`, `std_msgs`, `geometry_msgs`, `sensor_msgs`) are
//! written here from their published field lists; the project's own types are the `.msg` files
//! of the ROS 2 package `ros/activetouch_msgs` in this repository, included verbatim, so the
//! package a ROS 2 workspace builds and the schema this crate writes cannot drift apart.
//!
//! Units follow REP-103: metres, radians, unit quaternions. The project's own boundary is
//! millimetres and degrees; [`crate::convert`] converts between the two.

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// A message type's name, `.msg` text and the types that text refers to.
#[derive(Debug, Clone, Copy)]
pub struct Definition {
    /// `package/msg/Name`, as rosbag2 names schemas.
    pub name: &'static str,
    pub text: &'static str,
    pub dependencies: &'static [Definition],
}

impl Definition {
    /// `package/Name`, as the `MSG:` lines of a concatenated definition spell it.
    pub fn short_name(&self) -> String {
        self.name.replacen("/msg/", "/", 1)
    }

    /// The `ros2msg` schema: this type's text, then every type it depends on (each once, in
    /// depth-first order) after a line of 80 `=` and a `MSG: package/Name` line, as rosbag2
    /// writes it into MCAP files.
    pub fn schema_text(&self) -> String {
        let mut seen: Vec<&'static str> = Vec::new();
        let mut order: Vec<Definition> = Vec::new();
        fn visit(d: &Definition, seen: &mut Vec<&'static str>, order: &mut Vec<Definition>) {
            for dep in d.dependencies {
                if !seen.contains(&dep.name) {
                    seen.push(dep.name);
                    order.push(*dep);
                    visit(dep, seen, order);
                }
            }
        }
        visit(self, &mut seen, &mut order);
        let mut out = String::from(self.text.trim_end());
        out.push('\n');
        for dep in order {
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&dep.short_name());
            out.push('\n');
            out.push_str(dep.text.trim_end());
            out.push('\n');
        }
        out
    }
}

/// A ROS 2 message this crate can encode and decode as CDR.
pub trait RosMessage: Sized {
    const DEFINITION: Definition;

    /// Writes the fields (no encapsulation header) in declaration order.
    fn write(&self, w: &mut CdrWriter);
    /// Reads the fields written by [`RosMessage::write`].
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;

    /// The whole CDR message, encapsulation header included.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }

    /// Decodes a whole CDR message; bytes left over (beyond alignment padding) are an error.
    fn from_cdr(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        let m = Self::read(&mut r)?;
        r.finish()?;
        Ok(m)
    }
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the UNIX epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch; times before it count as 0.
    pub fn as_nanos(&self) -> u64 {
        (self.sec.max(0) as u64) * 1_000_000_000 + self.nanosec as u64
    }
}

impl RosMessage for Time {
    const DEFINITION: Definition = Definition {
        name: "builtin_interfaces/msg/Time",
        text: "int32 sec\nuint32 nanosec\n",
        dependencies: &[],
    };
    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let sec = r.i32("stamp.sec")?;
        let nanosec = r.u32("stamp.nanosec")?;
        if nanosec >= 1_000_000_000 {
            return Err(CdrError::Invalid {
                field: "stamp.nanosec",
                message: format!("{nanosec} is not below 10^9"),
            });
        }
        Ok(Self { sec, nanosec })
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl RosMessage for Header {
    const DEFINITION: Definition = Definition {
        name: "std_msgs/msg/Header",
        text: "builtin_interfaces/Time stamp\nstring frame_id\n",
        dependencies: &[Time::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time::read(r)?,
            frame_id: r.string("header.frame_id")?,
        })
    }
}

macro_rules! xyz_message {
    ($ty:ident, $name:literal, $t:ty, $ros:literal, $w:ident) => {
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $ty {
            pub x: $t,
            pub y: $t,
            pub z: $t,
        }

        impl RosMessage for $ty {
            const DEFINITION: Definition = Definition {
                name: $name,
                text: concat!($ros, " x\n", $ros, " y\n", $ros, " z\n"),
                dependencies: &[],
            };
            fn write(&self, w: &mut CdrWriter) {
                w.$w(self.x);
                w.$w(self.y);
                w.$w(self.z);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                Ok(Self {
                    x: r.$w(concat!(stringify!($ty), ".x"))?,
                    y: r.$w(concat!(stringify!($ty), ".y"))?,
                    z: r.$w(concat!(stringify!($ty), ".z"))?,
                })
            }
        }
    };
}

xyz_message!(Point, "geometry_msgs/msg/Point", f64, "float64", f64);
xyz_message!(Vector3, "geometry_msgs/msg/Vector3", f64, "float64", f64);
xyz_message!(Point32, "geometry_msgs/msg/Point32", f32, "float32", f32);

/// `geometry_msgs/msg/Quaternion` (x, y, z, w on the wire).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl RosMessage for Quaternion {
    const DEFINITION: Definition = Definition {
        name: "geometry_msgs/msg/Quaternion",
        text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        dependencies: &[],
    };
    fn write(&self, w: &mut CdrWriter) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
        w.f64(self.w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            x: r.f64("orientation.x")?,
            y: r.f64("orientation.y")?,
            z: r.f64("orientation.z")?,
            w: r.f64("orientation.w")?,
        })
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

impl RosMessage for Pose {
    const DEFINITION: Definition = Definition {
        name: "geometry_msgs/msg/Pose",
        text: "Point position\nQuaternion orientation\n",
        dependencies: &[Point::DEFINITION, Quaternion::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.position.write(w);
        self.orientation.write(w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            position: Point::read(r)?,
            orientation: Quaternion::read(r)?,
        })
    }
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

impl RosMessage for PoseStamped {
    const DEFINITION: Definition = Definition {
        name: "geometry_msgs/msg/PoseStamped",
        text: "std_msgs/Header header\nPose pose\n",
        dependencies: &[Header::DEFINITION, Pose::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        self.pose.write(w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            pose: Pose::read(r)?,
        })
    }
}

/// `geometry_msgs/msg/PolygonStamped`: a closed outline (the vision contour, the object).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PolygonStamped {
    pub header: Header,
    pub points: Vec<Point32>,
}

const POLYGON: Definition = Definition {
    name: "geometry_msgs/msg/Polygon",
    text: "Point32[] points\n",
    dependencies: &[Point32::DEFINITION],
};

impl RosMessage for PolygonStamped {
    const DEFINITION: Definition = Definition {
        name: "geometry_msgs/msg/PolygonStamped",
        text: "std_msgs/Header header\nPolygon polygon\n",
        dependencies: &[Header::DEFINITION, POLYGON],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.sequence_len(self.points.len());
        for p in &self.points {
            p.write(w);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let n = r.sequence_len("polygon.points", 12)?;
        let points = (0..n).map(|_| Point32::read(r)).collect::<Result<_, _>>()?;
        Ok(Self { header, points })
    }
}

/// `sensor_msgs/msg/Image`: camera frames; depth as `16UC1` in millimetres (REP-118).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    /// `mono8`, `16UC1`, … (sensor_msgs/image_encodings).
    pub encoding: String,
    pub is_bigendian: u8,
    /// Row length in bytes.
    pub step: u32,
    pub data: Vec<u8>,
}

impl RosMessage for Image {
    const DEFINITION: Definition = Definition {
        name: "sensor_msgs/msg/Image",
        text: "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
        dependencies: &[Header::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes_seq(&self.data);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let m = Self {
            header: Header::read(r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes_seq("data")?,
        };
        if m.data.len() as u64 != m.step as u64 * m.height as u64 {
            return Err(CdrError::Invalid {
                field: "data",
                message: format!(
                    "{} bytes, but step {} x height {}",
                    m.data.len(),
                    m.step,
                    m.height
                ),
            });
        }
        Ok(m)
    }
}

macro_rules! project_msg {
    ($file:literal) => {
        include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../ros/activetouch_msgs/msg/",
            $file
        ))
    };
}

/// `activetouch_msgs/msg/TrueEdge`: ground truth near a point (simulation only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueEdge {
    pub signed_distance: f64,
    pub tangent: f64,
    pub nearest: Point,
}

impl RosMessage for TrueEdge {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/TrueEdge",
        text: project_msg!("TrueEdge.msg"),
        dependencies: &[Point::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        w.f64(self.signed_distance);
        w.f64(self.tangent);
        self.nearest.write(w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            signed_distance: r.f64("truth.signed_distance")?,
            tangent: r.f64("truth.tangent")?,
            nearest: Point::read(r)?,
        })
    }
}

/// `activetouch_msgs/msg/Tap`: one tap as the sensor recorded it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tap {
    pub header: Header,
    pub index: u32,
    pub sensor: String,
    pub pose: Pose,
    pub n_samples: u32,
    pub n_dims: u32,
    /// Shared with the tap it was made from: recording a tap does not copy its values.
    pub values: std::sync::Arc<Vec<f32>>,
}

impl RosMessage for Tap {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/Tap",
        text: project_msg!("Tap.msg"),
        dependencies: &[Header::DEFINITION, Pose::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.index);
        w.string(&self.sensor);
        self.pose.write(w);
        w.u32(self.n_samples);
        w.u32(self.n_dims);
        w.f32_seq(&self.values);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let m = Self {
            header: Header::read(r)?,
            index: r.u32("index")?,
            sensor: r.string("sensor")?,
            pose: Pose::read(r)?,
            n_samples: r.u32("n_samples")?,
            n_dims: r.u32("n_dims")?,
            values: std::sync::Arc::new(r.f32_seq("values")?),
        };
        if m.values.len() as u64 != m.n_samples as u64 * m.n_dims as u64 {
            return Err(CdrError::Invalid {
                field: "values",
                message: format!(
                    "{} values, but n_samples {} x n_dims {}",
                    m.values.len(),
                    m.n_samples,
                    m.n_dims
                ),
            });
        }
        Ok(m)
    }
}

/// `activetouch_msgs/msg/FollowStep`: one tap of an edge-following run's log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FollowStep {
    pub header: Header,
    pub tap: u32,
    pub commanded: Point,
    pub sensor: Point,
    pub radial_estimate: f64,
    pub map_angle: f64,
    pub confidence: f64,
    pub believed_edge: Point,
    pub decided: bool,
    pub move_: Vector3,
    pub has_truth: bool,
    pub truth: TrueEdge,
}

impl RosMessage for FollowStep {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/FollowStep",
        text: project_msg!("FollowStep.msg"),
        dependencies: &[
            Header::DEFINITION,
            Point::DEFINITION,
            Vector3::DEFINITION,
            TrueEdge::DEFINITION,
        ],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.tap);
        self.commanded.write(w);
        self.sensor.write(w);
        w.f64(self.radial_estimate);
        w.f64(self.map_angle);
        w.f64(self.confidence);
        self.believed_edge.write(w);
        w.bool(self.decided);
        self.move_.write(w);
        w.bool(self.has_truth);
        self.truth.write(w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            tap: r.u32("tap")?,
            commanded: Point::read(r)?,
            sensor: Point::read(r)?,
            radial_estimate: r.f64("radial_estimate")?,
            map_angle: r.f64("map_angle")?,
            confidence: r.f64("confidence")?,
            believed_edge: Point::read(r)?,
            decided: r.bool("decided")?,
            move_: Vector3::read(r)?,
            has_truth: r.bool("has_truth")?,
            truth: TrueEdge::read(r)?,
        })
    }
}

/// `activetouch_msgs/msg/Decision`: a decision of an edge-following run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decision {
    pub header: Header,
    pub tap: u32,
    pub sensor: Point,
    pub angle: f64,
    pub probability: f64,
    pub radial_estimate: f64,
    pub taps: u32,
    pub forced: bool,
    pub has_truth: bool,
    pub truth: TrueEdge,
    pub angle_error: f64,
    pub radial_error: f64,
}

impl RosMessage for Decision {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/Decision",
        text: project_msg!("Decision.msg"),
        dependencies: &[Header::DEFINITION, Point::DEFINITION, TrueEdge::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.tap);
        self.sensor.write(w);
        w.f64(self.angle);
        w.f64(self.probability);
        w.f64(self.radial_estimate);
        w.u32(self.taps);
        w.bool(self.forced);
        w.bool(self.has_truth);
        self.truth.write(w);
        w.f64(self.angle_error);
        w.f64(self.radial_error);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            tap: r.u32("tap")?,
            sensor: Point::read(r)?,
            angle: r.f64("angle")?,
            probability: r.f64("probability")?,
            radial_estimate: r.f64("radial_estimate")?,
            taps: r.u32("taps")?,
            forced: r.bool("forced")?,
            has_truth: r.bool("has_truth")?,
            truth: TrueEdge::read(r)?,
            angle_error: r.f64("angle_error")?,
            radial_error: r.f64("radial_error")?,
        })
    }
}

/// `activetouch_msgs/msg/Belief`: the belief's marginals (or a prior's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Belief {
    pub header: Header,
    pub tap: u32,
    pub locations: Vec<f64>,
    pub identities: Vec<f64>,
    pub location_marginal: Vec<f64>,
    pub identity_marginal: Vec<f64>,
}

impl RosMessage for Belief {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/Belief",
        text: project_msg!("Belief.msg"),
        dependencies: &[Header::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.tap);
        w.f64_seq(&self.locations);
        w.f64_seq(&self.identities);
        w.f64_seq(&self.location_marginal);
        w.f64_seq(&self.identity_marginal);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            tap: r.u32("tap")?,
            locations: r.f64_seq("locations")?,
            identities: r.f64_seq("identities")?,
            location_marginal: r.f64_seq("location_marginal")?,
            identity_marginal: r.f64_seq("identity_marginal")?,
        })
    }
}

/// `activetouch_msgs/msg/TrajectoryStep`: one step of a manipulation run's log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryStep {
    pub header: Header,
    pub step: u32,
    pub time_from_start: f64,
    pub target: f64,
    pub commanded: f64,
    pub believed: f64,
    pub true_location: f64,
    pub move_classes: i64,
    pub map_probability: f64,
    pub credible_90_low: f64,
    pub credible_90_high: f64,
}

impl RosMessage for TrajectoryStep {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/TrajectoryStep",
        text: project_msg!("TrajectoryStep.msg"),
        dependencies: &[Header::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.step);
        w.f64(self.time_from_start);
        w.f64(self.target);
        w.f64(self.commanded);
        w.f64(self.believed);
        w.f64(self.true_location);
        w.i64(self.move_classes);
        w.f64(self.map_probability);
        w.f64(self.credible_90_low);
        w.f64(self.credible_90_high);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            step: r.u32("step")?,
            time_from_start: r.f64("time_from_start")?,
            target: r.f64("target")?,
            commanded: r.f64("commanded")?,
            believed: r.f64("believed")?,
            true_location: r.f64("true_location")?,
            move_classes: r.i64("move_classes")?,
            map_probability: r.f64("map_probability")?,
            credible_90_low: r.f64("credible_90_low")?,
            credible_90_high: r.f64("credible_90_high")?,
        })
    }
}

/// `activetouch_msgs/msg/RunStatus`: how a run ended.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunStatus {
    pub header: Header,
    pub command: String,
    pub status: String,
    pub reason: String,
    pub error: String,
    pub n_taps: u32,
    pub n_decisions: u32,
}

impl RosMessage for RunStatus {
    const DEFINITION: Definition = Definition {
        name: "activetouch_msgs/msg/RunStatus",
        text: project_msg!("RunStatus.msg"),
        dependencies: &[Header::DEFINITION],
    };
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string(&self.command);
        w.string(&self.status);
        w.string(&self.reason);
        w.string(&self.error);
        w.u32(self.n_taps);
        w.u32(self.n_decisions);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            command: r.string("command")?,
            status: r.string("status")?,
            reason: r.string("reason")?,
            error: r.string("error")?,
            n_taps: r.u32("n_taps")?,
            n_decisions: r.u32("n_decisions")?,
        })
    }
}
