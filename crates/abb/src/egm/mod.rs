//! ABB Externally Guided Motion (EGM): the wire messages, the sensor-side session logic and the
//! UDP client ([`EgmClient`], [`EgmRobot`]).
//!
//! The controller sends an `EgmRobot` every cycle (4 ms at 250 Hz); the sensor answers each one
//! with an `EgmSensor` carrying the position target (Cartesian position guidance). The schema is
//! the project's own proto2 description in `proto/egm.proto`, compiled by `build.rs` with protox
//! and prost-build (no system `protoc`).

mod client;
mod realtime;
mod session;
mod stats;

pub use client::{
    EgmClient, EgmConfig, EgmCounters, EgmLinkReport, EgmMonitor, EgmRobot, EgmRobotState,
    LinkState,
};
pub use realtime::RealtimeStatus;
pub use session::{Readiness, SessionEvent, SessionTracker, SessionVerdict};
pub use stats::LatencyHistogram;

/// The generated prost types for package `abb.egm`.
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/abb.egm.rs"));
}

use activetouch_devices::Pose;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use prost::Message;

/// Why a datagram is not a usable EGM message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EgmDecodeError {
    #[error("not a valid protobuf EgmRobot/EgmSensor message: {0}")]
    Protobuf(String),
    #[error("message has no header or no seqno")]
    NoHeader,
    #[error("message carries a non-finite number in {0}")]
    NonFinite(&'static str),
}

/// Decodes an `EgmRobot` datagram (controller → sensor).
pub fn decode_robot(bytes: &[u8]) -> Result<proto::EgmRobot, EgmDecodeError> {
    let msg =
        proto::EgmRobot::decode(bytes).map_err(|e| EgmDecodeError::Protobuf(e.to_string()))?;
    if msg.header.as_ref().and_then(|h| h.seqno).is_none() {
        return Err(EgmDecodeError::NoHeader);
    }
    if let Some(pose) = msg.feed_back.as_ref().and_then(|f| f.cartesian.as_ref()) {
        if !egm_pose_is_finite(pose) {
            return Err(EgmDecodeError::NonFinite("feedBack.cartesian"));
        }
    }
    Ok(msg)
}

/// Decodes an `EgmSensor` datagram (sensor → controller).
pub fn decode_sensor(bytes: &[u8]) -> Result<proto::EgmSensor, EgmDecodeError> {
    let msg =
        proto::EgmSensor::decode(bytes).map_err(|e| EgmDecodeError::Protobuf(e.to_string()))?;
    if msg.header.as_ref().and_then(|h| h.seqno).is_none() {
        return Err(EgmDecodeError::NoHeader);
    }
    if let Some(pose) = msg.planned.as_ref().and_then(|p| p.cartesian.as_ref()) {
        if !egm_pose_is_finite(pose) {
            return Err(EgmDecodeError::NonFinite("planned.cartesian"));
        }
    }
    Ok(msg)
}

fn egm_pose_is_finite(pose: &proto::EgmPose) -> bool {
    let pos_ok = pose
        .pos
        .as_ref()
        .is_none_or(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
    let q_ok = pose
        .orient
        .as_ref()
        .is_none_or(|q| [q.u0, q.u1, q.u2, q.u3].iter().all(|v| v.is_finite()));
    let e_ok = pose
        .euler
        .as_ref()
        .is_none_or(|e| e.x.is_finite() && e.y.is_finite() && e.z.is_finite());
    pos_ok && q_ok && e_ok
}

/// A [`Pose`] as an `EgmPose` (position + scalar-first quaternion, no Euler angles).
pub fn pose_to_egm(pose: &Pose) -> proto::EgmPose {
    let q = pose.orientation.quaternion();
    proto::EgmPose {
        pos: Some(proto::EgmCartesian {
            x: pose.position_mm.x,
            y: pose.position_mm.y,
            z: pose.position_mm.z,
        }),
        orient: Some(proto::EgmQuaternion {
            u0: q.w,
            u1: q.i,
            u2: q.j,
            u3: q.k,
        }),
        euler: None,
    }
}

/// An `EgmPose` as a [`Pose`]. Euler angles (degrees, x-y-z, as ABB applies them) win over the
/// quaternion when both are present; a pose without a position, or with a zero quaternion, is
/// `None`. A missing orientation is taken as identity.
pub fn pose_from_egm(pose: &proto::EgmPose) -> Option<Pose> {
    if !egm_pose_is_finite(pose) {
        return None;
    }
    let p = pose.pos.as_ref()?;
    let orientation = if let Some(e) = &pose.euler {
        // ABB's EGM Euler angles are rotations about the fixed x, then y, then z axes.
        UnitQuaternion::from_euler_angles(e.x.to_radians(), e.y.to_radians(), e.z.to_radians())
    } else if let Some(q) = &pose.orient {
        let q = Quaternion::new(q.u0, q.u1, q.u2, q.u3);
        if q.norm() < 1e-9 {
            return None;
        }
        UnitQuaternion::from_quaternion(q)
    } else {
        UnitQuaternion::identity()
    };
    Some(Pose {
        position_mm: Vector3::new(p.x, p.y, p.z),
        orientation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trips_through_egm() {
        let pose = Pose {
            position_mm: Vector3::new(400.0, -20.0, 150.0),
            orientation: UnitQuaternion::from_euler_angles(0.1, 3.0, -0.2),
        };
        let back = pose_from_egm(&pose_to_egm(&pose)).unwrap();
        assert!((back.position_mm - pose.position_mm).norm() < 1e-12);
        assert!(back.orientation.angle_to(&pose.orientation) < 1e-12);
    }

    #[test]
    fn euler_wins_over_quaternion() {
        let mut egm = pose_to_egm(&Pose::from_xyz_mm(1.0, 2.0, 3.0));
        egm.euler = Some(proto::EgmEuler {
            x: 0.0,
            y: 0.0,
            z: 90.0,
        });
        let pose = pose_from_egm(&egm).unwrap();
        assert!((pose.orientation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn garbage_is_refused() {
        assert!(decode_robot(&[0x07, 1, 2, 3]).is_err());
        assert!(matches!(decode_robot(&[]), Err(EgmDecodeError::NoHeader)));
        assert!(decode_sensor(&[0xff; 16]).is_err());
    }

    #[test]
    fn repeated_doubles_are_unpacked_on_the_wire() {
        // proto2 repeated scalars are not packed: one key (field 1, wire type 1 = 0x09) per value.
        let joints = proto::EgmJoints {
            joints: vec![1.0, 2.0],
        };
        let bytes = joints.encode_to_vec();
        assert_eq!(bytes.len(), 18);
        assert_eq!(bytes[0], 0x09);
        assert_eq!(bytes[9], 0x09);
    }
}
