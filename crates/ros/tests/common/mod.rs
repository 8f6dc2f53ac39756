//! A simulated edge-following run recorded live into an MCAP, with the run log the `follow`
//! command writes, shared by the recording tests.
#![allow(dead_code)]

use activetouch_control::{
    follow_edge, BayesPerceiver, ControlError, DecisionRecord, EdgeServo, FollowHooks, FollowRun,
    FollowStep,
};
use activetouch_devices::{DeviceError, TactileSensor, TapContext, Tapper};
use activetouch_experiments::{common, exploration};
use activetouch_perception::{HistogramModel, Tap};
use activetouch_ros::RunRecorder;
use activetouch_sim::{EdgeSetup, Object, SensorKind, SimWorld};
use serde_json::{json, Value};
use std::path::Path;
use std::sync::OnceLock;

pub const SEED: u64 = 7;

pub fn trained() -> &'static (EdgeSetup, HistogramModel) {
    static TRAINED: OnceLock<(EdgeSetup, HistogramModel)> = OnceLock::new();
    TRAINED.get_or_init(|| {
        let setup = common::edge_setup(SensorKind::IcubEdge);
        let trained = common::train_edge(&setup, SEED).expect("training");
        (setup, trained.model)
    })
}

/// A sensor that fails from tap `fail_at` on, as a node or cable dropping out would.
pub struct FailingSensor<S> {
    pub inner: S,
    pub taps: usize,
    pub fail_at: Option<usize>,
}

impl<S: TactileSensor> TactileSensor for FailingSensor<S> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn n_dims(&self) -> usize {
        self.inner.n_dims()
    }
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        if Some(self.taps) == self.fail_at {
            return Err(DeviceError::Disconnected {
                device: "sensor".into(),
                reason: "link dropped".into(),
            });
        }
        self.taps += 1;
        self.inner.record_tap(context)
    }
}

/// Follows a 30 mm disk on the simulated iCub rig, recording into `mcap` when given (steps and
/// decisions live, as `activetouch follow --record` does), and returns the run log as
/// `activetouch follow` writes it (the keys the library knows).
pub fn follow_disk(mcap: Option<&Path>, fail_at: Option<usize>) -> (FollowRun, Value) {
    follow_disk_with(mcap, fail_at, true)
}

/// [`follow_disk`], with the steps and decisions recorded live (`live_steps`) or only from the
/// run log at the end.
pub fn follow_disk_with(
    mcap: Option<&Path>,
    fail_at: Option<usize>,
    live_steps: bool,
) -> (FollowRun, Value) {
    let (run, log, recorder) = follow_disk_unfinished(mcap, fail_at, live_steps);
    if let Some(rec) = recorder {
        rec.finish("follow", &log).unwrap();
    }
    (run, log)
}

/// [`follow_disk_with`], leaving the recording to be finished.
pub fn follow_disk_unfinished(
    mcap: Option<&Path>,
    fail_at: Option<usize>,
    live_steps: bool,
) -> (FollowRun, Value, Option<RunRecorder>) {
    let (setup, model) = trained();
    let object = Object::disk([0.0, 0.0], 30.0).unwrap();
    let world = SimWorld::physics_edge(setup.clone(), object.clone(), SEED);
    let sensor = FailingSensor {
        inner: world.sensor(),
        taps: 0,
        fail_at,
    };
    let mut config = exploration::follow_config(setup);
    config.start_angle_deg = Some(90.0);
    config.max_taps = 300;
    let start = common::rightmost_point(&object).0;
    let truth = |p: [f64; 2]| Some(common::true_edge(&object, p));
    let policy = EdgeServo::paper(1.0);
    let motion = common::edge_motion(setup);
    let recorder = mcap.map(|p| RunRecorder::create(p).unwrap());
    let result = match &recorder {
        Some(rec) => {
            let mut tapper =
                Tapper::new(rec.robot(world.robot()), rec.sensor(sensor), motion).unwrap();
            let mut perceiver = rec.perceiver(BayesPerceiver::new(model.clone()));
            let on_step = |s: &FollowStep, d: Option<&DecisionRecord>| rec.follow_step(s, d);
            let hooks = FollowHooks {
                truth: Some(&truth),
                on_step: live_steps.then_some(&on_step as _),
                ..Default::default()
            };
            follow_edge(&mut tapper, &mut perceiver, &policy, &config, start, hooks)
        }
        None => {
            let mut tapper = Tapper::new(world.robot(), sensor, motion).unwrap();
            let mut perceiver = BayesPerceiver::new(model.clone());
            let hooks = FollowHooks {
                truth: Some(&truth),
                ..Default::default()
            };
            follow_edge(&mut tapper, &mut perceiver, &policy, &config, start, hooks)
        }
    };
    let (run, error) = match result {
        Ok(run) => (run, None),
        Err(ControlError::Interrupted { source, run }) => (*run, Some(source.to_string())),
        Err(e) => panic!("follow failed before it started: {e}"),
    };
    let log = json!({
        "object": object.name(),
        "sensor": "icub-edge",
        "robot": "sim",
        "policy": "servo",
        "gain": 1.0,
        "config": config,
        "seed": SEED,
        "status": run.status,
        "reason": run.reason,
        "summary": run.summary,
        "outline_mm": object.outline_mm(),
        "vision": null,
        "decisions": run.decisions,
        "steps": run.steps,
        "error": error,
        "egm": null,
    });
    (run, log, recorder)
}

/// JSON values equal, numbers within a relative 1e-9 (mm → m → mm is not exact in binary).
pub fn assert_json_close(a: &Value, b: &Value, at: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0),
                "{at}: {x} vs {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths");
            for (k, (p, q)) in x.iter().zip(y).enumerate() {
                assert_json_close(p, q, &format!("{at}[{k}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{at}: keys");
            for (k, v) in x {
                assert_json_close(v, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}
