//! [`IcubFingertip`]: the 12-taxel iCub fingertip as a `TactileSensor` over any [`CanTransport`].

use super::{
    AssemblerStats, Baseline, CanTransport, FingertipAssembler, FingertipReading, Recv, N_TAXELS,
};
use crate::HalError;
use activetouch_devices::{DeviceError, TactileSensor, TapContext};
use activetouch_perception::Tap;
use std::time::{Duration, Instant};

/// Settings of the fingertip driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingertipConfig {
    /// The fingertip's board address and triangle number (e.g. board 14, triangle 0 → 0x4E0).
    pub board: u8,
    pub triangle: u8,
    /// Longest wait for one complete reading before the tap fails with a timeout.
    pub reading_timeout: Duration,
    /// Drift compensation between taps: rate (0 = off) and the no-contact pressure threshold.
    pub drift_rate: f32,
    pub contact_threshold: f32,
}

impl Default for FingertipConfig {
    fn default() -> Self {
        Self {
            board: 14,
            triangle: 0,
            reading_timeout: Duration::from_millis(500),
            drift_rate: 0.0,
            contact_threshold: 5.0,
        }
    }
}

/// One fingertip: readings → pressures with per-taxel baseline → taps of `n_samples × 12`.
pub struct IcubFingertip<T> {
    name: String,
    transport: T,
    config: FingertipConfig,
    assembler: FingertipAssembler,
    baseline: Baseline,
}

impl<T: CanTransport> IcubFingertip<T> {
    pub fn new(transport: T, config: FingertipConfig) -> Result<Self, HalError> {
        if config.board > 15 || config.triangle > 15 {
            return Err(HalError::Config(format!(
                "board {} / triangle {} out of range 0..15",
                config.board, config.triangle
            )));
        }
        if !(0.0..=1.0).contains(&config.drift_rate) {
            return Err(HalError::Config(format!(
                "drift_rate must be in [0, 1], got {}",
                config.drift_rate
            )));
        }
        Ok(Self {
            name: format!(
                "icub-fingertip({} board {} triangle {})",
                transport.name(),
                config.board,
                config.triangle
            ),
            transport,
            assembler: FingertipAssembler::new(Some((config.board, config.triangle))),
            config,
            baseline: Baseline::default(),
        })
    }

    pub fn baseline(&self) -> &Baseline {
        &self.baseline
    }

    pub fn set_baseline(&mut self, baseline: Baseline) {
        self.baseline = baseline;
    }

    /// Frame counters (invalid frames, other fingertips, orphan tails, …).
    pub fn stats(&self) -> AssemblerStats {
        self.assembler.stats()
    }

    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// Waits for the next complete reading of this fingertip.
    pub fn read(&mut self) -> Result<FingertipReading, HalError> {
        let deadline = Instant::now() + self.config.reading_timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.transport.recv(left)? {
                Recv::Frame(f) => {
                    if let Some(r) = self.assembler.push(&f.frame, f.timestamp_s) {
                        return Ok(r);
                    }
                }
                Recv::Closed => {
                    return Err(HalError::Device(DeviceError::Disconnected {
                        device: self.name.clone(),
                        reason: "the CAN transport has no more frames".into(),
                    }))
                }
                Recv::Timeout => {}
            }
            if Instant::now() >= deadline {
                return Err(HalError::Device(DeviceError::Timeout {
                    device: self.name.clone(),
                    command: "read fingertip".into(),
                    timeout: self.config.reading_timeout,
                }));
            }
        }
    }

    /// Calibrates the baseline from `n` readings taken without contact.
    pub fn calibrate_baseline(&mut self, n: usize) -> Result<Baseline, HalError> {
        let readings = (0..n).map(|_| self.read()).collect::<Result<Vec<_>, _>>()?;
        self.baseline = Baseline::calibrate(&readings)?;
        Ok(self.baseline)
    }

    /// Reads one reading and tracks baseline drift when nothing touches the pad.
    pub fn read_idle(&mut self) -> Result<FingertipReading, HalError> {
        let r = self.read()?;
        if self.config.drift_rate > 0.0 {
            self.baseline.track_drift(
                &r.raw,
                self.config.contact_threshold,
                self.config.drift_rate,
            );
        }
        Ok(r)
    }

    /// Reads `n_samples` consecutive readings now, as baseline-compensated pressures.
    pub(crate) fn record_readings(&mut self, n_samples: usize) -> Result<Tap, HalError> {
        let mut values = Vec::with_capacity(n_samples * N_TAXELS);
        for _ in 0..n_samples {
            let r = self.read()?;
            values.extend_from_slice(&self.baseline.pressures(&r.raw));
        }
        Tap::new(n_samples, N_TAXELS, values).map_err(|e| HalError::Config(e.to_string()))
    }
}

impl<T: CanTransport> TactileSensor for IcubFingertip<T> {
    fn name(&self) -> &str {
        &self.name
    }
    fn n_dims(&self) -> usize {
        N_TAXELS
    }
    /// Records `n_samples` consecutive readings as baseline-compensated pressures.
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        let name = self.name.clone();
        self.record_readings(context.n_samples)
            .map_err(|e| e.into_device_error(&name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::icub::{encode, MemoryTransport, SkinId};
    use activetouch_devices::Pose;

    #[test]
    fn records_pressure_taps_from_frames_of_the_selected_fingertip() {
        let me = SkinId {
            class: 4,
            board: 14,
            triangle: 0,
        };
        let other = SkinId {
            class: 4,
            board: 14,
            triangle: 1,
        };
        let mut frames = Vec::new();
        for k in 0..5u8 {
            let mut raw = [245u8; 12];
            raw[2] = 245 - 10 * k;
            frames.extend(encode(other, &[0; 12], None));
            frames.extend(encode(me, &raw, None));
        }
        let mut tip =
            IcubFingertip::new(MemoryTransport::new(frames), FingertipConfig::default()).unwrap();
        tip.calibrate_baseline(1).unwrap();
        let tap = tip
            .record_tap(&TapContext {
                pose: Pose::identity(),
                n_samples: 4,
            })
            .unwrap();
        assert_eq!((tap.n_samples(), tap.n_dims()), (4, 12));
        let p2: Vec<f32> = (0..4).map(|j| tap.sample(j)[2]).collect();
        assert_eq!(p2, vec![10.0, 20.0, 30.0, 40.0]);
        assert_eq!(tip.stats().other_sources, 10);
        // Out of frames: a clear error, no panic.
        let err = tip
            .record_tap(&TapContext {
                pose: Pose::identity(),
                n_samples: 1,
            })
            .unwrap_err();
        assert!(err.to_string().contains("no more frames"), "{err}");
    }

    #[test]
    fn silent_bus_times_out() {
        let mut t = MemoryTransport::new([]);
        t.close_when_empty = false;
        let cfg = FingertipConfig {
            reading_timeout: Duration::from_millis(20),
            ..Default::default()
        };
        let mut tip = IcubFingertip::new(t, cfg).unwrap();
        assert!(matches!(
            tip.read(),
            Err(HalError::Device(DeviceError::Timeout { .. }))
        ));
    }
}
