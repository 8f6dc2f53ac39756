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
    /// Uniform mass: every class shifted in gets `1 / (N_loc · N_id)`, so the angle evidence of
    /// the belief is diluted by the shift.
    Uniform,
    /// Replicate the probability at the range's extremity (manipulation paper eq. 10).
    Replicate,
    /// Uniform over the location axis only (the exploration runners' reading of eq. 6: "the
    /// undetermined beliefs shifted from outside the location range are assumed uniformly
    /// distributed"): class `(l, i)` shifted in gets `P(θ_i) / N_loc` with `P(θ_i)` the identity
    /// marginal before the shift. A radial move says nothing about the edge angle, so the angle
    /// belief accumulated so far (and a prior's angle information) survives a large shift.
    UniformLocation,
}

/// `probabilities` (class order, `n_identities` per location row) shifted by `delta` location
/// classes, `P(l) ← P(l − delta)`, with the rows shifted in from outside the range filled as
/// `fill` says, normalised. Reference implementation of [`Perceiver::shift_locations`] that the
/// tests check `BayesPerceiver` (and so `Belief::shift_locations`) against.
#[cfg(test)]
pub(crate) fn shifted(
    probabilities: &[f64],
    n_identities: usize,
    delta: i64,
    fill: Fill,
) -> Vec<f64> {
    let n_id = n_identities.max(1);
    let n_loc = (probabilities.len() / n_id) as i64;
    let mut marginal = vec![0.0; n_id];
    for row in probabilities.chunks(n_id) {
        marginal.iter_mut().zip(row).for_each(|(m, v)| *m += v);
    }
    let mut out = vec![0.0; probabilities.len()];
    for l in 0..n_loc {
        let src = l - delta;
        for i in 0..n_id {
            out[l as usize * n_id + i] = if (0..n_loc).contains(&src) {
                probabilities[src as usize * n_id + i]
            } else {
                match fill {
                    Fill::Uniform => 1.0 / probabilities.len() as f64,
                    Fill::Replicate => probabilities[src.clamp(0, n_loc - 1) as usize * n_id + i],
                    Fill::UniformLocation => marginal[i] / n_loc as f64,
                }
            };
        }
    }
    let sum: f64 = out.iter().sum();
    if sum > 0.0 && sum.is_finite() {
        out.iter_mut().for_each(|v| *v /= sum);
    } else {
        out.fill(1.0 / probabilities.len().max(1) as f64);
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn identity_marginal_of(p: &[f64], n_id: usize) -> Vec<f64> {
        let mut m = vec![0.0; n_id];
        for row in p.chunks(n_id) {
            m.iter_mut().zip(row).for_each(|(m, v)| *m += v);
        }
        m
    }

    #[test]
    fn uniform_location_fill_keeps_the_angle_belief_through_a_full_shift() {
        // 4 locations × 3 angles, all evidence on angle 1.
        let mut p = vec![0.01; 12];
        for l in 0..4 {
            p[l * 3 + 1] = 0.2;
        }
        let s: f64 = p.iter().sum();
        p.iter_mut().for_each(|v| *v /= s);
        let before = identity_marginal_of(&p, 3);
        let kept = shifted(&p, 3, 5, Fill::UniformLocation);
        let after = identity_marginal_of(&kept, 3);
        for (a, b) in before.iter().zip(&after) {
            assert!((a - b).abs() < 1e-12, "{before:?} vs {after:?}");
        }
        // Every row is the same: nothing is known about the location any more.
        for row in kept.chunks(3) {
            assert!((row[1] - kept[1]).abs() < 1e-12);
        }
        // The uniform fill forgets the angle as well.
        let flat = shifted(&p, 3, 5, Fill::Uniform);
        assert!(flat.iter().all(|v| (v - 1.0 / 12.0).abs() < 1e-12));
    }

    #[test]
    fn uniform_location_fill_shifts_the_kept_rows() {
        let p: Vec<f64> = (1..=6).map(|v| v as f64 / 21.0).collect(); // 3 locations × 2 angles
        let out = shifted(&p, 2, 1, Fill::UniformLocation);
        // Row 0 is new: marginal / 3 = ((1+3+5)/21/3, (2+4+6)/21/3); rows 1, 2 are old rows 0, 1.
        let raw = [
            9.0 / 63.0,
            12.0 / 63.0,
            1.0 / 21.0,
            2.0 / 21.0,
            3.0 / 21.0,
            4.0 / 21.0,
        ];
        let sum: f64 = raw.iter().sum();
        for (o, r) in out.iter().zip(raw) {
            assert!((o - r / sum).abs() < 1e-12, "{out:?}");
        }
    }

    proptest! {
        #[test]
        fn shifted_beliefs_are_normalised_and_keep_ratios_of_kept_rows(
            w in proptest::collection::vec(0.001f64..1.0, 20),
            delta in -6i64..6,
            fill in 0usize..3,
        ) {
            let fill = [Fill::Uniform, Fill::Replicate, Fill::UniformLocation][fill];
            let s: f64 = w.iter().sum();
            let p: Vec<f64> = w.iter().map(|v| v / s).collect();
            let out = shifted(&p, 4, delta, fill); // 5 locations × 4 angles
            prop_assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            prop_assert!(out.iter().all(|v| *v >= 0.0));
            for l in 0..5i64 {
                let src = l - delta;
                if (0..5).contains(&src) && (0..5).contains(&(src + 1)) && (0..5).contains(&(l + 1)) {
                    let r_new = out[l as usize * 4] / out[(l as usize + 1) * 4];
                    let r_old = p[src as usize * 4] / p[(src as usize + 1) * 4];
                    prop_assert!((r_new - r_old).abs() < 1e-9 * r_old.max(1.0));
                }
            }
        }
    }
}
