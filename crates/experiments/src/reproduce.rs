//! `reproduce`: every runner, then `REPORT.md` and `report.json` in the output directory.

use crate::common::Effort;
use crate::output::{ensure_dir, json};
use crate::report::{markdown, PaperSection};
use crate::ExperimentError;
use std::path::Path;
use std::time::Instant;

/// Runs all papers' runners into `out` and writes the report; returns the sections.
pub fn reproduce(out: &Path, quick: bool) -> Result<Vec<PaperSection>, ExperimentError> {
    ensure_dir(out)?;
    let effort = Effort { quick };
    let start = Instant::now();
    let mut sections = Vec::new();
    tracing::info!("angle/position paper");
    sections.push(crate::angle_position::run(out, effort)?);
    tracing::info!("manipulation paper");
    sections.push(crate::manipulation::run(out, effort)?);
    tracing::info!("exploration paper");
    sections.push(crate::exploration::run(out, effort)?);
    tracing::info!("beyond the papers: information-gain policy");
    sections.push(crate::beyond::run(out, effort)?);
    let elapsed = start.elapsed().as_secs_f64();
    json(out, "report", &sections)?;
    let path = out.join("REPORT.md");
    std::fs::write(&path, markdown(&sections, quick, elapsed)).map_err(|e| {
        ExperimentError::Io {
            path: path.display().to_string(),
            source: e,
        }
    })?;
    Ok(sections)
}
