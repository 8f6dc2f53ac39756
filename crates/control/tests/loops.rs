//! The perceive–act loops against a tiny fake world: a robot that goes where it is told, a
//! "sensor" whose tap carries the true (radial, angle) of the nearest edge plus noise, and a
//! Gaussian-likelihood perceiver over a small grid.

use activetouch_control::*;
use activetouch_devices::{
    DeviceError, Pose, RecordingRobot, TactileSensor, TapContext, TapMotion, Tapper,
};
use activetouch_perception::Tap;
use std::cell::Cell;
use std::rc::Rc;

/// Tiny deterministic noise source (xorshift), enough for a fake.
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// Polygon outline, counter-clockwise.
fn truth_of(poly: &[[f64; 2]], p: [f64; 2]) -> TrueEdge {
    let mut best = (f64::INFINITY, [0.0, 0.0], 0.0);
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        let s = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0);
        let q = [a[0] + s * d[0], a[1] + s * d[1]];
        let dist = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
        if dist < best.0 {
            best = (dist, q, d[1].atan2(d[0]).to_degrees());
        }
    }
    // Inside test by winding (crossing number).
    let mut inside = false;
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
        {
            inside = !inside;
        }
    }
    TrueEdge {
        signed_distance_mm: if inside { -best.0 } else { best.0 },
        tangent_deg: best.2,
        nearest_mm: best.1,
    }
}

struct EdgeSensor {
    poly: Vec<[f64; 2]>,
    noise: Noise,
}
impl TactileSensor for EdgeSensor {
    fn name(&self) -> &str {
        "fake-edge"
    }
    fn n_dims(&self) -> usize {
        3
    }
    fn record_tap(&mut self, c: &TapContext) -> Result<Tap, DeviceError> {
        let t = truth_of(&self.poly, [c.pose.position_mm.x, c.pose.position_mm.y]);
        let r = t.signed_distance_mm.clamp(-12.0, 12.0) + 0.6 * self.noise.next();
        let a = t.tangent_deg.to_radians() + 0.2 * self.noise.next();
        Tap::new(1, 3, vec![r as f32, a.cos() as f32, a.sin() as f32])
            .map_err(|e| DeviceError::Other(e.to_string()))
    }
}

/// Gaussian likelihood over radial classes −9..=10 mm and 18 angles.
struct FakePerceiver {
    loc: Vec<f64>,
    id: Vec<f64>,
    p: Vec<f64>,
}
impl FakePerceiver {
    fn edge() -> Self {
        let loc: Vec<f64> = (-9..=10).map(|v| v as f64).collect();
        let id: Vec<f64> = (0..18).map(|i| i as f64 * 20.0).collect();
        let n = loc.len() * id.len();
        Self {
            loc,
            id,
            p: vec![1.0 / n as f64; n],
        }
    }
    fn line(n: usize, step: f64) -> Self {
        let loc: Vec<f64> = (0..n).map(|i| i as f64 * step).collect();
        Self {
            loc,
            id: vec![0.0],
            p: vec![1.0 / n as f64; n],
        }
    }
    fn normalise(&mut self) {
        let s: f64 = self.p.iter().sum();
        self.p.iter_mut().for_each(|v| *v /= s);
    }
}
impl Perceiver for FakePerceiver {
    fn locations_mm(&self) -> &[f64] {
        &self.loc
    }
    fn identities_deg(&self) -> &[f64] {
        &self.id
    }
    fn reset(&mut self, prior: Option<&[f64]>) -> Result<(), ControlError> {
        match prior {
            Some(w) => self.p.copy_from_slice(w),
            None => self.p.iter_mut().for_each(|v| *v = 1.0),
        }
        self.normalise();
        Ok(())
    }
    fn observe(&mut self, tap: &Tap) -> Result<(), ControlError> {
        let v = tap.values();
        let n_id = self.id.len();
        for (c, p) in self.p.iter_mut().enumerate() {
            let (l, i) = (c / n_id, c % n_id);
            let dr = (v[0] as f64 - self.loc[l]) / 1.0;
            let mut ll = -0.5 * dr * dr;
            if n_id > 1 {
                let a = self.id[i].to_radians();
                let dc = v[1] as f64 - a.cos();
                let ds = v[2] as f64 - a.sin();
                ll += -0.5 * (dc * dc + ds * ds) / 0.04;
            }
            *p *= ll.exp().max(1e-300);
        }
        self.normalise();
        Ok(())
    }
    fn probabilities(&self) -> &[f64] {
        &self.p
    }
    fn shift_locations(&mut self, delta: i64, fill: Fill) {
        let n_id = self.id.len();
        let n = self.loc.len() as i64;
        let old = self.p.clone();
        for l in 0..n {
            let src = l - delta;
            for i in 0..n_id {
                self.p[l as usize * n_id + i] = if (0..n).contains(&src) {
                    old[src as usize * n_id + i]
                } else {
                    match fill {
                        Fill::Uniform => 1.0 / (n as f64 * n_id as f64),
                        Fill::Replicate => old[src.clamp(0, n - 1) as usize * n_id + i],
                        Fill::UniformLocation => {
                            (0..n as usize).map(|r| old[r * n_id + i]).sum::<f64>() / n as f64
                        }
                    }
                };
            }
        }
        self.normalise();
    }
    fn temper(&mut self, alpha: f64) {
        self.p.iter_mut().for_each(|v| *v = v.powf(alpha));
        self.normalise();
    }
}

