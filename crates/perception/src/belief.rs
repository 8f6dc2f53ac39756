//! The joint posterior over a [`ClassGrid`] and the operations of biomimetic active touch on it:
//! recursive Bayes (exploration eqs. 1–2), marginals (angle/position eqs. 5–6), MAP and the
//! intermediate location estimate (exploration eq. 4), the threshold decision (exploration eq. 3,
//! angle/position eq. 7), shifting with the sensor (exploration eq. 6, manipulation eq. 10) and
//! the power-law prior (manipulation eq. 6).
//!
//! Invariant: the probabilities are finite, non-negative and sum to 1 (to rounding) after every
//! operation; no input makes a belief NaN or all-zero (updates combine in the log domain when
//! the direct product would underflow, and an update that every class with mass finds impossible
//! leaves the belief unchanged).

use crate::{ClassGrid, PerceptionError};

/// How the location classes that shift in from outside the range are filled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ShiftFill {
    /// Exploration paper eq. 6: the undetermined beliefs are uniform — each entering class gets
    /// `1 / n_classes` (the value of the uniform belief), then the belief is renormalised.
    Uniform,
    /// Manipulation paper eq. 10: each entering class takes the (pre-shift) probability at that
    /// extremity of the range (same identity), then the belief is renormalised.
    Replicate,
    /// Exploration paper eq. 6 read as uniform over location only: entering class `(l, i)` gets
    /// `P(θ_i) / N_loc`, `P(θ_i)` the identity marginal before the shift, then the belief is
    /// renormalised. A move along the location axis says nothing about the identity, so the
    /// identity belief (and a prior's identity information) survives a large shift.
    UniformLocation,
}

/// A threshold decision (exploration eq. 3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Decision {
    /// The location estimate (eq. 4) at the decision.
    pub location: usize,
    /// The MAP identity of the marginal that crossed (0 on location-only grids).
    pub identity: usize,
    /// The marginal probability that crossed the threshold.
    pub probability: f64,
}

/// The joint posterior `P(r_l, θ_i | z_1:t)` in class order (`location * n_identities + identity`).
#[derive(Debug, Clone, PartialEq)]
pub struct Belief {
    n_locations: usize,
    n_identities: usize,
    p: Vec<f64>,
}

impl Belief {
    /// The uniform belief `1 / N`.
    pub fn uniform(grid: &ClassGrid) -> Self {
        let n = grid.n_classes();
        Self {
            n_locations: grid.n_locations(),
            n_identities: grid.n_identities(),
            p: vec![1.0 / n as f64; n],
        }
    }

    /// The belief of a prior (see [`crate::Prior::belief`]).
    pub fn from_prior(grid: &ClassGrid, prior: &crate::Prior) -> Result<Self, PerceptionError> {
        prior.belief(grid)
    }

