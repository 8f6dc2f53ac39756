//! The edge-following perceive–act loop (contour following and exploratory edge servoing).
//!
//! One loop serves both papers: the angle/position paper's contour following is
//! [`crate::Fixation`] with 2 mm exploratory steps, the exploration paper's is
//! [`crate::EdgeServo`] with gain g; either may start every decision from a prior (uniform or
//! visual). Each tap: record at the commanded position → Bayesian update → estimate
//! `r_est` (eq. 4) → threshold decision on the angle marginal → move (radial correction along the
//! outward normal of the last decided angle, plus a tangential exploratory step after a decision)
//! → shift the belief with the radial move (eq. 6) or re-initialise it to the prior after a
//! decision. Every tap is logged.

use crate::geometry::{dist, outward_normal, tangent, wrap_deg, ClosureTracker, RadialAxis};
use crate::perceiver::{decide, estimate, Fill, Perceiver};
use crate::policy::EdgePolicy;
use crate::ControlError;
use activetouch_devices::{Robot, TactileSensor, Tapper};
use serde::{Deserialize, Serialize};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Went once around the outline and came back to the start.
    Closed,
    /// Recognised it had left the edge (see [`FollowConfig`]).
    Lost,
    /// A trajectory (manipulation) ran to its end.
    Finished,
    /// The tap or decision budget ran out first.
    Budget,
    /// A device or the model failed mid-run (`reason` holds the error). Only in the run
    /// that [`ControlError::Interrupted`] carries.
    Failed,
    /// Stopped between taps on request ([`FollowHooks::stop`]).
    Stopped,
}

/// Settings of the edge-following loop. Defaults are the project's, not per-figure tuning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FollowConfig {
    /// Decision threshold on the angle marginal (0.8 angle/position paper; 2/N_θ exploration).
    pub threshold: f64,
    /// How the grid's location axis maps to the radial displacement of the edge frame.
    pub radial: RadialAxis,
    /// Edge angle (deg) assumed for radial corrections before the first decision; `None` uses
    /// the belief's current MAP angle.
    pub start_angle_deg: Option<f64>,
    /// Use the belief's current MAP angle (instead of the last decision) as the direction of the
    /// radial corrections during perception.
    pub correct_along_current_estimate: bool,
    pub max_taps: usize,
    pub max_decisions: usize,
    /// After this many taps without crossing the threshold, decide by MAP anyway (a *forced*
    /// decision), so that an ambiguous spot such as a sharp corner is passed; `None` never forces.
    pub force_decision_after: Option<usize>,
    /// Lost after this many forced decisions in a row (the edge is nowhere to be found).
    pub max_forced_in_a_row: usize,
    /// Lost when this many taps pass without a decision.
    pub max_taps_per_decision: usize,
    /// Lost when this many consecutive taps put `r_est` at an end of the radial range (free
    /// space, or wholly on the object) even though the corrections should have moved it back.
    pub max_saturated_taps: usize,
    /// Recovery from overshooting a sharp convex corner (not in the papers): after
    /// `backtrack_after` consecutive taps that put the sensor in free space (r_est at the outer
    /// end of the range), go back to the last decision's position and continue with half the
    /// exploratory step (restored after the next threshold decision). `None` disables it (the
    /// papers' algorithms).
    pub backtrack_after: Option<usize>,
    /// Largest radial excursion (mm) of the corrections within one decision episode; `None` is
    /// half the location range. Keeps a confused belief from walking the sensor away (not in the
    /// papers; `Some(f64::INFINITY)` disables it, as the exploration runners do).
    pub max_episode_excursion_mm: Option<f64>,
    /// Power-law prior across decision episodes (manipulation paper eq. 6, used here between
    /// episodes): a new episode starts from the last posterior's angle marginal to the power α,
    /// uniform over location (times the episode prior, e.g. the visual prior of exploration
    /// eq. 9) instead of from the episode prior alone. `None` (default) is the exploration
    /// paper's re-initialisation, the same as α = 0.
    pub episode_prior_alpha: Option<f64>,
    /// How the belief is filled when a radial correction shifts it (eq. 6 of the exploration
    /// paper): beliefs shifted in from outside the location range.
    pub shift_fill: Fill,
    /// Turning (deg) the decided angles must accumulate before the contour can close.
    pub closure_min_turning_deg: f64,
    /// Distance (mm) from the first decision that counts as "back at the start"; `None` is the
    /// exploratory step plus 2 mm.
    pub closure_radius_mm: Option<f64>,
}

