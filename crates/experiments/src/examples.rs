//! Fig. 5 of each paper: example taps per simulated sensor (time series of every dimension),
//! from `activetouch_sim::examples::fig5_taps`.

use crate::output::{csv, Cell};
use crate::plot::{self, Chart, Series, PALETTE};
use crate::report::PaperSection;
use crate::ExperimentError;
use activetouch_sim::SensorKind;
use std::path::Path;

/// Writes `<name>.csv` (label, sample, dim, value) and `<name>.svg/.png`.
pub fn fig5(
    dir: &Path,
    kind: SensorKind,
    name: &str,
    section: &mut PaperSection,
) -> Result<(), ExperimentError> {
    let taps = activetouch_sim::examples::fig5_taps(kind, crate::common::BASE_SEED)?;
    let mut rows = Vec::new();
    for (label, tap) in &taps {
        for j in 0..tap.n_samples() {
            for (k, v) in tap.sample(j).iter().enumerate() {
                rows.push(vec![
                    Cell::from(label.as_str()),
                    j.into(),
                    k.into(),
                    (*v as f64).into(),
                ]);
            }
        }
    }
    csv(dir, name, &["label", "sample", "dim", "value"], rows)?;
    let (y0, y1) = taps
        .iter()
        .flat_map(|(_, t)| t.values().iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v as f64), b.max(v as f64))
        });
    let charts: Vec<Chart> = taps
        .iter()
        .map(|(label, tap)| Chart {
            title: label.clone(),
            x_label: "sample".into(),
            y_label: "value".into(),
            series: (0..tap.n_dims())
                .map(|k| Series {
                    name: String::new(),
                    points: (0..tap.n_samples())
                        .map(|j| (j as f64, tap.sample(j)[k] as f64))
                        .collect(),
                    color: PALETTE[k % PALETTE.len()],
                    markers: false,
                    dashed: false,
                })
                .collect(),
            y_range: Some((y0, y1.max(y0 + 1e-6))),
            ..Default::default()
        })
        .collect();
    let columns = charts.len().clamp(1, 4);
    let rows_n = charts.len().div_ceil(columns).max(1);
    plot::panels(
        &dir.join(name),
        (360 * columns as u32, 300 * rows_n as u32),
        columns,
        &charts,
    )?;
    section.figures.push(name.to_string());
    Ok(())
}
