//! What the perceive–act loop needs from perception: a belief over the class grid that taps
//! update and moves shift.
//!
//! The loop is written against the [`Perceiver`] trait so that it runs with the histogram model
//! and belief of `activetouch-perception` , with a replayed log of
//! likelihoods, or with a tiny fake in tests. Class order is the perception crate's:
//! `class = location * n_identities + identity`.

use crate::ControlError;
use activetouch_perception::Tap;
use serde::{Deserialize, Serialize};

/// How beliefs shifted in from outside the location range are filled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fill {
    /// Uniform mass (exploration paper eq. 6).
    Uniform,
    /// Replicate the probability at the range's extremity (manipulation paper eq. 10).
    Replicate,
}

/// A Bayesian belief over `n_locations × n_identities` classes together with the likelihood model
/// that turns a tap into evidence.
pub trait Perceiver {
    /// Location axis values (mm), ascending and evenly spaced.
    fn locations_mm(&self) -> &[f64];
    /// Identity axis values (degrees, circular); a single value for location-only grids.
    fn identities_deg(&self) -> &[f64];
    /// Resets the belief to `prior` (class order, any non-negative weights; normalised by the
    /// implementation) or to the uniform prior when `None`.
    fn reset(&mut self, prior: Option<&[f64]>) -> Result<(), ControlError>;
    /// Bayesian update with one tap (angle/position paper eqs. 3–4).
    fn observe(&mut self, tap: &Tap) -> Result<(), ControlError>;
    /// Posterior probabilities in class order; sums to 1.
    fn probabilities(&self) -> &[f64];
    /// Moves the belief with the sensor by `delta` location classes (positive = towards larger
    /// location values): `P(l) ← P(l − delta)`.
    fn shift_locations(&mut self, delta: i64, fill: Fill);
    /// Power-law prior `P ← P^α / Σ P^α` (manipulation paper eq. 6).
    fn temper(&mut self, alpha: f64);

    fn n_locations(&self) -> usize {
        self.locations_mm().len()
    }
    fn n_identities(&self) -> usize {
        self.identities_deg().len()
    }
    /// Spacing of the location classes (mm); 1 when there is a single location class.
    fn location_step_mm(&self) -> f64 {
        let l = self.locations_mm();
        if l.len() < 2 {
            1.0
        } else {
            (l[l.len() - 1] - l[0]) / (l.len() - 1) as f64
        }
    }
}

/// Marginal over locations (angle/position paper eq. 6).
pub fn location_marginal(p: &(impl Perceiver + ?Sized)) -> Vec<f64> {
    let n_id = p.n_identities();
    p.probabilities()
        .chunks(n_id)
        .map(|row| row.iter().sum())
        .collect()
}

/// Marginal over identities (angle/position paper eq. 5).
pub fn identity_marginal(p: &(impl Perceiver + ?Sized)) -> Vec<f64> {
    let n_id = p.n_identities();
    let mut out = vec![0.0; n_id];
    for row in p.probabilities().chunks(n_id) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
    out
}

/// Index of the largest value; the first one on ties, 0 for an empty slice.
pub fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = i;
        }
    }
    best
}

/// A perceptual decision: the belief crossed the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub location: usize,
    pub identity: usize,
    /// The marginal probability that crossed the threshold.
    pub probability: f64,
}

/// Current estimate and, if the threshold is crossed, the decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// MAP location class of the location marginal (exploration paper eq. 4).
    pub location: usize,
    /// MAP identity class of the identity marginal.
    pub identity: usize,
    /// Largest identity-marginal probability (location marginal for location-only grids).
    pub confidence: f64,
}

/// MAP estimates from the marginals.
pub fn estimate(p: &(impl Perceiver + ?Sized)) -> Estimate {
    let loc = location_marginal(p);
    let id = identity_marginal(p);
    let location = argmax(&loc);
    let identity = argmax(&id);
    let confidence = if p.n_identities() > 1 {
        id[identity]
    } else {
        loc[location]
    };
    Estimate {
        location,
        identity,
        confidence,
    }
}

/// Threshold crossing rule (angle/position eq. 7, exploration eq. 3): a decision when the
/// identity marginal (the location marginal for location-only grids) exceeds `threshold`.
pub fn decide(p: &(impl Perceiver + ?Sized), threshold: f64) -> Option<Decision> {
    let e = estimate(p);
    (e.confidence > threshold).then_some(Decision {
        location: e.location,
        identity: e.identity,
        probability: e.confidence,
    })
}
