//! The rolling cylinder of the manipulation paper: an 18-pin TacTip (pins ~8 mm apart on the
//! 40 mm hemispherical pad) pressed on a 40 mm diameter cylinder that rolls on a rubber-covered
//! plate as the sensor moves laterally (along x). Rolling without slip at both contacts moves
//! the cylinder centre half as far as the sensor.
//!
//! Frames: the cylinder axis is along y; its top touches the plane z = 0 directly above the
//! axis. `offset_mm = u` is the cylinder axis minus the sensor axis (world x). The pad (radius
//! R = 20 mm), pressed to depth δ at u = 0, overlaps the cylinder (radius r = 20 mm) along their
//! line of centres by `d(u) = R + r − √(u² + (R + r − δ)²)` ([`indentation_mm`]); they touch
//! while `d > 0`, i.e. `|u| < u_c(δ)`.
//!
//! **Stick or roll.** The pad drives the cylinder through friction at the contact, and the
//! friction available grows with the normal force, i.e. with the indentation; the cylinder
//! resists through the rolling resistance of the rubber plate and the home magnets of its ends.
//! It therefore rolls only while `d ≥` [`ROLL_DEPTH_MM`] (1 mm); at shallower, glancing contact
//! the pad slides over the stationary cylinder ([`rolls`]). The nominal press δ = 4 mm makes
//! rolling span `|u| ≤ 15 mm` exactly (`√((40 − 1)² − 36²) = 15`), so the cylinder is rolled,
//! with at least 1 mm of indentation, over the paper's contact range 5–65 mm of the sweep, and
//! the glancing contacts (`15 < |u| < u_c = 17.4 mm`) fall just outside it, at 2.6–5 mm and
//! 65–67.4 mm, where the paper reports "glancing or no contacts" (Sec. IV-B).
//!
//! Location classes (the paper's sensor position along its 80 mm sweep, 0.1 mm steps) map to
//! `u` as the data collection produced them: rolling starts at 5 mm with `u = +15`, the cylinder
//! rolls (u changes at half the sensor's rate) until `u = −15` at 65 mm, and outside the
//! rolling range the cylinder stays put (u changes at the full rate): see
//! [`offset_of_location_mm`].

use crate::membrane::{hex_pins_on_dome, Membrane, MembraneParams};
use crate::rng::normal;
use crate::SimError;
use activetouch_perception::Tap;

pub const CYLINDER_RADIUS_MM: f64 = 20.0;
pub const PAD_RADIUS_MM: f64 = 20.0;
/// Nominal press depth of the sweep (mm): the pad apex this far below the cylinder's top at zero
/// offset, so that the cylinder rolls over u ∈ [−15, 15] mm (see module docs).
pub const NOMINAL_DEPTH_MM: f64 = 4.0;
/// Smallest indentation (mm) at which the pad's friction rolls the cylinder; shallower
/// (glancing) contact slides over it.
pub const ROLL_DEPTH_MM: f64 = 1.0;
/// Half-width of the rolling range in cylinder offset (mm) at the nominal depth.
pub const CONTACT_HALF_RANGE_MM: f64 = 15.0;
/// Location (mm along the sweep) where the cylinder offset is zero.
pub const CENTRE_LOCATION_MM: f64 = 35.0;
/// Sweep length (mm) and number of location classes.
pub const SWEEP_MM: f64 = 80.0;
pub const N_LOCATIONS: usize = 800;
pub const N_SAMPLES: usize = 15;

/// Cylinder offset `u` (mm) at sweep location `x` (mm); see module docs.
pub fn offset_of_location_mm(location_mm: f64) -> f64 {
    let lo = CENTRE_LOCATION_MM - 2.0 * CONTACT_HALF_RANGE_MM;
    let hi = CENTRE_LOCATION_MM + 2.0 * CONTACT_HALF_RANGE_MM;
    if location_mm < lo {
        CONTACT_HALF_RANGE_MM + (lo - location_mm)
    } else if location_mm > hi {
        -CONTACT_HALF_RANGE_MM - (location_mm - hi)
    } else {
        (CENTRE_LOCATION_MM - location_mm) / 2.0
    }
}

/// Inverse of [`offset_of_location_mm`].
pub fn location_of_offset_mm(offset_mm: f64) -> f64 {
    let lo = CENTRE_LOCATION_MM - 2.0 * CONTACT_HALF_RANGE_MM;
    let hi = CENTRE_LOCATION_MM + 2.0 * CONTACT_HALF_RANGE_MM;
    if offset_mm > CONTACT_HALF_RANGE_MM {
        lo - (offset_mm - CONTACT_HALF_RANGE_MM)
    } else if offset_mm < -CONTACT_HALF_RANGE_MM {
        hi + (-CONTACT_HALF_RANGE_MM - offset_mm)
    } else {
        CENTRE_LOCATION_MM - 2.0 * offset_mm
    }
}

