//! The simulated arm of the virtual controller: frames, speed and zone settings, timed motion
//! segments for RAPID moves, the EGM following model, and the server's world zones.

use super::kinematics::{compose, forward, inverse, inverse_kinematics, within_limits};
use crate::rapid::Zone;
use activetouch_devices::Pose;
use nalgebra::Vector3;
use std::time::{Duration, Instant};

/// The RAPID server's controller-side world zones (on the TCP, base frame): the robot stops
/// outside the box `[-600,-500,30]..[600,500,500]` mm, inside a ±115 mm cube at the base and
/// inside a 200 mm radius, 500 mm high cylinder at the base.
pub fn violates_world_zones(p: &Vector3<f64>) -> Option<&'static str> {
    if !(p.x >= -600.0
        && p.x <= 600.0
        && p.y >= -500.0
        && p.y <= 500.0
        && p.z >= 30.0
        && p.z <= 500.0)
    {
        return Some("outside the work box [-600,-500,30]..[600,500,500] mm");
    }
    if p.x.abs() <= 115.0 && p.y.abs() <= 115.0 && p.z.abs() <= 115.0 {
        return Some("inside the ±115 mm base cube");
    }
    if (p.x * p.x + p.y * p.y).sqrt() < 200.0 && p.z >= 0.0 && p.z <= 500.0 {
        return Some("inside the 200 mm base cylinder");
    }
    None
}

#[derive(Debug, Clone)]
enum Path {
    Linear {
        from: Pose,
        to: Pose,
    },
    Circular {
        from: Pose,
        to: Pose,
        center: Vector3<f64>,
        /// Unit vectors spanning the circle's plane, `u` towards `from`.
        u: Vector3<f64>,
        v: Vector3<f64>,
        radius: f64,
        sweep_rad: f64,
    },
    Joint {
        from: [f64; 6],
        to: [f64; 6],
    },
}

#[derive(Debug, Clone)]
struct Segment {
    path: Path,
    /// The tool used to turn TCP poses into flange poses during this segment.
    tool: Pose,
    start: Instant,
    duration: Duration,
    /// Path parameter at which the motion ends (< 1 when a world zone stops it).
    end_u: f64,
}

/// How a requested move turned out.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionPlan {
    /// Time until the move ends (already scaled).
    pub duration: Duration,
    /// Time until the ack may be sent (earlier than `duration` with blending zones).
    pub ack_after: Duration,
    /// Set when a world zone (or a joint limit) stops the move part way.
    pub stopped_by: Option<String>,
}

/// The arm state shared by the RAPID server, the EGM side and pose taps.
#[derive(Debug, Clone)]
pub struct Arm {
    pub tool: Pose,
    pub work_object: Pose,
    pub linear_speed_mm_s: f64,
    pub angular_speed_deg_s: f64,
    pub zone: Zone,
    pub world_zones: bool,
    /// RAPID moves run this many times faster than real time.
    pub time_scale: f64,
    flange: Pose,
    joints_deg: [f64; 6],
    joints_valid: bool,
    segment: Option<Segment>,
    /// EGM following model state: TCP velocity in the work object (mm/s).
    egm_velocity: Vector3<f64>,
    pub egm_zone_stops: u64,
}

const IDENTITY: Pose = Pose {
    position_mm: Vector3::new(0.0, 0.0, 0.0),
    orientation: nalgebra::Unit::new_unchecked(nalgebra::Quaternion::new(1.0, 0.0, 0.0, 0.0)),
};

impl Arm {
    pub fn new(start_joints_deg: [f64; 6], time_scale: f64, world_zones: bool) -> Self {
        Self {
            tool: IDENTITY,
            work_object: IDENTITY,
            // The server's start-up defaults.
            linear_speed_mm_s: 100.0,
            angular_speed_deg_s: 50.0,
            zone: Zone::preset("z0").unwrap_or(Zone::FINE),
            world_zones,
            time_scale: if time_scale.is_finite() && time_scale > 0.0 {
                time_scale
            } else {
                1.0
            },
            flange: forward(&start_joints_deg),
            joints_deg: start_joints_deg,
            joints_valid: true,
            segment: None,
            egm_velocity: Vector3::zeros(),
            egm_zone_stops: 0,
        }
    }

    /// Advances the active segment to `now`.
    pub fn update(&mut self, now: Instant) {
        let Some(seg) = self.segment.clone() else {
            return;
        };
        let elapsed = now.saturating_duration_since(seg.start);
        let done = elapsed >= seg.duration;
        let frac = if seg.duration.is_zero() {
            1.0
        } else {
            (elapsed.as_secs_f64() / seg.duration.as_secs_f64()).min(1.0)
        };
        let u = seg.end_u * frac;
        match &seg.path {
            Path::Joint { from, to } => {
                let mut j = [0.0; 6];
                for k in 0..6 {
                    j[k] = from[k] + (to[k] - from[k]) * u;
                }
                self.joints_deg = j;
                self.joints_valid = true;
                self.flange = forward(&j);
            }
            path => {
                let tcp_world = eval_cartesian(path, u);
                self.flange = compose(&tcp_world, &inverse(&seg.tool));
                self.joints_valid = false;
            }
        }
        if done {
            self.segment = None;
        }
    }