impl Default for FollowConfig {
    fn default() -> Self {
        Self {
            threshold: 0.8,
            radial: RadialAxis {
                edge_location_mm: 0.0,
                outward_sign: 1.0,
            },
            start_angle_deg: None,
            correct_along_current_estimate: false,
            max_taps: 4000,
            max_decisions: 1000,
            force_decision_after: Some(30),
            max_forced_in_a_row: 3,
            max_taps_per_decision: 50,
            max_saturated_taps: 6,
            backtrack_after: None,
            max_episode_excursion_mm: None,
            episode_prior_alpha: None,
            shift_fill: Fill::Uniform,
            closure_min_turning_deg: 300.0,
            closure_radius_mm: None,
        }
    }
}

impl FollowConfig {
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |m: &str| Err(ControlError::InvalidConfig(m.into()));
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return bad("threshold must be in (0, 1]");
        }
        if !(self.radial.outward_sign == 1.0 || self.radial.outward_sign == -1.0) {
            return bad("radial.outward_sign must be +1 or -1");
        }
        if !self.radial.edge_location_mm.is_finite() {
            return bad("radial.edge_location_mm must be finite");
        }
        if let Some(alpha) = self.episode_prior_alpha {
            if !(0.0..=1.0).contains(&alpha) {
                return bad("episode_prior_alpha (the power-law prior α) must be in [0, 1]");
            }
        }
        if self.max_taps == 0 || self.max_decisions == 0 || self.max_taps_per_decision == 0 {
            return bad("max_taps, max_decisions and max_taps_per_decision must be positive");
        }
        if let Some(r) = self.closure_radius_mm {
            if r.is_nan() || r <= 0.0 {
                return bad("closure_radius_mm must be positive");
            }
        }
        Ok(())
    }
}

/// What the environment knows about the true edge near a point (simulation only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueEdge {
    /// Signed distance (mm) to the outline: positive outside the object.
    pub signed_distance_mm: f64,
    /// Tangent angle (deg, object on the left) at the nearest outline point.
    pub tangent_deg: f64,
    /// Nearest outline point (mm).
    pub nearest_mm: [f64; 2],
}

/// Prior for a new decision episode: `(sensor position, last decided angle) → class weights`.
pub type PriorFn<'a> = dyn FnMut([f64; 2], Option<f64>) -> Option<Vec<f64>> + 'a;

/// Sees a step as it is logged, with the decision it made if any.
pub type StepFn<'a> = dyn Fn(&FollowStep, Option<&DecisionRecord>) + 'a;

/// Optional hooks of a run.
#[derive(Default)]
pub struct FollowHooks<'a> {
    /// Ground truth at a sensor position, when the environment can tell it.
    pub truth: Option<&'a dyn Fn([f64; 2]) -> Option<TrueEdge>>,
    /// Prior for a new decision episode at a sensor position, given the last decided angle;
    /// `None` (or a `None` answer) means uniform. Class order, any positive weights.
    pub prior: Option<Box<PriorFn<'a>>>,
    /// Polled before every tap: `true` ends the run there with status
    /// [`RunStatus::Stopped`] (Ctrl-C on a real robot, which is then left above the object).
    pub stop: Option<&'a dyn Fn() -> bool>,
    /// Called with every step as it is logged, and the decision it made if it made one (a
    /// live recording writes them while the run goes on rather than all at its end).
    pub on_step: Option<&'a StepFn<'a>>,
}

