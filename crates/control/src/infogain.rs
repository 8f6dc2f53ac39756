//! [`InfoGain`]: where to tap next, chosen by the information the next tap is expected to give.
//!
//! The papers' active perception moves the sensor to a fixed fixation point relative to the
//! location estimate (angle/position paper eqs. 8–9, [`crate::Fixation`]). `InfoGain` instead
//! scores every candidate relative move `Δ` (location classes; the moves that keep the location
//! estimate on the grid, at most [`InfoGainConfig::max_move_classes`] away) by the expected
//! reduction of the entropy of the decided quantity after the next tap, and makes the best one.
//!
//! **Predicted tap evidence.** Eq. 7 (exploration paper; angle/position eqs. 1–2) makes a tap's
//! log-likelihood of class `c'` the *mean* over its `J` samples and `K` dims of
//! `log P_k(b|c')`. For a tap at true class `c`, that mean concentrates (law of large numbers,
//! `J·K` = 1200 terms on the iCub) at its expectation under the model's own histograms,
//!
//! ```text
//! G(c, c') = (1/K) Σ_k Σ_b P_k(b|c) log P_k(b|c')                       (1)
//!          = base_c' (1 + B ε / N_c) + (Σ_{k,b} n_kc(b) δ_kc'(b) + ε S_c') / (K N_c)
//! ```
//!
//! with `P_k(b|c) = (n_kc(b) + ε) / N_c` (manipulation eq. 3), `N_c` the class's training
//! samples, `base_c' = ln ε − ln N_c'`, `δ_kc'(b) = ln(n_kc'(b) + ε) − ln ε` (zero for an empty
//! bin), `S_c' = Σ_{k,b} δ_kc'(b)` and `B` bins. `G` is computed **exactly** once, from the
//! training counts, as a sparse product (only bins both classes occupied contribute to the
//! middle sum: the cost is `Σ` over (dim, bin) columns of (classes occupying it)², not
//! `N² K B`), and stored as an `N × N` f32 table (6.7 MB for the 1296-class iCub grid). The
//! predicted posterior after moving by `Δ` and tapping at true class `c` is then (angle/position
//! eqs. 3–4, the shift of exploration eq. 6 with the true location clamped to the grid as the
//! Monte Carlo does)
//!
//! ```text
//! q_{c,Δ}(c') ∝ P(c') exp G(s_Δ(c), s_Δ(c')),   s_Δ(l, i) = (clamp(l + Δ), i)      (2)
//! ```
//!
//! This is a deterministic stand-in for sampling taps: it keeps how well the classes around the
//! candidate location are told apart (the ranking that matters), and drops the tap-to-tap spread
//! of eq. 7's mean, so it is optimistic about how far one tap narrows the belief.
//!
//! Eq. 1 scores a class against its own histograms, which were built from the very taps it
//! averages over: with few training taps per class (the TacTip's 254 dims) a class looks far
//! more distinct from its neighbours than a new tap will find it, even where the taps carry no
//! information (free space). [`InfoGain::from_training`] therefore estimates the same
//! expectation from the training data, cross-validated:
//!
//! ```text
//! G(c, c') = mean over c's training taps t of loglik_c'(t)            (c' ≠ c)     (1b)
//! G(c, c)  = mean over t of eq. 7 for class c with t's samples removed from n_kc
//! ```
//!
//! (the off-diagonal taps are not in `c'`'s histograms, so need no correction).
//! [`InfoGain::new`] needs only the model and computes eq. 1.
//!
//! **Expected entropy.** With `H_T(q)` the entropy of the decided quantity `T` under `q` — the
//! angle marginal (eq. 5), the location marginal (eq. 6) or the whole class ([`InfoTarget`]) —
//!
//! ```text
//! score(Δ) = H_T(P) − Σ_c P(c) H_T(q_{c,Δ}) − cost · |Δ|                 (3)
//! ```
//!
//! The sum over true classes and the normaliser of (2) run over a set of classes standing for
//! the belief: the most probable classes with their probabilities when at most
//! [`InfoGainConfig::particles`] of them hold all but [`InfoGainConfig::mass_tolerance`] of the
//! mass (exact up to that tail), otherwise `particles` points drawn by systematic resampling of
//! the belief (quantiles `(m + ½)/M` of its cumulative sum: deterministic, duplicates merged
//! into weights). A decision step costs `candidates × M²` table reads and exponentials
//! (benchmarked in `benches/benches/control.rs`, `control/infogain_step/*`).
//!
//! **Ties and the cost of moving.** `cost` ([`InfoGainConfig::move_cost_nats_per_class`],
//! default 0) charges each class moved. Candidates within
//! [`InfoGainConfig::tie_tolerance_nats`] of the best score are ties, broken by the smallest
//! `|Δ|` (stay rather than move for nothing), then the smaller `Δ`. The choice is a function of
//! the belief alone.

