//! Fault injection for the virtual controller, changeable at run time through the handle.

use crate::rapid::RapidCommand;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// Faults on the EGM datagrams the controller sends. Probabilities are per datagram; the random
/// draws come from a ChaCha8 generator seeded with `seed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgmFaults {
    /// Datagram not sent at all.
    pub drop_probability: f64,
    /// Datagram sent twice.
    pub duplicate_probability: f64,
    /// Datagram made undecodable (its first byte set to an invalid protobuf key, a few more
    /// bytes flipped) before sending.
    pub corrupt_probability: f64,
    /// Datagram held back by `delay_ms` (so it arrives after later ones: out of order).
    pub delay_probability: f64,
    pub delay_ms: u64,
    /// A burst of loss starts at this datagram: it and the next `burst_len − 1` are not sent.
    pub burst_probability: f64,
    pub burst_len: u32,
    /// Silence: no datagram at all from `silence_after_s` (since start) for `silence_for_s`.
    pub silence_after_s: Option<f64>,
    pub silence_for_s: f64,
    pub seed: u64,
}

impl Default for EgmFaults {
    fn default() -> Self {
        Self {
            drop_probability: 0.0,
            duplicate_probability: 0.0,
            corrupt_probability: 0.0,
            delay_probability: 0.0,
            delay_ms: 20,
            burst_probability: 0.0,
            burst_len: 10,
            silence_after_s: None,
            silence_for_s: 0.0,
            seed: 0,
        }
    }
}

impl EgmFaults {
    pub fn validate(&self) -> Result<(), String> {
        for (name, p) in [
            ("drop_probability", self.drop_probability),
            ("duplicate_probability", self.duplicate_probability),
            ("corrupt_probability", self.corrupt_probability),
            ("delay_probability", self.delay_probability),
            ("burst_probability", self.burst_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{name} must be within 0..=1, got {p}"));
            }
        }
        if !(self.silence_for_s.is_finite() && self.silence_for_s >= 0.0) {
            return Err(format!(
                "silence_for_s must be a non-negative number, got {}",
                self.silence_for_s
            ));
        }
        if let Some(t) = self.silence_after_s {
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("silence_after_s must be non-negative, got {t}"));
            }
        }
        Ok(())
    }
}

/// Faults of the RAPID server.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RapidFaults {
    /// Commands answered with ack 0 (without being carried out).
    pub ack_zero_on: BTreeSet<RapidCommand>,
    /// Commands on which the server drops the connection instead of answering, as the real
    /// server does on a motion error.
    pub drop_on: BTreeSet<RapidCommand>,
    /// Close the connection instead of answering request number N+1 of a connection (once).
    pub disconnect_after_requests: Option<u64>,
    /// Extra delay before every reply (ms).
    pub reply_delay_ms: u64,
}

impl PartialOrd for RapidCommand {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for RapidCommand {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.code().cmp(&other.code())
    }
}
