//! A simulated Kinect V2 depth camera looking obliquely at an extruded object on a table.
//!
//! The scene is the table plane `z = table_z_mm` (robot/world frame, z up) and one object: a planar
//! outline (a closed polygon in mm, any shape) extruded upward from the table by `thickness_mm`,
//! with a flat top and vertical side walls. Each pixel is ray-cast at `S × S` sub-pixel rays; the
//! physics that shapes a real Kinect V2 frame is then applied:
//!
//! - **mixed ("flying") pixels**: a time-of-flight pixel integrates the light returned from its
//!   whole footprint; where the footprint straddles a depth edge (the object's rim against the
//!   table behind it) the measured depth is the return-intensity-weighted mean of the sub-ray depths
//!   (intensity ∝ cos(incidence) / range²), i.e. a point floating between foreground and
//!   background. The sensor's own edge filter drops a share of them (`flying_invalid_prob`);
//! - **axial noise** growing with distance and incidence angle θ:
//!   `σ = (σ₀ + σ₂ (z − 0.5 m)²) · (1 + k_θ θ² / (π/2 − θ)²)` — the distance-quadratic and
//!   incidence forms of published Kinect characterisations (Nguyen et al. 2012; Fankhauser et al.
//!   2015 for the V2), with magnitudes of ≈ 1–2 mm at 1–1.5 m;
//! - **invalid pixels** (depth 0): no return, range outside 0.5–4.5 m, grazing incidence beyond
//!   `max_incidence_deg`, random dropouts;
//! - quantisation to whole millimetres (the Kinect's `u16` frame).
//!
//! Nothing here biases the object's outline: any inward shift of a contour extracted from these
//! frames comes from mixing, noise and the vision pipeline's own criteria.
//!
//! **Camera convention** (as in `activetouch-vision`): camera frame x right, y down, z forward;
//! depth is the camera-frame z; `p_world = R · p_cam + eye`, R's columns being the camera axes in the
//! world frame. Frames are deterministic per seed: the n-th capture of a camera built with a seed
//! is always the same.

use activetouch_devices::{CameraIntrinsics, DepthCamera, DepthFrame, DeviceError};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Why a simulated Kinect could not be built.
#[derive(Debug, thiserror::Error)]
pub enum KinectError {
    #[error("invalid object: {0}")]
    Object(String),
    #[error("invalid camera: {0}")]
    Camera(String),
    #[error("invalid noise parameter `{0}`: {1}")]
    Noise(&'static str, String),
}

/// A planar outline (closed polygon, mm, world xy) extruded up from the table by `thickness_mm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExtrudedObject {
    outline_mm: Vec<[f64; 2]>,
    thickness_mm: f64,
}