/// Overlap (mm) of the pad pressed by `depth_mm` and a cylinder at offset `offset_mm`, along
/// their line of centres; negative when they do not touch.
pub fn indentation_mm(offset_mm: f64, depth_mm: f64) -> f64 {
    let sum = PAD_RADIUS_MM + CYLINDER_RADIUS_MM;
    sum - (offset_mm * offset_mm + (sum - depth_mm).powi(2)).sqrt()
}

/// True when the pad pressed by `depth_mm` touches a cylinder at offset `offset_mm`.
pub fn in_contact(offset_mm: f64, depth_mm: f64) -> bool {
    indentation_mm(offset_mm, depth_mm) > 0.0
}

/// True when a lateral move of the pad pressed by `depth_mm` rolls a cylinder at offset
/// `offset_mm` (indentation at least [`ROLL_DEPTH_MM`]); otherwise it slides over it or misses.
pub fn rolls(offset_mm: f64, depth_mm: f64) -> bool {
    indentation_mm(offset_mm, depth_mm) >= ROLL_DEPTH_MM - 1e-9
}

/// Noise of the roller data. See `docs/simulation.md`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RollerNoise {
    /// Pin tracking noise per pin, axis and frame (mm).
    pub tracking_sd_mm: f64,
    /// Per-increment variation of the pressing depth (plate flatness, cylinder runout), mm.
    pub depth_sd_mm: f64,
    /// Per-increment error of the cylinder offset (micro-slip, backlash), mm.
    pub offset_sd_mm: f64,
    /// Per-increment membrane drift per pin (mm).
    pub drift_sd_mm: f64,
}

impl RollerNoise {
    pub fn calibrated() -> Self {
        Self {
            tracking_sd_mm: 0.03,
            depth_sd_mm: 0.02,
            offset_sd_mm: 0.03,
            drift_sd_mm: 0.01,
        }
    }

    pub fn none() -> Self {
        Self {
            tracking_sd_mm: 0.0,
            depth_sd_mm: 0.0,
            offset_sd_mm: 0.0,
            drift_sd_mm: 0.0,
        }
    }
}

/// The 18-pin TacTip on the rolling cylinder.
#[derive(Debug, Clone)]
pub struct RollerSensor {
    membrane: Membrane,
    noise: RollerNoise,
}

impl RollerSensor {
    pub const N_PINS: usize = 18;

    pub fn paper() -> Self {
        Self::with_noise(RollerNoise::calibrated())
    }

    pub fn with_noise(noise: RollerNoise) -> Self {
        let params = MembraneParams {
            pad_radius_mm: PAD_RADIUS_MM,
            cell_mm: 1.0,
            shear_sigma_mm: 3.0,
            shear_gain: 1.2,
            bulge_gain_mm: 0.3,
            bulge_length_mm: 10.0,
            reference_volume_mm3: 300.0,
        };
        // Two hexagonal rings at 8 mm pitch, no centre pin: 6 + 12 = 18 pins.
        let pins = hex_pins_on_dome(8.0, 2, PAD_RADIUS_MM, true);
        Self {
            membrane: Membrane::new(params, pins, 18.0),
            noise,
        }
    }

    pub fn noise(&self) -> &RollerNoise {
        &self.noise
    }

    pub fn membrane(&self) -> &Membrane {
        &self.membrane
    }

    pub fn n_dims(&self) -> usize {
        2 * Self::N_PINS
    }

    /// Indentation of the pad cells by the cylinder at offset `u` with the pad apex `depth_mm`
    /// below the cylinder's top.
    fn field(&self, offset_mm: f64, depth_mm: f64, out: &mut [f32]) {
        let rc = CYLINDER_RADIUS_MM;
        for ((f, cell), sag) in out
            .iter_mut()
            .zip(self.membrane.cells())
            .zip(self.membrane.sag())
        {
            let dx = cell[0] - offset_mm;
            *f = if dx.abs() >= rc {
                0.0
            } else {
                let top = -rc + (rc * rc - dx * dx).sqrt();
                let pad = -depth_mm + sag;
                (top - pad).max(0.0) as f32
            };
        }
    }