    pub fn is_moving(&self) -> bool {
        self.segment.is_some()
    }

    /// Time left of the active segment.
    pub fn remaining(&self, now: Instant) -> Duration {
        self.segment.as_ref().map_or(Duration::ZERO, |s| {
            (s.start + s.duration).saturating_duration_since(now)
        })
    }

    fn tcp_world(&self) -> Pose {
        compose(&self.flange, &self.tool)
    }

    /// TCP in the current work object (what RAPID's get pose reports). EGM reports the TCP in
    /// its own fixed frame instead ([`Arm::tcp_base`]): a work object a RAPID client set
    /// before does not move it.
    pub fn tcp(&self) -> Pose {
        compose(&inverse(&self.work_object), &self.tcp_world())
    }

    /// TCP in the base frame.
    pub fn tcp_base(&self) -> Pose {
        self.tcp_world()
    }

    pub fn joints(&mut self) -> [f64; 6] {
        if !self.joints_valid {
            if let Some(j) = inverse_kinematics(&self.flange, &self.joints_deg) {
                self.joints_deg = j;
            }
            self.joints_valid = true;
        }
        self.joints_deg
    }

    /// The joint angles if they are known without an inverse-kinematics search.
    pub fn known_joints(&self) -> Option<[f64; 6]> {
        self.joints_valid.then_some(self.joints_deg)
    }

    fn scaled(&self, seconds: f64) -> Duration {
        Duration::from_secs_f64((seconds / self.time_scale).clamp(0.0, 3600.0))
    }

    fn first_violation(&self, path: &Path) -> Option<(f64, String)> {
        if !self.world_zones {
            return None;
        }
        let n = 200;
        for i in 0..=n {
            let u = f64::from(i) / f64::from(n);
            let p = match path {
                Path::Joint { from, to } => {
                    let mut j = [0.0; 6];
                    for k in 0..6 {
                        j[k] = from[k] + (to[k] - from[k]) * u;
                    }
                    compose(&forward(&j), &self.tool).position_mm
                }
                path => eval_cartesian(path, u).position_mm,
            };
            if let Some(why) = violates_world_zones(&p) {
                let stop_u = (f64::from(i) - 1.0).max(0.0) / f64::from(n);
                return Some((stop_u, format!("world zone: TCP would be {why} at {p:?}")));
            }
        }
        None
    }

    fn start(&mut self, now: Instant, path: Path, full_seconds: f64, length_mm: f64) -> MotionPlan {
        let (end_u, stopped_by) = match self.first_violation(&path) {
            Some((u, why)) => (u, Some(why)),
            None => (1.0, None),
        };
        let duration = self.scaled(full_seconds * end_u);
        let ack_after = if self.zone.fine || stopped_by.is_some() || length_mm <= 0.0 {
            duration
        } else {
            let keep =
                ((length_mm - f64::from(self.zone.pzone_tcp_mm)) / length_mm).clamp(0.0, 1.0);
            duration.mul_f64(keep)
        };
        self.segment = Some(Segment {
            path,
            tool: self.tool,
            start: now,
            duration,
            end_u,
        });
        self.egm_velocity = Vector3::zeros();
        MotionPlan {
            duration,
            ack_after,
            stopped_by,
        }
    }

    fn cartesian_seconds(&self, length_mm: f64, angle_rad: f64) -> f64 {
        (length_mm / self.linear_speed_mm_s.max(1e-3))
            .max(angle_rad.to_degrees() / self.angular_speed_deg_s.max(1e-3))
    }

    /// MoveL to `target` (TCP in the work object).
    pub fn move_linear(&mut self, now: Instant, target: &Pose) -> MotionPlan {
        self.update(now);
        let from = self.tcp_world();
        let to = compose(&self.work_object, target);
        let length = (to.position_mm - from.position_mm).norm();
        let secs = self.cartesian_seconds(length, from.orientation.angle_to(&to.orientation));
        self.start(now, Path::Linear { from, to }, secs, length)
    }