/// A decision recorded in the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    pub tap: usize,
    /// Sensor position (robot-reported) at the deciding tap.
    pub sensor_mm: [f64; 2],
    pub angle_deg: f64,
    pub probability: f64,
    pub radial_estimate_mm: f64,
    /// Taps this decision took.
    pub taps: usize,
    /// Decided by MAP after `force_decision_after` taps rather than by the threshold.
    pub forced: bool,
    pub truth: Option<TrueEdge>,
    /// |θ_dec − true tangent| (deg), when the truth is known.
    pub angle_error_deg: Option<f64>,
    /// |r_est − true signed distance| (mm), when the truth is known.
    pub radial_error_mm: Option<f64>,
}

/// One tap of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowStep {
    pub tap: usize,
    pub commanded_mm: [f64; 2],
    pub sensor_mm: [f64; 2],
    pub radial_estimate_mm: f64,
    pub map_angle_deg: f64,
    pub confidence: f64,
    /// The believed edge point: sensor minus `r_est` along the outward normal used.
    pub believed_edge_mm: [f64; 2],
    pub decided: bool,
    pub move_mm: [f64; 2],
    pub truth: Option<TrueEdge>,
}

/// Summary errors of a run (means over decisions; `None` without ground truth).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowSummary {
    pub n_taps: usize,
    pub n_decisions: usize,
    pub mean_taps_per_decision: Option<f64>,
    pub mean_angle_error_deg: Option<f64>,
    /// Mean perceptual radial error |r_est − r_true| (mm).
    pub mean_radial_error_mm: Option<f64>,
    /// Mean distance of the traced contour (sensor positions at decisions) to the true outline.
    pub mean_position_error_mm: Option<f64>,
    /// Mean distance of the believed edge points to the true outline.
    pub mean_believed_edge_error_mm: Option<f64>,
    pub turning_deg: f64,
    pub path_mm: f64,
}

/// The full log of an edge-following run (the `run.json` of `activetouch follow`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowRun {
    pub status: RunStatus,
    /// Why the run stopped, in words.
    pub reason: String,
    pub summary: FollowSummary,
    pub decisions: Vec<DecisionRecord>,
    pub steps: Vec<FollowStep>,
}

impl FollowRun {
    /// The traced contour: sensor positions at the decisions.
    pub fn traced_contour_mm(&self) -> Vec<[f64; 2]> {
        self.decisions.iter().map(|d| d.sensor_mm).collect()
    }
}

/// The prior of a new episode under the power-law prior: the last posterior's identity (angle)
/// marginal to the power α, uniform over location — the move between episodes carries the
/// sensor along the edge to an unknown radial position, while the edge's angle persists (as
/// eq. 6's shift keeps the angle belief) — times the episode prior `w` (uniform when `None`),
/// normalised; the episode prior alone if the product vanishes. Class order `loc * n_id + id`.
fn carried_prior(
    previous: &[f64],
    n_identities: usize,
    alpha: f64,
    episode: Option<Vec<f64>>,
) -> Vec<f64> {
    let n_id = n_identities.max(1);
    let mut marginal = vec![0.0; n_id];
    for (k, p) in previous.iter().enumerate() {
        marginal[k % n_id] += p.max(0.0);
    }
    let mut carried: Vec<f64> = (0..previous.len())
        .map(|k| marginal[k % n_id].powf(alpha))
        .collect();
    if let Some(w) = &episode {
        carried.iter_mut().zip(w).for_each(|(c, w)| *c *= w);
    }
    let sum: f64 = carried.iter().sum();
    if !(sum.is_finite() && sum > 0.0) {
        return episode.unwrap_or_else(|| vec![1.0; previous.len()]);
    }
    carried.iter_mut().for_each(|c| *c /= sum);
    carried
}

