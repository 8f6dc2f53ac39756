//! Synthetic TacTip camera frames rendered from known pin positions, for end-to-end tests of
//! detection and tracking with a known ground truth.
//!
//! The image model: a bright background outside the dome, a dark membrane inside it, each pin a
//! bright disc with a blurred edge (a logistic profile of width `blur_px`, radially symmetric so
//! its true centre is the pin position), a few LED glints on the rim, radial vignetting
//! (brightness × (1 − v·ρ²), ρ = distance from the frame centre over the half-diagonal) and
//! Gaussian sensor noise from a seeded ChaCha RNG.

use super::GrayFrame;
use crate::HalError;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Camera and appearance parameters of a rendered frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    pub width: usize,
    pub height: usize,
    pub dome_center_x: f32,
    pub dome_center_y: f32,
    pub dome_radius_px: f32,
    pub pin_radius_px: f32,
    /// Edge blur (px): the pin profile goes from 88 % to 12 % over ±blur around its radius.
    pub blur_px: f32,
    pub background_level: f32,
    pub membrane_level: f32,
    pub pin_level: f32,
    /// Vignetting strength v in [0, 1).
    pub vignetting: f32,
    /// Standard deviation of the additive Gaussian noise (gray levels).
    pub noise_sigma: f32,
    /// Number of LED glints drawn on the rim.
    pub glints: usize,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            dome_center_x: 320.0,
            dome_center_y: 240.0,
            dome_radius_px: 215.0,
            pin_radius_px: 5.0,
            blur_px: 1.2,
            background_level: 235.0,
            membrane_level: 45.0,
            pin_level: 215.0,
            vignetting: 0.25,
            noise_sigma: 3.0,
            glints: 6,
        }
    }
}

/// Pins on a hexagonal lattice: `rings` rings around a centre pin (1 + 3·rings·(rings+1) pins;
/// 10 rings give the 331-pin TacTip), nearest-neighbour distance `pitch_px`.
pub fn hex_lattice(rings: usize, pitch_px: f32, center: [f32; 2]) -> Vec<[f32; 2]> {
    let r = rings as isize;
    let mut out = Vec::with_capacity(1 + 3 * rings * (rings + 1));
    for q in -r..=r {
        for s in (-r).max(-q - r)..=r.min(-q + r) {
            let x = pitch_px * (q as f32 + s as f32 / 2.0);
            let y = pitch_px * (s as f32 * 3f32.sqrt() / 2.0);
            out.push([center[0] + x, center[1] + y]);
        }
    }
    out
}

