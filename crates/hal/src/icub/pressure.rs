//! Raw taxel values → pressures with a per-taxel baseline (drift compensation).
//!
//! The converter reads about 245 with no load and its value falls with pressure, so the host
//! computes `pressure = 255 − raw − baseline`, with the baseline measured on no-contact readings
//! (≈ 10 for an untouched taxel) and, optionally, tracked slowly while nothing touches the pad.

use super::{FingertipReading, N_TAXELS};
use crate::HalError;
use serde::{Deserialize, Serialize};

/// Per-taxel baseline in "255 − raw" units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    pub values: [f32; N_TAXELS],
}

impl Default for Baseline {
    /// No compensation: pressure = 255 − raw.
    fn default() -> Self {
        Self {
            values: [0.0; N_TAXELS],
        }
    }
}

impl Baseline {
    /// The mean of `255 − raw` over no-contact readings.
    pub fn calibrate(readings: &[FingertipReading]) -> Result<Self, HalError> {
        if readings.is_empty() {
            return Err(HalError::Config(
                "baseline calibration needs at least one no-contact reading".into(),
            ));
        }
        let mut values = [0f32; N_TAXELS];
        for r in readings {
            for (v, &raw) in values.iter_mut().zip(&r.raw) {
                *v += 255.0 - raw as f32;
            }
        }
        for v in &mut values {
            *v /= readings.len() as f32;
        }
        Ok(Self { values })
    }

    /// `255 − raw − baseline` per taxel.
    pub fn pressures(&self, raw: &[u8; N_TAXELS]) -> [f32; N_TAXELS] {
        let mut out = [0f32; N_TAXELS];
        for ((o, &r), b) in out.iter_mut().zip(raw).zip(&self.values) {
            *o = 255.0 - r as f32 - b;
        }
        out
    }

    /// Drift compensation: when every taxel's pressure is below `contact_threshold` (no contact),
    /// moves the baseline a fraction `rate` (0..=1) towards this reading. Returns whether it did.
    pub fn track_drift(&mut self, raw: &[u8; N_TAXELS], contact_threshold: f32, rate: f32) -> bool {
        let p = self.pressures(raw);
        if p.iter().any(|&v| v >= contact_threshold) {
            return false;
        }
        let rate = rate.clamp(0.0, 1.0);
        for (b, &r) in self.values.iter_mut().zip(raw) {
            *b += rate * (255.0 - r as f32 - *b);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icub::SkinId;

    fn reading(raw: [u8; 12]) -> FingertipReading {
        FingertipReading {
            id: SkinId {
                class: 4,
                board: 14,
                triangle: 0,
            },
            raw,
            diagnostics: None,
            timestamp_s: None,
        }
    }

    #[test]
    fn calibrated_baseline_zeroes_no_contact_and_pressure_rises_with_load() {
        let mut idle = [245u8; 12];
        idle[3] = 240;
        let b = Baseline::calibrate(&[reading(idle), reading(idle)]).unwrap();
        assert!(b.pressures(&idle).iter().all(|p| p.abs() < 1e-6));
        let mut pressed = idle;
        pressed[3] = 200;
        assert_eq!(b.pressures(&pressed)[3], 40.0);
        assert!(Baseline::calibrate(&[]).is_err());
    }

    #[test]
    fn drift_tracking_only_without_contact() {
        let mut b = Baseline::calibrate(&[reading([245; 12])]).unwrap();
        assert!(b.track_drift(&[243; 12], 5.0, 0.5));
        assert!((b.values[0] - 11.0).abs() < 1e-6);
        let mut touched = [243u8; 12];
        touched[0] = 150;
        assert!(!b.track_drift(&touched, 5.0, 0.5));
        assert!((b.values[0] - 11.0).abs() < 1e-6);
    }
}