/// Runs edge following from `start_mm` until the contour closes, the edge is lost, or the budget
/// runs out. Device and perception failures are errors; the three outcomes are statuses. A
/// failure once the loop is under way is [`ControlError::Interrupted`], which carries the run
/// up to it (status [`RunStatus::Failed`]) so that it can still be logged.
pub fn follow_edge<R, S, P, Pol>(
    tapper: &mut Tapper<R, S>,
    perceiver: &mut P,
    policy: &Pol,
    config: &FollowConfig,
    start_mm: [f64; 2],
    mut hooks: FollowHooks<'_>,
) -> Result<FollowRun, ControlError>
where
    R: Robot,
    S: TactileSensor,
    P: Perceiver + ?Sized,
    Pol: EdgePolicy + ?Sized,
{
    config.validate()?;
    if !(start_mm[0].is_finite() && start_mm[1].is_finite()) {
        return Err(ControlError::InvalidConfig(
            "start position must be finite".into(),
        ));
    }
    let locations = perceiver.locations_mm().to_vec();
    let identities = perceiver.identities_deg().to_vec();
    if locations.is_empty() || identities.is_empty() {
        return Err(ControlError::InvalidConfig(
            "perceiver has an empty grid".into(),
        ));
    }
    let step_mm = perceiver.location_step_mm();
    let exploratory = policy.exploratory_mm();
    let mut closure = ClosureTracker::new(
        config.closure_min_turning_deg,
        config.closure_radius_mm.unwrap_or(exploratory.abs() + 2.0),
    );

    let alpha = config.episode_prior_alpha;
    let mut reset = |perceiver: &mut P, at: [f64; 2], last: Option<f64>, first: bool| {
        let prior = hooks.prior.as_mut().and_then(|f| f(at, last));
        let prior = match alpha.filter(|_| !first) {
            Some(alpha) => Some(carried_prior(
                perceiver.probabilities(),
                perceiver.n_identities(),
                alpha,
                prior,
            )),
            None => prior,
        };
        perceiver.reset(prior.as_deref())
    };
    reset(perceiver, start_mm, config.start_angle_deg, true)?;

    let mut p = start_mm;
    let mut last_decision: Option<f64> = None;
    let mut steps = Vec::new();
    let mut decisions: Vec<DecisionRecord> = Vec::new();
    let mut taps_since = 0usize;
    let mut saturated = 0usize;
    let mut forced_in_a_row = 0usize;
    let mut free_in_a_row = 0usize;
    let mut step_scale = 1.0f64;
    let mut backtracks_in_a_row = 0usize;
    let mut episode_excursion = 0.0f64;
    let radial_values: Vec<f64> = locations
        .iter()
        .map(|&l| config.radial.radial_mm(l))
        .collect();
    let r_outer = radial_values
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let range_mm = (r_outer - radial_values.iter().cloned().fold(f64::INFINITY, f64::min)).abs();
    let max_excursion = config.max_episode_excursion_mm.unwrap_or(range_mm / 2.0);
    // The loop's value on a failure: the error, with the steps so far kept.
    macro_rules! or_stop {
        ($e:expr) => {
            match $e {
                Ok(v) => v,
                Err(e) => break Err(ControlError::from(e)),
            }
        };
    }
    // A failure mid-run still returns what was recorded before it (see the end).
    let outcome: Result<(RunStatus, String), ControlError> = loop {
        if hooks.stop.is_some_and(|stop| stop()) {
            break Ok((
                RunStatus::Stopped,
                format!("stop requested after {} taps", steps.len()),
            ));
        }
        if steps.len() >= config.max_taps {
            break Ok((
                RunStatus::Budget,
                format!("tap budget of {} used", config.max_taps),
            ));
        }
        let tap = or_stop!(tapper.tap_at(p[0], p[1]));
        let sensor = or_stop!(tapper.position_xy().map(|(x, y)| [x, y]));
        or_stop!(perceiver.observe(&tap));
        taps_since += 1;
        let n = steps.len();
        tracing::info!("tap {} at ({:.1}, {:.1}) mm", n + 1, sensor[0], sensor[1]);

        let est = estimate(perceiver);
        let r_est = config.radial.radial_mm(locations[est.location]);
        let map_angle = identities[est.identity];
        let truth = hooks.truth.and_then(|f| f(sensor));
        if est.location == 0 || est.location + 1 == locations.len() {
            saturated += 1;
        } else {
            saturated = 0;
        }
        if (r_est - r_outer).abs() < 1e-9 {
            free_in_a_row += 1;
        } else {
            free_in_a_row = 0;
        }

        let mut decision = decide(perceiver, config.threshold);
        let mut forced = false;
        if decision.is_none() && config.force_decision_after.is_some_and(|n| taps_since >= n) {
            forced = true;
            decision = Some(crate::perceiver::Decision {
                location: est.location,
                identity: est.identity,
                probability: est.confidence,
            });
        }
        let direction = match (decision, last_decision) {
            (Some(d), _) => identities[d.identity],
            (None, Some(last)) if !config.correct_along_current_estimate => last,
            (None, None) => config.start_angle_deg.unwrap_or(map_angle),
            (None, Some(_)) => map_angle,
        };
        let normal = outward_normal(direction);
        let believed_edge = [sensor[0] - r_est * normal[0], sensor[1] - r_est * normal[1]];
        let mut radial_move = policy.corrective_from_belief(
            perceiver.probabilities(),
            r_est,
            step_mm,
            &config.radial,
        );
        // Clamp the episode's accumulated radial excursion, in whole classes.
        let allowed = (max_excursion - episode_excursion.abs()).max(0.0);
        if radial_move.abs() > allowed && radial_move * episode_excursion >= 0.0 {
            radial_move = radial_move.signum() * (allowed / step_mm).floor() * step_mm;
        }
        let mut mv = [radial_move * normal[0], radial_move * normal[1]];
        let mut closed = false;
        if let Some(d) = decision {
            let angle = identities[d.identity];
            let t = tangent(angle);
            mv[0] += step_scale * exploratory * t[0];
            mv[1] += step_scale * exploratory * t[1];
            if !forced {
                step_scale = 1.0;
            }
            decisions.push(DecisionRecord {
                tap: n,
                sensor_mm: sensor,
                angle_deg: angle,
                probability: d.probability,
                radial_estimate_mm: r_est,
                taps: taps_since,
                forced,
                truth,
                angle_error_deg: truth.map(|t| wrap_deg(angle - t.tangent_deg).abs()),
                radial_error_mm: truth.map(|t| (r_est - t.signed_distance_mm).abs()),
            });
            closed = closure.update(sensor, angle);
            last_decision = Some(angle);
            taps_since = 0;
            forced_in_a_row = if forced { forced_in_a_row + 1 } else { 0 };
        }
        steps.push(FollowStep {
            tap: n,
            commanded_mm: p,
            sensor_mm: sensor,
            radial_estimate_mm: r_est,
            map_angle_deg: map_angle,
            confidence: est.confidence,
            believed_edge_mm: believed_edge,
            decided: decision.is_some(),
            move_mm: mv,
            truth,
        });
        if let (Some(on_step), Some(step)) = (hooks.on_step, steps.last()) {
            on_step(step, decision.is_some().then(|| decisions.last()).flatten());
        }
        if closed {
            break Ok((
                RunStatus::Closed,
                format!(
                    "back within {:.1} mm of the start after {:.0}° of turning",
                    closure.radius_mm,
                    closure.turning_deg()
                ),
            ));
        }
        if saturated >= config.max_saturated_taps {
            break Ok((
                RunStatus::Lost,
                format!("{saturated} consecutive taps at the end of the radial range"),
            ));
        }
        if forced_in_a_row >= config.max_forced_in_a_row.max(1) {
            break Ok((
                RunStatus::Lost,
                format!("{forced_in_a_row} forced decisions in a row: no edge evidence"),
            ));
        }
        if taps_since >= config.max_taps_per_decision {
            break Ok((
                RunStatus::Lost,
                format!("no decision within {taps_since} taps"),
            ));
        }
        if decisions.len() >= config.max_decisions {
            break Ok((
                RunStatus::Budget,
                format!("decision budget of {} used", config.max_decisions),
            ));
        }
        let backtrack = decision.is_none()
            && config
                .backtrack_after
                .is_some_and(|n| free_in_a_row >= n.max(1))
            && !decisions.is_empty();
        if backtrack {
            backtracks_in_a_row += 1;
            if backtracks_in_a_row > 4 {
                break Ok((
                    RunStatus::Lost,
                    "free space after 4 backtracks to the last contact".to_string(),
                ));
            }
            let last = &decisions[decisions.len() - 1];
            let back = last.sensor_mm;
            if let Some(step) = steps.last_mut() {
                step.move_mm = [back[0] - p[0], back[1] - p[1]];
            }
            p = back;
            step_scale = (step_scale * 0.5).max(step_mm / exploratory.abs().max(1e-9));
            free_in_a_row = 0;
            saturated = 0;
            taps_since = 0;
            episode_excursion = 0.0;
            or_stop!(reset(perceiver, p, last_decision, false));
            continue;
        }
        p = [p[0] + mv[0], p[1] + mv[1]];
        if decision.is_some() {
            if !forced {
                backtracks_in_a_row = 0;
            }
            episode_excursion = 0.0;
            or_stop!(reset(perceiver, p, last_decision, false));
        } else {
            episode_excursion += radial_move;
            let k = config.radial.shift_classes(radial_move, step_mm);
            if k != 0 {
                perceiver.shift_locations(k, config.shift_fill);
            }
        }
    };

    let (status, reason, failure) = match outcome {
        Ok((status, reason)) => (status, reason, None),
        Err(e) => (RunStatus::Failed, e.to_string(), Some(e)),
    };
    let summary = summarise(&steps, &decisions, &closure, hooks.truth);
    let run = FollowRun {
        status,
        reason,
        summary,
        decisions,
        steps,
    };
    match failure {
        None => Ok(run),
        Some(source) => Err(ControlError::Interrupted {
            source: Box::new(source),
            run: Box::new(run),
        }),
    }
}

