//! IRB 120 kinematics for the virtual controller: forward kinematics from the arm's link lengths
//! and a damped-least-squares inverse (only used to report joint angles after Cartesian moves).

use activetouch_devices::Pose;
use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

/// Joint limits of the IRB 120 (degrees): axis 1..6.
pub const JOINT_LIMITS_DEG: [(f64, f64); 6] = [
    (-165.0, 165.0),
    (-110.0, 110.0),
    (-110.0, 70.0),
    (-160.0, 160.0),
    (-120.0, 120.0),
    (-400.0, 400.0),
];

/// Composition `a * b` of two rigid poses.
pub fn compose(a: &Pose, b: &Pose) -> Pose {
    Pose {
        position_mm: a.position_mm + a.orientation * b.position_mm,
        orientation: a.orientation * b.orientation,
    }
}

pub fn inverse(a: &Pose) -> Pose {
    let q = a.orientation.inverse();
    Pose {
        position_mm: -(q * a.position_mm),
        orientation: q,
    }
}

fn rot(axis: Vector3<f64>, angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(axis * angle_rad)
}

/// Flange pose in the base frame for joint angles in degrees.
///
/// IRB 120 geometry: shoulder height 290 mm, upper arm 270 mm, elbow offset 70 mm, forearm
/// 302 mm, wrist to flange 72 mm. At all-zero joints the flange is at (374, 0, 630) mm with its
/// z axis pointing along base +x, quaternion (0.7071, 0, 0.7071, 0), as on the real arm.
pub fn forward(joints_deg: &[f64; 6]) -> Pose {
    let j: Vec<f64> = joints_deg.iter().map(|d| d.to_radians()).collect();
    let x = Vector3::x();
    let y = Vector3::y();
    let z = Vector3::z();
    let mut q = rot(z, j[0]);
    let mut p = q * Vector3::new(0.0, 0.0, 290.0);
    q *= rot(y, j[1]);
    p += q * Vector3::new(0.0, 0.0, 270.0);
    q *= rot(y, j[2]);
    p += q * Vector3::new(302.0, 0.0, 70.0);
    q *= rot(x, j[3]);
    q *= rot(y, j[4]);
    p += q * Vector3::new(72.0, 0.0, 0.0);
    q *= rot(x, j[5]);
    q *= rot(y, std::f64::consts::FRAC_PI_2);
    Pose {
        position_mm: p,
        orientation: q,
    }
}

pub fn within_limits(joints_deg: &[f64; 6]) -> bool {
    joints_deg
        .iter()
        .zip(JOINT_LIMITS_DEG)
        .all(|(j, (lo, hi))| j.is_finite() && *j >= lo && *j <= hi)
}

/// 6-vector error (mm, and rad scaled by 100 mm) from `a` to `b`.
fn pose_error(a: &Pose, b: &Pose) -> Vector6<f64> {
    let dp = b.position_mm - a.position_mm;
    let dq = (b.orientation * a.orientation.inverse()).scaled_axis() * 100.0;
    Vector6::new(dp.x, dp.y, dp.z, dq.x, dq.y, dq.z)
}

/// Joint angles (degrees) that put the flange at `target`, starting the search from `seed`.
/// `None` if the search does not get within 0.01 mm / 0.01° or leaves the joint limits.
pub fn inverse_kinematics(target: &Pose, seed: &[f64; 6]) -> Option<[f64; 6]> {
    let mut j = *seed;
    for _ in 0..200 {
        let current = forward(&j);
        let e = pose_error(&current, target);
        if e.norm() < 1e-2 {
            return within_limits(&j).then_some(j);
        }
        let mut jac = Matrix6::zeros();
        let h = 1e-4;
        for k in 0..6 {
            let mut jp = j;
            jp[k] += h;
            let d = pose_error(&current, &forward(&jp)) / h;
            jac.set_column(k, &d);
        }
        let lambda = 1.0;
        let jt = jac.transpose();
        let step = (jt * jac + Matrix6::identity() * lambda)
            .try_inverse()
            .map(|m| m * jt * e)?;
        for k in 0..6 {
            // Limit each step so the linearisation stays valid.
            j[k] += step[k].clamp(-10.0, 10.0);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_joints_match_the_irb120_calibration_pose() {
        let p = forward(&[0.0; 6]);
        assert!((p.position_mm - Vector3::new(374.0, 0.0, 630.0)).norm() < 1e-9);
        let q = p.orientation.quaternion();
        assert!((q.w - 0.5f64.sqrt()).abs() < 1e-9 && (q.j - 0.5f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn inverse_recovers_joints() {
        let joints = [10.0, 25.0, 15.0, 5.0, 45.0, -20.0];
        let target = forward(&joints);
        let found = inverse_kinematics(&target, &[0.0, 20.0, 20.0, 0.0, 50.0, 0.0]).unwrap();
        let back = forward(&found);
        assert!((back.position_mm - target.position_mm).norm() < 0.05);
        assert!(back.orientation.angle_to(&target.orientation) < 1e-3);
    }

    #[test]
    fn compose_and_inverse_cancel() {
        let a = Pose {
            position_mm: Vector3::new(1.0, 2.0, 3.0),
            orientation: UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
        };
        let id = compose(&a, &inverse(&a));
        assert!(id.position_mm.norm() < 1e-12);
        assert!(id.orientation.angle() < 1e-12);
    }
}
