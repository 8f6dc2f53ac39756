//! The Rust side of the Gymnasium environment `activetouch/EdgeFollow-v0`
//! (`python/activetouch/gym.py`): a physics world of `activetouch-sim` (the simulator the papers'
//! reproduction uses) stepped one tap at a time.
//!
//! Frame of the moves: the sensor carries a heading, initially the counter-clockwise tangent of
//! the outline at the start point (the outline's rightmost point, where the CLI's follower
//! starts). An action `(radial, tangential)` in mm moves the sensor `tangential` along the
//! heading and `radial` to its right — outward while it travels counter-clockwise round the
//! object, as the papers' radial axis — then taps there; the heading becomes the direction of
//! that move. Progress is measured as arc length along the outline (counter-clockwise positive)
//! of the outline point nearest the sensor.

use activetouch_devices::Tapper;
use activetouch_experiments::common::{self, BASE_SEED};
use activetouch_perception::Tap;
use activetouch_sim::{EdgeSetup, Object, SimRobot, SimSensor, SimWorld};
use nalgebra::Point2;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{experiment, runtime, value_error};
use crate::follow::{edge_setup, load_object};
use crate::model::HistogramModel;

/// An outline as a closed polygon, parameterised by counter-clockwise arc length.
struct Outline {
    points: Vec<[f64; 2]>,
    /// Arc length at each vertex (in the polygon's own order), and the total.
    cumulative: Vec<f64>,
    perimeter_mm: f64,
    /// The polygon runs clockwise (its arc length is then negated).
    clockwise: bool,
}

impl Outline {
    fn new(points: Vec<[f64; 2]>) -> Result<Self, String> {
        if points.len() < 3 {
            return Err(format!("the outline has {} points; need 3", points.len()));
        }
        let n = points.len();
        let mut cumulative = Vec::with_capacity(n);
        let (mut length, mut area2) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = (points[i], points[(i + 1) % n]);
            cumulative.push(length);
            length += ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            area2 += a[0] * b[1] - b[0] * a[1];
        }
        if length.is_nan() || length <= 0.0 {
            return Err("the outline has zero length".into());
        }
        Ok(Self {
            points,
            cumulative,
            perimeter_mm: length,
            clockwise: area2 < 0.0,
        })
    }

    /// Counter-clockwise arc length of the outline point nearest `p`, in [0, perimeter), and
    /// the counter-clockwise tangent direction there (radians).
    fn locate(&self, p: [f64; 2]) -> (f64, f64) {
        let n = self.points.len();
        let (mut best, mut best_s, mut best_dir) = (f64::INFINITY, 0.0, 0.0);
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            if len2 == 0.0 {
                continue;
            }
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
            let d2 = (p[0] - qx).powi(2) + (p[1] - qy).powi(2);
            if d2 < best {
                best = d2;
                best_s = self.cumulative[i] + t * len2.sqrt();
                best_dir = dy.atan2(dx);
            }
        }
        if self.clockwise {
            (
                (self.perimeter_mm - best_s) % self.perimeter_mm,
                best_dir + std::f64::consts::PI,
            )
        } else {
            (best_s, best_dir)
        }
    }

    /// The signed arc-length change from `from` to `to`, wrapped to (−perimeter/2, perimeter/2].
    fn progress(&self, from: f64, to: f64) -> f64 {
        let l = self.perimeter_mm;
        let mut d = (to - from) % l;
        if d > l / 2.0 {
            d -= l;
        } else if d <= -l / 2.0 {
            d += l;
        }
        d
    }
}

/// One episode's state.
struct Episode {
    tapper: Tapper<SimRobot, SimSensor>,
    position_mm: [f64; 2],
    heading_rad: f64,
    arc_mm: f64,
    travelled_mm: f64,
    steps: usize,
}

/// The edge-following world stepped tap by tap (see the module docs of `gym_env.rs` for the
/// frame of the moves). Used by `activetouch.gym.EdgeFollowEnv`; usable alone.
///
/// `EdgeFollowSim(sensor="tactip-edge", object="disk:radius=20", loss_distance_mm=None,
/// robot_noise_mm=0.0)`: `loss_distance_mm` (default: the farthest location class of the
/// sensor's grid from the edge) is how far from the edge the sensor may stray before the
/// episode is lost.
#[pyclass(module = "activetouch", name = "EdgeFollowSim")]
pub struct EdgeFollowSim {
    setup: EdgeSetup,
    object: Object,
    outline: Outline,
    loss_distance_mm: f64,
    robot_noise_mm: f64,
    episode: Option<Episode>,
}

impl EdgeFollowSim {
    fn tap_array<'py>(&self, py: Python<'py>, tap: Tap) -> PyResult<Bound<'py, PyAny>> {
        let (s, d) = (tap.n_samples(), tap.n_dims());
        Ok(PyArray1::from_vec(py, tap.into_values())
            .reshape([s, d])?
            .into_any())
    }

    /// The step report: where the sensor is relative to the edge and what the move achieved.
    fn info<'py>(&self, py: Python<'py>, progress_mm: f64) -> PyResult<Bound<'py, PyDict>> {
        let e = self.episode.as_ref().expect("an episode is running");
        let q = self
            .object
            .query(Point2::new(e.position_mm[0], e.position_mm[1]));
        let distance_mm = -q.signed_distance_mm;
        let info = PyDict::new(py);
        info.set_item("position_mm", e.position_mm.to_vec())?;
        info.set_item("heading_deg", e.heading_rad.to_degrees())?;
        info.set_item("distance_mm", distance_mm)?;
        info.set_item("edge_angle_deg", q.tangent_angle_deg)?;
        info.set_item("progress_mm", progress_mm)?;
        info.set_item("travelled_mm", e.travelled_mm)?;
        info.set_item("perimeter_mm", self.outline.perimeter_mm)?;
        info.set_item("steps", e.steps)?;
        info.set_item("closed", e.travelled_mm >= self.outline.perimeter_mm)?;
        info.set_item("lost", distance_mm.abs() > self.loss_distance_mm)?;
        Ok(info)
    }

    fn tap_here(py: Python<'_>, e: &mut Episode) -> PyResult<Tap> {
        let [x, y] = e.position_mm;
        let tapper = &mut e.tapper;
        py.detach(|| tapper.tap_at(x, y))
            .map_err(|err| runtime(&err))
    }
}

