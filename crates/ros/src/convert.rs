//! The unit boundary between activetouch and ROS 2.
//!
//! activetouch speaks millimetres and degrees (as RAPID and EGM do); ROS 2 speaks
//! metres and radians (REP-103). Every message this crate writes is converted here, and only
//! here: positions ÷ 1000, angles × π/180, quaternions unchanged but reordered from the
//! project's scalar-first wire order `(qw, qx, qy, qz)` to ROS's `(x, y, z, w)`. Frames: poses
//! are in the robot's work object (`frame_id` [`WORK_OBJECT_FRAME`]), whose z is up from the
//! table top, right-handed as REP-103 asks; depth images are in the camera's optical frame
//! (REP-103's `_optical` suffix: x right, y down, z forward, as `activetouch-vision` has it).

use crate::msg::{Header, Image, Point, Point32, Pose, Quaternion, Time};
use activetouch_devices::{DepthFrame, Pose as DevicePose};
use nalgebra::{Quaternion as NQuaternion, UnitQuaternion, Vector3};

/// `frame_id` of every pose and outline: the robot's work object (the table-top frame).
pub const WORK_OBJECT_FRAME: &str = "work_object";
/// `frame_id` of depth frames: the depth camera's optical frame.
pub const CAMERA_OPTICAL_FRAME: &str = "depth_camera_optical";

pub fn m(mm: f64) -> f64 {
    mm / 1000.0
}

pub fn mm(m: f64) -> f64 {
    m * 1000.0
}

pub fn rad(deg: f64) -> f64 {
    deg.to_radians()
}

pub fn deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// `NaN` for a value the run log does not have (ROS messages have no optional fields).
pub fn or_nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

pub fn from_nan(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// A table-plane position (mm) as a point in metres with z = 0.
pub fn point_xy(p_mm: [f64; 2]) -> Point {
    Point {
        x: m(p_mm[0]),
        y: m(p_mm[1]),
        z: 0.0,
    }
}

pub fn xy_mm(p: &Point) -> [f64; 2] {
    [mm(p.x), mm(p.y)]
}

/// An outline in mm (table plane) as ROS polygon points in metres.
pub fn polygon(points_mm: &[[f64; 2]]) -> Vec<Point32> {
    points_mm
        .iter()
        .map(|p| Point32 {
            x: m(p[0]) as f32,
            y: m(p[1]) as f32,
            z: 0.0,
        })
        .collect()
}

/// A device pose (mm, scalar-first unit quaternion) as a ROS pose (m, x-y-z-w quaternion).
pub fn pose(p: &DevicePose) -> Pose {
    let q = p.orientation.quaternion();
    Pose {
        position: Point {
            x: m(p.position_mm.x),
            y: m(p.position_mm.y),
            z: m(p.position_mm.z),
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// A ROS pose back to a device pose; `None` for non-finite values or a zero quaternion.
pub fn device_pose(p: &Pose) -> Option<DevicePose> {
    let v = [
        p.position.x,
        p.position.y,
        p.position.z,
        p.orientation.w,
        p.orientation.x,
        p.orientation.y,
        p.orientation.z,
    ];
    if v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let q = NQuaternion::new(v[3], v[4], v[5], v[6]);
    if q.norm() < 1e-9 {
        return None;
    }
    Some(DevicePose {
        position_mm: Vector3::new(mm(v[0]), mm(v[1]), mm(v[2])),
        orientation: UnitQuaternion::from_quaternion(q),
    })
}

pub fn header(stamp_ns: u64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.to_string(),
    }
}

/// A depth frame as `sensor_msgs/Image` `16UC1`, millimetres, little-endian (REP-118; 0 is no
/// reading, as the project's depth frames have it).
pub fn depth_image(frame: &DepthFrame, stamp_ns: u64) -> Image {
    let mut data = Vec::with_capacity(frame.depth_mm.len() * 2);
    for d in &frame.depth_mm {
        data.extend_from_slice(&d.to_le_bytes());
    }
    Image {
        header: header(stamp_ns, CAMERA_OPTICAL_FRAME),
        height: frame.height,
        width: frame.width,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: frame.width * 2,
        data,
    }
}

/// A `16UC1` image back to a depth frame; other encodings and sizes that do not add up are
/// errors naming what is wrong.
pub fn depth_frame(image: &Image) -> Result<DepthFrame, String> {
    if image.encoding != "16UC1" {
        return Err(format!(
            "depth image encoding is {:?}, expected \"16UC1\"",
            image.encoding
        ));
    }
    let row = image.width as usize * 2;
    if (image.step as usize) < row {
        return Err(format!(
            "depth image step {} is less than 2 x width {}",
            image.step, image.width
        ));
    }
    if image.data.len() != image.step as usize * image.height as usize {
        return Err(format!(
            "depth image has {} bytes, expected step {} x height {}",
            image.data.len(),
            image.step,
            image.height
        ));
    }
    let mut depth_mm = Vec::with_capacity(image.width as usize * image.height as usize);
    for r in image.data.chunks_exact(image.step as usize) {
        for px in r[..row].chunks_exact(2) {
            let b = [px[0], px[1]];
            depth_mm.push(if image.is_bigendian != 0 {
                u16::from_be_bytes(b)
            } else {
                u16::from_le_bytes(b)
            });
        }
    }
    Ok(DepthFrame {
        width: image.width,
        height: image.height,
        depth_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_cross_the_boundary_in_metres_with_the_quaternion_reordered() {
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI / 3.0);
        let p = DevicePose {
            position_mm: Vector3::new(400.0, -12.5, 100.0),
            orientation: q,
        };
        let r = pose(&p);
        assert_eq!(
            (r.position.x, r.position.y, r.position.z),
            (0.4, -0.0125, 0.1)
        );
        let wire = p.to_wire();
        assert_eq!(
            [
                r.orientation.w,
                r.orientation.x,
                r.orientation.y,
                r.orientation.z
            ],
            [wire[3], wire[4], wire[5], wire[6]]
        );
        let back = device_pose(&r).unwrap();
        assert!((back.position_mm - p.position_mm).norm() < 1e-12);
        assert!(back.orientation.angle_to(&p.orientation) < 1e-12);
        let zero = Pose {
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 0.0,
            },
            ..r
        };
        assert!(device_pose(&zero).is_none());
    }

    #[test]
    fn depth_frames_are_16uc1_millimetres_and_come_back() {
        let frame = DepthFrame {
            width: 3,
            height: 2,
            depth_mm: vec![0, 500, 65535, 1, 2, 1234],
        };
        let image = depth_image(&frame, 5);
        assert_eq!(image.encoding, "16UC1");
        assert_eq!(image.step, 6);
        assert_eq!(&image.data[2..4], &500u16.to_le_bytes());
        assert_eq!(depth_frame(&image).unwrap(), frame);
        let mut bad = image.clone();
        bad.encoding = "32FC1".into();
        assert!(depth_frame(&bad).unwrap_err().contains("32FC1"));
        bad = image;
        bad.data.pop();
        assert!(depth_frame(&bad).is_err());
    }
}