use crate::ControlError;
use activetouch_perception::validation::MovePolicy;
use activetouch_perception::{ClassGrid, Dataset, HistogramModel};
use serde::{Deserialize, Serialize};

/// The quantity whose entropy the next tap should reduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InfoTarget {
    /// The identity (edge angle) marginal, angle/position eq. 5: the quantity the threshold
    /// decides.
    Angle,
    /// The location (position) marginal, eq. 6.
    Position,
    /// The whole class (angle and position jointly).
    Both,
}

/// Settings of [`InfoGain`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InfoGainConfig {
    pub target: InfoTarget,
    /// Largest move considered, in location classes; `None`: anywhere on the location axis.
    pub max_move_classes: Option<usize>,
    /// Nats of expected information a move must buy per location class it travels.
    pub move_cost_nats_per_class: f64,
    /// Most classes standing for the belief (`M` in the module docs).
    pub particles: usize,
    /// Belief mass the most probable classes may leave out and still count as exact.
    pub mass_tolerance: f64,
    /// Scores closer than this to the best are ties (nats).
    pub tie_tolerance_nats: f64,
    /// Tangential step along the decided edge after a decision (mm), as in
    /// [`crate::Fixation`]; used when the policy drives the edge follower.
    pub exploratory_step_mm: f64,
}

impl Default for InfoGainConfig {
    fn default() -> Self {
        Self {
            target: InfoTarget::Angle,
            max_move_classes: None,
            move_cost_nats_per_class: 0.0,
            particles: 40,
            mass_tolerance: 1e-3,
            tie_tolerance_nats: 1e-3,
            exploratory_step_mm: 2.0,
        }
    }
}

impl InfoGainConfig {
    fn validate(&self) -> Result<(), ControlError> {
        let bad = |m: String| Err(ControlError::InvalidConfig(m));
        if self.particles == 0 {
            return bad("infogain: particles must be at least 1".into());
        }
        if !(self.mass_tolerance >= 0.0 && self.mass_tolerance < 1.0) {
            return bad(format!(
                "infogain: mass_tolerance {} is outside [0, 1)",
                self.mass_tolerance
            ));
        }
        for (name, v) in [
            ("move_cost_nats_per_class", self.move_cost_nats_per_class),
            ("tie_tolerance_nats", self.tie_tolerance_nats),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!(
                    "infogain: {name} must be finite and non-negative, got {v}"
                ));
            }
        }
        if !self.exploratory_step_mm.is_finite() {
            return bad("infogain: exploratory_step_mm must be finite".into());
        }
        Ok(())
    }
}

/// One candidate move and its score (eq. 3 of the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateScore {
    /// The move (location classes).
    pub delta: i64,
    /// `Σ_c P(c) H_T(q_{c,Δ})` (nats).
    pub expected_entropy: f64,
    /// `H_T(P) − expected_entropy` (nats).
    pub expected_gain: f64,
    /// `expected_gain − cost · |Δ|`.
    pub score: f64,
}

/// The information-gain policy (see the module docs).
#[derive(Debug, Clone)]
pub struct InfoGain {
    config: InfoGainConfig,
    grid: ClassGrid,
    /// `G(c, c')` of eq. 1 at `c * n + c'`.
    expected: Vec<f32>,
}

