//! [`BayesPerceiver`]: the histogram likelihood model and belief of `activetouch-perception`
//! behind the [`Perceiver`] interface of the loops.

use crate::perceiver::{Fill, Perceiver};
use crate::ControlError;
use activetouch_perception::{Belief, HistogramModel, ShiftFill, Tap};

/// A trained [`HistogramModel`] plus the running [`Belief`] over its grid.
#[derive(Debug, Clone)]
pub struct BayesPerceiver {
    model: HistogramModel,
    belief: Belief,
    loglik: Vec<f64>,
}

impl BayesPerceiver {
    pub fn new(model: HistogramModel) -> Self {
        let belief = Belief::uniform(model.grid());
        let loglik = vec![0.0; model.grid().n_classes()];
        Self {
            model,
            belief,
            loglik,
        }
    }
    pub fn model(&self) -> &HistogramModel {
        &self.model
    }
    pub fn belief(&self) -> &Belief {
        &self.belief
    }
    /// The log likelihoods of the last observed tap (class order).
    pub fn last_log_likelihood(&self) -> &[f64] {
        &self.loglik
    }
}

impl Perceiver for BayesPerceiver {
    fn locations_mm(&self) -> &[f64] {
        self.model.grid().locations_mm()
    }
    fn identities_deg(&self) -> &[f64] {
        self.model.grid().identities_deg()
    }
    fn reset(&mut self, prior: Option<&[f64]>) -> Result<(), ControlError> {
        self.belief = match prior {
            None => Belief::uniform(self.model.grid()),
            Some(w) => Belief::from_weights(self.model.grid(), w.to_vec())?,
        };
        Ok(())
    }
    fn observe(&mut self, tap: &Tap) -> Result<(), ControlError> {
        self.model.log_likelihood_into(tap, &mut self.loglik)?;
        self.belief.update(&self.loglik)?;
        Ok(())
    }
    fn probabilities(&self) -> &[f64] {
        self.belief.probabilities()
    }
    fn shift_locations(&mut self, delta: i64, fill: Fill) {
        let fill = match fill {
            Fill::Uniform => ShiftFill::Uniform,
            Fill::Replicate => ShiftFill::Replicate,
        };
        self.belief.shift_locations(delta, fill);
    }
    fn temper(&mut self, alpha: f64) {
        // α is validated by the loop's configuration; an out-of-range value leaves the belief.
        let _ = self.belief.temper(alpha);
    }
    fn location_step_mm(&self) -> f64 {
        self.model.grid().location_step_mm()
    }
}