#[pymethods]
impl EdgeFollowSim {
    #[new]
    #[pyo3(signature = (sensor="tactip-edge", object="disk:radius=20", loss_distance_mm=None, robot_noise_mm=0.0))]
    fn new(
        sensor: &str,
        object: &str,
        loss_distance_mm: Option<f64>,
        robot_noise_mm: f64,
    ) -> PyResult<Self> {
        let (_, setup) = edge_setup(sensor)?;
        let object = load_object(object)?;
        let outline = Outline::new(object.outline_mm()).map_err(value_error)?;
        let origin = setup.location_origin_mm();
        let reach = setup
            .grid()
            .locations_mm()
            .iter()
            .map(|l| (l - origin).abs())
            .fold(0.0, f64::max);
        let loss_distance_mm = loss_distance_mm.unwrap_or(reach);
        if !(loss_distance_mm.is_finite() && loss_distance_mm > 0.0) {
            return Err(value_error(format!(
                "loss_distance_mm must be a positive number, got {loss_distance_mm}"
            )));
        }
        if !(robot_noise_mm.is_finite() && robot_noise_mm >= 0.0) {
            return Err(value_error(format!(
                "robot_noise_mm must be a finite number ≥ 0, got {robot_noise_mm}"
            )));
        }
        Ok(Self {
            setup,
            object,
            outline,
            loss_distance_mm,
            robot_noise_mm,
            episode: None,
        })
    }

    /// Starts an episode on a fresh world seeded by `seed` (tap k's noise comes from
    /// (seed, k), so equal seeds give equal episodes): taps at the outline's rightmost point.
    /// Returns (tap float32 [n_samples, n_dims], info).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let world = SimWorld::following_edge(self.setup.clone(), self.object.clone(), seed)
            .with_robot_noise(self.robot_noise_mm);
        let tapper = Tapper::new(
            world.robot(),
            world.sensor(),
            common::edge_motion(&self.setup),
        )
        .map_err(|e| runtime(&e))?;
        let start = common::rightmost_point(&self.object).0;
        let (arc_mm, heading_rad) = self.outline.locate(start);
        let mut episode = Episode {
            tapper,
            position_mm: start,
            heading_rad,
            arc_mm,
            travelled_mm: 0.0,
            steps: 0,
        };
        let tap = Self::tap_here(py, &mut episode)?;
        self.episode = Some(episode);
        let info = self.info(py, 0.0)?;
        Ok((self.tap_array(py, tap)?, info))
    }

    /// Moves `tangential_mm` along the heading and `radial_mm` to its right (outward when
    /// travelling counter-clockwise), taps, and turns the heading to the move's direction.
    /// Returns (tap, info); info holds progress_mm (arc length gained, counter-clockwise
    /// positive), distance_mm (to the edge, positive outside), closed and lost.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        radial_mm: f64,
        tangential_mm: f64,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        if !(radial_mm.is_finite() && tangential_mm.is_finite()) {
            return Err(value_error(format!(
                "the move ({radial_mm}, {tangential_mm}) mm is not finite"
            )));
        }
        let Some(e) = self.episode.as_mut() else {
            return Err(value_error("call reset() before step()"));
        };
        let (s, c) = e.heading_rad.sin_cos();
        let dx = tangential_mm * c + radial_mm * s;
        let dy = tangential_mm * s - radial_mm * c;
        e.position_mm = [e.position_mm[0] + dx, e.position_mm[1] + dy];
        if dx.hypot(dy) > 1e-9 {
            e.heading_rad = dy.atan2(dx);
        }
        e.steps += 1;
        let tap = Self::tap_here(py, e)?;
        let (arc, _) = self.outline.locate(e.position_mm);
        let progress = self.outline.progress(e.arc_mm, arc);
        e.arc_mm = arc;
        e.travelled_mm += progress;
        let info = self.info(py, progress)?;
        Ok((self.tap_array(py, tap)?, info))
    }

    #[getter]
    fn n_samples(&self) -> usize {
        self.setup.n_samples()
    }
    #[getter]
    fn n_dims(&self) -> usize {
        self.setup.n_dims()
    }
    #[getter]
    fn perimeter_mm(&self) -> f64 {
        self.outline.perimeter_mm
    }
    #[getter]
    fn loss_distance_mm(&self) -> f64 {
        self.loss_distance_mm
    }
    /// The object's outline, mm [n_points, 2].
    #[getter]
    fn outline_mm(&self) -> Vec<[f64; 2]> {
        self.outline.points.clone()
    }
}

/// The model `follow` uses by default for an edge sensor: trained on the simulated training
/// set of the reproduction's base seed (each paper's measurement-model settings).
#[pyfunction]
pub fn default_edge_model(py: Python<'_>, sensor: &str) -> PyResult<HistogramModel> {
    let (_, setup) = edge_setup(sensor)?;
    let inner = py
        .detach(|| common::train_edge(&setup, BASE_SEED))
        .map_err(experiment)?
        .model;
    Ok(HistogramModel { inner })
}
