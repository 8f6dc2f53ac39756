//! The trajectory-following perceive–act loop of the manipulation paper (Fig. 4).
//!
//! Each step t: (optionally) an unknown disturbance of the world → power-law prior from the
//! previous posterior (eq. 6) → tap → Bayesian update (eqs. 4–5) → `x_est` = MAP location (eq. 7)
//! → move `π = x_traj − x_est` clamped to ±10 mm as whole location classes (eq. 9) → shift the
//! belief by the same number of classes with edge-replicate fill (eq. 10).
//!
//! The move computed at time t is aimed at the target of the *next* tap, `x_traj(t + Δt)`, so
//! that the location tapped at time t is the one the policy chose for time t.

use crate::follow::{mean, RunStatus};
use crate::perceiver::{estimate, location_marginal, Fill, Perceiver};
use crate::policy::Trajectory;
use crate::ControlError;
use activetouch_devices::{Robot, TactileSensor, Tapper};
use serde::{Deserialize, Serialize};

/// Settings of a manipulation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManipulateConfig {
    pub policy: Trajectory,
    /// Power-law exponent α of the prior (1 = recursive Bayes, 0 = maximum likelihood).
    pub alpha: f64,
    /// Duration (s) and time per step (s): 100 s at 1 s per tap in the paper.
    pub duration_s: f64,
    pub dt_s: f64,
    /// Robot (x, y) of location 0 mm; locations run along +x.
    pub origin_mm: [f64; 2],
    /// Location (mm) the sensor starts at (it is placed there before the first tap).
    pub start_location_mm: f64,
    /// Stay pressed on the object and move laterally between taps (the manipulation paper's
    /// rolling: lifting would not roll the cylinder); `false` lifts and taps like edge following.
    pub keep_contact: bool,
}

impl ManipulateConfig {
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |m: &str| Err(ControlError::InvalidConfig(m.into()));
        if !(0.0..=1.0).contains(&self.alpha) {
            return bad("alpha must be in [0, 1]");
        }
        if !(self.dt_s > 0.0 && self.duration_s >= 0.0 && self.duration_s.is_finite()) {
            return bad("dt_s must be positive and duration_s non-negative");
        }
        if self.policy.max_move_mm.is_nan() || self.policy.max_move_mm <= 0.0 {
            return bad("policy.max_move_mm must be positive");
        }
        if !(self.origin_mm.iter().all(|v| v.is_finite()) && self.start_location_mm.is_finite()) {
            return bad("origin_mm and start_location_mm must be finite");
        }
        Ok(())
    }
    pub fn n_steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize + 1
    }
}

/// True location (mm) of the sensor relative to the object, read from the world.
pub type TruthFn<'a, R, S> = dyn FnMut(&mut Tapper<R, S>) -> Option<f64> + 'a;
/// Applies disturbances to the world at a time (s).
pub type DisturbanceFn<'a, R, S> = dyn FnMut(f64, &mut Tapper<R, S>) + 'a;

/// Optional hooks of a manipulation run.
pub struct ManipulateHooks<'a, R, S> {
    /// True location (mm) of the sensor relative to the object, when the world can tell it.
    pub truth: Option<&'a mut TruthFn<'a, R, S>>,
    /// Called before each step with its time (s): apply unknown disturbances here.
    pub disturbance: Option<&'a mut DisturbanceFn<'a, R, S>>,
}

impl<R, S> Default for ManipulateHooks<'_, R, S> {
    fn default() -> Self {
        Self {
            truth: None,
            disturbance: None,
        }
    }
}

/// One step of a manipulation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManipulateStep {
    pub t_s: f64,
    /// Target location x_traj(t).
    pub target_mm: f64,
    /// Location the sensor was commanded to (in the belief's frame).
    pub commanded_mm: f64,
    /// x_est(t), the MAP location after this tap.
    pub believed_mm: f64,
    /// True location, when known.
    pub true_mm: Option<f64>,
    pub move_classes: i64,
    /// Posterior probability of the MAP location class after this tap (belief evolution).
    #[serde(default)]
    pub map_probability: Option<f64>,
    /// Central 90 % credible interval (mm) of the location marginal after this tap.
    #[serde(default)]
    pub credible_90_mm: Option<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManipulateSummary {
    pub n_steps: usize,
    /// Mean |true − target| over the run (mm), when the truth is known.
    pub mean_tracking_error_mm: Option<f64>,
    /// Mean |believed − true| over the run (mm), when the truth is known.
    pub mean_perception_error_mm: Option<f64>,
}

/// The log of a manipulation run (the `run.json` of `activetouch manipulate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManipulateRun {
    pub status: RunStatus,
    pub alpha: f64,
    pub summary: ManipulateSummary,
    pub steps: Vec<ManipulateStep>,
}

impl ManipulateRun {
    /// Mean |true − target| over the steps with `from_s ≤ t < to_s`.
    pub fn tracking_error_between(&self, from_s: f64, to_s: f64) -> Option<f64> {
        mean(
            self.steps
                .iter()
                .filter(|s| s.t_s >= from_s && s.t_s < to_s)
                .filter_map(|s| s.true_mm.map(|x| (x - s.target_mm).abs())),
        )
    }