impl ExtrudedObject {
    /// The outline is closed implicitly (last vertex joins the first); a repeated closing vertex
    /// is dropped. Needs ≥ 3 finite vertices enclosing a non-zero area and a positive thickness.
    pub fn new(mut outline_mm: Vec<[f64; 2]>, thickness_mm: f64) -> Result<Self, KinectError> {
        if outline_mm.len() > 1 && outline_mm.first() == outline_mm.last() {
            outline_mm.pop();
        }
        if outline_mm.len() < 3 {
            return Err(KinectError::Object(format!(
                "outline has {} vertices, need at least 3",
                outline_mm.len()
            )));
        }
        if outline_mm
            .iter()
            .any(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(KinectError::Object(
                "outline vertices must be finite".into(),
            ));
        }
        let n = outline_mm.len();
        let area: f64 = (0..n)
            .map(|i| {
                let (a, b) = (outline_mm[i], outline_mm[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            * 0.5;
        if area.abs() < 1e-6 {
            return Err(KinectError::Object("outline encloses no area".into()));
        }
        if !(thickness_mm.is_finite() && thickness_mm > 0.0) {
            return Err(KinectError::Object(format!(
                "thickness_mm = {thickness_mm} must be positive"
            )));
        }
        Ok(Self {
            outline_mm,
            thickness_mm,
        })
    }

    /// A disk of `radius_mm` centred at `centre_mm`, as a polygon of `segments` vertices.
    pub fn disk(
        centre_mm: [f64; 2],
        radius_mm: f64,
        thickness_mm: f64,
        segments: usize,
    ) -> Result<Self, KinectError> {
        if !(radius_mm.is_finite() && radius_mm > 0.0) || segments < 8 {
            return Err(KinectError::Object(format!(
                "disk needs a positive radius (got {radius_mm}) and ≥ 8 segments (got {segments})"
            )));
        }
        let outline = (0..segments)
            .map(|i| {
                let a = i as f64 / segments as f64 * std::f64::consts::TAU;
                [
                    centre_mm[0] + radius_mm * a.cos(),
                    centre_mm[1] + radius_mm * a.sin(),
                ]
            })
            .collect();
        Self::new(outline, thickness_mm)
    }

    pub fn outline_mm(&self) -> &[[f64; 2]] {
        &self.outline_mm
    }
    pub fn thickness_mm(&self) -> f64 {
        self.thickness_mm
    }

    /// Even-odd point-in-polygon test.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let v = &self.outline_mm;
        let mut inside = false;
        let mut j = v.len() - 1;
        for i in 0..v.len() {
            let (a, b) = (v[i], v[j]);
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }

    /// Axis-aligned bounding box `(min, max)` of the outline.
    pub fn bounds_mm(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in &self.outline_mm {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }
}

/// Where the camera is: optical centre and orientation in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Columns: camera x (right), y (down), z (forward) axes in the world frame.
    pub rotation: Matrix3<f64>,
    /// Optical centre in the world frame, mm.
    pub eye_mm: Vector3<f64>,
}

impl CameraPose {
    /// Looking from `eye_mm` at `target_mm` with world `up` appearing upward in the image.
    pub fn look_at(
        eye_mm: [f64; 3],
        target_mm: [f64; 3],
        up: [f64; 3],
    ) -> Result<Self, KinectError> {
        let eye = Vector3::from(eye_mm);
        let fwd = Vector3::from(target_mm) - eye;
        let up = Vector3::from(up);
        if !fwd.iter().chain(up.iter()).all(|v| v.is_finite()) || fwd.norm() < 1e-9 {
            return Err(KinectError::Camera(
                "look_at needs finite eye ≠ target and up".into(),
            ));
        }
        let z = fwd.normalize();
        let x = z.cross(&up);
        if up.norm() == 0.0 || x.norm() < 1e-9 * up.norm() {
            return Err(KinectError::Camera(
                "`up` is parallel to the viewing direction".into(),
            ));
        }
        let x = x.normalize();
        let y = z.cross(&x);
        Ok(Self {
            rotation: Matrix3::from_columns(&[x, y, z]),
            eye_mm: eye,
        })
    }

    /// A camera `distance_mm` from `target_mm`, raised by `elevation_deg` above the table plane and
    /// placed at world azimuth `azimuth_deg` around the target (0° = on the +x side, 90° = +y).
    pub fn orbit(
        target_mm: [f64; 3],
        distance_mm: f64,
        elevation_deg: f64,
        azimuth_deg: f64,
    ) -> Result<Self, KinectError> {
        let distance_ok = distance_mm.is_finite() && distance_mm > 0.0;
        let elevation_ok = elevation_deg > 0.0 && elevation_deg < 90.0;
        if !distance_ok || !elevation_ok {
            return Err(KinectError::Camera(format!(
                "orbit needs distance > 0 (got {distance_mm}) and elevation in (0°, 90°) (got {elevation_deg})"
            )));
        }
        let (el, az) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
        let eye = [
            target_mm[0] + distance_mm * el.cos() * az.cos(),
            target_mm[1] + distance_mm * el.cos() * az.sin(),
            target_mm[2] + distance_mm * el.sin(),
        ];
        Self::look_at(eye, target_mm, [0.0, 0.0, 1.0])
    }
}

/// Noise and artefact model of the simulated Kinect V2 (defaults in the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KinectNoise {
    /// σ₀: axial noise at 0.5 m, fronto-parallel, mm.
    pub axial_base_mm: f64,
    /// σ₂: growth of axial noise with (z − 0.5 m)², mm per m².
    pub axial_quadratic_mm_per_m2: f64,
    /// k_θ: weight of the incidence term θ²/(π/2 − θ)².
    pub incidence_gain: f64,
    /// Sub-rays per pixel side (footprint integration; 1 disables mixed pixels).
    pub supersample: usize,
    /// A pixel whose sub-ray depths spread more than this is a mixed ("flying") pixel, mm.
    pub mixed_spread_mm: f64,
    /// Share of mixed pixels the sensor's edge filter invalidates.
    pub flying_invalid_prob: f64,
    /// Random dropout share of all pixels.
    pub dropout_prob: f64,
    /// Returns steeper than this incidence angle are lost, degrees.
    pub max_incidence_deg: f64,
    /// Valid depth range, mm.
    pub min_depth_mm: f64,
    pub max_depth_mm: f64,
}

impl Default for KinectNoise {
    fn default() -> Self {
        Self {
            axial_base_mm: 1.0,
            axial_quadratic_mm_per_m2: 0.6,
            incidence_gain: 0.1,
            supersample: 3,
            mixed_spread_mm: 5.0,
            flying_invalid_prob: 0.3,
            dropout_prob: 0.002,
            max_incidence_deg: 85.0,
            min_depth_mm: 500.0,
            max_depth_mm: 4500.0,
        }
    }
}

impl KinectNoise {
    /// No noise, no dropouts, no mixing: the ideal ray-cast depth (still quantised to mm).
    pub fn ideal() -> Self {
        Self {
            axial_base_mm: 0.0,
            axial_quadratic_mm_per_m2: 0.0,
            incidence_gain: 0.0,
            supersample: 1,
            mixed_spread_mm: f64::INFINITY,
            flying_invalid_prob: 0.0,
            dropout_prob: 0.0,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), KinectError> {
        let nonneg = [
            ("axial_base_mm", self.axial_base_mm),
            ("axial_quadratic_mm_per_m2", self.axial_quadratic_mm_per_m2),
            ("incidence_gain", self.incidence_gain),
            ("mixed_spread_mm", self.mixed_spread_mm),
            ("min_depth_mm", self.min_depth_mm),
        ];
        for (name, v) in nonneg {
            if v.is_nan() || v < 0.0 {
                return Err(KinectError::Noise(name, format!("{v} must be ≥ 0")));
            }
        }
        for (name, v) in [
            ("flying_invalid_prob", self.flying_invalid_prob),
            ("dropout_prob", self.dropout_prob),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(KinectError::Noise(name, format!("{v} must be in [0, 1]")));
            }
        }
        if self.supersample == 0 || self.supersample > 16 {
            return Err(KinectError::Noise(
                "supersample",
                format!("{} must be in 1..=16", self.supersample),
            ));
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return Err(KinectError::Noise(
                "max_incidence_deg",
                format!("{} must be in (0, 90]", self.max_incidence_deg),
            ));
        }
        if self.max_depth_mm.is_nan()
            || self.max_depth_mm <= self.min_depth_mm
            || self.max_depth_mm > 65535.0
        {
            return Err(KinectError::Noise(
                "max_depth_mm",
                format!(
                    "{} must exceed min_depth_mm and fit in u16",
                    self.max_depth_mm
                ),
            ));
        }
        Ok(())
    }
}

/// The scene, camera and sensor model of a simulated Kinect V2.
#[derive(Debug, Clone)]
pub struct SimKinect {
    name: String,
    intrinsics: CameraIntrinsics,
    pose: CameraPose,
    object: ExtrudedObject,
    table_z_mm: f64,
    noise: KinectNoise,
    rng: ChaCha8Rng,
}

/// One ray hit: distance along the unit ray, surface normal (world).
#[derive(Debug, Clone, Copy)]
struct Hit {
    t: f64,
    normal: Vector3<f64>,
}

impl SimKinect {
    /// A Kinect V2 (512 × 424, `CameraIntrinsics::kinect2()`) at `pose`.
    pub fn new(
        pose: CameraPose,
        object: ExtrudedObject,
        table_z_mm: f64,
        noise: KinectNoise,
        seed: u64,
    ) -> Result<Self, KinectError> {
        noise.validate()?;
        if !table_z_mm.is_finite() {
            return Err(KinectError::Object("table_z_mm must be finite".into()));
        }
        let r = pose.rotation;
        if !r.iter().chain(pose.eye_mm.iter()).all(|v| v.is_finite())
            || (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6
        {
            return Err(KinectError::Camera(
                "rotation must be orthonormal and finite".into(),
            ));
        }
        if pose.eye_mm.z <= table_z_mm + object.thickness_mm {
            return Err(KinectError::Camera(
                "the camera must be above the object's top".into(),
            ));
        }
        Ok(Self {
            name: "sim-kinect2".into(),
            intrinsics: CameraIntrinsics::kinect2(),
            pose,
            object,
            table_z_mm,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The default oblique setup: the camera 1.2 m from the object's centre (at its top), 40°
    /// above the table, on the −y side (azimuth −90°), as a Kinect mounted on a safety barrier
    /// away from the arm would see it. Table at z = 0.
    pub fn oblique(
        object: ExtrudedObject,
        noise: KinectNoise,
        seed: u64,
    ) -> Result<Self, KinectError> {
        Self::oblique_at(object, DEFAULT_DISTANCE_MM, noise, seed)
    }

    /// [`Self::oblique`] with the camera `distance_mm` from the object's top centre.
    pub fn oblique_at(
        object: ExtrudedObject,
        distance_mm: f64,
        noise: KinectNoise,
        seed: u64,
    ) -> Result<Self, KinectError> {
        let (lo, hi) = object.bounds_mm();
        let target = [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            object.thickness_mm,
        ];
        let pose = CameraPose::orbit(
            target,
            distance_mm,
            DEFAULT_ELEVATION_DEG,
            DEFAULT_AZIMUTH_DEG,
        )?;
        Self::new(pose, object, 0.0, noise, seed)
    }

    pub fn pose(&self) -> &CameraPose {
        &self.pose
    }
    pub fn object(&self) -> &ExtrudedObject {
        &self.object
    }
    pub fn table_z_mm(&self) -> f64 {
        self.table_z_mm
    }
    pub fn noise(&self) -> &KinectNoise {
        &self.noise
    }

    /// The nearest surface hit by the ray `eye + t·dir` (`dir` unit, world frame).
    fn cast(&self, dir: &Vector3<f64>) -> Option<Hit> {
        let e = self.pose.eye_mm;
        let top_z = self.table_z_mm + self.object.thickness_mm;
        let mut best: Option<Hit> = None;
        let mut consider = |h: Hit| {
            if h.t > 0.0 && best.is_none_or(|b| h.t < b.t) {
                best = Some(h);
            }
        };
        if dir.z < 0.0 {
            consider(Hit {
                t: (self.table_z_mm - e.z) / dir.z,
                normal: Vector3::z(),
            });
        }
        // Object: only rays passing through its bounding box can hit it.
        let (lo, hi) = self.object.bounds_mm();
        if dir.z < 0.0 {
            let t_top = (top_z - e.z) / dir.z;
            let t_bottom = (self.table_z_mm - e.z) / dir.z;
            let (a, b) = (e + dir * t_top, e + dir * t_bottom);
            let (xmin, xmax) = (a.x.min(b.x), a.x.max(b.x));
            let (ymin, ymax) = (a.y.min(b.y), a.y.max(b.y));
            if xmax < lo[0] || xmin > hi[0] || ymax < lo[1] || ymin > hi[1] {
                return best;
            }
            if self.object.contains([a.x, a.y]) {
                consider(Hit {
                    t: t_top,
                    normal: Vector3::z(),
                });
            }
            // Side walls between the top and table planes.
            let v = &self.object.outline_mm;
            let (dx, dy) = (dir.x, dir.y);
            for i in 0..v.len() {
                let (p, q) = (v[i], v[(i + 1) % v.len()]);
                let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
                let den = dx * ey - dy * ex;
                if den.abs() < 1e-15 {
                    continue;
                }
                let (wx, wy) = (p[0] - e.x, p[1] - e.y);
                let t = (wx * ey - wy * ex) / den;
                let s = (wx * dy - wy * dx) / den;
                if !(0.0..=1.0).contains(&s) || t <= 0.0 {
                    continue;
                }
                let z = e.z + dir.z * t;
                if z >= self.table_z_mm && z <= top_z {
                    let mut n = Vector3::new(ey, -ex, 0.0).normalize();
                    if n.dot(dir) > 0.0 {
                        n = -n;
                    }
                    consider(Hit { t, normal: n });
                }
            }
        }
        best
    }

    /// Noise-free depth (camera z, mm) of the pixel centre `(u, v)`; `None` when nothing is hit.
    pub fn ideal_depth_mm(&self, u: f64, v: f64) -> Option<f64> {
        let (dir, cos_axis) = self.ray(u, v);
        self.cast(&dir).map(|h| h.t * cos_axis)
    }

    /// Unit world ray through image point `(u, v)` and the cosine between it and the optical axis.
    fn ray(&self, u: f64, v: f64) -> (Vector3<f64>, f64) {
        let k = &self.intrinsics;
        let c = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        let n = c.norm();
        (self.pose.rotation * (c / n), 1.0 / n)
    }

    /// Renders one frame, advancing the camera's random stream.
    pub fn render(&mut self) -> DepthFrame {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let nz = self.noise;
        let s = nz.supersample;
        let max_cos = nz.max_incidence_deg.to_radians().cos();
        let mut depth = vec![0u16; w * h];
        let mut sub: Vec<(f64, f64, f64)> = Vec::with_capacity(s * s); // (depth, weight, cos_inc)
        for v in 0..h {
            for u in 0..w {
                sub.clear();
                for j in 0..s {
                    for i in 0..s {
                        let (du, dv) = (
                            (i as f64 + 0.5) / s as f64 - 0.5,
                            (j as f64 + 0.5) / s as f64 - 0.5,
                        );
                        let (dir, cos_axis) = self.ray(u as f64 + du, v as f64 + dv);
                        if let Some(hit) = self.cast(&dir) {
                            let cos_inc = -hit.normal.dot(&dir);
                            if cos_inc > max_cos {
                                let range_m = hit.t * 1e-3;
                                sub.push((
                                    hit.t * cos_axis,
                                    cos_inc / (range_m * range_m),
                                    cos_inc,
                                ));
                            }
                        }
                    }
                }
                // Draw every random number unconditionally so one pixel's fate never shifts the
                // stream of the others.
                let gauss: f64 = StandardNormal.sample(&mut self.rng);
                let u_drop: f64 = self.rng.random();
                let u_fly: f64 = self.rng.random();
                // A pixel needs returns from most of its footprint to be valid.
                if sub.len() * 2 < s * s || u_drop < nz.dropout_prob {
                    continue;
                }
                let wsum: f64 = sub.iter().map(|x| x.1).sum();
                let z = sub.iter().map(|x| x.0 * x.1).sum::<f64>() / wsum;
                let cos_inc = sub.iter().map(|x| x.2 * x.1).sum::<f64>() / wsum;
                let (zmin, zmax) = sub.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| {
                    (a.0.min(x.0), a.1.max(x.0))
                });
                if zmax - zmin > nz.mixed_spread_mm && u_fly < nz.flying_invalid_prob {
                    continue;
                }
                let theta = cos_inc.clamp(0.0, 1.0).acos();
                let zm = z * 1e-3 - 0.5;
                let sigma = (nz.axial_base_mm + nz.axial_quadratic_mm_per_m2 * zm * zm)
                    * (1.0
                        + nz.incidence_gain * theta * theta
                            / (std::f64::consts::FRAC_PI_2 - theta).max(1e-3).powi(2));
                let measured = z + sigma * gauss;
                if measured < nz.min_depth_mm || measured > nz.max_depth_mm {
                    continue;
                }
                depth[v * w + u] = measured.round() as u16;
            }
        }
        DepthFrame {
            width: w as u32,
            height: h as u32,
            depth_mm: depth,
        }
    }
}

/// Default camera distance from the object, mm.
pub const DEFAULT_DISTANCE_MM: f64 = 1200.0;
/// Default camera elevation above the table, degrees.
pub const DEFAULT_ELEVATION_DEG: f64 = 40.0;
/// Default camera azimuth around the object, degrees (−90° = on the −y side).
pub const DEFAULT_AZIMUTH_DEG: f64 = -90.0;

impl DepthCamera for SimKinect {
    fn name(&self) -> &str {
        &self.name
    }
    fn intrinsics(&self) -> CameraIntrinsics {
        self.intrinsics
    }
    fn capture(&mut self) -> Result<DepthFrame, DeviceError> {
        Ok(self.render())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disk_cam(noise: KinectNoise, seed: u64) -> SimKinect {
        let obj = ExtrudedObject::disk([0.0, 0.0], 50.0, 10.0, 256).unwrap();
        SimKinect::oblique(obj, noise, seed).unwrap()
    }

    #[test]
    fn ideal_frame_sees_table_and_disk_top_at_the_right_depths() {
        let mut cam = disk_cam(KinectNoise::ideal(), 1);
        let f = cam.capture().unwrap();
        assert_eq!((f.width, f.height), (512, 424));
        // The table fills the view (the top row sees it ≈ 3.7 m away, inside the 4.5 m range);
        // only side-wall pixels seen at grazing incidence (> 85°) return nothing.
        let invalid = f.depth_mm.iter().filter(|&&d| d == 0).count();
        assert!(invalid < 60, "{invalid} invalid pixels");
        // The optical axis hits the disk's top centre at 1200 mm.
        let k = CameraIntrinsics::kinect2();
        let d = cam.ideal_depth_mm(k.cx, k.cy).unwrap();
        assert!((d - 1200.0).abs() < 1e-6, "{d}");
        // A pixel on the top is 10 mm / sin(40°) nearer along the ray than the table behind it
        // would be: compare with a world without the object.
        let flat = SimKinect::new(
            *cam.pose(),
            ExtrudedObject::disk([1e5, 1e5], 1.0, 10.0, 8).unwrap(),
            0.0,
            KinectNoise::ideal(),
            1,
        )
        .unwrap();
        let table = flat.ideal_depth_mm(k.cx, k.cy).unwrap();
        let expected = 10.0 / 40f64.to_radians().sin();
        assert!((table - d - expected).abs() < 1e-6, "{table} {d}");
    }

    #[test]
    fn noise_grows_with_distance_and_edges_make_flying_pixels() {
        let mut ideal = disk_cam(KinectNoise::ideal(), 3);
        let mut noisy = disk_cam(
            KinectNoise {
                dropout_prob: 0.0,
                flying_invalid_prob: 0.0,
                ..KinectNoise::default()
            },
            3,
        );
        let (fi, fn_) = (ideal.render(), noisy.render());
        let w = 512;
        let rms_row = |v: usize| {
            let mut s = 0.0;
            for u in 0..w {
                let i = v * w + u;
                s += (fi.depth_mm[i] as f64 - fn_.depth_mm[i] as f64).powi(2);
            }
            (s / w as f64).sqrt()
        };
        // Top rows look farther away (and at more grazing incidence) than bottom rows.
        let (far, near) = (rms_row(120), rms_row(418));
        assert!(
            far > 1.5 * near && near > 0.5 && far < 20.0,
            "far {far} near {near}"
        );
        // Mixed pixels: with noise off but footprint integration on, pixels straddling the rim
        // measure depths between the disk top and the table, away from the centre ray's depth.
        let mut mixing = disk_cam(
            KinectNoise {
                axial_base_mm: 0.0,
                axial_quadratic_mm_per_m2: 0.0,
                dropout_prob: 0.0,
                flying_invalid_prob: 0.0,
                ..KinectNoise::default()
            },
            3,
        );
        let fm = mixing.render();
        let mut between = 0;
        for i in 0..fm.depth_mm.len() {
            let d = (fm.depth_mm[i] as f64 - fi.depth_mm[i] as f64).abs();
            if d > 3.0 && d < 14.0 {
                between += 1;
            }
        }
        assert!(between > 10, "{between} mixed pixels");
    }

    #[test]
    fn deterministic_per_seed_and_frames_differ() {
        let mut a = disk_cam(KinectNoise::default(), 42);
        let mut b = disk_cam(KinectNoise::default(), 42);
        let (a1, b1) = (a.render(), b.render());
        assert_eq!(a1, b1);
        let a2 = a.render();
        assert_ne!(a1, a2);
        let mut c = disk_cam(KinectNoise::default(), 43);
        assert_ne!(c.render(), a1);
        // Dropouts and filtered flying pixels in the lower half (all in range there).
        let invalid = a1.depth_mm[212 * 512..].iter().filter(|&&d| d == 0).count();
        assert!(invalid > 50 && invalid < 2000, "{invalid} invalid pixels");
    }

    #[test]
    fn bad_scenes_are_refused() {
        assert!(ExtrudedObject::new(vec![[0.0, 0.0], [1.0, 0.0]], 5.0).is_err());
        assert!(ExtrudedObject::new(vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 5.0).is_err());
        assert!(ExtrudedObject::disk([0.0, 0.0], 10.0, 0.0, 32).is_err());
        assert!(CameraPose::look_at([0.0, 0.0, 100.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).is_err());
        let obj = ExtrudedObject::disk([0.0, 0.0], 10.0, 5.0, 32).unwrap();
        let noise = KinectNoise {
            supersample: 0,
            ..KinectNoise::default()
        };
        assert!(SimKinect::oblique(obj.clone(), noise, 0).is_err());
        let below =
            CameraPose::look_at([0.0, -100.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        assert!(SimKinect::new(below, obj.clone(), 0.0, KinectNoise::default(), 0).is_err());
        assert!(obj.contains([0.0, 0.0]) && !obj.contains([11.0, 0.0]));
    }
}
