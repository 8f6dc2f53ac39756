//! The TacTip edge sensor of the exploration paper: a 40 mm hemispherical pad (R = 20 mm) with
//! 127 pins on a hexagonal lattice of ~3 mm pitch, tapped onto the flat top (z = 0) of an object.
//!
//! A tap presses the pad to depth δ (from the robot pose, plus jitter) and releases over
//! `n_samples` camera frames (20–25 in the paper). At each frame the footprint of the pad on the
//! object's top is the disc of radius √(2Rδ_t − δ_t²) clipped by the object's outline; the
//! indentation field `I = max(0, δ_t − sag)` over that footprint drives the pins through the
//! [`Membrane`] model. Output: 254 dims per frame, pins' x displacements (dims 0..127) then y
//! displacements (dims 127..254), in mm in the sensor frame.

use crate::membrane::{hex_pins_on_dome, Membrane, MembraneParams};
use crate::rng::normal;
use crate::{Object, PlanarPose, SimError};
use activetouch_perception::Tap;
use nalgebra::{Point2, Vector2};
use rand::Rng;

/// Noise of one TacTip tap (all standard deviations, per tap unless stated). See
/// `docs/simulation.md` for the calibration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TactipNoise {
    /// Tap-depth jitter (robot z plus gel creep), mm.
    pub depth_sd_mm: f64,
    /// Lateral placement jitter of the contact (each axis), mm.
    pub lateral_sd_mm: f64,
    /// Yaw jitter of the pad about its axis, degrees.
    pub yaw_sd_deg: f64,
    /// Pin-tracking noise, per pin, axis and frame, mm.
    pub tracking_sd_mm: f64,
    /// Membrane drift between taps: a per-pin offset held over one tap, mm.
    pub drift_sd_mm: f64,
    /// Timing jitter of the tap relative to the camera frames (uniform ±, in frames).
    pub timing_jitter_frames: f64,
}

impl TactipNoise {
    /// The calibrated levels (docs/simulation.md).
    pub fn calibrated() -> Self {
        Self {
            depth_sd_mm: 0.4,
            lateral_sd_mm: 0.6,
            yaw_sd_deg: 5.0,
            tracking_sd_mm: 0.04,
            drift_sd_mm: 0.03,
            timing_jitter_frames: 1.0,
        }
    }

    pub fn none() -> Self {
        Self {
            depth_sd_mm: 0.0,
            lateral_sd_mm: 0.0,
            yaw_sd_deg: 0.0,
            tracking_sd_mm: 0.0,
            drift_sd_mm: 0.0,
            timing_jitter_frames: 0.0,
        }
    }
}

/// Press–hold–release profile of a tap at normalised time τ ∈ [0, 1]: rises over 0.1..0.4,
/// holds to 0.6, releases by 0.9 (smoothstep ramps).
pub fn press_profile(tau: f64) -> f64 {
    let smooth = |x: f64| {
        let x = x.clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    };
    if tau < 0.5 {
        smooth((tau - 0.1) / 0.3)
    } else {
        1.0 - smooth((tau - 0.6) / 0.3)
    }
}

/// Viscoelastic lag of the membrane per frame: displacement follows the instantaneous
/// equilibrium with this first-order gain (1 = no lag), giving the release its hysteresis.
const MEMBRANE_LAG: f32 = 0.65;

/// The simulated TacTip used on edges (exploration paper).
#[derive(Debug, Clone)]
pub struct TactipEdgeSensor {
    membrane: Membrane,
    noise: TactipNoise,
}

impl TactipEdgeSensor {
    pub const PAD_RADIUS_MM: f64 = 20.0;
    pub const N_PINS: usize = 127;

    /// The exploration paper's sensor with the calibrated noise.
    pub fn paper() -> Self {
        Self::with_noise(TactipNoise::calibrated())
    }

    pub fn with_noise(noise: TactipNoise) -> Self {
        let params = MembraneParams {
            pad_radius_mm: Self::PAD_RADIUS_MM,
            cell_mm: 1.0,
            shear_sigma_mm: 2.0,
            shear_gain: 2.4,
            bulge_gain_mm: 0.6,
            bulge_length_mm: 10.0,
            reference_volume_mm3: 520.0,
        };
        let pins = hex_pins_on_dome(3.0, 6, Self::PAD_RADIUS_MM, false);
        // Footprint radius at 6 mm depth is 14.3 mm; the raster covers it with margin.
        Self {
            membrane: Membrane::new(params, pins, 15.0),
            noise,
        }
    }