    /// Time (s) after `from_s` until the tracking error first falls below `tolerance_mm` and
    /// stays there for `hold_steps` steps; `None` if it never does.
    pub fn recovery_time_s(
        &self,
        from_s: f64,
        tolerance_mm: f64,
        hold_steps: usize,
    ) -> Option<f64> {
        self.first_held_s(from_s, hold_steps, |s| {
            s.true_mm
                .is_some_and(|x| (x - s.target_mm).abs() < tolerance_mm)
        })
    }

    /// Time (s) after `from_s` until the estimate `x_est` first comes within `tolerance_mm` of
    /// the true location and stays there for `hold_steps` steps: the loop has "realized the
    /// location had shifted" (manipulation paper Sec. IV-D) and its next moves (at most 10 mm
    /// each) correct the trajectory; `None` if it never does or the truth is unknown.
    pub fn realisation_time_s(
        &self,
        from_s: f64,
        tolerance_mm: f64,
        hold_steps: usize,
    ) -> Option<f64> {
        self.first_held_s(from_s, hold_steps, |s| {
            s.true_mm
                .is_some_and(|x| (x - s.believed_mm).abs() < tolerance_mm)
        })
    }

    /// Time (s) after `from_s` of the first step from which `ok` holds for `hold_steps` steps.
    fn first_held_s(
        &self,
        from_s: f64,
        hold_steps: usize,
        ok: impl Fn(&ManipulateStep) -> bool,
    ) -> Option<f64> {
        let after: Vec<&ManipulateStep> = self.steps.iter().filter(|s| s.t_s >= from_s).collect();
        let ok: Vec<bool> = after.iter().map(|s| ok(s)).collect();
        let hold = hold_steps.max(1);
        (0..ok.len())
            .find(|&i| i + hold <= ok.len() && ok[i..i + hold].iter().all(|&b| b))
            .map(|i| after[i].t_s - from_s)
    }
}

/// Central credible interval `[lo, hi]` (mm) holding `mass` of a location marginal: the
/// locations where the cumulative probability crosses `(1 − mass)/2` and `(1 + mass)/2`.
fn credible_interval_mm(marginal: &[f64], locations_mm: &[f64], mass: f64) -> [f64; 2] {
    let total: f64 = marginal.iter().sum();
    let (lo_q, hi_q) = ((1.0 - mass) / 2.0 * total, (1.0 + mass) / 2.0 * total);
    let (mut lo, mut hi) = (0, marginal.len().saturating_sub(1));
    let mut cumulative = 0.0;
    let mut found_lo = false;
    for (i, p) in marginal.iter().enumerate() {
        cumulative += p;
        if !found_lo && cumulative >= lo_q {
            lo = i;
            found_lo = true;
        }
        if cumulative >= hi_q {
            hi = i;
            break;
        }
    }
    [locations_mm[lo], locations_mm[hi.max(lo)]]
}

/// Moves to `(x, y)` at the pressed height (descending from above on the first call) and
/// records one tap there without lifting.
fn pressed_tap<R: Robot, S: TactileSensor>(
    tapper: &mut Tapper<R, S>,
    x: f64,
    y: f64,
    first: bool,
) -> Result<activetouch_perception::Tap, ControlError> {
    let current = tapper.robot.pose()?;
    let m = tapper.motion;
    let at = |z: f64| activetouch_devices::Pose {
        position_mm: nalgebra::Vector3::new(x, y, z),
        orientation: current.orientation,
    };
    if first {
        let lifted = activetouch_devices::Pose {
            position_mm: nalgebra::Vector3::new(
                current.position_mm.x,
                current.position_mm.y,
                current.position_mm.z.max(m.approach_height_mm),
            ),
            orientation: current.orientation,
        };
        tapper.robot.move_linear(&lifted)?;
        tapper.robot.move_linear(&at(m.approach_height_mm))?;
    }
    tapper.robot.move_linear(&at(-m.press_depth_mm))?;
    let pose = tapper.robot.pose()?;
    Ok(tapper.sensor.record_tap(&activetouch_devices::TapContext {
        pose,
        n_samples: m.n_samples,
    })?)
}