    /// Data of one increment: `n_samples` frames while the cylinder offset moves from
    /// `offset_start_mm` to `offset_end_mm` with the pad at `depth_mm`. Outputs pin x
    /// displacements (dims 0..18) then y (18..36), mm, sensor frame. The noise terms that are
    /// constant over an increment are drawn once here.
    pub fn increment<R: rand::Rng + ?Sized>(
        &self,
        offset_start_mm: f64,
        offset_end_mm: f64,
        depth_mm: f64,
        n_samples: usize,
        rng: &mut R,
    ) -> Result<Tap, SimError> {
        if n_samples == 0 {
            return Err(SimError::InvalidArgument(
                "a tap needs at least one sample".into(),
            ));
        }
        if !(offset_start_mm.is_finite() && offset_end_mm.is_finite() && depth_mm.is_finite()) {
            return Err(SimError::InvalidArgument("non-finite roller state".into()));
        }
        let nz = &self.noise;
        let n_pins = self.membrane.n_pins();
        let depth = depth_mm + nz.depth_sd_mm * normal(rng);
        let du = nz.offset_sd_mm * normal(rng);
        let drift: Vec<f32> = (0..2 * n_pins)
            .map(|_| (nz.drift_sd_mm * normal(rng)) as f32)
            .collect();
        let mut field = vec![0.0f32; self.membrane.cells().len()];
        let mut disp = vec![0.0f32; 2 * n_pins];
        let mut values = vec![0.0f32; n_samples * 2 * n_pins];
        for j in 0..n_samples {
            let t = if n_samples > 1 {
                j as f64 / (n_samples - 1) as f64
            } else {
                0.5
            };
            let u = offset_start_mm + t * (offset_end_mm - offset_start_mm) + du;
            self.field(u, depth, &mut field);
            self.membrane.displace(&field, &mut disp);
            let row = &mut values[j * 2 * n_pins..(j + 1) * 2 * n_pins];
            for p in 0..n_pins {
                for axis in 0..2 {
                    row[axis * n_pins + p] = disp[2 * p + axis]
                        + drift[2 * p + axis]
                        + (nz.tracking_sd_mm * normal(rng)) as f32;
                }
            }
        }
        Tap::new(n_samples, 2 * n_pins, values).map_err(SimError::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_depth_rolls_the_cylinder_between_5_and_65_mm() {
        let d = NOMINAL_DEPTH_MM;
        // Rolling (indentation ≥ 1 mm) exactly over the paper's contact range.
        for x in [5.05, 10.0, 35.0, 60.0, 64.95] {
            assert!(rolls(offset_of_location_mm(x), d), "x = {x}");
        }
        for x in [4.9, 65.1] {
            assert!(!rolls(offset_of_location_mm(x), d), "x = {x}");
        }
        assert!((indentation_mm(CONTACT_HALF_RANGE_MM, d) - ROLL_DEPTH_MM).abs() < 1e-9);
        assert!((indentation_mm(0.0, d) - d).abs() < 1e-12);
        // Glancing (sliding) contact just outside it, none beyond u_c ≈ 17.4 mm.
        for x in [3.0, 4.9, 65.1, 67.0] {
            assert!(in_contact(offset_of_location_mm(x), d), "x = {x}");
        }
        for x in [0.0, 2.4, 67.6, 79.9] {
            assert!(!in_contact(offset_of_location_mm(x), d), "x = {x}");
        }
        for x in [0.0, 3.0, 10.0, 35.0, 60.0, 70.0, 79.9] {
            assert!((location_of_offset_mm(offset_of_location_mm(x)) - x).abs() < 1e-9);
        }
    }

    /// The ends of the rolling range are a firm contact: several pins move by more than the
    /// per-frame tracking noise (0.03 mm; ~0.09 mm at the ends, ~1 mm at the centre), while
    /// the no-contact increments leave the pins at rest.
    #[test]
    fn ends_of_the_rolling_range_move_several_pins() {
        use rand::SeedableRng;
        let sensor = RollerSensor::with_noise(RollerNoise::none());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let moved = |u: f64, rng: &mut rand_chacha::ChaCha8Rng| {
            let tap = sensor.increment(u, u, NOMINAL_DEPTH_MM, 1, rng).unwrap();
            let v = tap.values();
            (0..RollerSensor::N_PINS)
                .filter(|&p| v[p].hypot(v[p + RollerSensor::N_PINS]) > 0.05)
                .count()
        };
        for u in [0.0, CONTACT_HALF_RANGE_MM, -CONTACT_HALF_RANGE_MM] {
            assert!(moved(u, &mut rng) >= 4, "u = {u}");
        }
        assert_eq!(moved(18.0, &mut rng), 0);
    }
}
