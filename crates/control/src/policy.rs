//! Control policies: from the current perceptual estimate to the next move.
//!
//! - [`Fixation`] — active perception of the angle/position paper (eqs. 8–9): move by
//!   `x_target − x_MAP` so that the sensor sits on its best class; after a decision, an
//!   exploratory step along the decided edge (2 mm in that paper's contour following).
//! - [`EdgeServo`] — exploratory edge servoing of the exploration paper (§III-B.2, eqs. 4–6):
//!   after every tap a radial corrective move `[g (r_fix − r_est)]_l` floored to a class; after
//!   every decision a tangential exploratory move of `3 g` mm along θ_dec.
//! - [`Trajectory`] — trajectory following of the manipulation paper (eq. 9):
//!   `π(t) = x_traj(t) − x_est(t)`, clamped to ±`max_move_mm` (10 mm), applied as a whole number
//!   of location classes.

use serde::{Deserialize, Serialize};

/// An edge-following policy: radial correction after every tap, tangential step after a decision.
pub trait EdgePolicy {
    /// Radial move (mm, along the outward normal) given the current radial estimate `r_est_mm`.
    fn corrective_mm(&self, r_est_mm: f64, location_step_mm: f64) -> f64;
    /// Radial move (mm) given the whole belief (class order) as well; the follower calls this.
    /// By default [`EdgePolicy::corrective_mm`] of the estimate; [`crate::InfoGain`] scores
    /// the belief.
    fn corrective_from_belief(
        &self,
        _belief: &[f64],
        r_est_mm: f64,
        location_step_mm: f64,
        _radial: &crate::RadialAxis,
    ) -> f64 {
        self.corrective_mm(r_est_mm, location_step_mm)
    }
    /// Tangential move (mm) along the decided edge angle after a decision.
    fn exploratory_mm(&self) -> f64;
}

/// Active fixation (angle/position paper eqs. 8–9): `Δ = x_target − x_MAP`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fixation {
    /// Radial displacement (mm, edge frame) of the sensor's best class.
    pub target_mm: f64,
    /// Exploratory step after each decision (mm); 2 mm in the paper's contour following.
    pub exploratory_step_mm: f64,
}

impl EdgePolicy for Fixation {
    fn corrective_mm(&self, r_est_mm: f64, _location_step_mm: f64) -> f64 {
        self.target_mm - r_est_mm
    }
    fn exploratory_mm(&self) -> f64 {
        self.exploratory_step_mm
    }
}

/// Exploratory edge servoing with gain `g` (exploration paper eqs. 4–6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeServo {
    /// Gain g scaling both the radial correction and the exploratory step.
    pub gain: f64,
    /// Fixation displacement r_fix (mm); 0 centres the sensor on the edge.
    pub r_fix_mm: f64,
    /// Exploratory step at unit gain (3 mm in the paper).
    pub base_step_mm: f64,
}

impl EdgeServo {
    /// The paper's settings: r_fix = 0 and an exploratory step of 3g mm.
    pub fn paper(gain: f64) -> Self {
        Self {
            gain,
            r_fix_mm: 0.0,
            base_step_mm: 3.0,
        }
    }
}

impl EdgePolicy for EdgeServo {
    /// Eq. 5, `[g (r_fix − r_est)]_l`: the move is rounded *down in magnitude* to a whole number
    /// of location classes, so a correction never overshoots the class it aims at.
    fn corrective_mm(&self, r_est_mm: f64, location_step_mm: f64) -> f64 {
        floor_to_class(self.gain * (self.r_fix_mm - r_est_mm), location_step_mm)
    }
    fn exploratory_mm(&self) -> f64 {
        self.gain * self.base_step_mm
    }
}

/// Rounds `move_mm` towards zero to a multiple of `step_mm` (the `[·]_l` of exploration eq. 5).
pub fn floor_to_class(move_mm: f64, step_mm: f64) -> f64 {
    if step_mm.is_nan() || step_mm <= 0.0 || !move_mm.is_finite() {
        return 0.0;
    }
    // A hair of tolerance so that 2.9999999 classes (floating noise) counts as 3.
    (move_mm / step_mm + 1e-9 * move_mm.signum()).trunc() * step_mm
}

/// The manipulation paper's target trajectory `x_traj(t) = a · t · sin(2πt / T)` around a centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SineRamp {
    /// Growth of the amplitude (mm per second); 0.4 in the paper.
    pub amplitude_rate_mm_s: f64,
    /// Period T (s); 20 in the paper.
    pub period_s: f64,
    /// Location (mm) the oscillation is centred on (the middle of the location range).
    pub centre_mm: f64,
}

impl SineRamp {
    pub fn paper(centre_mm: f64) -> Self {
        Self {
            amplitude_rate_mm_s: 0.4,
            period_s: 20.0,
            centre_mm,
        }
    }
    pub fn at(&self, t_s: f64) -> f64 {
        self.centre_mm
            + self.amplitude_rate_mm_s * t_s * (std::f64::consts::TAU * t_s / self.period_s).sin()
    }
}

/// Trajectory following (manipulation paper eq. 9) with a move clamp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub target: SineRamp,
    /// Largest move per step (mm); 10 in the paper.
    pub max_move_mm: f64,
}

impl Trajectory {
    /// `π = clamp(x_traj(t) − x_est, ±max_move_mm)` as a whole number of location classes
    /// (Δl = π/Δx, rounded to the nearest class).
    pub fn move_classes(&self, t_s: f64, x_est_mm: f64, location_step_mm: f64) -> i64 {
        let pi = (self.target.at(t_s) - x_est_mm).clamp(-self.max_move_mm, self.max_move_mm);
        let classes = (pi / location_step_mm).round();
        let limit = (self.max_move_mm / location_step_mm + 1e-9).floor();
        classes.clamp(-limit, limit) as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fixation_moves_to_target() {
        let f = Fixation {
            target_mm: 0.0,
            exploratory_step_mm: 2.0,
        };
        assert_eq!(f.corrective_mm(3.0, 1.0), -3.0);
    }

    #[test]
    fn edge_servo_floors_towards_zero() {
        let s = EdgeServo::paper(1.5);
        // 1.5 · (0 − 3) = −4.5 → −4 classes of 1 mm.
        assert_eq!(s.corrective_mm(3.0, 1.0), -4.0);
        assert_eq!(s.corrective_mm(-0.5, 1.0), 0.0);
        assert_eq!(s.exploratory_mm(), 4.5);
    }

    #[test]
    fn trajectory_matches_the_paper_formula() {
        let r = SineRamp::paper(40.0);
        assert!((r.at(5.0) - (40.0 + 2.0)).abs() < 1e-12);
        assert!((r.at(0.0) - 40.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn corrective_move_never_overshoots(g in 0.1f64..3.0, r in -10.0f64..10.0, step in 0.1f64..2.0) {
            let s = EdgeServo { gain: g, r_fix_mm: 0.0, base_step_mm: 3.0 };
            let m = s.corrective_mm(r, step);
            prop_assert!(m.abs() <= (g * r).abs() + 1e-9);
            prop_assert!(m * r <= 0.0);
            let k = m / step;
            prop_assert!((k - k.round()).abs() < 1e-6);
        }

        #[test]
        fn trajectory_moves_are_clamped(t in 0.0f64..100.0, x in -50.0f64..150.0, step in 0.05f64..1.0) {
            let p = Trajectory { target: SineRamp::paper(40.0), max_move_mm: 10.0 };
            let k = p.move_classes(t, x, step);
            prop_assert!((k as f64 * step).abs() <= 10.0 + 1e-9);
        }
    }
}