/// Runs trajectory following for the configured duration.
pub fn manipulate<R, S, P>(
    tapper: &mut Tapper<R, S>,
    perceiver: &mut P,
    config: &ManipulateConfig,
    mut hooks: ManipulateHooks<'_, R, S>,
) -> Result<ManipulateRun, ControlError>
where
    R: Robot,
    S: TactileSensor,
    P: Perceiver + ?Sized,
{
    config.validate()?;
    let locations = perceiver.locations_mm().to_vec();
    if locations.is_empty() {
        return Err(ControlError::InvalidConfig(
            "perceiver has an empty grid".into(),
        ));
    }
    let step = perceiver.location_step_mm();
    perceiver.reset(None)?;
    let mut x = config.start_location_mm;
    let mut steps = Vec::with_capacity(config.n_steps());
    for k in 0..config.n_steps() {
        let t = k as f64 * config.dt_s;
        if let Some(d) = hooks.disturbance.as_mut() {
            d(t, tapper);
        }
        if k > 0 && config.alpha < 1.0 {
            perceiver.temper(config.alpha);
        }
        let (px, py) = (config.origin_mm[0] + x, config.origin_mm[1]);
        let tap = if config.keep_contact {
            pressed_tap(tapper, px, py, k == 0)?
        } else {
            tapper.tap_at(px, py)?
        };
        perceiver.observe(&tap)?;
        let marginal = location_marginal(perceiver);
        let map_class = estimate(perceiver).location;
        let x_est = locations[map_class];
        let true_mm = hooks.truth.as_mut().and_then(|f| f(tapper));
        // Keep the believed location after the move inside the range the model covers: beyond
        // it the sensor would only walk off the object.
        let (lo, hi) = (locations[0], locations[locations.len() - 1]);
        let mut dl = config.policy.move_classes(t + config.dt_s, x_est, step);
        let k_lo = ((lo - x_est) / step - 1e-9).ceil() as i64;
        let k_hi = ((hi - x_est) / step + 1e-9).floor() as i64;
        if k_lo <= k_hi {
            dl = dl.clamp(k_lo, k_hi);
        }
        steps.push(ManipulateStep {
            t_s: t,
            target_mm: config.policy.target.at(t),
            commanded_mm: x,
            believed_mm: x_est,
            true_mm,
            move_classes: dl,
            map_probability: Some(marginal[map_class]),
            credible_90_mm: Some(credible_interval_mm(&marginal, &locations, 0.9)),
        });
        x += dl as f64 * step;
        if dl != 0 {
            perceiver.shift_locations(dl, Fill::Replicate);
        }
    }
    let summary = ManipulateSummary {
        n_steps: steps.len(),
        mean_tracking_error_mm: mean(
            steps
                .iter()
                .filter_map(|s| s.true_mm.map(|x| (x - s.target_mm).abs())),
        ),
        mean_perception_error_mm: mean(
            steps
                .iter()
                .filter_map(|s| s.true_mm.map(|x| (x - s.believed_mm).abs())),
        ),
    };
    Ok(ManipulateRun {
        status: RunStatus::Finished,
        alpha: config.alpha,
        summary,
        steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(t_s: f64, target_mm: f64, believed_mm: f64, true_mm: f64) -> ManipulateStep {
        ManipulateStep {
            t_s,
            target_mm,
            commanded_mm: true_mm,
            believed_mm,
            true_mm: Some(true_mm),
            move_classes: 0,
            map_probability: None,
            credible_90_mm: None,
        }
    }

    /// A 20 mm shift at t = 2 s that the estimate takes up at t = 5 s and the loop corrects by
    /// t = 7 s: the delay until it is realized (3 s) precedes the recovery (5 s); a loop whose
    /// estimate never follows the shift realizes nothing and never recovers.
    #[test]
    fn realisation_precedes_recovery() {
        let mut steps = vec![step(0.0, 40.0, 40.0, 40.0), step(1.0, 40.0, 40.0, 40.0)];
        for t in 2..5 {
            steps.push(step(t as f64, 40.0, 40.0, 60.0));
        }
        steps.push(step(5.0, 40.0, 60.0, 60.0));
        steps.push(step(6.0, 40.0, 50.0, 50.0));
        for t in 7..12 {
            steps.push(step(t as f64, 40.0, 40.2, 40.2));
        }
        let run = ManipulateRun {
            status: RunStatus::Finished,
            alpha: 0.95,
            summary: ManipulateSummary {
                n_steps: steps.len(),
                mean_tracking_error_mm: None,
                mean_perception_error_mm: None,
            },
            steps: steps.clone(),
        };
        assert_eq!(run.realisation_time_s(2.0, 3.0, 5), Some(3.0));
        assert_eq!(run.recovery_time_s(2.0, 3.0, 5), Some(5.0));
        let stuck: Vec<ManipulateStep> = steps
            .iter()
            .map(|s| step(s.t_s, 40.0, 40.0, if s.t_s >= 2.0 { 60.0 } else { 40.0 }))
            .collect();
        let never = ManipulateRun {
            steps: stuck,
            ..run
        };
        assert_eq!(never.realisation_time_s(2.0, 3.0, 5), None);
        assert_eq!(never.recovery_time_s(2.0, 3.0, 5), None);
    }

    #[test]
    fn credible_interval_covers_the_central_mass() {
        let locations: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let mut marginal = vec![0.0; 10];
        marginal[4] = 0.5;
        marginal[5] = 0.5;
        assert_eq!(credible_interval_mm(&marginal, &locations, 0.9), [4.0, 5.0]);
        let uniform = vec![0.1; 10];
        assert_eq!(credible_interval_mm(&uniform, &locations, 0.8), [0.0, 8.0]);
        let mut peak = vec![0.0; 10];
        peak[7] = 1.0;
        assert_eq!(credible_interval_mm(&peak, &locations, 0.9), [7.0, 7.0]);
    }
}
