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
            Fill::UniformLocation => ShiftFill::UniformLocation,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perceiver::shifted;
    use activetouch_perception::{ClassGrid, Dataset, DatasetMetadata, HistogramConfig};

    fn perceiver() -> BayesPerceiver {
        let grid = ClassGrid::regular(0.0, 1.0, 5, 0.0, 90.0, 4).unwrap();
        let mut taps = Vec::new();
        let (mut li, mut ii) = (Vec::new(), Vec::new());
        for c in 0..grid.n_classes() {
            let (l, i) = grid.class_labels(c);
            for k in 0..3 {
                let v = [l as f32 + 0.1 * k as f32, i as f32 - 0.1 * k as f32];
                taps.push(Tap::new(1, 2, v.to_vec()).unwrap());
                li.push(l);
                ii.push(i);
            }
        }
        let meta = DatasetMetadata {
            sensor: "test".into(),
            seed: None,
            units: "au".into(),
            generator: "bayes tests".into(),
            extra: serde_json::Value::Null,
        };
        let data = Dataset::new(grid, taps, li, ii, meta).unwrap();
        BayesPerceiver::new(HistogramModel::train(&data, &HistogramConfig::default()).unwrap())
    }

    #[test]
    fn every_fill_matches_the_reference_shift() {
        for fill in [Fill::Uniform, Fill::Replicate, Fill::UniformLocation] {
            for delta in [-7, -2, 0, 1, 3, 6] {
                let mut p = perceiver();
                p.observe(&Tap::new(1, 2, vec![1.0, 2.0]).unwrap()).unwrap();
                let expected = if delta == 0 {
                    p.probabilities().to_vec()
                } else {
                    shifted(p.probabilities(), 4, delta, fill)
                };
                p.shift_locations(delta, fill);
                for (a, b) in p.probabilities().iter().zip(&expected) {
                    assert!((a - b).abs() < 1e-12, "{fill:?} by {delta}");
                }
            }
        }
    }
}
