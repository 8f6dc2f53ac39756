//! Offline Monte Carlo validation (angle/position paper §III-B/C, exploration §II-B).
//!
//! Each trial draws a random true class, then repeatedly draws a random test tap of the current
//! true class, updates the belief and checks the threshold decision (exploration eq. 3). In
//! **passive** mode the sensor stays put. In **active** mode, after every tap that does not
//! decide, the sensor moves by `Δ = target − x_est` location classes (angle/position eqs. 8–9,
//! `x_est` the location estimate of exploration eq. 4): the true location class changes by `Δ`
//! (clamped to the grid — the sensor cannot leave the range the data cover) and the belief is
//! shifted by `Δ` with uniform fill (exploration eq. 6). At the decision the trial records the
//! angle error (circular, deg), position error (mm, against the current true class) and the
//! reaction time (taps). In **infogain** mode the move after every tap that does not decide is
//! chosen by a caller's [`MovePolicy`] from the whole belief ([`run_validation_with_policy`];
//! the control crate's `InfoGain` policy is one); the world and the belief follow it as in active
//! mode.
//!
//! Every test tap's likelihood is evaluated once ([`LikelihoodTable`], batch evaluation) and
//! reused.
//!
//! **Common random numbers across thresholds.** Iteration `i` runs one trajectory that serves
//! every threshold: the taps drawn (passive) and the moves `target − x_est` after each tap
//! (active) do not depend on the threshold until it decides, so one accumulation up to the
//! highest threshold (or the cap) records each threshold's decision, errors and reaction time at
//! the first tap its threshold is exceeded. Each threshold's result is exactly what running that
//! threshold alone gives (tested), and each threshold still averages `iterations` independent
//! trials; across thresholds the trials share their random numbers, so differences between
//! thresholds are less noisy than with independent trials (and the curves are monotone in the
//! threshold for reaction time). The cost is that of the highest threshold alone instead of the
//! sum over thresholds. Iterations run in parallel (rayon); iteration `i`'s RNG is a ChaCha8
//! seeded from `(seed, i, mode)` and results are reduced in iteration order, so a seed gives
//! bit-identical results for any thread count. (Before this scheme each threshold drew its own
//! trials from `(seed, threshold index, i, mode)`: same statistics, other random numbers.)
//!
//! Safeguard: a trial that has not crossed the threshold after `max_taps` taps (default
//! [`DEFAULT_MAX_TAPS`]; e.g. threshold 1.0 can never be crossed strictly) stops and decides by
//! MAP; it counts with reaction time `max_taps` and is reported in `capped_trials`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::belief::argmax;
use crate::{check_threshold, Belief, ClassGrid, Dataset, HistogramModel, PerceptionError, Prior};

/// Default cap on taps per trial.
pub const DEFAULT_MAX_TAPS: usize = 200;

/// Passive (sensor fixed) or active (fixation on a target location) perception.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValidationMode {
    Passive,
    Active,
    /// Moves chosen by a [`MovePolicy`] (see [`run_validation_with_policy`]).
    #[serde(rename = "infogain")]
    InfoGain,
}

/// A rule choosing the next move of a Monte Carlo trial from the belief, for
/// [`run_validation_with_policy`]. It must be deterministic (a function of the belief), so that
/// a seed gives the same results for any thread count.
pub trait MovePolicy: Sync {
    /// Classes of the grid the policy was built for (checked against the test data's).
    fn n_classes(&self) -> usize;
    /// The move, in location classes (positive = towards larger location values), after a tap
    /// that did not decide; `belief` is the normalised posterior in class order.
    fn choose_move(&self, belief: &[f64]) -> i64;
}

impl ValidationMode {
    fn tag(self) -> u64 {
        match self {
            ValidationMode::Passive => 1,
            ValidationMode::Active => 2,
            ValidationMode::InfoGain => 4,
        }
    }
}

/// Settings of [`run_validation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationConfig {
    pub mode: ValidationMode,
    /// Decision thresholds, each in (0, 1].
    pub thresholds: Vec<f64>,
    /// Trials per threshold.
    pub iterations: usize,
    pub seed: u64,
    /// Active mode target; `None` = the grid's centre location. The nearest location class
    /// is fixated; a target more than half a step off the location axis is an error.
    pub target_location_mm: Option<f64>,
    /// Cap on taps per trial (≥ 1).
    pub max_taps: usize,
    /// The prior every trial starts from.
    pub prior: Prior,
}