    /// MoveC through `via` to `end` (TCP in the work object). Collinear points move linearly.
    pub fn move_circular(&mut self, now: Instant, via: &Pose, end: &Pose) -> MotionPlan {
        self.update(now);
        let from = self.tcp_world();
        let via_w = compose(&self.work_object, via);
        let to = compose(&self.work_object, end);
        let angle = from.orientation.angle_to(&to.orientation);
        match circle(from.position_mm, via_w.position_mm, to.position_mm) {
            Some((center, u, v, radius, sweep_rad)) => {
                let length = radius * sweep_rad;
                let secs = self.cartesian_seconds(length, angle);
                self.start(
                    now,
                    Path::Circular {
                        from,
                        to,
                        center,
                        u,
                        v,
                        radius,
                        sweep_rad,
                    },
                    secs,
                    length,
                )
            }
            None => {
                let length = (to.position_mm - from.position_mm).norm();
                let secs = self.cartesian_seconds(length, angle);
                self.start(now, Path::Linear { from, to }, secs, length)
            }
        }
    }

    /// MoveAbsJ. Joint limits are checked first (a violation stops before moving).
    pub fn move_joints(&mut self, now: Instant, joints_deg: &[f64; 6]) -> MotionPlan {
        self.update(now);
        if !within_limits(joints_deg) {
            return MotionPlan {
                duration: Duration::ZERO,
                ack_after: Duration::ZERO,
                stopped_by: Some(format!("joint limits: {joints_deg:?} is outside them")),
            };
        }
        let from = self.joints();
        let max_delta = from
            .iter()
            .zip(joints_deg)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let secs = max_delta / self.angular_speed_deg_s.max(1e-3);
        let length = (compose(&forward(joints_deg), &self.tool).position_mm
            - self.tcp_world().position_mm)
            .norm();
        self.start(
            now,
            Path::Joint {
                from,
                to: *joints_deg,
            },
            secs,
            length,
        )
    }

    /// Abandons the active segment where it is (the robot stops).
    pub fn halt(&mut self, now: Instant) {
        self.update(now);
        if let Some(seg) = self.segment.take() {
            if let Path::Joint { .. } = seg.path {
                self.joints_valid = true;
            }
        }
        self.egm_velocity = Vector3::zeros();
    }

    /// One step of the EGM following model towards `target` (TCP in the base frame, EGM's
    /// frame as `EGMActPose` fixes it on a real controller — whatever work object a RAPID
    /// program used before, as when a RAPID program starts the EGM session): TCP speed
    /// limited to `max_speed`, acceleration to `max_accel`, with braking so the target is
    /// approached without overshoot; orientation rate-limited. Does nothing while a RAPID move
    /// is active. A step into a world zone is not taken.
    pub fn egm_step(
        &mut self,
        now: Instant,
        target: &Pose,
        dt_s: f64,
        max_speed_mm_s: f64,
        max_accel_mm_s2: f64,
        max_angular_deg_s: f64,
    ) {
        self.update(now);
        if self.segment.is_some() || dt_s <= 0.0 {
            return;
        }
        let current = self.tcp_base();
        let delta = target.position_mm - current.position_mm;
        let dist = delta.norm();
        let desired = if dist > 1e-9 {
            let v = max_speed_mm_s.min((2.0 * max_accel_mm_s2 * dist).sqrt());
            // Never ask for more than reaches the target within this step.
            delta / dist * v.min(dist / dt_s)
        } else {
            Vector3::zeros()
        };
        let mut dv = desired - self.egm_velocity;
        let max_dv = max_accel_mm_s2 * dt_s;
        if dv.norm() > max_dv {
            dv *= max_dv / dv.norm();
        }
        let velocity = self.egm_velocity + dv;
        let position = current.position_mm + velocity * dt_s;
        let angle = current.orientation.angle_to(&target.orientation);
        let max_rad = max_angular_deg_s.to_radians() * dt_s;
        let orientation = if angle <= max_rad {
            target.orientation
        } else {
            current
                .orientation
                .try_slerp(&target.orientation, max_rad / angle, 1e-9)
                .unwrap_or(target.orientation)
        };
        let next = Pose {
            position_mm: position,
            orientation,
        };
        let next_world = next;
        if self.world_zones && violates_world_zones(&next_world.position_mm).is_some() {
            self.egm_velocity = Vector3::zeros();
            self.egm_zone_stops += 1;
            return;
        }
        self.egm_velocity = velocity;
        self.flange = compose(&next_world, &inverse(&self.tool));
        self.joints_valid = false;
    }

    pub fn egm_speed_mm_s(&self) -> f64 {
        self.egm_velocity.norm()
    }
}