/// A class standing for the belief, with its weight and labels.
#[derive(Debug, Clone, Copy)]
struct Particle {
    class: usize,
    weight: f64,
    location: usize,
    identity: usize,
}

impl InfoGain {
    /// Builds the policy for `model`'s grid, computing eq. 1 from its training counts.
    pub fn new(model: &HistogramModel, config: InfoGainConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            grid: model.grid().clone(),
            expected: expected_loglik(model),
        })
    }

    /// As [`InfoGain::new`], with eq. 1 replaced by its cross-validated estimate on the data
    /// the model was trained on (eq. 1b of the module docs): `G(c, c')` is the mean
    /// log-likelihood of class `c'` over `c`'s training taps, each tap's own class scored
    /// with the tap's samples left out of that class's histograms. Errors if `train` is not on
    /// the model's grid or dims.
    pub fn from_training(
        model: &HistogramModel,
        train: &Dataset,
        config: InfoGainConfig,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        if train.grid() != model.grid() {
            return Err(ControlError::InvalidConfig(
                "infogain: the training data's class grid differs from the model's".into(),
            ));
        }
        Ok(Self {
            config,
            grid: model.grid().clone(),
            expected: cross_validated_loglik(model, train)?,
        })
    }

    pub fn config(&self) -> &InfoGainConfig {
        &self.config
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    /// `G(c, c')` (eq. 1): the expected log-likelihood of class `c'` for a tap of class `c`.
    pub fn expected_log_likelihood(&self, true_class: usize, class: usize) -> f64 {
        self.expected[true_class * self.grid.n_classes() + class] as f64
    }

    /// Every candidate move with its score, in ascending `Δ`. Errors if `belief` does not have
    /// one probability per class or is not a distribution.
    pub fn scores(&self, belief: &[f64]) -> Result<Vec<CandidateScore>, ControlError> {
        let n = self.grid.n_classes();
        if belief.len() != n {
            return Err(ControlError::InvalidConfig(format!(
                "infogain: a belief of {} values for a grid of {n} classes",
                belief.len()
            )));
        }
        let total: f64 = belief.iter().sum();
        if !(total.is_finite() && total > 0.0) || belief.iter().any(|p| p.is_nan() || *p < 0.0) {
            return Err(ControlError::InvalidConfig(
                "infogain: the belief is not a probability distribution".into(),
            ));
        }
        Ok(self.scores_unchecked(belief, total))
    }

    /// The best move (location classes) for `belief`; see the module docs for ties.
    pub fn choose(&self, belief: &[f64]) -> Result<i64, ControlError> {
        Ok(best_of(
            &self.scores(belief)?,
            self.config.tie_tolerance_nats,
        ))
    }

    fn scores_unchecked(&self, belief: &[f64], total: f64) -> Vec<CandidateScore> {
        let n_loc = self.grid.n_locations();
        let particles = self.particles(belief, total);
        let loc_est = location_estimate(belief, self.grid.n_identities());
        let reach = self.config.max_move_classes.unwrap_or(n_loc) as i64;
        let lo = (-(loc_est as i64)).max(-reach);
        let hi = (n_loc as i64 - 1 - loc_est as i64).min(reach);
        let labels = self.labels(&particles);
        let weights: Vec<f64> = particles.iter().map(|p| p.weight).collect();
        let now = entropy_by_label(&weights, &labels.0, labels.1, &mut Vec::new());
        let mut work = Work::default();
        (lo..=hi)
            .map(|delta| {
                let expected_entropy = self.expected_entropy(&particles, &labels, delta, &mut work);
                let expected_gain = now - expected_entropy;
                CandidateScore {
                    delta,
                    expected_entropy,
                    expected_gain,
                    score: expected_gain
                        - self.config.move_cost_nats_per_class * delta.unsigned_abs() as f64,
                }
            })
            .collect()
    }

    /// Eq. 3's sum over true classes for one move.
    fn expected_entropy(
        &self,
        particles: &[Particle],
        labels: &(Vec<usize>, usize),
        delta: i64,
        work: &mut Work,
    ) -> f64 {
        let n = self.grid.n_classes();
        let n_id = self.grid.n_identities();
        let last_loc = self.grid.n_locations() as i64 - 1;
        work.shifted.clear();
        work.shifted.extend(particles.iter().map(|p| {
            let l = (p.location as i64 + delta).clamp(0, last_loc) as usize;
            l * n_id + p.identity
        }));
        work.log_weights.clear();
        work.log_weights
            .extend(particles.iter().map(|p| p.weight.ln()));
        let mut sum = 0.0;
        for (m, p) in particles.iter().enumerate() {
            let row = &self.expected[work.shifted[m] * n..(work.shifted[m] + 1) * n];
            work.post.clear();
            let mut max = f64::NEG_INFINITY;
            for (k, &a) in work.shifted.iter().enumerate() {
                let v = work.log_weights[k] + row[a] as f64;
                max = max.max(v);
                work.post.push(v);
            }
            // Terms below e^-40 of the largest cannot move an f64 entropy: skip their exp.
            work.post.iter_mut().for_each(|v| {
                let d = *v - max;
                *v = if d > -40.0 { d.exp() } else { 0.0 };
            });
            sum += p.weight * entropy_by_label(&work.post, &labels.0, labels.1, &mut work.bins);
        }
        sum
    }

    /// Each particle's label of the target quantity, compacted to `0..count`.
    fn labels(&self, particles: &[Particle]) -> (Vec<usize>, usize) {
        let key = |p: &Particle| match self.config.target {
            InfoTarget::Angle => p.identity,
            InfoTarget::Position => p.location,
            InfoTarget::Both => p.class,
        };
        let mut seen: Vec<usize> = particles.iter().map(key).collect();
        seen.sort_unstable();
        seen.dedup();
        let labels = particles
            .iter()
            .map(|p| seen.binary_search(&key(p)).expect("label is present"))
            .collect();
        (labels, seen.len())
    }

    /// The classes standing for the belief (module docs): the most probable ones while they are
    /// few enough to hold all but the tolerated tail, else a systematic resample.
    fn particles(&self, belief: &[f64], total: f64) -> Vec<Particle> {
        let m = self.config.particles.min(belief.len());
        let mut order: Vec<usize> = (0..belief.len()).collect();
        let by_mass = |a: &usize, b: &usize| belief[*b].total_cmp(&belief[*a]).then(a.cmp(b));
        if m < order.len() {
            order.select_nth_unstable_by(m - 1, by_mass);
            order.truncate(m);
        }
        order.sort_unstable_by(by_mass);
        let mut kept = Vec::with_capacity(m);
        let mut mass = 0.0;
        for &c in &order {
            if belief[c] <= 0.0 {
                break;
            }
            kept.push((c, belief[c]));
            mass += belief[c];
            if mass >= (1.0 - self.config.mass_tolerance) * total {
                break;
            }
        }
        if mass < (1.0 - self.config.mass_tolerance) * total {
            kept.clear();
            let mut cumulative = 0.0;
            let mut next = 0usize;
            for (c, &p) in belief.iter().enumerate() {
                cumulative += p / total;
                let mut hits = 0usize;
                while next < m && (next as f64 + 0.5) / m as f64 <= cumulative {
                    hits += 1;
                    next += 1;
                }
                if hits > 0 {
                    kept.push((c, hits as f64));
                }
            }
            if next < m {
                // Rounding left the last quantiles past the sum: they belong to the last class
                // with mass.
                let last = belief.iter().rposition(|p| *p > 0.0).unwrap_or(0);
                match kept.last_mut() {
                    Some(k) if k.0 == last => k.1 += (m - next) as f64,
                    _ => kept.push((last, (m - next) as f64)),
                }
            }
        }
        let sum: f64 = kept.iter().map(|k| k.1).sum();
        kept.into_iter()
            .map(|(class, w)| {
                let (location, identity) = self.grid.class_labels(class);
                Particle {
                    class,
                    weight: w / sum,
                    location,
                    identity,
                }
            })
            .collect()
    }
}

