//! Reading fingertip readings off a transport in bulk (the `icub dump` command).

use super::{AssemblerStats, Baseline, CanTransport, FingertipAssembler, FingertipReading, Recv};
use crate::HalError;
use activetouch_perception::npy::{NpyArray, NpyData};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Every reading of a transport with what was dropped on the way.
#[derive(Debug, Clone)]
pub struct Dump {
    pub readings: Vec<FingertipReading>,
    pub stats: AssemblerStats,
    /// Per fingertip (board, triangle), the baseline from its first readings.
    pub baselines: BTreeMap<(u8, u8), Baseline>,
}

/// Reads until the transport closes, `max_readings` complete readings arrived, or nothing came
/// for `idle_timeout`. `filter = Some((board, triangle))` keeps one fingertip.
pub fn dump<T: CanTransport>(
    transport: &mut T,
    filter: Option<(u8, u8)>,
    max_readings: Option<usize>,
    idle_timeout: Duration,
    baseline_readings: usize,
) -> Result<Dump, HalError> {
    let mut assembler = FingertipAssembler::new(filter);
    let mut readings = Vec::new();
    let mut last = Instant::now();
    while max_readings.is_none_or(|m| readings.len() < m) {
        match transport.recv(idle_timeout)? {
            Recv::Frame(f) => {
                if let Some(r) = assembler.push(&f.frame, f.timestamp_s) {
                    readings.push(r);
                    last = Instant::now();
                }
            }
            Recv::Closed => break,
            Recv::Timeout => {}
        }
        if last.elapsed() >= idle_timeout {
            break;
        }
    }
    let mut by_source: BTreeMap<(u8, u8), Vec<FingertipReading>> = BTreeMap::new();
    for r in &readings {
        let v = by_source.entry(r.id.source()).or_default();
        if v.len() < baseline_readings {
            v.push(*r);
        }
    }
    let mut baselines = BTreeMap::new();
    for (source, rs) in by_source {
        let b = if rs.is_empty() {
            Baseline::default()
        } else {
            Baseline::calibrate(&rs)?
        };
        baselines.insert(source, b);
    }
    Ok(Dump {
        readings,
        stats: assembler.stats(),
        baselines,
    })
}

impl Dump {
    /// Baseline-compensated pressures `[n_readings][12]`.
    pub fn pressures(&self) -> Vec<f32> {
        self.readings
            .iter()
            .flat_map(|r| {
                self.baselines
                    .get(&r.id.source())
                    .copied()
                    .unwrap_or_default()
                    .pressures(&r.raw)
            })
            .collect()
    }

    /// Arrays for an `.npz`: `raw` u8 `[n, 12]`, `pressure` f32 `[n, 12]`, `timestamp_s` f64
    /// `[n]` (NaN when unknown), `board`, `triangle`, `out_of_range_mask`, `error_flags` i32
    /// `[n]` (−1 without diagnostics), `baseline` f32 `[n, 12]`; with `samples_per_tap`, also
    /// `taps` f32 `[n_taps, samples_per_tap, 12]` of consecutive readings (a trailing partial tap
    /// is left out).
    pub fn npz_arrays(&self, samples_per_tap: Option<usize>) -> Vec<(&'static str, NpyArray)> {
        let n = self.readings.len();
        let pressure = self.pressures();
        let i32s = |f: &dyn Fn(&FingertipReading) -> i32| -> NpyData {
            NpyData::I32(self.readings.iter().map(f).collect())
        };
        let mut out = vec![
            (
                "raw",
                NpyArray::new(
                    vec![n, 12],
                    NpyData::U8(self.readings.iter().flat_map(|r| r.raw).collect()),
                ),
            ),
            (
                "pressure",
                NpyArray::new(vec![n, 12], NpyData::F32(pressure.clone())),
            ),
            (
                "timestamp_s",
                NpyArray::new(
                    vec![n],
                    NpyData::F64(
                        self.readings
                            .iter()
                            .map(|r| r.timestamp_s.unwrap_or(f64::NAN))
                            .collect(),
                    ),
                ),
            ),
            (
                "board",
                NpyArray::new(vec![n], i32s(&|r| r.id.board as i32)),
            ),
            (
                "triangle",
                NpyArray::new(vec![n], i32s(&|r| r.id.triangle as i32)),
            ),
            (
                "out_of_range_mask",
                NpyArray::new(
                    vec![n],
                    i32s(&|r| r.diagnostics.map_or(-1, |d| d.out_of_range_mask as i32)),
                ),
            ),
            (
                "error_flags",
                NpyArray::new(
                    vec![n],
                    i32s(&|r| r.diagnostics.map_or(-1, |d| d.error_flags as i32)),
                ),
            ),
        ];
        if let Some(s) = samples_per_tap.filter(|&s| s > 0) {
            let n_taps = n / s;
            out.push((
                "taps",
                NpyArray::new(
                    vec![n_taps, s, 12],
                    NpyData::F32(pressure[..n_taps * s * 12].to_vec()),
                ),
            ));
        }
        out
    }
}