impl ValidationConfig {
    pub fn new(mode: ValidationMode, thresholds: Vec<f64>, iterations: usize, seed: u64) -> Self {
        Self {
            mode,
            thresholds,
            iterations,
            seed,
            target_location_mm: None,
            max_taps: DEFAULT_MAX_TAPS,
            prior: Prior::Uniform,
        }
    }
}

/// Means over the trials of one threshold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThresholdResult {
    pub threshold: f64,
    pub mean_angle_error_deg: f64,
    pub mean_position_error_mm: f64,
    pub mean_reaction_time_taps: f64,
    /// Sample standard deviations over the trials (0 for a single trial; see
    /// [`ThresholdResult::standard_errors`]). Absent from results written before they were
    /// reported (read as 0).
    #[serde(default)]
    pub std_angle_error_deg: f64,
    #[serde(default)]
    pub std_position_error_mm: f64,
    #[serde(default)]
    pub std_reaction_time_taps: f64,
    /// Trials stopped by the `max_taps` safeguard.
    pub capped_trials: usize,
    pub iterations: usize,
}

impl ThresholdResult {
    /// Standard errors of the three means (angle, position, reaction time): each deviation
    /// / √iterations.
    pub fn standard_errors(&self) -> [f64; 3] {
        let root_n = (self.iterations.max(1) as f64).sqrt();
        [
            self.std_angle_error_deg,
            self.std_position_error_mm,
            self.std_reaction_time_taps,
        ]
        .map(|std| std / root_n)
    }
}

/// The result of [`run_validation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationResult {
    pub mode: ValidationMode,
    pub seed: u64,
    pub iterations: usize,
    pub max_taps: usize,
    /// The target location class of active mode (in mm), `None` in passive mode.
    pub target_location_mm: Option<f64>,
    pub results: Vec<ThresholdResult>,
}

/// Log-likelihoods of every test tap, evaluated once, with the taps' true classes.
#[derive(Debug, Clone)]
pub struct LikelihoodTable {
    grid: ClassGrid,
    loglik: Vec<f64>,
    /// `exp(loglik − max over classes)` per tap.
    lik: Vec<f64>,
    class_of_tap: Vec<usize>,
    taps_by_class: Vec<Vec<usize>>,
}

impl LikelihoodTable {
    /// Batch-evaluates every tap of `test` with `model`. Errors if the grids differ or a class has
    /// no test taps (named).
    pub fn from_model(model: &HistogramModel, test: &Dataset) -> Result<Self, PerceptionError> {
        if model.grid() != test.grid() {
            return Err(PerceptionError::InvalidDataset(
                "the test data's class grid differs from the model's".into(),
            ));
        }
        let loglik = model.log_likelihood_batch(test.taps())?;
        let classes = (0..test.len()).map(|i| test.class_of(i)).collect();
        Self::from_loglik(test.grid().clone(), loglik, classes)
    }

