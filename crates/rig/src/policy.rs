//! The edge-following policies by name. Adding one is a variant and one line in [`POLICIES`].

use crate::sensor::SensorKind;
use crate::RigError;
use activetouch_control::{EdgePolicy, EdgeServo, Fixation, InfoGain, InfoGainConfig};
use activetouch_perception::HistogramModel;

/// The exploratory step of the angle/position paper's contour following (mm), per unit gain.
pub const FIXATION_STEP_MM: f64 = crate::defaults::angle_position::FOLLOW_STEP_MM;

/// A policy of the follow loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyKind {
    /// Exploratory edge servoing (exploration eqs. 4–6): 3g mm along the edge, radial g(r_fix − r).
    EdgeServo,
    /// Active fixation (angle/position eqs. 8–9): Δ = target − x_MAP, 2g mm along the edge.
    Fixation,
    /// Information gain (docs/infogain.md): the radial move whose next tap is expected to
    /// reduce the angle entropy most, then 2g mm along the edge.
    InfoGain,
}

/// Builds a policy from the gain g and the model it perceives with.
pub type Build = fn(f64, &HistogramModel) -> Result<Box<dyn EdgePolicy>, RigError>;

/// Name, kind and builder of every policy.
pub const POLICIES: &[(&str, PolicyKind, Build)] = &[
    ("edge-servo", PolicyKind::EdgeServo, |g, _| {
        Ok(Box::new(EdgeServo::paper(g)))
    }),
    ("fixation", PolicyKind::Fixation, |g, _| {
        Ok(Box::new(Fixation {
            target_mm: 0.0,
            exploratory_step_mm: FIXATION_STEP_MM * g,
        }))
    }),
    ("infogain", PolicyKind::InfoGain, |g, model| {
        let config = InfoGainConfig {
            exploratory_step_mm: FIXATION_STEP_MM * g,
            ..Default::default()
        };
        Ok(Box::new(InfoGain::new(model, config)?))
    }),
];

impl PolicyKind {
    pub fn parse(name: &str) -> Result<Self, RigError> {
        POLICIES
            .iter()
            .find(|(n, _, _)| *n == name)
            .map(|(_, k, _)| *k)
            .ok_or_else(|| {
                let names: Vec<&str> = POLICIES.iter().map(|(n, _, _)| *n).collect();
                RigError::config(format!(
                    "policy `{name}`: expected one of {}",
                    names.join(", ")
                ))
            })
    }

    pub fn name(self) -> &'static str {
        self.entry().0
    }

    /// The paper's policy of a sensor: fixation for the iCub, edge servoing for the TacTip.
    pub fn default_for(sensor: SensorKind) -> Self {
        match sensor {
            SensorKind::IcubEdge | SensorKind::IcubCan => PolicyKind::Fixation,
            SensorKind::TactipEdge | SensorKind::TactipCamera | SensorKind::TactipRoller => {
                PolicyKind::EdgeServo
            }
        }
    }

    pub fn build(self, gain: f64, model: &HistogramModel) -> Result<Box<dyn EdgePolicy>, RigError> {
        (self.entry().2)(gain, model)
    }

    fn entry(self) -> &'static (&'static str, PolicyKind, Build) {
        POLICIES
            .iter()
            .find(|(_, k, _)| *k == self)
            .expect("every policy kind has an entry in POLICIES")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_policy_round_trips_by_name() {
        use activetouch_perception::synthetic::{synthetic_dataset, SyntheticSpec};
        let grid = activetouch_perception::ClassGrid::regular(0.0, 1.0, 6, 0.0, 30.0, 12).unwrap();
        let spec = SyntheticSpec {
            n_samples: 5,
            n_dims: 4,
            taps_per_class: 3,
            noise: 0.2,
            seed: 1,
        };
        let data = synthetic_dataset(&grid, &spec).unwrap();
        let model = HistogramModel::train(&data, &Default::default()).unwrap();
        for (name, kind, _) in POLICIES {
            assert_eq!(PolicyKind::parse(name).unwrap(), *kind);
            assert_eq!(kind.name(), *name);
            assert!(kind.build(1.0, &model).unwrap().exploratory_mm() > 0.0);
        }
        let e = PolicyKind::parse("wander").unwrap_err().to_string();
        assert!(e.contains("edge-servo, fixation, infogain"), "{e}");
    }
}
