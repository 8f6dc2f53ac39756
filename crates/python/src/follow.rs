//! `activetouch.follow`: edge following around an object outline (exploration paper §III-C,
//! angle/position paper §III-D) on the simulated world or with a real ABB controller
//! (`rapid://host:port`, `egm://addr:port`) and the simulated sensor tapping where the
//! controller says the robot is — the CLI's `follow` without vision or a real sensor.
//!
//! The run goes through the rig layer exactly as the CLI's does: the keywords become the rig's
//! typed `FollowOptions`, `FollowRigConfig::resolve` fills the defaults and checks every value,
//! `FollowRig` brings robot, sensor, model and policy up and runs, and its `FollowReport` is
//! what the CLI writes as `run.json`.

use activetouch_perception::HistogramModel as RustModel;
use activetouch_rig::config::FollowOptions;
use activetouch_rig::object::SHORT_FORMS;
use activetouch_rig::{FollowRig, FollowRigConfig, RigError};
use activetouch_sim::{EdgeSetup, Object, SensorKind};
use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

use crate::data::json_to_py;
use crate::errors::{chain, perception, value_error};
use crate::model::HistogramModel;

/// Whether `text` names one of the rig's short forms (`disk:…`, `tape`, …) rather than a file.
fn is_short_form(text: &str) -> bool {
    let kind = text.split_once(':').map_or(text, |(k, _)| k);
    SHORT_FORMS
        .iter()
        .any(|(names, _, _)| names.contains(&kind))
}

/// A shape from the rig's object loader: a short form (`disk:radius=20`, …, `ValueError` when
/// ill-formed) or a JSON shape file (`OSError` when it cannot be read).
pub fn load_object(text: &str) -> PyResult<Object> {
    if !is_short_form(text) && !Path::new(text).is_file() {
        return Err(PyOSError::new_err(format!(
            "object {text}: not a short form and not a readable shape file"
        )));
    }
    activetouch_rig::object::load(text).map_err(|e| rig_error(&e))
}

/// The edge setup of an edge sensor name.
pub fn edge_setup(sensor: &str) -> PyResult<(SensorKind, EdgeSetup)> {
    let kind: SensorKind = sensor
        .parse()
        .map_err(|e: activetouch_sim::SimError| value_error(format!("sensor: {}", chain(&e))))?;
    match kind {
        SensorKind::TactipEdge => Ok((kind, EdgeSetup::tactip_edge())),
        SensorKind::IcubEdge => Ok((kind, EdgeSetup::icub_edge())),
        SensorKind::TactipRoller => Err(value_error(
            "sensor tactip-roller is for manipulation, not edge following",
        )),
    }
}

/// Rig errors: a refused value → `ValueError`; a device, link or run failure → `RuntimeError`.
fn rig_error(e: &RigError) -> PyErr {
    match e {
        RigError::Config(_) => value_error(chain(e)),
        _ => PyRuntimeError::new_err(chain(e)),
    }
}

/// Brings the rig up and runs it (no Python objects: it runs with the GIL released); the run
/// log as JSON, with `error` set when a device failure interrupted the run.
fn run_rig(
    options: FollowOptions,
    model: Option<RustModel>,
) -> Result<serde_json::Value, RigError> {
    let config = FollowRigConfig::resolve(options, None)?;
    let mut rig = FollowRig::open_with_model(&config, None, model)?;
    let outcome = rig.run(None)?;
    serde_json::to_value(&outcome.report)
        .map_err(|e| RigError::Device(format!("writing the run log: {e}")))
}

/// Follows the outline of `object` (`disk:radius=20`, `ellipse:a=40,b=25[,rot=30]`,
/// `rect:w=80,h=40[,r=5]`, `tape`, or a JSON shape file) with the `sensor` ("tactip-edge" or
/// "icub-edge", simulated) on `robot` ("sim", "replay", or a controller `rapid://host:port` /
/// `egm://addr:port`). Keywords as the CLI's `follow`: policy ("edge-servo" | "fixation" |
/// "infogain"), gain, threshold, alpha, start_mm (x, y), model (a HistogramModel or a path;
/// default: trained on simulated data of the sensor), max_taps, robot_noise_mm,
/// work_object_mm (x, y, z). Returns what `run.json` holds, as a dict; a run that a device
/// failure interrupted still returns its log, with `error` set and `status` "failed".
#[pyfunction]
#[pyo3(signature = (object, robot="sim", sensor="tactip-edge", seed=0, *, policy=None, gain=1.0, threshold=None, alpha=None, start_mm=None, model=None, max_taps=4000, robot_noise_mm=0.0, work_object_mm=[400.0, 0.0, 100.0]))]
#[allow(clippy::too_many_arguments)]
pub fn follow<'py>(
    py: Python<'py>,
    object: &str,
    robot: &str,
    sensor: &str,
    seed: u64,
    policy: Option<String>,
    gain: f64,
    threshold: Option<f64>,
    alpha: Option<f64>,
    start_mm: Option<[f64; 2]>,
    model: Option<&Bound<'py, PyAny>>,
    max_taps: usize,
    robot_noise_mm: f64,
    work_object_mm: [f64; 3],
) -> PyResult<Bound<'py, PyAny>> {
    edge_setup(sensor)?;
    if let Some(p) = start_mm {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(value_error("start_mm must be finite"));
        }
    }
    // A missing shape file is an OSError, as for every other file this package reads.
    load_object(object)?;
    let model = match model {
        None => None,
        Some(m) => Some(match m.cast::<HistogramModel>() {
            Ok(m) => m.get().inner.clone(),
            Err(_) => {
                let path: PathBuf = m.extract().map_err(|_| {
                    value_error("model must be a HistogramModel or a path to a model file")
                })?;
                RustModel::load(&path).map_err(perception)?
            }
        }),
    };
    let options = FollowOptions {
        object: Some(object.to_string()),
        robot: Some(robot.to_string()),
        sensor: Some(sensor.to_string()),
        policy,
        gain: Some(gain),
        threshold,
        alpha,
        start_mm,
        max_taps: Some(max_taps),
        robot_noise_mm: Some(robot_noise_mm),
        work_object_mm: Some(work_object_mm),
        seed: Some(seed),
        ..FollowOptions::default()
    };
    let value = py
        .detach(|| run_rig(options, model))
        .map_err(|e| rig_error(&e))?;
    json_to_py(py, &value)
}