fn eval_cartesian(path: &Path, u: f64) -> Pose {
    match path {
        Path::Linear { from, to } => Pose {
            position_mm: from.position_mm + (to.position_mm - from.position_mm) * u,
            orientation: from
                .orientation
                .try_slerp(&to.orientation, u, 1e-9)
                .unwrap_or(to.orientation),
        },
        Path::Circular {
            from,
            to,
            center,
            u: eu,
            v: ev,
            radius,
            sweep_rad,
        } => {
            let a = sweep_rad * u;
            Pose {
                position_mm: center + (eu * a.cos() + ev * a.sin()) * *radius,
                orientation: from
                    .orientation
                    .try_slerp(&to.orientation, u, 1e-9)
                    .unwrap_or(to.orientation),
            }
        }
        Path::Joint { .. } => Pose::identity(),
    }
}

/// The circle through `a`, `b`, `c` (in that order): centre, in-plane unit vectors (`u` towards
/// `a`, `v` so that the arc from `a` through `b` to `c` has increasing angle), radius and the
/// sweep angle from `a` to `c`. `None` if the points are (nearly) collinear.
#[allow(clippy::type_complexity)]
fn circle(
    a: Vector3<f64>,
    b: Vector3<f64>,
    c: Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>, f64, f64)> {
    let ab = b - a;
    let ac = c - a;
    let n = ab.cross(&ac);
    let n2 = n.norm_squared();
    if n2 < 1e-6 {
        return None;
    }
    let center =
        a + (n.cross(&ab) * ac.norm_squared() + ac.cross(&n) * ab.norm_squared()) / (2.0 * n2);
    let radius = (a - center).norm();
    let u = (a - center) / radius;
    let v = n.normalize().cross(&u);
    let angle_of = |p: Vector3<f64>| {
        let d = p - center;
        let t = d.dot(&v).atan2(d.dot(&u));
        if t < 0.0 {
            t + std::f64::consts::TAU
        } else {
            t
        }
    };
    Some((center, u, v, radius, angle_of(c)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_zones_match_the_protocol_description() {
        assert!(violates_world_zones(&Vector3::new(400.0, 0.0, 200.0)).is_none());
        assert!(violates_world_zones(&Vector3::new(400.0, 0.0, 20.0)).is_some());
        assert!(violates_world_zones(&Vector3::new(700.0, 0.0, 200.0)).is_some());
        assert!(violates_world_zones(&Vector3::new(150.0, 0.0, 200.0)).is_some());
        assert!(violates_world_zones(&Vector3::new(0.0, 250.0, 200.0)).is_none());
    }

    #[test]
    fn linear_move_takes_distance_over_speed_and_ends_on_target() {
        let mut arm = Arm::new([0.0, 20.0, 20.0, 0.0, 50.0, 0.0], 1.0, true);
        let t0 = Instant::now();
        let start = arm.tcp();
        let target = start.translated(Vector3::new(10.0, 0.0, 0.0));
        let plan = arm.move_linear(t0, &target);
        assert!(plan.stopped_by.is_none());
        assert!((plan.duration.as_secs_f64() - 0.1).abs() < 1e-6);
        arm.update(t0 + Duration::from_millis(50));
        assert!((arm.tcp().position_mm.x - start.position_mm.x - 5.0).abs() < 1e-6);
        arm.update(t0 + Duration::from_millis(200));
        assert!(!arm.is_moving());
        assert!((arm.tcp().position_mm - target.position_mm).norm() < 1e-9);
    }

    #[test]
    fn a_move_into_a_world_zone_stops_short() {
        let mut arm = Arm::new([0.0, 20.0, 20.0, 0.0, 50.0, 0.0], 1000.0, true);
        let t0 = Instant::now();
        let target = Pose {
            position_mm: Vector3::new(368.0, 0.0, 0.0),
            orientation: arm.tcp().orientation,
        };
        let plan = arm.move_linear(t0, &target);
        assert!(plan.stopped_by.is_some());
        arm.update(t0 + Duration::from_secs(10));
        assert!(arm.tcp().position_mm.z >= 30.0);
    }

    #[test]
    fn circle_through_three_points() {
        let (center, _, _, r, sweep) = circle(
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
        )
        .unwrap();
        assert!(center.norm() < 1e-12);
        assert!((r - 1.0).abs() < 1e-12);
        assert!((sweep - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn egm_model_converges_without_overshoot_beyond_a_step() {
        let mut arm = Arm::new([0.0, 20.0, 20.0, 0.0, 50.0, 0.0], 1.0, true);
        let target = arm.tcp_base().translated(Vector3::new(0.0, 30.0, 0.0));
        let t0 = Instant::now();
        let mut max_speed: f64 = 0.0;
        for i in 0..500 {
            arm.egm_step(
                t0 + Duration::from_millis(4 * i),
                &target,
                0.004,
                100.0,
                1000.0,
                90.0,
            );
            max_speed = max_speed.max(arm.egm_speed_mm_s());
        }
        assert!((arm.tcp_base().position_mm - target.position_mm).norm() < 0.05);
        assert!(max_speed <= 100.0 + 1e-9);
    }
}