pub(crate) fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v;
        n += 1;
    }
    (n > 0).then(|| s / n as f64)
}

fn summarise(
    steps: &[FollowStep],
    decisions: &[DecisionRecord],
    closure: &ClosureTracker,
    truth: Option<&dyn Fn([f64; 2]) -> Option<TrueEdge>>,
) -> FollowSummary {
    let believed = truth.and_then(|f| {
        mean(
            steps
                .iter()
                .filter(|s| s.decided)
                .filter_map(|s| f(s.believed_edge_mm))
                .map(|t| t.signed_distance_mm.abs()),
        )
    });
    FollowSummary {
        n_taps: steps.len(),
        n_decisions: decisions.len(),
        mean_taps_per_decision: mean(decisions.iter().map(|d| d.taps as f64)),
        mean_angle_error_deg: mean(decisions.iter().filter_map(|d| d.angle_error_deg)),
        mean_radial_error_mm: mean(decisions.iter().filter_map(|d| d.radial_error_mm)),
        mean_position_error_mm: mean(
            decisions
                .iter()
                .filter_map(|d| d.truth.map(|t| t.signed_distance_mm.abs())),
        ),
        mean_believed_edge_error_mm: believed,
        turning_deg: closure.turning_deg(),
        path_mm: closure.path_mm(),
    }
}