#[derive(Default)]
struct Work {
    shifted: Vec<usize>,
    log_weights: Vec<f64>,
    post: Vec<f64>,
    bins: Vec<f64>,
}

/// The best candidate's move: highest score, ties (within `tolerance`) to the smallest `|Δ|`,
/// then the smaller `Δ`; 0 when there is no candidate.
fn best_of(scores: &[CandidateScore], tolerance: f64) -> i64 {
    let best = scores
        .iter()
        .map(|s| s.score)
        .fold(f64::NEG_INFINITY, f64::max);
    scores
        .iter()
        .filter(|s| s.score >= best - tolerance)
        .min_by_key(|s| (s.delta.unsigned_abs(), s.delta))
        .map_or(0, |s| s.delta)
}

/// MAP location of the location marginal (first on ties, as the Monte Carlo and the loops).
fn location_estimate(belief: &[f64], n_id: usize) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (l, row) in belief.chunks_exact(n_id).enumerate() {
        let s: f64 = row.iter().sum();
        if s > best.1 {
            best = (l, s);
        }
    }
    best.0
}

/// Entropy (nats) of the distribution `weights` (unnormalised) aggregated by `labels`.
fn entropy_by_label(
    weights: &[f64],
    labels: &[usize],
    n_labels: usize,
    bins: &mut Vec<f64>,
) -> f64 {
    bins.clear();
    bins.resize(n_labels, 0.0);
    let mut total = 0.0;
    for (&w, &l) in weights.iter().zip(labels) {
        bins[l] += w;
        total += w;
    }
    if total.is_nan() || total <= 0.0 {
        return 0.0;
    }
    let mut h = 0.0;
    for &b in bins.iter() {
        if b > 0.0 {
            let q = b / total;
            h -= q * q.ln();
        }
    }
    h.max(0.0)
}

