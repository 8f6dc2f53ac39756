//! The iCub capacitive fingertip of the angle/position paper: 12 taxels on a curved fingertip
//! (about 14 mm wide, 22 mm long), tapped vertically by a z axis that stops when the summed
//! pressure crosses a fixed threshold — so the depth of each tap is uncertain and depends on
//! how much of the fingertip is on the object.
//!
//! Model: the fingertip surface is an elliptic paraboloid (radii of curvature 7 mm across,
//! 12 mm along) bounded by its outline. Pressed by δ onto the flat top, the foam indentation
//! `I = max(0, δ − sag)` over the part of the fingertip above the object; each taxel integrates
//! it through a Gaussian of its pad smoothed by the foam. The capacitive reading saturates,
//! `v = V·(1 − exp(−P/P_sat))` counts, and the foam's viscoelasticity lags the readings (slower
//! on release). J = 100 samples at 50 Hz: press–hold–release — the z axis descends from sample
//! ≈ 5, stops at the pressure threshold and holds that depth while the CDC samples, and returns
//! from sample 92, so most of a tap's samples are in contact (the data eq. 2 averages over).
//! Readings are 8-bit integer counts (0–255).

use crate::rng::normal;
use crate::{Object, PlanarPose, SimError};
use activetouch_perception::Tap;
use nalgebra::{Point2, Vector2};
use rand::Rng;

/// Taxel centres in the fingertip frame (mm; y along the finger), staggered like the iCub pad.
pub const TAXELS_MM: [[f64; 2]; 12] = [
    [-2.4, 7.0],
    [2.4, 7.0],
    [-4.6, 3.6],
    [0.0, 3.8],
    [4.6, 3.6],
    [-2.4, 0.4],
    [2.4, 0.4],
    [-4.6, -3.0],
    [0.0, -2.8],
    [4.6, -3.0],
    [-2.4, -6.2],
    [2.4, -6.2],
];

/// Noise of one iCub tap. See `docs/simulation.md`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IcubNoise {
    /// White noise of each reading, counts.
    pub reading_sd: f64,
    /// Per-tap baseline offset of each taxel (drift), counts.
    pub baseline_sd: f64,
    /// Relative jitter of the descent speed (Lego z axis).
    pub speed_rel_sd: f64,
    /// Extra travel after the threshold is crossed: uniform 0..max samples of latency.
    pub max_latency_samples: usize,
    /// Jitter of the contact onset time, samples.
    pub onset_sd_samples: f64,
    /// Lateral placement jitter of the contact (each axis), mm.
    pub lateral_sd_mm: f64,
    /// Jitter of the object's angle as placed by hand, degrees.
    pub angle_sd_deg: f64,
    /// Relative taxel gain variation, per tap.
    pub gain_rel_sd: f64,
}

impl IcubNoise {
    pub fn calibrated() -> Self {
        Self {
            reading_sd: 2.0,
            baseline_sd: 2.0,
            speed_rel_sd: 0.15,
            max_latency_samples: 3,
            onset_sd_samples: 3.0,
            lateral_sd_mm: 0.5,
            angle_sd_deg: 2.0,
            gain_rel_sd: 0.05,
        }
    }

    pub fn none() -> Self {
        Self {
            reading_sd: 0.0,
            baseline_sd: 0.0,
            speed_rel_sd: 0.0,
            max_latency_samples: 0,
            onset_sd_samples: 0.0,
            lateral_sd_mm: 0.0,
            angle_sd_deg: 0.0,
            gain_rel_sd: 0.0,
        }
    }
}