    pub fn noise(&self) -> &TactipNoise {
        &self.noise
    }

    pub fn membrane(&self) -> &Membrane {
        &self.membrane
    }

    pub fn n_dims(&self) -> usize {
        2 * self.membrane.n_pins()
    }

    /// Radius of the pad's footprint on a flat top when pressed by `depth_mm`: √(2Rδ − δ²).
    pub fn footprint_radius_mm(depth_mm: f64) -> f64 {
        let d = depth_mm.clamp(0.0, Self::PAD_RADIUS_MM);
        (2.0 * Self::PAD_RADIUS_MM * d - d * d).sqrt()
    }

    /// One tap with the pad axis at `pose` pressed `depth_mm` below the object's top
    /// (non-positive depth: no contact, only noise).
    pub fn tap<R: Rng + ?Sized>(
        &self,
        object: &Object,
        pose: &PlanarPose,
        depth_mm: f64,
        n_samples: usize,
        rng: &mut R,
    ) -> Result<Tap, SimError> {
        pose.check_tap_request(depth_mm, n_samples)?;
        let nz = &self.noise;
        let depth = (depth_mm + nz.depth_sd_mm * normal(rng)).min(6.0);
        let jittered = PlanarPose {
            x_mm: pose.x_mm + nz.lateral_sd_mm * normal(rng),
            y_mm: pose.y_mm + nz.lateral_sd_mm * normal(rng),
            yaw_deg: pose.yaw_deg + nz.yaw_sd_deg * normal(rng),
        };
        let onset = nz.timing_jitter_frames * (2.0 * rng.random::<f64>() - 1.0);
        let n_pins = self.membrane.n_pins();
        let drift: Vec<f32> = (0..2 * n_pins)
            .map(|_| (nz.drift_sd_mm * normal(rng)) as f32)
            .collect();

        let weights = self.inside_weights(object, &jittered, depth);
        let cells = self.membrane.cells().len();
        let sag = self.membrane.sag();
        let mut field = vec![0.0f32; cells];
        let mut equilibrium = vec![0.0f32; 2 * n_pins];
        let mut state = vec![0.0f32; 2 * n_pins];
        let mut values = vec![0.0f32; n_samples * 2 * n_pins];
        for j in 0..n_samples {
            let tau = (j as f64 + 0.5 - onset) / n_samples as f64;
            let d = depth * press_profile(tau);
            if d > 0.0 {
                for (c, f) in field.iter_mut().enumerate() {
                    *f = weights[c] * ((d - sag[c]).max(0.0) as f32);
                }
                self.membrane.displace(&field, &mut equilibrium);
            } else {
                equilibrium.iter_mut().for_each(|v| *v = 0.0);
            }
            let row = &mut values[j * 2 * n_pins..(j + 1) * 2 * n_pins];
            for p in 0..n_pins {
                for axis in 0..2 {
                    let s = &mut state[2 * p + axis];
                    *s += MEMBRANE_LAG * (equilibrium[2 * p + axis] - *s);
                    let noise = (nz.tracking_sd_mm * normal(rng)) as f32;
                    // Block layout: x of all pins, then y of all pins.
                    row[axis * n_pins + p] = *s + drift[2 * p + axis] + noise;
                }
            }
        }
        Tap::new(n_samples, 2 * n_pins, values).map_err(SimError::from)
    }

    /// Fraction of each raster cell that lies on the object (anti-aliased by signed distance);
    /// cells the pad cannot reach at `max_depth_mm` are 0.
    fn inside_weights(&self, object: &Object, pose: &PlanarPose, max_depth_mm: f64) -> Vec<f32> {
        let h = self.membrane.params().cell_mm;
        let (s, c) = pose.yaw_deg.to_radians().sin_cos();
        let origin = Point2::new(pose.x_mm, pose.y_mm);
        self.membrane
            .cells()
            .iter()
            .zip(self.membrane.sag())
            .map(|(cell, &sag)| {
                if sag >= max_depth_mm {
                    return 0.0;
                }
                let p = origin + Vector2::new(c * cell[0] - s * cell[1], s * cell[0] + c * cell[1]);
                let sd = object.signed_distance_mm(p);
                (0.5 + sd / h).clamp(0.0, 1.0) as f32
            })
            .collect()
    }
}
