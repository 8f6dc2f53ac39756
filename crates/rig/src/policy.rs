//! The edge-following policies by name. Adding one is a variant and one line in [`POLICIES`].

use crate::sensor::SensorKind;
use crate::RigError;
use activetouch_control::{EdgePolicy, EdgeServo, Fixation};

/// The exploratory step of the angle/position paper's contour following (mm), per unit gain.
pub const FIXATION_STEP_MM: f64 = activetouch_experiments::angle_position::FOLLOW_STEP_MM;

/// A policy of the follow loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyKind {
    /// Exploratory edge servoing (exploration eqs. 4–6): 3g mm along the edge, radial g(r_fix − r).
    EdgeServo,
    /// Active fixation (angle/position eqs. 8–9): Δ = target − x_MAP, 2g mm along the edge.
    Fixation,
}

/// Builds a policy from the gain g.
pub type Build = fn(f64) -> Box<dyn EdgePolicy>;

/// Name, kind and builder of every policy.
pub const POLICIES: &[(&str, PolicyKind, Build)] = &[
    ("edge-servo", PolicyKind::EdgeServo, |g| {
        Box::new(EdgeServo::paper(g))
    }),
    ("fixation", PolicyKind::Fixation, |g| {
        Box::new(Fixation {
            target_mm: 0.0,
            exploratory_step_mm: FIXATION_STEP_MM * g,
        })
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

    pub fn build(self, gain: f64) -> Box<dyn EdgePolicy> {
        (self.entry().2)(gain)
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
        for (name, kind, _) in POLICIES {
            assert_eq!(PolicyKind::parse(name).unwrap(), *kind);
            assert_eq!(kind.name(), *name);
            assert!(kind.build(1.0).exploratory_mm() > 0.0);
        }
        let e = PolicyKind::parse("wander").unwrap_err().to_string();
        assert!(e.contains("edge-servo, fixation"), "{e}");
    }
}