const RADIUS_ACROSS_MM: f64 = 7.0;
const RADIUS_ALONG_MM: f64 = 12.0;
const HALF_WIDTH_MM: f64 = 7.0;
const HALF_LENGTH_MM: f64 = 11.0;
const CELL_MM: f64 = 0.5;
/// Width of a taxel's sensitivity (pad radius ~1.8 mm, blurred by ~1 mm of foam).
const TAXEL_SIGMA_MM: f64 = 2.0;
/// Saturation of the capacitive reading, counts (8-bit CDC output).
const V_MAX: f64 = 240.0;
/// Indentation·area (mm³ weighted) giving 63 % of saturation.
const P_SAT: f64 = 20.0;
/// Contact threshold on the summed readings (counts) that stops the z axis.
const STOP_THRESHOLD: f64 = 1000.0;
/// Nominal descent per sample (mm) and release per sample (mm).
const DESCENT_MM: f64 = 0.1;
const RELEASE_MM: f64 = 0.25;
/// Nominal contact-onset sample (of J = 100).
const ONSET_SAMPLE: f64 = 5.0;
/// Sample (of J = 100) at which the z axis releases after holding at the stop depth.
const RELEASE_SAMPLE: f64 = 92.0;
/// Foam lag gains per sample while loading and unloading.
const LAG_LOAD: f64 = 0.7;
const LAG_UNLOAD: f64 = 0.3;

/// The simulated iCub fingertip.
#[derive(Debug, Clone)]
pub struct IcubFingertip {
    noise: IcubNoise,
    cells: Vec<[f64; 2]>,
    sag: Vec<f64>,
    /// Per cell: (taxel, weight) with weight × cell area included.
    scatter: Vec<Vec<(usize, f64)>>,
}

impl IcubFingertip {
    pub const N_TAXELS: usize = 12;
    pub const N_SAMPLES: usize = 100;

    pub fn paper() -> Self {
        Self::with_noise(IcubNoise::calibrated())
    }

    pub fn with_noise(noise: IcubNoise) -> Self {
        let mut cells = Vec::new();
        let mut sag = Vec::new();
        let (nx, ny) = (
            (HALF_WIDTH_MM / CELL_MM) as i64,
            (HALF_LENGTH_MM / CELL_MM) as i64,
        );
        for iy in -ny..=ny {
            for ix in -nx..=nx {
                let (x, y) = (ix as f64 * CELL_MM, iy as f64 * CELL_MM);
                if (x / HALF_WIDTH_MM).powi(2) + (y / HALF_LENGTH_MM).powi(2) > 1.0 {
                    continue;
                }
                cells.push([x, y]);
                sag.push(x * x / (2.0 * RADIUS_ACROSS_MM) + y * y / (2.0 * RADIUS_ALONG_MM));
            }
        }
        let area = CELL_MM * CELL_MM;
        let scatter = cells
            .iter()
            .map(|c| {
                TAXELS_MM
                    .iter()
                    .enumerate()
                    .filter_map(|(k, t)| {
                        let d2 = (c[0] - t[0]).powi(2) + (c[1] - t[1]).powi(2);
                        (d2 < 9.0 * TAXEL_SIGMA_MM * TAXEL_SIGMA_MM).then(|| {
                            (
                                k,
                                area * (-d2 / (2.0 * TAXEL_SIGMA_MM * TAXEL_SIGMA_MM)).exp(),
                            )
                        })
                    })
                    .collect()
            })
            .collect();
        Self {
            noise,
            cells,
            sag,
            scatter,
        }
    }

    pub fn noise(&self) -> &IcubNoise {
        &self.noise
    }

    pub fn n_dims(&self) -> usize {
        Self::N_TAXELS
    }

    fn readings(&self, weights: &[f64], depth: f64, gains: &[f64; 12], out: &mut [f64; 12]) {
        let mut p = [0.0f64; 12];
        if depth > 0.0 {
            for (c, &w) in weights.iter().enumerate() {
                if w <= 0.0 {
                    continue;
                }
                let ind = depth - self.sag[c];
                if ind <= 0.0 {
                    continue;
                }
                for &(k, kw) in &self.scatter[c] {
                    p[k] += w * ind * kw;
                }
            }
        }
        for k in 0..12 {
            out[k] = gains[k] * V_MAX * (1.0 - (-p[k] / P_SAT).exp());
        }
    }

