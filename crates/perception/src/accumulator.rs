//! The evidence accumulator: tap → Bayes update → threshold decision, from a pluggable prior,
//! optionally with the power-law prior α between taps (manipulation eq. 6).

use crate::{Belief, ClassGrid, Decision, HistogramModel, PerceptionError, Prior, Tap};

/// What one observed tap produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Taps accumulated so far (the reaction time when `decision` is `Some`).
    pub taps: usize,
    /// The threshold decision, if the belief crossed it on this tap.
    pub decision: Option<Decision>,
    /// The intermediate location estimate (exploration eq. 4) after this tap.
    pub location_estimate: usize,
    /// The joint MAP class after this tap.
    pub map: (usize, usize),
}

/// Accumulates taps until a threshold decision (exploration eqs. 1–4).
#[derive(Debug, Clone)]
pub struct EvidenceAccumulator {
    grid: ClassGrid,
    prior: Prior,
    threshold: f64,
    alpha: f64,
    belief: Belief,
    taps: usize,
    decision: Option<Decision>,
}

impl EvidenceAccumulator {
    /// `threshold` must be in (0, 1].
    pub fn new(grid: ClassGrid, prior: Prior, threshold: f64) -> Result<Self, PerceptionError> {
        check_threshold(threshold)?;
        let belief = prior.belief(&grid)?;
        Ok(Self {
            grid,
            prior,
            threshold,
            alpha: 1.0,
            belief,
            taps: 0,
            decision: None,
        })
    }

    /// Before every tap after the first, replace the belief by the power-law prior `P^α`
    /// (manipulation eq. 6). α = 1 (the default) is standard recursive Bayes.
    pub fn with_alpha(mut self, alpha: f64) -> Result<Self, PerceptionError> {
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(PerceptionError::InvalidArgument(format!(
                "alpha must be finite and >= 0, got {alpha}"
            )));
        }
        self.alpha = alpha;
        Ok(self)
    }

    pub fn grid(&self) -> &ClassGrid {
        &self.grid
    }

    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// For moves: e.g. `belief_mut().shift_locations(..)` after the sensor moved.
    pub fn belief_mut(&mut self) -> &mut Belief {
        &mut self.belief
    }

    pub fn taps(&self) -> usize {
        self.taps
    }

    /// The first decision made since the last reset.
    pub fn decision(&self) -> Option<Decision> {
        self.decision
    }

    /// Back to the prior, zero taps, no decision.
    pub fn reset(&mut self) -> Result<(), PerceptionError> {
        self.belief = self.prior.belief(&self.grid)?;
        self.taps = 0;
        self.decision = None;
        Ok(())
    }

    /// Starts a new perception from a given belief (e.g. a visual prior computed elsewhere).
    pub fn reset_to(&mut self, belief: Belief) -> Result<(), PerceptionError> {
        if belief.probabilities().len() != self.grid.n_classes() {
            return Err(PerceptionError::InvalidArgument(
                "belief is over a different grid".into(),
            ));
        }
        self.belief = belief;
        self.taps = 0;
        self.decision = None;
        Ok(())
    }

    /// One tap's log-likelihoods (class order) → update → decide.
    pub fn observe(&mut self, log_likelihood: &[f64]) -> Result<Step, PerceptionError> {
        if self.taps > 0 && self.alpha != 1.0 {
            self.belief.temper(self.alpha)?;
        }
        self.belief.update(log_likelihood)?;
        self.taps += 1;
        let decision = self.belief.decide(self.threshold);
        if self.decision.is_none() {
            self.decision = decision;
        }
        Ok(Step {
            taps: self.taps,
            decision,
            location_estimate: self.belief.location_estimate(),
            map: self.belief.map(),
        })
    }

    /// Evaluates `tap` with `model` and observes it.
    pub fn observe_tap(
        &mut self,
        model: &HistogramModel,
        tap: &Tap,
    ) -> Result<Step, PerceptionError> {
        if model.grid() != &self.grid {
            return Err(PerceptionError::InvalidArgument(
                "the model's class grid differs from the accumulator's".into(),
            ));
        }
        let ll = model.log_likelihood(tap)?;
        self.observe(&ll)
    }
}

/// Thresholds are probabilities in (0, 1].
pub fn check_threshold(threshold: f64) -> Result<(), PerceptionError> {
    if threshold > 0.0 && threshold <= 1.0 {
        Ok(())
    } else {
        Err(PerceptionError::InvalidArgument(format!(
            "decision threshold {threshold} is outside (0, 1]"
        )))
    }
}