fn tapper(sensor: EdgeSensor) -> Tapper<RecordingRobot, EdgeSensor> {
    Tapper::new(
        RecordingRobot::at(Pose::from_xyz_mm(0.0, 0.0, 5.0)),
        sensor,
        TapMotion {
            n_samples: 1,
            ..TapMotion::default()
        },
    )
    .unwrap()
}

fn circle(r: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

fn star() -> Vec<[f64; 2]> {
    (0..200)
        .map(|i| {
            let t = i as f64 / 200.0 * std::f64::consts::TAU;
            let r = 30.0 + 7.0 * (4.0 * t).cos();
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

fn run(poly: Vec<[f64; 2]>, start: [f64; 2], gain: f64) -> FollowRun {
    let config = FollowConfig {
        threshold: 0.8,
        start_angle_deg: Some(90.0),
        ..FollowConfig::default()
    };
    run_with(poly, start, gain, &config)
}

fn run_with(poly: Vec<[f64; 2]>, start: [f64; 2], gain: f64, config: &FollowConfig) -> FollowRun {
    let truth_poly = poly.clone();
    let truth = move |p: [f64; 2]| Some(truth_of(&truth_poly, p));
    let mut t = tapper(EdgeSensor {
        poly,
        noise: Noise(0x9e3779b97f4a7c15),
    });
    let mut perceiver = FakePerceiver::edge();
    // every step and decision reaches the hook as it is logged, in order
    let seen = std::cell::RefCell::new((Vec::new(), Vec::new()));
    let on_step = |s: &FollowStep, d: Option<&DecisionRecord>| {
        assert_eq!(s.decided, d.is_some());
        let mut seen = seen.borrow_mut();
        seen.0.push(s.clone());
        seen.1.extend(d.cloned());
    };
    let run = follow_edge(
        &mut t,
        &mut perceiver,
        &EdgeServo::paper(gain),
        config,
        start,
        FollowHooks {
            truth: Some(&truth),
            on_step: Some(&on_step),
            ..Default::default()
        },
    )
    .unwrap();
    let (steps, decisions) = seen.into_inner();
    assert_eq!(steps, run.steps);
    assert_eq!(decisions, run.decisions);
    run
}

#[test]
fn follows_a_disk_closed_with_small_error() {
    let r = run(circle(20.0, 360), [20.0, 0.0], 1.0);
    assert_eq!(r.status, RunStatus::Closed, "{}", r.reason);
    assert!(
        r.summary.mean_position_error_mm.unwrap() < 2.0,
        "{:?}",
        r.summary
    );
    assert!(
        r.summary.mean_angle_error_deg.unwrap() < 15.0,
        "{:?}",
        r.summary
    );
    // About one turn: the perimeter over the 3 mm step.
    let n = r.summary.n_decisions as f64;
    assert!((30.0..60.0).contains(&n), "{n} decisions");
    let json = serde_json::to_string(&r).unwrap();
    let back: FollowRun = serde_json::from_str(&json).unwrap();
    assert_eq!(back.status, RunStatus::Closed);
}

#[test]
fn the_exploration_settings_close_a_disk_too() {
    // Eq. 6 fill uniform over location only, and no bound on the radial excursion.
    let config = FollowConfig {
        threshold: 0.8,
        start_angle_deg: Some(90.0),
        shift_fill: Fill::UniformLocation,
        max_episode_excursion_mm: Some(f64::INFINITY),
        ..FollowConfig::default()
    };
    for gain in [0.5, 1.0, 1.5] {
        let r = run_with(circle(20.0, 360), [20.0, 0.0], gain, &config);
        assert_eq!(r.status, RunStatus::Closed, "g = {gain}: {}", r.reason);
        assert!(
            r.summary.mean_position_error_mm.unwrap() < 2.0,
            "{:?}",
            r.summary
        );
    }
}

#[test]
fn follows_a_non_convex_outline_closed() {
    let r = run(star(), [37.0, 0.0], 1.0);
    assert_eq!(r.status, RunStatus::Closed, "{}", r.reason);
    assert!(
        r.summary.mean_position_error_mm.unwrap() < 2.5,
        "{:?}",
        r.summary
    );
    assert!(r.summary.turning_deg > 300.0);
}

#[test]
fn a_large_disk_also_closes_with_a_large_gain() {
    let r = run(circle(60.0, 720), [60.0, 0.0], 2.0);
    assert_eq!(r.status, RunStatus::Closed, "{}", r.reason);
}

#[test]
fn far_from_any_edge_the_follower_reports_lost() {
    // Start 80 mm away: every tap is free space and corrections along the assumed normal lead
    // nowhere useful.
    let r = run(circle(10.0, 90), [10.0, 80.0], 1.0);
    assert_eq!(r.status, RunStatus::Lost, "{}", r.reason);
    assert!(r.steps.len() < 100);
}

#[test]
fn visual_prior_hook_is_used_for_each_decision_episode() {
    let poly = circle(20.0, 360);
    let truth_poly = poly.clone();
    let truth = move |p: [f64; 2]| Some(truth_of(&truth_poly, p));
    let calls = Rc::new(Cell::new(0usize));
    let c2 = calls.clone();
    let mut prior = move |_: [f64; 2], _: Option<f64>| {
        c2.set(c2.get() + 1);
        None
    };
    let mut t = tapper(EdgeSensor {
        poly,
        noise: Noise(7),
    });
    let mut perceiver = FakePerceiver::edge();
    let r = follow_edge(
        &mut t,
        &mut perceiver,
        &Fixation {
            target_mm: 0.0,
            exploratory_step_mm: 2.0,
        },
        &FollowConfig {
            start_angle_deg: Some(90.0),
            ..FollowConfig::default()
        },
        [20.0, 0.0],
        FollowHooks {
            truth: Some(&truth),
            prior: Some(Box::new(&mut prior)),
            stop: None,
            on_step: None,
        },
    )
    .unwrap();
    assert_eq!(r.status, RunStatus::Closed, "{}", r.reason);
    // Once at the start, once after every decision but the closing one.
    assert_eq!(calls.get(), r.summary.n_decisions);
}

/// 1-D roller: tap value = location of the sensor relative to the object (+noise).
struct Roller {
    offset: Rc<Cell<f64>>,
    noise: Noise,
}
impl TactileSensor for Roller {
    fn name(&self) -> &str {
        "fake-roller"
    }
    fn n_dims(&self) -> usize {
        1
    }
    fn record_tap(&mut self, c: &TapContext) -> Result<Tap, DeviceError> {
        let x = c.pose.position_mm.x - self.offset.get() + 1.5 * self.noise.next();
        Tap::new(1, 1, vec![x as f32]).map_err(|e| DeviceError::Other(e.to_string()))
    }
}

fn manipulation(alpha: f64, disturb: bool) -> ManipulateRun {
    let offset = Rc::new(Cell::new(0.0));
    let sensor = Roller {
        offset: offset.clone(),
        noise: Noise(42),
    };
    let mut t = Tapper::new(
        RecordingRobot::at(Pose::from_xyz_mm(40.0, 0.0, 5.0)),
        sensor,
        TapMotion {
            n_samples: 1,
            ..TapMotion::default()
        },
    )
    .unwrap();
    let mut p = FakePerceiver::line(161, 0.5);
    let o2 = offset.clone();
    let mut truth = move |t: &mut Tapper<RecordingRobot, Roller>| {
        Some(t.robot.current_pose().position_mm.x - o2.get())
    };
    let mut disturbance = move |time: f64, _: &mut Tapper<RecordingRobot, Roller>| {
        if disturb && (time - 50.0).abs() < 1e-9 {
            offset.set(offset.get() + 20.0);
        }
    };
    let config = ManipulateConfig {
        policy: Trajectory {
            target: SineRamp::paper(40.0),
            max_move_mm: 10.0,
        },
        alpha,
        duration_s: 100.0,
        dt_s: 1.0,
        origin_mm: [0.0, 0.0],
        start_location_mm: 40.0,
        keep_contact: disturb,
    };
    manipulate(
        &mut t,
        &mut p,
        &config,
        ManipulateHooks {
            truth: Some(&mut truth),
            disturbance: Some(&mut disturbance),
        },
    )
    .unwrap()
}

#[test]
fn recursive_bayes_tracks_best_without_disturbance() {
    let a1 = manipulation(1.0, false);
    let a0 = manipulation(0.0, false);
    assert_eq!(a1.status, RunStatus::Finished);
    assert_eq!(a1.steps.len(), 101);
    assert!(
        a1.summary.mean_tracking_error_mm.unwrap() < a0.summary.mean_tracking_error_mm.unwrap()
    );
}

#[test]
fn diminished_prior_recovers_from_a_disturbance_recursive_bayes_does_not() {
    let a1 = manipulation(1.0, true);
    let a0 = manipulation(0.0, true);
    assert!(a1.recovery_time_s(50.0, 3.0, 5).is_none());
    let r0 = a0
        .recovery_time_s(50.0, 3.0, 5)
        .expect("alpha = 0 recovers");
    assert!(r0 <= 3.0, "{r0}");
    assert!(a1.tracking_error_between(60.0, 100.0).unwrap() > 10.0);
}

/// The delay of the number for the paper's Figs. 9B/10B: α = 0 takes up the 20 mm shift with
/// its next tap and the correcting moves (≤ 10 mm each) come after it; α = 1 never realizes it.
/// (The fake perceiver's probabilities underflow to zero, so it cannot show α = 0.95's delay;
/// the reproduction's α = 0.95 claim, 2–30 s on the roller model, does.)
#[test]
fn the_disturbance_is_realized_before_it_is_corrected() {
    let [d1, d0] = [1.0, 0.0].map(|a| {
        let run = manipulation(a, true);
        (
            run.realisation_time_s(50.0, 3.0, 5),
            run.recovery_time_s(50.0, 3.0, 5),
        )
    });
    assert_eq!(d1, (None, None));
    let (real0, rec0) = (d0.0.unwrap(), d0.1.unwrap());
    assert!(real0 <= 1.0, "{real0}");
    assert!(rec0 >= real0 + 1.0, "{d0:?}");
}

#[test]
fn sharp_corners_are_passed_with_backtracking() {
    // An equilateral triangle (60° corners, 120° turns) of side 60 mm, counter-clockwise.
    let tri = vec![[30.0, 0.0], [-15.0, 26.0], [-15.0, -26.0]];
    let truth_poly = tri.clone();
    let truth = move |p: [f64; 2]| Some(truth_of(&truth_poly, p));
    let mut t = tapper(EdgeSensor {
        poly: tri,
        noise: Noise(11),
    });
    let mut perceiver = FakePerceiver::edge();
    let config = FollowConfig {
        start_angle_deg: Some(120.0),
        backtrack_after: Some(2),
        ..FollowConfig::default()
    };
    let r = follow_edge(
        &mut t,
        &mut perceiver,
        &EdgeServo::paper(1.0),
        &config,
        [7.5, 13.0],
        FollowHooks {
            truth: Some(&truth),
            prior: None,
            stop: None,
            on_step: None,
        },
    )
    .unwrap();
    assert_eq!(r.status, RunStatus::Closed, "{}", r.reason);
    assert!(
        r.summary.mean_position_error_mm.unwrap() < 3.0,
        "{:?}",
        r.summary
    );
}

#[test]
fn follow_config_files_without_a_shift_fill_keep_the_uniform_fill() {
    let old: FollowConfig = serde_json::from_str(r#"{"threshold": 0.5}"#).unwrap();
    assert_eq!(old.shift_fill, Fill::Uniform);
    let new: FollowConfig = serde_json::from_str(r#"{"shift_fill": "uniform_location"}"#).unwrap();
    assert_eq!(new.shift_fill, Fill::UniformLocation);
}

/// A perceiver whose source fails on its `fail_at`-th tap (1-based), as a sensor whose link
/// drops mid-run would.
struct FailingPerceiver {
    inner: FakePerceiver,
    observed: usize,
    fail_at: usize,
}
impl Perceiver for FailingPerceiver {
    fn locations_mm(&self) -> &[f64] {
        self.inner.locations_mm()
    }
    fn identities_deg(&self) -> &[f64] {
        self.inner.identities_deg()
    }
    fn reset(&mut self, prior: Option<&[f64]>) -> Result<(), ControlError> {
        self.inner.reset(prior)
    }
    fn observe(&mut self, tap: &Tap) -> Result<(), ControlError> {
        self.observed += 1;
        if self.observed == self.fail_at {
            return Err(ControlError::Device(DeviceError::Disconnected {
                device: "fake".into(),
                reason: "link dropped".into(),
            }));
        }
        self.inner.observe(tap)
    }
    fn probabilities(&self) -> &[f64] {
        self.inner.probabilities()
    }
    fn shift_locations(&mut self, delta: i64, fill: Fill) {
        self.inner.shift_locations(delta, fill)
    }
    fn temper(&mut self, alpha: f64) {
        self.inner.temper(alpha)
    }
}

/// Follows a 30 mm disk from its rightmost point with `perceiver` and the `stop` hook.
fn disk_run(
    perceiver: &mut dyn Perceiver,
    stop: Option<&dyn Fn() -> bool>,
) -> Result<FollowRun, ControlError> {
    let poly = circle(30.0, 200);
    let truth_poly = poly.clone();
    let truth = move |p: [f64; 2]| Some(truth_of(&truth_poly, p));
    let mut t = tapper(EdgeSensor {
        poly,
        noise: Noise(0x9e3779b97f4a7c15),
    });
    let config = FollowConfig {
        threshold: 0.8,
        start_angle_deg: Some(90.0),
        ..FollowConfig::default()
    };
    follow_edge(
        &mut t,
        perceiver,
        &EdgeServo::paper(0.5),
        &config,
        [30.0, 0.0],
        FollowHooks {
            truth: Some(&truth),
            prior: None,
            stop,
            on_step: None,
        },
    )
}

#[test]
fn a_failure_mid_run_returns_the_steps_recorded_before_it() {
    let mut perceiver = FailingPerceiver {
        inner: FakePerceiver::edge(),
        observed: 0,
        fail_at: 13,
    };
    let result = disk_run(&mut perceiver, None);
    let Err(error) = result else {
        panic!("the failure was not reported")
    };
    let message = error.to_string();
    let ControlError::Interrupted { source, run } = error else {
        panic!("expected an interrupted run, got {error:?}")
    };
    assert!(matches!(
        *source,
        ControlError::Device(DeviceError::Disconnected { .. })
    ));
    assert_eq!(run.status, RunStatus::Failed);
    assert_eq!(
        run.steps.len(),
        12,
        "the twelve taps before the failing one"
    );
    assert_eq!(run.summary.n_taps, 12);
    assert!(run.reason.contains("link dropped"), "{}", run.reason);
    assert!(message.contains("after 12 taps"), "{message}");
    assert!(
        !run.decisions.is_empty(),
        "decisions before the failure are kept"
    );
}

#[test]
fn a_stop_request_ends_the_run_between_taps() {
    let polls = Cell::new(0usize);
    let stop = || {
        polls.set(polls.get() + 1);
        polls.get() > 7
    };
    let run = disk_run(&mut FakePerceiver::edge(), Some(&stop)).unwrap();
    assert_eq!(run.status, RunStatus::Stopped);
    assert_eq!(
        run.steps.len(),
        7,
        "polled before each tap, the eighth poll stops"
    );
    assert!(run.reason.contains("after 7 taps"), "{}", run.reason);
}

/// As [`EdgeSensor`], but the angle reading blurs with the distance to the edge, as a real pad's
/// does (an edge far from the sensor's centre says little about its angle): the case the
/// information-gain policy is for.
struct BlurredEdgeSensor {
    poly: Vec<[f64; 2]>,
    noise: Noise,
}

/// The blurred sensor's reading at signed distance `r` and edge angle `angle_deg`.
fn blurred_tap(r: f64, angle_deg: f64, noise: &mut Noise) -> Tap {
    let r = r.clamp(-12.0, 12.0);
    let a = angle_deg.to_radians() + (0.15 + 0.3 * r.abs()) * noise.next();
    let r = r + 0.6 * noise.next();
    Tap::new(1, 3, vec![r as f32, a.cos() as f32, a.sin() as f32]).unwrap()
}

impl TactileSensor for BlurredEdgeSensor {
    fn name(&self) -> &str {
        "fake-blurred-edge"
    }
    fn n_dims(&self) -> usize {
        3
    }
    fn record_tap(&mut self, c: &TapContext) -> Result<Tap, DeviceError> {
        let t = truth_of(&self.poly, [c.pose.position_mm.x, c.pose.position_mm.y]);
        Ok(blurred_tap(
            t.signed_distance_mm,
            t.tangent_deg,
            &mut self.noise,
        ))
    }
}

/// Taps of the blurred sensor on the fake perceiver's grid (radial −9..=10 mm, 18 angles).
fn blurred_dataset(per_class: usize, seed: u64) -> activetouch_perception::Dataset {
    use activetouch_perception::{ClassGrid, Dataset};
    let grid = ClassGrid::regular(-9.0, 1.0, 20, 0.0, 20.0, 18).unwrap();
    let mut noise = Noise(seed);
    let (mut taps, mut li, mut ii) = (Vec::new(), Vec::new(), Vec::new());
    for c in 0..grid.n_classes() {
        let (l, i) = grid.class_labels(c);
        for _ in 0..per_class {
            taps.push(blurred_tap(
                grid.locations_mm()[l],
                grid.identities_deg()[i],
                &mut noise,
            ));
            li.push(l);
            ii.push(i);
        }
    }
    Dataset::new(grid, taps, li, ii, Default::default()).unwrap()
}

fn blurred_model() -> activetouch_perception::HistogramModel {
    let config = activetouch_perception::HistogramConfig {
        n_bins: 40,
        ..Default::default()
    };
    activetouch_perception::HistogramModel::train(&blurred_dataset(40, 0x51ed), &config).unwrap()
}

fn infogain_disk_run(model: &activetouch_perception::HistogramModel) -> FollowRun {
    let poly = circle(30.0, 200);
    let truth_poly = poly.clone();
    let truth = move |p: [f64; 2]| Some(truth_of(&truth_poly, p));
    let mut t = tapper_of(BlurredEdgeSensor {
        poly,
        noise: Noise(0x9e3779b97f4a7c15),
    });
    let policy = InfoGain::new(model, InfoGainConfig::default()).unwrap();
    let mut perceiver = BayesPerceiver::new(model.clone());
    let config = FollowConfig {
        threshold: 0.8,
        start_angle_deg: Some(90.0),
        ..FollowConfig::default()
    };
    // Start 5 mm outside the edge, where the angle is hard to read.
    follow_edge(
        &mut t,
        &mut perceiver,
        &policy,
        &config,
        [35.0, 0.0],
        FollowHooks {
            truth: Some(&truth),
            prior: None,
            stop: None,
            on_step: None,
        },
    )
    .unwrap()
}

fn tapper_of<S: TactileSensor>(sensor: S) -> Tapper<RecordingRobot, S> {
    Tapper::new(
        RecordingRobot::at(Pose::from_xyz_mm(0.0, 0.0, 5.0)),
        sensor,
        TapMotion {
            n_samples: 1,
            ..TapMotion::default()
        },
    )
    .unwrap()
}

#[test]
fn the_follower_takes_the_infogain_policy_and_closes_a_disk() {
    let model = blurred_model();
    let run = infogain_disk_run(&model);
    assert_eq!(
        run.status,
        RunStatus::Closed,
        "{}: {:?}",
        run.reason,
        run.summary
    );
    // It moves towards the edge, where the angle is told apart, and decides there.
    let radial: Vec<f64> = run
        .decisions
        .iter()
        .filter_map(|d| d.truth.map(|t| t.signed_distance_mm.abs()))
        .collect();
    let mean_radial = radial.iter().sum::<f64>() / radial.len() as f64;
    assert!(
        mean_radial < 2.5,
        "mean |r| at the decisions {mean_radial:.2} mm"
    );
    let errors: Vec<f64> = run
        .decisions
        .iter()
        .filter_map(|d| d.angle_error_deg)
        .collect();
    let mean_error = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean_error < 15.0, "mean angle error {mean_error:.1}°");
    assert!(run.steps.iter().any(|s| {
        let radial_move = s.move_mm[0].hypot(s.move_mm[1]);
        !s.decided && radial_move > 0.5
    }));
    // Deterministic: the same world and model give the same run.
    let again = infogain_disk_run(&model);
    assert_eq!(run, again);
}

#[test]
fn infogain_validation_beats_passive_and_is_the_same_for_any_thread_count() {
    use activetouch_perception::validation::{
        run_validation, run_validation_with_policy, LikelihoodTable, ValidationConfig,
        ValidationMode,
    };
    let model = blurred_model();
    let table = LikelihoodTable::from_model(&model, &blurred_dataset(10, 0xfeed)).unwrap();
    let policy = InfoGain::new(&model, InfoGainConfig::default()).unwrap();
    let config = ValidationConfig::new(ValidationMode::InfoGain, vec![0.5, 0.8, 0.95], 300, 26);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_validation_with_policy(&table, &config, &policy).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one.mode, ValidationMode::InfoGain);
    // The Monte Carlo refuses the mode without its policy.
    assert!(run_validation(&table, &config).is_err());
    let passive = run_validation(
        &table,
        &ValidationConfig {
            mode: ValidationMode::Passive,
            ..config.clone()
        },
    )
    .unwrap();
    for (i, p) in one.results.iter().zip(&passive.results) {
        assert!(
            i.mean_angle_error_deg < p.mean_angle_error_deg,
            "threshold {}: info-gain {:.2}° vs passive {:.2}°",
            i.threshold,
            i.mean_angle_error_deg,
            p.mean_angle_error_deg
        );
    }
}