/// Eq. 1 of the module docs for every pair of classes, from the model's training counts.
fn expected_loglik(model: &HistogramModel) -> Vec<f32> {
    let n = model.n_classes();
    let (k_dims, n_bins) = (model.n_dims(), model.n_bins());
    let eps = model.epsilon();
    let ln_eps = eps.ln();
    // Per class: samples N_c (the same in every dim), base_c and S_c.
    let samples: Vec<f64> = (0..n)
        .map(|c| model.counts(c, 0).iter().map(|&v| v as f64).sum())
        .collect();
    let base: Vec<f64> = samples.iter().map(|&s| ln_eps - s.ln()).collect();
    let mut s_sum = vec![0.0f64; n];
    // Per (dim, bin) column: the classes with a count there, the count and δ.
    let mut columns: Vec<Vec<(u32, f64, f64)>> = vec![Vec::new(); k_dims * n_bins];
    for (c, s) in s_sum.iter_mut().enumerate() {
        for k in 0..k_dims {
            for (b, &count) in model.counts(c, k).iter().enumerate() {
                if count > 0 {
                    let delta = (count as f64 + eps).ln() - ln_eps;
                    *s += delta;
                    columns[k * n_bins + b].push((c as u32, count as f64, delta));
                }
            }
        }
    }
    let mut out = vec![0.0f32; n * n];
    let mut acc = vec![0.0f64; n];
    for c in 0..n {
        acc.fill(0.0);
        for k in 0..k_dims {
            for (b, &count) in model.counts(c, k).iter().enumerate() {
                if count > 0 {
                    let w = count as f64;
                    for &(c2, _, delta) in &columns[k * n_bins + b] {
                        acc[c2 as usize] += w * delta;
                    }
                }
            }
        }
        let scale = 1.0 + n_bins as f64 * eps / samples[c];
        let norm = 1.0 / (k_dims as f64 * samples[c]);
        for (c2, o) in out[c * n..(c + 1) * n].iter_mut().enumerate() {
            *o = (base[c2] * scale + (acc[c2] + eps * s_sum[c2]) * norm) as f32;
        }
    }
    out
}