/// Distance between two points (mm); exposed for runners that compare traces.
pub fn distance_mm(a: [f64; 2], b: [f64; 2]) -> f64 {
    dist(a, b)
}

#[cfg(test)]
mod tests {
    use super::carried_prior;

    #[test]
    fn the_carried_prior_keeps_the_angle_belief_to_the_power_alpha_and_spreads_location() {
        // 2 locations × 2 identities, class order loc * n_id + id; angle marginal (0.8, 0.2).
        let previous = [0.7, 0.1, 0.1, 0.1];
        let p = carried_prior(&previous, 2, 1.0, None);
        assert!((p[0] - 0.4).abs() < 1e-12 && (p[2] - 0.4).abs() < 1e-12);
        assert!((p[1] - 0.1).abs() < 1e-12 && (p[3] - 0.1).abs() < 1e-12);
        // α = 0 forgets: uniform; a visual prior multiplies in.
        let p = carried_prior(&previous, 2, 0.0, None);
        assert!(p.iter().all(|v| (v - 0.25).abs() < 1e-12));
        let p = carried_prior(&previous, 2, 1.0, Some(vec![1.0, 1.0, 0.0, 0.0]));
        assert!((p[0] - 0.8).abs() < 1e-12 && p[2] == 0.0);
        // A product that vanishes falls back to the episode prior.
        let p = carried_prior(&[1.0, 0.0], 2, 1.0, Some(vec![0.0, 1.0]));
        assert_eq!(p, vec![0.0, 1.0]);
    }
}