    /// From precomputed log-likelihoods (flat `n_taps × n_classes`) and each tap's true class.
    pub fn from_loglik(
        grid: ClassGrid,
        loglik: Vec<f64>,
        class_of_tap: Vec<usize>,
    ) -> Result<Self, PerceptionError> {
        let n_classes = grid.n_classes();
        if loglik.len() != class_of_tap.len() * n_classes {
            return Err(PerceptionError::InvalidArgument(format!(
                "{} log-likelihoods for {} taps × {n_classes} classes",
                loglik.len(),
                class_of_tap.len()
            )));
        }
        let mut taps_by_class = vec![Vec::new(); n_classes];
        for (i, &c) in class_of_tap.iter().enumerate() {
            if c >= n_classes {
                return Err(PerceptionError::InvalidArgument(format!(
                    "tap {i} has class {c} outside the grid's {n_classes}"
                )));
            }
            taps_by_class[c].push(i);
        }
        if let Some(c) = taps_by_class.iter().position(Vec::is_empty) {
            let (l, d) = grid.class_labels(c);
            return Err(PerceptionError::InvalidDataset(format!(
                "class {c} (location {l} = {} mm, identity {d} = {} deg) has no test taps",
                grid.locations_mm()[l],
                grid.identities_deg()[d]
            )));
        }
        let mut lik = Vec::with_capacity(loglik.len());
        for (t, row) in loglik.chunks_exact(n_classes).enumerate() {
            if let Some(k) = row.iter().position(|v| v.is_nan() || *v == f64::INFINITY) {
                return Err(PerceptionError::InvalidArgument(format!(
                    "log-likelihood of tap {t}, class {k} is {}",
                    row[k]
                )));
            }
            let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if max == f64::NEG_INFINITY {
                return Err(PerceptionError::InvalidArgument(format!(
                    "tap {t} is impossible under every class"
                )));
            }
            lik.extend(row.iter().map(|&v| (v - max).exp()));
        }
        Ok(Self {
            grid,
            loglik,
            lik,
            class_of_tap,
            taps_by_class,
        })
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn n_taps(&self) -> usize {
        self.class_of_tap.len()
    }

    /// Flat `n_taps × n_classes`.
    pub fn loglik(&self) -> &[f64] {
        &self.loglik
    }

    pub fn class_of_tap(&self) -> &[usize] {
        &self.class_of_tap
    }

    fn lik_row(&self, tap: usize) -> &[f64] {
        let n = self.grid.n_classes();
        &self.lik[tap * n..(tap + 1) * n]
    }
}

fn trial_rng(seed: u64, stream: u64, iteration: u64, tag: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&stream.to_le_bytes());
    key[16..24].copy_from_slice(&iteration.to_le_bytes());
    key[24..].copy_from_slice(&tag.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

#[derive(Debug, Clone, Copy)]
struct Outcome {
    angle_error_deg: f64,
    position_error_mm: f64,
    taps: usize,
    capped: bool,
}

struct TrialSpec<'a> {
    table: &'a LikelihoodTable,
    prior: &'a Belief,
    /// Decision thresholds in ascending order; `f64::NEG_INFINITY` decides after one tap
    /// (single-tap MAP).
    thresholds: &'a [f64],
    mover: Mover<'a>,
    max_taps: usize,
}

/// How a trial moves after a tap that does not decide.
#[derive(Clone, Copy)]
enum Mover<'a> {
    Stay,
    /// Active mode: `Δ = target − x_est` (the target location class).
    Fixate(usize),
    Policy(&'a dyn MovePolicy),
}

/// One trajectory for every threshold of `spec` at once (common random numbers): the drawn taps
/// and, in active mode, the moves `target − x_est` do not depend on the threshold, so a single
/// accumulation records, tap by tap, the decision of each threshold the moment the belief first
/// exceeds it (and of the rest at the `max_taps` cap). `out[i]` is exactly the outcome a trial
/// run for `spec.thresholds[i]` alone, with the same RNG, would give.
///
/// The belief is kept unnormalised between taps (its total mass `z` is tracked) so that one
/// fused pass per tap does the Bayes product, the marginals and the normaliser; it is rescaled
/// only when `z` drifts towards underflow. Decisions divide by `z`, so this equals
/// [`Belief::update`] followed by [`Belief::decide`] up to rounding.
fn run_trajectory(
    spec: &TrialSpec,
    start_class: usize,
    rng: &mut ChaCha8Rng,
    out: &mut Vec<Outcome>,
) {
    out.clear();
    let grid = &spec.table.grid;
    let (n_loc, n_id) = (grid.n_locations(), grid.n_identities());
    let (mut true_loc, true_id) = grid.class_labels(start_class);
    let mut p = spec.prior.probabilities().to_vec();
    let mut scratch = vec![0.0; p.len()];
    let mut loc_marg = vec![0.0; n_loc];
    let mut id_marg = vec![0.0; n_id];
    let mut normalised = Vec::new();
    let mut taps = 0;
    let mut z: f64;
    loop {
        let class = grid.class_index(true_loc, true_id);
        let candidates = &spec.table.taps_by_class[class];
        let tap = candidates[rng.random_range(0..candidates.len())];
        let lik = spec.table.lik_row(tap);
        let z_new = update_fused(&p, lik, &mut scratch, n_id, &mut loc_marg, &mut id_marg);
        if z_new > 0.0 && z_new.is_finite() {
            std::mem::swap(&mut p, &mut scratch);
            z = z_new;
        } else {
            // Every class with mass is (numerically) impossible: keep the previous belief.
            z = marginals(&p, n_id, &mut loc_marg, &mut id_marg);
        }
        if z < 1e-200 {
            let inv = 1.0 / z;
            p.iter_mut().for_each(|x| *x *= inv);
            loc_marg.iter_mut().for_each(|x| *x *= inv);
            id_marg.iter_mut().for_each(|x| *x *= inv);
            z = 1.0;
        }
        taps += 1;
        let loc_est = argmax(&loc_marg);
        let id_est = if n_id == 1 { 0 } else { argmax(&id_marg) };
        // Exploration eq. 3 / angle-position eq. 7: the identity marginal's maximum (location
        // for location-only grids) must exceed the threshold.
        let best = if n_id == 1 {
            loc_marg[loc_est]
        } else {
            id_marg[id_est]
        } / z;
        let capped = taps >= spec.max_taps;
        while let Some(&th) = spec.thresholds.get(out.len()) {
            let crossed = best > th;
            if !(crossed || capped) {
                break;
            }
            out.push(Outcome {
                angle_error_deg: grid.identity_error_deg(id_est, true_id),
                position_error_mm: grid.location_error_mm(loc_est, true_loc),
                taps,
                capped: !crossed,
            });
        }
        if out.len() == spec.thresholds.len() {
            return;
        }
        let delta = match spec.mover {
            Mover::Stay => 0,
            Mover::Fixate(target) => target as i64 - loc_est as i64,
            Mover::Policy(policy) => {
                let inv = 1.0 / z;
                normalised.clear();
                normalised.extend(p.iter().map(|x| x * inv));
                policy.choose_move(&normalised)
            }
        };
        if delta != 0 {
            true_loc = (true_loc as i64 + delta).clamp(0, n_loc as i64 - 1) as usize;
            shift_unnormalised(&mut p, &mut scratch, n_loc, n_id, delta, z);
        }
    }
}

/// `out = p · lik` with the location and identity marginals and the total, in one pass.
fn update_fused(
    p: &[f64],
    lik: &[f64],
    out: &mut [f64],
    n_id: usize,
    loc: &mut [f64],
    id: &mut [f64],
) -> f64 {
    id.fill(0.0);
    let mut total = 0.0;
    let rows = p
        .chunks_exact(n_id)
        .zip(lik.chunks_exact(n_id))
        .zip(out.chunks_exact_mut(n_id));
    for (l, ((row, lrow), orow)) in rows.enumerate() {
        let mut s = 0.0;
        for (((o, &x), &w), a) in orow.iter_mut().zip(row).zip(lrow).zip(id.iter_mut()) {
            let v = x * w;
            *o = v;
            *a += v;
            s += v;
        }
        loc[l] = s;
        total += s;
    }
    total
}

/// Uniform-fill shift (exploration eq. 6) of an unnormalised belief of total mass `z`: entering
/// classes get `z / N`, the same as [`Belief::shift_locations`] after normalisation.
fn shift_unnormalised(
    p: &mut Vec<f64>,
    scratch: &mut Vec<f64>,
    n_loc: usize,
    n_id: usize,
    delta: i64,
    z: f64,
) {
    let fill = z / p.len() as f64;
    for l in 0..n_loc as i64 {
        let src = l - delta;
        let dst = &mut scratch[l as usize * n_id..(l as usize + 1) * n_id];
        if (0..n_loc as i64).contains(&src) {
            dst.copy_from_slice(&p[src as usize * n_id..(src as usize + 1) * n_id]);
        } else {
            dst.fill(fill);
        }
    }
    std::mem::swap(p, scratch);
}

fn marginals(p: &[f64], n_id: usize, loc: &mut [f64], id: &mut [f64]) -> f64 {
    id.fill(0.0);
    let mut total = 0.0;
    for (l, row) in p.chunks_exact(n_id).enumerate() {
        let mut s = 0.0;
        for (a, &b) in id.iter_mut().zip(row) {
            *a += b;
            s += b;
        }
        loc[l] = s;
        total += s;
    }
    total
}

fn check_common(
    max_taps: usize,
    prior: &Prior,
    grid: &ClassGrid,
) -> Result<Belief, PerceptionError> {
    if max_taps == 0 {
        return Err(PerceptionError::InvalidArgument(
            "max_taps must be at least 1".into(),
        ));
    }
    prior.belief(grid)
}

/// Runs the Monte Carlo validation described in the module docs (passive or active mode; the
/// infogain mode needs its policy: [`run_validation_with_policy`]).
pub fn run_validation(
    table: &LikelihoodTable,
    config: &ValidationConfig,
) -> Result<ValidationResult, PerceptionError> {
    run_with_mover(table, config, None, &|_, _| {})
}

/// As [`run_validation`], calling `on_trial(done, total)` after each trial (from the worker
/// threads, in no particular order), for a progress display; the results are the same.
pub fn run_validation_with_progress(
    table: &LikelihoodTable,
    config: &ValidationConfig,
    on_trial: &(dyn Fn(usize, usize) + Sync),
) -> Result<ValidationResult, PerceptionError> {
    run_with_mover(table, config, None, on_trial)
}

/// The Monte Carlo of [`run_validation`] with the moves chosen by `policy` (mode
/// [`ValidationMode::InfoGain`], which `config.mode` must be), with the same common random
/// numbers and the same per-seed determinism for any thread count.
pub fn run_validation_with_policy(
    table: &LikelihoodTable,
    config: &ValidationConfig,
    policy: &dyn MovePolicy,
) -> Result<ValidationResult, PerceptionError> {
    if config.mode != ValidationMode::InfoGain {
        return Err(PerceptionError::InvalidArgument(format!(
            "a move policy drives the infogain mode, not {:?}",
            config.mode
        )));
    }
    if policy.n_classes() != table.grid.n_classes() {
        return Err(PerceptionError::InvalidArgument(format!(
            "the move policy was built for {} classes, the test data have {}",
            policy.n_classes(),
            table.grid.n_classes()
        )));
    }
    run_with_mover(table, config, Some(policy), &|_, _| {})
}

fn run_with_mover(
    table: &LikelihoodTable,
    config: &ValidationConfig,
    policy: Option<&dyn MovePolicy>,
    on_trial: &(dyn Fn(usize, usize) + Sync),
) -> Result<ValidationResult, PerceptionError> {
    if config.thresholds.is_empty() {
        return Err(PerceptionError::InvalidArgument(
            "at least one threshold is needed".into(),
        ));
    }
    for &t in &config.thresholds {
        check_threshold(t)?;
    }
    if config.iterations == 0 {
        return Err(PerceptionError::InvalidArgument(
            "iterations must be at least 1".into(),
        ));
    }
    let grid = &table.grid;
    let prior = check_common(config.max_taps, &config.prior, grid)?;
    let target = match config.mode {
        ValidationMode::Passive | ValidationMode::InfoGain => None,
        ValidationMode::Active => Some(match config.target_location_mm {
            None => grid.centre_location(),
            Some(mm) if mm.is_finite() => target_class(grid, mm)?,
            Some(mm) => {
                return Err(PerceptionError::InvalidArgument(format!(
                    "target location {mm} mm is not finite"
                )))
            }
        }),
    };
    let mover = match (config.mode, target, policy) {
        (ValidationMode::InfoGain, _, Some(policy)) => Mover::Policy(policy),
        (ValidationMode::InfoGain, _, None) => {
            return Err(PerceptionError::InvalidArgument(
                "the infogain mode needs a move policy (run_validation_with_policy)".into(),
            ))
        }
        (_, Some(t), _) => Mover::Fixate(t),
        (_, None, _) => Mover::Stay,
    };
    let n_classes = grid.n_classes();
    let iterations = config.iterations;
    // Thresholds ascending (the trajectory decides them in that order); results keep the
    // caller's order.
    let mut order: Vec<usize> = (0..config.thresholds.len()).collect();
    order.sort_by(|&i, &j| config.thresholds[i].total_cmp(&config.thresholds[j]));
    let sorted: Vec<f64> = order.iter().map(|&i| config.thresholds[i]).collect();
    let spec = TrialSpec {
        table,
        prior: &prior,
        thresholds: &sorted,
        mover,
        max_taps: config.max_taps,
    };
    // One trajectory per iteration serves every threshold (common random numbers).
    let done = std::sync::atomic::AtomicUsize::new(0);
    let outcomes: Vec<Vec<Outcome>> = (0..iterations)
        .into_par_iter()
        .with_min_len(16)
        .map_init(Vec::new, |buf, it| {
            let mut rng = trial_rng(config.seed, 0, it as u64, config.mode.tag());
            let start = rng.random_range(0..n_classes);
            run_trajectory(&spec, start, &mut rng, buf);
            on_trial(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                iterations,
            );
            buf.clone()
        })
        .collect();
    let mut results: Vec<Option<ThresholdResult>> = vec![None; config.thresholds.len()];
    for (k, &t_idx) in order.iter().enumerate() {
        let trials = || outcomes.iter().map(|v| &v[k]);
        let angle = MeanStd::of(trials().map(|o| o.angle_error_deg));
        let position = MeanStd::of(trials().map(|o| o.position_error_mm));
        let taps = MeanStd::of(trials().map(|o| o.taps as f64));
        results[t_idx] = Some(ThresholdResult {
            threshold: sorted[k],
            mean_angle_error_deg: angle.mean,
            mean_position_error_mm: position.mean,
            mean_reaction_time_taps: taps.mean,
            std_angle_error_deg: angle.std,
            std_position_error_mm: position.std,
            std_reaction_time_taps: taps.std,
            capped_trials: trials().filter(|o| o.capped).count(),
            iterations,
        });
    }
    let results = results.into_iter().flatten().collect();
    Ok(ValidationResult {
        mode: config.mode,
        seed: config.seed,
        iterations,
        max_taps: config.max_taps,
        target_location_mm: target.map(|t| grid.locations_mm()[t]),
        results,
    })
}

/// Mean and sample standard deviation of a sequence (two passes: the mean is the same sum in
/// the same order as a plain mean, and the deviation does not cancel catastrophically).
struct MeanStd {
    mean: f64,
    std: f64,
}

impl MeanStd {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let (n, sum) = values
            .clone()
            .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
        let mean = sum / n as f64;
        let squares: f64 = values.map(|v| (v - mean) * (v - mean)).sum();
        let std = if n > 1 {
            (squares / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, std }
    }
}

/// Per-true-class passive errors (for ring plots such as Fig. 6 of the angle/position paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassErrorTable {
    pub n_locations: usize,
    pub n_identities: usize,
    /// `None`: single-tap MAP; `Some(p)`: accumulated to threshold `p`.
    pub threshold: Option<f64>,
    pub iterations_per_class: usize,
    /// Class order (`location * n_identities + identity`).
    pub mean_angle_error_deg: Vec<f64>,
    pub mean_position_error_mm: Vec<f64>,
    pub mean_reaction_time_taps: Vec<f64>,
}