/// Eq. 1b of the module docs: per class the mean, over its training taps, of every class's
/// log-likelihood (eq. 7), with the tap's own class evaluated leave-one-tap-out.
fn cross_validated_loglik(
    model: &HistogramModel,
    train: &Dataset,
) -> Result<Vec<f32>, ControlError> {
    let n = model.n_classes();
    let (k_dims, n_bins, eps) = (model.n_dims(), model.n_bins(), model.epsilon());
    let loglik = model.log_likelihood_batch(train.taps())?;
    let samples: Vec<f64> = (0..n)
        .map(|c| model.counts(c, 0).iter().map(|&v| v as f64).sum())
        .collect();
    let mut sum = vec![0.0f64; n * n];
    let mut taps = vec![0usize; n];
    let mut own = vec![0.0f64; n];
    let mut own_taps = vec![0usize; n];
    let mut tap_counts = vec![0u32; n_bins];
    for (t, row) in loglik.chunks_exact(n).enumerate() {
        let c = train.class_of(t);
        taps[c] += 1;
        sum[c * n..(c + 1) * n]
            .iter_mut()
            .zip(row)
            .for_each(|(s, v)| *s += v);
        let tap = &train.taps()[t];
        let j = tap.n_samples() as f64;
        let rest = samples[c] - j;
        if rest <= 0.0 {
            continue; // a single training tap: nothing to leave it out of
        }
        let mut acc = 0.0;
        for k in 0..k_dims {
            tap_counts.fill(0);
            for s in 0..tap.n_samples() {
                tap_counts[model.bin(k, tap.sample(s)[k])] += 1;
            }
            let counts = model.counts(c, k);
            for (b, &m) in tap_counts.iter().enumerate() {
                if m > 0 {
                    let left = counts[b].saturating_sub(m) as f64;
                    acc += m as f64 * ((left + eps) / rest).ln();
                }
            }
        }
        own[c] += acc / (j * k_dims as f64);
        own_taps[c] += 1;
    }
    let mut out = vec![0.0f32; n * n];
    for c in 0..n {
        let inv = 1.0 / taps[c].max(1) as f64;
        for (o, s) in out[c * n..(c + 1) * n].iter_mut().zip(&sum[c * n..]) {
            *o = (s * inv) as f32;
        }
        if own_taps[c] == taps[c] && taps[c] > 0 {
            out[c * n + c] = (own[c] / own_taps[c] as f64) as f32;
        }
    }
    Ok(out)
}

impl MovePolicy for InfoGain {
    fn n_classes(&self) -> usize {
        self.grid.n_classes()
    }

    /// The Monte Carlo's beliefs are normalised and sized to the grid (checked when the
    /// validation starts); anything else stays put.
    fn choose_move(&self, belief: &[f64]) -> i64 {
        self.choose(belief).unwrap_or(0)
    }
}

impl crate::policy::EdgePolicy for InfoGain {
    /// Without the belief there is nothing to score: stay. The follower passes the belief
    /// ([`crate::policy::EdgePolicy::corrective_from_belief`]).
    fn corrective_mm(&self, _r_est_mm: f64, _location_step_mm: f64) -> f64 {
        0.0
    }

    fn corrective_from_belief(
        &self,
        belief: &[f64],
        r_est_mm: f64,
        location_step_mm: f64,
        radial: &crate::RadialAxis,
    ) -> f64 {
        match self.choose(belief) {
            // Δ classes along the location axis; the follower shifts the belief by
            // `radial.shift_classes(move)`, which gives back Δ.
            Ok(delta) => delta as f64 * location_step_mm * radial.outward_sign.signum(),
            Err(e) => {
                tracing::warn!("infogain: {e}; staying put");
                self.corrective_mm(r_est_mm, location_step_mm)
            }
        }
    }