    /// One tap with the fingertip centre at `pose`; the z axis descends at most `max_depth_mm`
    /// below the object's top and stops early when the summed pressure crosses the threshold.
    pub fn tap<R: Rng + ?Sized>(
        &self,
        object: &Object,
        pose: &PlanarPose,
        max_depth_mm: f64,
        n_samples: usize,
        rng: &mut R,
    ) -> Result<Tap, SimError> {
        pose.check_tap_request(max_depth_mm, n_samples)?;
        let nz = &self.noise;
        let jittered = PlanarPose {
            x_mm: pose.x_mm + nz.lateral_sd_mm * normal(rng),
            y_mm: pose.y_mm + nz.lateral_sd_mm * normal(rng),
            yaw_deg: pose.yaw_deg + nz.angle_sd_deg * normal(rng),
        };
        let speed = DESCENT_MM * (1.0 + nz.speed_rel_sd * normal(rng)).max(0.3);
        let latency = if nz.max_latency_samples > 0 {
            rng.random_range(0..=nz.max_latency_samples)
        } else {
            1
        };
        let onset = (ONSET_SAMPLE * n_samples as f64 / Self::N_SAMPLES as f64
            + nz.onset_sd_samples * normal(rng))
        .max(0.0);
        let mut gains = [1.0f64; 12];
        let mut baseline = [0.0f64; 12];
        for k in 0..12 {
            gains[k] = (1.0 + nz.gain_rel_sd * normal(rng)).max(0.5);
            baseline[k] = nz.baseline_sd * normal(rng);
        }
        let weights = self.inside_weights(object, &jittered);

        // Depth trajectory (press–hold–release): descend from `onset` until the (instantaneous,
        // noiseless) summed reading crosses the threshold or the travel ends, overshoot by
        // `latency`, hold that depth while the CDC samples, then return from `release`.
        let release = (RELEASE_SAMPLE * n_samples as f64 / Self::N_SAMPLES as f64).round() as usize;
        let mut depth = vec![0.0f64; n_samples];
        let mut r = [0.0f64; 12];
        let mut stop_at: Option<usize> = None;
        let mut cap = f64::INFINITY;
        let mut d_peak = 0.0f64;
        for (j, depth_j) in depth.iter_mut().enumerate() {
            let t = j as f64 - onset;
            // The release starts at `release`, or right after a stop that comes later.
            let release_from = release.max(stop_at.map_or(0, |s| s + 1));
            if j >= release_from {
                *depth_j = (d_peak - RELEASE_MM * (j + 1 - release_from) as f64).max(0.0);
                continue;
            }
            match stop_at {
                None => {
                    let d = (t * speed).clamp(0.0, max_depth_mm.max(0.0));
                    *depth_j = d;
                    d_peak = d;
                    if d > 0.0 {
                        self.readings(&weights, d, &gains, &mut r);
                        let sum: f64 = r.iter().sum();
                        if d >= max_depth_mm {
                            cap = max_depth_mm;
                            stop_at = Some(j);
                        } else if sum >= STOP_THRESHOLD {
                            stop_at = Some(j + latency);
                        }
                    }
                }
                Some(s) if j <= s => {
                    let d = (t * speed).min(cap);
                    *depth_j = d;
                    d_peak = d;
                }
                Some(_) => *depth_j = d_peak,
            }
        }
        let mut values = vec![0.0f32; n_samples * 12];
        let mut state = [0.0f64; 12];
        for j in 0..n_samples {
            self.readings(&weights, depth[j], &gains, &mut r);
            for k in 0..12 {
                let lag = if r[k] >= state[k] {
                    LAG_LOAD
                } else {
                    LAG_UNLOAD
                };
                state[k] += lag * (r[k] - state[k]);
                let v = state[k] + baseline[k] + nz.reading_sd * normal(rng);
                // 8-bit CDC output: integer counts, 0..=255.
                values[j * 12 + k] = v.round().clamp(0.0, 255.0) as f32;
            }
        }
        Tap::new(n_samples, 12, values).map_err(SimError::from)
    }

    fn inside_weights(&self, object: &Object, pose: &PlanarPose) -> Vec<f64> {
        let (s, c) = pose.yaw_deg.to_radians().sin_cos();
        let origin = Point2::new(pose.x_mm, pose.y_mm);
        self.cells
            .iter()
            .map(|cell| {
                let p = origin + Vector2::new(c * cell[0] - s * cell[1], s * cell[0] + c * cell[1]);
                (0.5 + object.signed_distance_mm(p) / CELL_MM).clamp(0.0, 1.0)
            })
            .collect()
    }
}