/// Passive perception started from every true class `iterations_per_class` times: single-tap
/// MAP when `threshold` is `None`, else accumulation to the threshold (capped at `max_taps`).
/// Deterministic per seed, like [`run_validation`].
pub fn passive_class_errors(
    table: &LikelihoodTable,
    threshold: Option<f64>,
    iterations_per_class: usize,
    seed: u64,
    max_taps: usize,
) -> Result<ClassErrorTable, PerceptionError> {
    if let Some(t) = threshold {
        check_threshold(t)?;
    }
    if iterations_per_class == 0 {
        return Err(PerceptionError::InvalidArgument(
            "iterations_per_class must be at least 1".into(),
        ));
    }
    let grid = &table.grid;
    let prior = check_common(max_taps, &Prior::Uniform, grid)?;
    let thresholds = [threshold.unwrap_or(f64::NEG_INFINITY)];
    let spec = TrialSpec {
        table,
        prior: &prior,
        thresholds: &thresholds,
        mover: Mover::Stay,
        max_taps,
    };
    let per_class: Vec<(f64, f64, f64)> = (0..grid.n_classes())
        .into_par_iter()
        .map(|c| {
            let (mut a, mut p, mut r) = (0.0, 0.0, 0.0);
            let mut out = Vec::with_capacity(1);
            for it in 0..iterations_per_class {
                let mut rng = trial_rng(seed, c as u64, it as u64, 3);
                run_trajectory(&spec, c, &mut rng, &mut out);
                let o = out[0];
                a += o.angle_error_deg;
                p += o.position_error_mm;
                r += o.taps as f64;
            }
            let n = iterations_per_class as f64;
            (a / n, p / n, r / n)
        })
        .collect();
    Ok(ClassErrorTable {
        n_locations: grid.n_locations(),
        n_identities: grid.n_identities(),
        threshold,
        iterations_per_class,
        mean_angle_error_deg: per_class.iter().map(|x| x.0).collect(),
        mean_position_error_mm: per_class.iter().map(|x| x.1).collect(),
        mean_reaction_time_taps: per_class.iter().map(|x| x.2).collect(),
    })
}