    fn exploratory_mm(&self) -> f64 {
        self.config.exploratory_step_mm
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use activetouch_perception::{DatasetMetadata, HistogramConfig, Tap};
    use proptest::prelude::*;

    /// 5 locations × 4 angles; the angle is told apart only at location 2 (elsewhere every
    /// angle gives the same taps), the location everywhere.
    fn model() -> HistogramModel {
        HistogramModel::train(&training_data(), &HistogramConfig::default()).unwrap()
    }

    fn training_data() -> Dataset {
        let grid = ClassGrid::regular(0.0, 1.0, 5, 0.0, 90.0, 4).unwrap();
        let (mut taps, mut li, mut ii) = (Vec::new(), Vec::new(), Vec::new());
        for c in 0..grid.n_classes() {
            let (l, i) = grid.class_labels(c);
            for k in 0..4 {
                let angle = if l == 2 { i as f32 * 10.0 } else { 0.0 };
                let v = [l as f32 * 10.0 + k as f32, angle + k as f32];
                taps.push(Tap::new(1, 2, v.to_vec()).unwrap());
                li.push(l);
                ii.push(i);
            }
        }
        let meta = DatasetMetadata {
            sensor: "test".into(),
            seed: None,
            units: "au".into(),
            generator: "infogain tests".into(),
            extra: serde_json::Value::Null,
        };
        Dataset::new(grid, taps, li, ii, meta).unwrap()
    }

    /// Eq. 1 written out directly over every (dim, bin).
    fn expected_direct(model: &HistogramModel, c: usize, c2: usize) -> f64 {
        let eps = model.epsilon();
        let mut sum = 0.0;
        for k in 0..model.n_dims() {
            let n1 = model.counts(c, k);
            let n2 = model.counts(c2, k);
            let s1: f64 = n1.iter().map(|&v| v as f64).sum();
            let s2: f64 = n2.iter().map(|&v| v as f64).sum();
            for b in 0..model.n_bins() {
                sum += (n1[b] as f64 + eps) / s1 * ((n2[b] as f64 + eps) / s2).ln();
            }
        }
        sum / model.n_dims() as f64
    }

    #[test]
    fn the_expected_loglik_table_is_eq_1() {
        let m = model();
        let ig = InfoGain::new(&m, InfoGainConfig::default()).unwrap();
        for c in 0..m.n_classes() {
            for c2 in 0..m.n_classes() {
                let a = ig.expected_log_likelihood(c, c2);
                let b = expected_direct(&m, c, c2);
                assert!(
                    (a - b).abs() < 1e-5 * b.abs().max(1.0),
                    "{c},{c2}: {a} vs {b}"
                );
            }
            // Gibbs: the true class has the highest expected log-likelihood.
            let own = ig.expected_log_likelihood(c, c);
            assert!((0..m.n_classes()).all(|c2| ig.expected_log_likelihood(c, c2) <= own + 1e-6));
        }
    }

    #[test]
    fn the_cross_validated_table_is_eq_1b() {
        let m = model();
        let data = training_data();
        let ig = InfoGain::from_training(&m, &data, InfoGainConfig::default()).unwrap();
        let loglik = m.log_likelihood_batch(data.taps()).unwrap();
        let n = m.n_classes();
        for c in 0..n {
            let rows: Vec<&[f64]> = (0..data.len())
                .filter(|&t| data.class_of(t) == c)
                .map(|t| &loglik[t * n..(t + 1) * n])
                .collect();
            for c2 in 0..n {
                let mean = rows.iter().map(|r| r[c2]).sum::<f64>() / rows.len() as f64;
                let g = ig.expected_log_likelihood(c, c2);
                if c2 == c {
                    // Left out, every tap's samples lose their own counts.
                    assert!(g < mean - 1.0, "{c}: {g} vs in-sample {mean}");
                } else {
                    assert!((g - mean).abs() < 1e-5 * mean.abs().max(1.0), "{c},{c2}");
                }
            }
        }
    }

    #[test]
    fn it_moves_to_where_the_angle_is_told_apart() {
        let m = model();
        let ig = InfoGain::new(&m, InfoGainConfig::default()).unwrap();
        let n_id = 4;
        for loc in [0usize, 1, 3, 4] {
            // Location known, angle unknown.
            let mut belief = vec![0.0; 20];
            belief[loc * n_id..(loc + 1) * n_id].fill(0.25);
            assert_eq!(ig.choose(&belief).unwrap(), 2 - loc as i64, "from {loc}");
        }
        // Already there: stay.
        let mut belief = vec![0.0; 20];
        belief[2 * n_id..3 * n_id].fill(0.25);
        assert_eq!(ig.choose(&belief).unwrap(), 0);
    }

    #[test]
    fn the_move_cost_and_the_reach_keep_it_in_place() {
        let m = model();
        let mut belief = vec![0.0; 20];
        belief[0..4].fill(0.25);
        let expensive = InfoGainConfig {
            move_cost_nats_per_class: 10.0,
            ..InfoGainConfig::default()
        };
        assert_eq!(
            InfoGain::new(&m, expensive)
                .unwrap()
                .choose(&belief)
                .unwrap(),
            0
        );
        let short = InfoGainConfig {
            max_move_classes: Some(1),
            ..InfoGainConfig::default()
        };
        let ig = InfoGain::new(&m, short).unwrap();
        let scores = ig.scores(&belief).unwrap();
        assert_eq!(
            scores.iter().map(|s| s.delta).collect::<Vec<_>>(),
            vec![0, 1]
        );
    }

    #[test]
    fn ties_go_to_the_smallest_move() {
        let s = |delta, score| CandidateScore {
            delta,
            expected_entropy: 0.0,
            expected_gain: score,
            score,
        };
        assert_eq!(
            best_of(&[s(-2, 1.0), s(-1, 0.5), s(1, 1.0), s(2, 1.0)], 1e-3),
            1
        );
        assert_eq!(best_of(&[s(-1, 1.0), s(1, 1.0)], 1e-3), -1);
        assert_eq!(best_of(&[s(-1, 1.0), s(0, 0.9995)], 1e-3), 0);
        assert_eq!(best_of(&[], 1e-3), 0);
    }

    #[test]
    fn bad_beliefs_and_settings_are_errors() {
        let m = model();
        let ig = InfoGain::new(&m, InfoGainConfig::default()).unwrap();
        assert!(ig.scores(&[0.5; 3]).is_err());
        assert!(ig.scores(&[f64::NAN; 20]).is_err());
        assert!(ig.scores(&[0.0; 20]).is_err());
        for config in [
            InfoGainConfig {
                particles: 0,
                ..InfoGainConfig::default()
            },
            InfoGainConfig {
                mass_tolerance: 1.0,
                ..InfoGainConfig::default()
            },
            InfoGainConfig {
                move_cost_nats_per_class: -1.0,
                ..InfoGainConfig::default()
            },
        ] {
            assert!(InfoGain::new(&m, config).is_err());
        }
    }

    proptest! {
        #[test]
        fn gains_are_bounded_by_the_current_entropy_and_choices_are_candidates(
            w in proptest::collection::vec(0.0f64..1.0, 20),
            particles in 1usize..30,
            target in 0usize..3,
        ) {
            prop_assume!(w.iter().sum::<f64>() > 1e-3);
            let m = model();
            let config = InfoGainConfig {
                particles,
                target: [InfoTarget::Angle, InfoTarget::Position, InfoTarget::Both][target],
                ..InfoGainConfig::default()
            };
            let ig = InfoGain::new(&m, config).unwrap();
            let scores = ig.scores(&w).unwrap();
            prop_assert!(!scores.is_empty());
            for s in &scores {
                prop_assert!(s.expected_entropy >= -1e-12);
                prop_assert!(s.expected_gain.is_finite());
                // An entropy over at most 20 labels.
                prop_assert!(s.expected_entropy <= 20f64.ln() + 1e-9);
                prop_assert!(s.expected_gain <= 20f64.ln() + 1e-9);
            }
            let chosen = ig.choose(&w).unwrap();
            prop_assert!(scores.iter().any(|s| s.delta == chosen));
            // Deterministic.
            prop_assert_eq!(ig.choose(&w).unwrap(), chosen);
        }
    }
}
