//! Priors over the class grid: uniform, and the visual Gaussian of the exploration paper (eq. 9).
//! The power-law prior of the previous posterior (manipulation eq. 6) acts on a running belief:
//! see [`crate::Belief::temper`] and [`crate::EvidenceAccumulator::with_alpha`].

use serde::{Deserialize, Serialize};

use crate::{wrap_angle_deg, Belief, ClassGrid, PerceptionError};

/// A prior belief `P(r_l, θ_i | z_0)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Prior {
    /// `1 / N` for every class.
    Uniform,
    /// Exploration paper eq. 9: `∝ exp[−(r_l − r)² / (2σ²κ_r²) − (θ_i − θ)² / (2σ²κ_θ²)]`, with
    /// `κ_r` the location range ([`ClassGrid::location_range_mm`]), `κ_θ = 360°`, and the angle
    /// difference wrapped to ±180°. Normalised over the grid (which replaces the `1/(2πσ²)`
    /// factor). `sigma` > 0; `sigma = ∞` gives the uniform prior.
    VisualGaussian {
        location_mm: f64,
        angle_deg: f64,
        sigma: f64,
    },
}

impl Prior {
    /// The normalised prior belief on `grid`.
    pub fn belief(&self, grid: &ClassGrid) -> Result<Belief, PerceptionError> {
        match *self {
            Prior::Uniform => Ok(Belief::uniform(grid)),
            Prior::VisualGaussian {
                location_mm,
                angle_deg,
                sigma,
            } => {
                if !(location_mm.is_finite() && angle_deg.is_finite()) {
                    return Err(PerceptionError::InvalidArgument(format!(
                        "visual prior centre ({location_mm} mm, {angle_deg} deg) is not finite"
                    )));
                }
                if sigma.is_nan() || sigma <= 0.0 {
                    return Err(PerceptionError::InvalidArgument(format!(
                        "visual prior sigma must be > 0, got {sigma}"
                    )));
                }
                let kappa_r = grid.location_range_mm();
                let kappa_theta = 360.0;
                let mut log_w = Vec::with_capacity(grid.n_classes());
                for &r in grid.locations_mm() {
                    for &theta in grid.identities_deg() {
                        let dr = (r - location_mm) / (sigma * kappa_r);
                        let dt = wrap_angle_deg(theta - angle_deg) / (sigma * kappa_theta);
                        log_w.push(-0.5 * (dr * dr + dt * dt));
                    }
                }
                Belief::from_log_weights(grid, &log_w)
            }
        }
    }
}