/// The location class an active-mode target `mm` fixates: the nearest one, for targets on
/// the grid's location axis or within half a step of its ends. A target further out is an
/// error naming the axis: it would silently fixate the end class (a target in the wrong unit,
/// say, still gives numbers).
fn target_class(grid: &ClassGrid, mm: f64) -> Result<usize, PerceptionError> {
    let locations = grid.locations_mm();
    let (first, last) = (locations[0], locations[locations.len() - 1]);
    let half_step = 0.5 * grid.location_step_mm();
    if mm < first - half_step || mm > last + half_step {
        return Err(PerceptionError::InvalidArgument(format!(
            "target location {mm} mm is off the grid's location axis ({first} to {last} mm, \
             {} locations)",
            locations.len()
        )));
    }
    Ok(grid.nearest_location(mm))
}

#[cfg(test)]
mod tests {
    use super::MeanStd;
    use crate::{ClassGrid, PerceptionError};

    #[test]
    fn active_targets_must_lie_on_the_location_axis() {
        // locations 0, 2, …, 18 mm
        let grid = ClassGrid::regular(0.0, 2.0, 10, 0.0, 5.0, 3).unwrap();
        assert_eq!(super::target_class(&grid, 9.2).unwrap(), 5);
        assert_eq!(super::target_class(&grid, -0.9).unwrap(), 0);
        assert_eq!(super::target_class(&grid, 18.9).unwrap(), 9);
        for off in [-1.1, 19.1, 1e9] {
            match super::target_class(&grid, off) {
                Err(PerceptionError::InvalidArgument(m)) => {
                    assert!(
                        m.contains("off the grid's location axis (0 to 18 mm"),
                        "{m}"
                    )
                }
                other => panic!("{off} mm: {other:?}"),
            }
        }
    }

    #[test]
    fn mean_and_sample_deviation() {
        let m = MeanStd::of([1.0, 2.0, 3.0, 4.0].into_iter());
        assert_eq!(m.mean, 2.5);
        assert!((m.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        // far from zero, a one-pass formula would lose the spread to cancellation
        let m = MeanStd::of([1e9 + 1.0, 1e9 + 2.0, 1e9 + 3.0].into_iter());
        assert_eq!(m.std, 1.0);
        let m = MeanStd::of(std::iter::once(7.0));
        assert_eq!((m.mean, m.std), (7.0, 0.0));
    }

    #[test]
    fn standard_errors_divide_the_deviations_by_the_root_of_the_trials() {
        let r = super::ThresholdResult {
            threshold: 0.5,
            mean_angle_error_deg: 3.0,
            mean_position_error_mm: 0.2,
            mean_reaction_time_taps: 4.0,
            std_angle_error_deg: 2.0,
            std_position_error_mm: 0.5,
            std_reaction_time_taps: 6.0,
            capped_trials: 0,
            iterations: 400,
        };
        assert_eq!(r.standard_errors(), [0.1, 0.025, 0.3]);
    }
}