/// Renders one frame with pins at `pins` (px). `seed` drives the noise.
pub fn render_frame(
    pins: &[[f32; 2]],
    config: &RenderConfig,
    seed: u64,
) -> Result<GrayFrame, HalError> {
    let c = config;
    if c.width == 0 || c.height == 0 || c.width * c.height > 1 << 26 {
        return Err(HalError::Config(format!(
            "render size {} × {} is out of range",
            c.width, c.height
        )));
    }
    let positive = |v: f32| v.is_finite() && v > 0.0;
    let valid = positive(c.blur_px)
        && positive(c.pin_radius_px)
        && positive(c.dome_radius_px)
        && (0.0..1.0).contains(&c.vignetting)
        && c.noise_sigma.is_finite()
        && c.noise_sigma >= 0.0;
    if !valid {
        return Err(HalError::Config(
            "render: blur, pin radius and dome radius must be positive, vignetting in [0, 1), noise ≥ 0"
                .into(),
        ));
    }
    let (w, h) = (c.width, c.height);
    let mut img = vec![0f32; w * h];
    // Background and membrane, with a soft dome edge.
    for y in 0..h {
        for x in 0..w {
            let d = ((x as f32 - c.dome_center_x).powi(2) + (y as f32 - c.dome_center_y).powi(2))
                .sqrt();
            let inside = logistic((c.dome_radius_px - d) / c.blur_px);
            img[y * w + x] = c.membrane_level * inside + c.background_level * (1.0 - inside);
        }
    }
    // Pins: paint each in its own patch (max with what is there).
    let reach = c.pin_radius_px + 4.0 * c.blur_px + 1.0;
    let amp = c.pin_level - c.membrane_level;
    for p in pins {
        if !(p[0].is_finite() && p[1].is_finite()) {
            continue;
        }
        let x0 = (p[0] - reach).floor().max(0.0) as usize;
        let y0 = (p[1] - reach).floor().max(0.0) as usize;
        let x1 = ((p[0] + reach).ceil().max(0.0) as usize).min(w - 1);
        let y1 = ((p[1] + reach).ceil().max(0.0) as usize).min(h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let d = ((x as f32 - p[0]).powi(2) + (y as f32 - p[1]).powi(2)).sqrt();
                let v = c.membrane_level + amp * logistic((c.pin_radius_px - d) / c.blur_px);
                let px = &mut img[y * w + x];
                *px = px.max(v);
            }
        }
    }
    // Glints: small saturated spots on the rim.
    for g in 0..c.glints {
        let a = std::f32::consts::TAU * (g as f32 + 0.3) / c.glints as f32;
        let (gx, gy) = (
            c.dome_center_x + c.dome_radius_px * 0.97 * a.cos(),
            c.dome_center_y + c.dome_radius_px * 0.97 * a.sin(),
        );
        let reach = 8.0;
        for y in (gy - reach).max(0.0) as usize..=((gy + reach).max(0.0) as usize).min(h - 1) {
            for x in (gx - reach).max(0.0) as usize..=((gx + reach).max(0.0) as usize).min(w - 1) {
                let d2 = (x as f32 - gx).powi(2) + (y as f32 - gy).powi(2);
                let v = 255.0 * (-d2 / 8.0).exp();
                let px = &mut img[y * w + x];
                *px = px.max(v);
            }
        }
    }
    // Vignetting and noise.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0f32, c.noise_sigma.max(0.0))
        .map_err(|e| HalError::Config(format!("noise: {e}")))?;
    let half_diag2 = ((w * w + h * h) as f32) / 4.0;
    let (fcx, fcy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let rho2 = ((x as f32 - fcx).powi(2) + (y as f32 - fcy).powi(2)) / half_diag2;
            let mut v = img[y * w + x] * (1.0 - c.vignetting * rho2);
            if c.noise_sigma > 0.0 {
                v += noise.sample(&mut rng);
            }
            out[y * w + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    GrayFrame::new(w, h, out)
}

/// Logistic edge profile scaled so that ±1 maps to about 88 % / 12 %.
fn logistic(t: f32) -> f32 {
    1.0 / (1.0 + (-2.0 * t).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_lattice_has_centred_hexagonal_count_and_pitch() {
        for rings in 0..5 {
            assert_eq!(
                hex_lattice(rings, 10.0, [0.0, 0.0]).len(),
                1 + 3 * rings * (rings + 1)
            );
        }
        let pins = hex_lattice(10, 17.0, [320.0, 240.0]);
        assert_eq!(pins.len(), 331);
        let nn = super::super::track::nearest_neighbour_distances(&pins);
        assert!(nn.iter().all(|d| (d - 17.0).abs() < 1e-3));
    }

    #[test]
    fn rendering_is_deterministic_for_a_seed() {
        let pins = hex_lattice(3, 20.0, [320.0, 240.0]);
        let cfg = RenderConfig::default();
        let a = render_frame(&pins, &cfg, 7).unwrap();
        let b = render_frame(&pins, &cfg, 7).unwrap();
        let c2 = render_frame(&pins, &cfg, 8).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c2);
        // A pin centre is bright, the membrane between pins dark, the corner bright.
        assert!(a.get(320, 240).unwrap() > 180);
        assert!(a.get(330, 240).unwrap() < 90);
        assert!(a.get(3, 3).unwrap() > 150);
    }
}