    /// A belief from non-negative weights in class order (normalised here).
    pub fn from_weights(grid: &ClassGrid, weights: Vec<f64>) -> Result<Self, PerceptionError> {
        if weights.len() != grid.n_classes() {
            return Err(PerceptionError::InvalidArgument(format!(
                "{} weights for {} classes",
                weights.len(),
                grid.n_classes()
            )));
        }
        if let Some(i) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(PerceptionError::InvalidArgument(format!(
                "weight {i} = {} is not a finite non-negative number",
                weights[i]
            )));
        }
        let sum: f64 = weights.iter().sum();
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(PerceptionError::InvalidArgument(
                "weights must have a positive finite sum".into(),
            ));
        }
        Ok(Self {
            n_locations: grid.n_locations(),
            n_identities: grid.n_identities(),
            p: weights.into_iter().map(|w| w / sum).collect(),
        })
    }

    /// A belief from log-weights (−∞ allowed, not all), normalised with log-sum-exp.
    pub fn from_log_weights(grid: &ClassGrid, log_w: &[f64]) -> Result<Self, PerceptionError> {
        let mut b = Self::uniform(grid);
        if log_w.len() != b.p.len() {
            return Err(PerceptionError::InvalidArgument(format!(
                "{} log-weights for {} classes",
                log_w.len(),
                b.p.len()
            )));
        }
        check_log_values(log_w)?;
        if !b.set_from_log(log_w.iter().copied()) {
            return Err(PerceptionError::InvalidArgument(
                "every log-weight is −∞".into(),
            ));
        }
        Ok(b)
    }

    pub fn n_locations(&self) -> usize {
        self.n_locations
    }

    pub fn n_identities(&self) -> usize {
        self.n_identities
    }

    /// Probabilities in class order.
    pub fn probabilities(&self) -> &[f64] {
        &self.p
    }

    /// Sets `p ∝ exp(log_w)` if any entry is finite; returns false (and leaves `p`) otherwise.
    fn set_from_log(&mut self, log_w: impl Iterator<Item = f64> + Clone) -> bool {
        let max = log_w.clone().fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY {
            return false;
        }
        for (p, l) in self.p.iter_mut().zip(log_w) {
            *p = (l - max).exp();
        }
        let sum: f64 = self.p.iter().sum();
        self.p.iter_mut().for_each(|p| *p /= sum);
        true
    }

    /// Recursive Bayes with the tap's log-likelihoods `log P(z_t | r_l, θ_i)` (exploration eqs.
    /// 1–2), in the log domain. `−∞` entries (impossible classes) are allowed; NaN and `+∞` are
    /// errors. If every class with mass is impossible the belief is left unchanged.
    pub fn update(&mut self, log_likelihood: &[f64]) -> Result<(), PerceptionError> {
        self.check_len(log_likelihood.len())?;
        check_log_values(log_likelihood)?;
        let max = log_likelihood
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        if max == f64::NEG_INFINITY {
            return Ok(());
        }
        let mut sum = 0.0;
        let mut next = Vec::with_capacity(self.p.len());
        for (&p, &l) in self.p.iter().zip(log_likelihood) {
            let w = p * (l - max).exp();
            sum += w;
            next.push(w);
        }
        if sum >= f64::MIN_POSITIVE && sum.is_finite() {
            next.iter_mut().for_each(|w| *w /= sum);
            self.p = next;
        } else {
            let logs: Vec<f64> = self
                .p
                .iter()
                .zip(log_likelihood)
                .map(|(&p, &l)| p.ln() + l)
                .collect();
            self.set_from_log(logs.into_iter());
        }
        Ok(())
    }

    /// Bayes update with likelihoods on any common scale (non-negative, finite), e.g.
    /// `exp(loglik − max loglik)` precomputed once per test tap in Monte Carlo validation.
    /// Same semantics as [`Belief::update`].
    pub fn update_with_likelihood(&mut self, likelihood: &[f64]) -> Result<(), PerceptionError> {
        self.check_len(likelihood.len())?;
        if let Some(i) = likelihood
            .iter()
            .position(|l| !(l.is_finite() && *l >= 0.0))
        {
            return Err(PerceptionError::InvalidArgument(format!(
                "likelihood {i} = {} is not a finite non-negative number",
                likelihood[i]
            )));
        }
        self.update_with_likelihood_unchecked(likelihood);
        Ok(())
    }

    /// As [`Belief::update_with_likelihood`], with the checks left to the caller.
    pub(crate) fn update_with_likelihood_unchecked(&mut self, likelihood: &[f64]) {
        let sum: f64 = self.p.iter().zip(likelihood).map(|(p, l)| p * l).sum();
        if sum >= f64::MIN_POSITIVE && sum.is_finite() {
            let inv = 1.0 / sum;
            for (p, &l) in self.p.iter_mut().zip(likelihood) {
                *p = *p * l * inv;
            }
        } else {
            // The product underflowed: redo it in the log domain (unchanged if impossible).
            let logs: Vec<f64> = self
                .p
                .iter()
                .zip(likelihood)
                .map(|(&p, &l)| p.ln() + l.ln())
                .collect();
            self.set_from_log(logs.into_iter());
        }
    }

    fn check_len(&self, n: usize) -> Result<(), PerceptionError> {
        if n != self.p.len() {
            return Err(PerceptionError::InvalidArgument(format!(
                "{n} likelihood values for a belief over {} classes",
                self.p.len()
            )));
        }
        Ok(())
    }

    /// `P(r_l | z)`, summed over identities (angle/position eq. 6).
    pub fn location_marginal(&self) -> Vec<f64> {
        self.p
            .chunks_exact(self.n_identities)
            .map(|row| row.iter().sum())
            .collect()
    }

    /// `P(θ_i | z)`, summed over locations (angle/position eq. 5).
    pub fn identity_marginal(&self) -> Vec<f64> {
        let mut m = vec![0.0; self.n_identities];
        for row in self.p.chunks_exact(self.n_identities) {
            m.iter_mut().zip(row).for_each(|(a, b)| *a += b);
        }
        m
    }

    /// The joint MAP class `(location, identity)` (first on ties).
    pub fn map(&self) -> (usize, usize) {
        let c = argmax(&self.p);
        (c / self.n_identities, c % self.n_identities)
    }

    /// The intermediate location estimate `r_est = argmax_l Σ_i P(r_l, θ_i)` (exploration eq. 4).
    pub fn location_estimate(&self) -> usize {
        argmax(&self.location_marginal())
    }

    /// The MAP identity of the identity marginal.
    pub fn identity_estimate(&self) -> usize {
        argmax(&self.identity_marginal())
    }

    /// The threshold decision (exploration eq. 3): if the largest identity marginal exceeds
    /// `threshold` (strictly), decide that identity and the location estimate (eq. 4). On a
    /// location-only grid (one identity) the threshold is applied to the location marginal.
    pub fn decide(&self, threshold: f64) -> Option<Decision> {
        let loc = self.location_marginal();
        let location = argmax(&loc);
        if self.n_identities == 1 {
            let probability = loc[location];
            return (probability > threshold).then_some(Decision {
                location,
                identity: 0,
                probability,
            });
        }
        let id = self.identity_marginal();
        let identity = argmax(&id);
        (id[identity] > threshold).then_some(Decision {
            location,
            identity,
            probability: id[identity],
        })
    }

    /// The decision made regardless of any threshold (MAP identity and location estimate), e.g.
    /// when a trial runs out of taps.
    pub fn forced_decision(&self) -> Decision {
        let loc = self.location_marginal();
        let location = argmax(&loc);
        if self.n_identities == 1 {
            return Decision {
                location,
                identity: 0,
                probability: loc[location],
            };
        }
        let id = self.identity_marginal();
        let identity = argmax(&id);
        Decision {
            location,
            identity,
            probability: id[identity],
        }
    }

    /// Moves the belief with the sensor by `delta` location classes:
    /// `P(r_l, θ_i) ← P(r_{l−Δ}, θ_i)` (exploration eq. 6, manipulation eq. 10), filling the
    /// entering classes as `fill` says, then renormalising.
    ///
    /// Returns the probability mass that left the range (before renormalisation): the kept
    /// classes carry exactly `1 − returned` of the old mass, in the same proportions.
    pub fn shift_locations(&mut self, delta: i64, fill: ShiftFill) -> f64 {
        if delta == 0 {
            return 0.0;
        }
        let (n_loc, n_id) = (self.n_locations as i64, self.n_identities);
        let spread_identities: Vec<f64> = match fill {
            ShiftFill::UniformLocation => self
                .identity_marginal()
                .iter()
                .map(|m| m / n_loc as f64)
                .collect(),
            _ => Vec::new(),
        };
        let old = std::mem::take(&mut self.p);
        let mut new = vec![0.0; old.len()];
        let uniform = 1.0 / old.len() as f64;
        let mut kept = 0.0;
        for l in 0..n_loc {
            let src = l - delta;
            let dst = &mut new[l as usize * n_id..(l as usize + 1) * n_id];
            if (0..n_loc).contains(&src) {
                let s = &old[src as usize * n_id..(src as usize + 1) * n_id];
                dst.copy_from_slice(s);
                kept += s.iter().sum::<f64>();
            } else {
                match fill {
                    ShiftFill::Uniform => dst.fill(uniform),
                    ShiftFill::Replicate => {
                        let edge = src.clamp(0, n_loc - 1) as usize;
                        dst.copy_from_slice(&old[edge * n_id..(edge + 1) * n_id]);
                    }
                    ShiftFill::UniformLocation => dst.copy_from_slice(&spread_identities),
                }
            }
        }
        let sum: f64 = new.iter().sum();
        if sum >= f64::MIN_POSITIVE && sum.is_finite() {
            new.iter_mut().for_each(|p| *p /= sum);
            self.p = new;
        } else {
            // Only possible with Replicate when all mass left: nothing is known any more.
            // (UniformLocation always enters mass: the old belief sums to 1.)
            self.p = vec![uniform; old.len()];
        }
        (1.0 - kept).max(0.0)
    }

    /// The power-law prior of the previous posterior, `P ∝ P^α` (manipulation eq. 6): α = 1 keeps
    /// the belief (standard recursive Bayes), α = 0 makes it uniform (maximum likelihood).
    /// α must be finite and ≥ 0.
    pub fn temper(&mut self, alpha: f64) -> Result<(), PerceptionError> {
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(PerceptionError::InvalidArgument(format!(
                "the power-law exponent alpha must be finite and >= 0, got {alpha}"
            )));
        }
        if alpha == 1.0 {
            return Ok(());
        }
        if alpha == 0.0 {
            let n = self.p.len() as f64;
            self.p.iter_mut().for_each(|p| *p = 1.0 / n);
            return Ok(());
        }
        let logs: Vec<f64> = self.p.iter().map(|&p| alpha * p.ln()).collect();
        self.set_from_log(logs.into_iter());
        Ok(())
    }

    /// Multiplies by another belief over the same grid (e.g. fusing a prior) and renormalises;
    /// if the two have disjoint support the belief is left unchanged.
    pub fn fuse(&mut self, other: &Belief) -> Result<(), PerceptionError> {
        self.check_len(other.p.len())?;
        let logs: Vec<f64> = self
            .p
            .iter()
            .zip(&other.p)
            .map(|(a, b)| a.ln() + b.ln())
            .collect();
        self.set_from_log(logs.into_iter());
        Ok(())
    }
}

fn check_log_values(v: &[f64]) -> Result<(), PerceptionError> {
    if let Some(i) = v.iter().position(|l| l.is_nan() || *l == f64::INFINITY) {
        return Err(PerceptionError::InvalidArgument(format!(
            "log-likelihood {i} is {} (must be finite or −∞)",
            v[i]
        )));
    }
    Ok(())
}

/// Index of the first maximum.
pub(crate) fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}
