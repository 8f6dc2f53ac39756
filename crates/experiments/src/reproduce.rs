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
    type Runner = fn(&Path, Effort) -> Result<PaperSection, ExperimentError>;
    let papers: [(&str, Runner); 4] = [
        ("angle/position paper", crate::angle_position::run),
        ("manipulation paper", crate::manipulation::run),
        ("exploration paper", crate::exploration::run),
        (
            "beyond the papers: information-gain policy",
            crate::beyond::run,
        ),
    ];
    // One line per paper on stderr, terminal or not: each takes from seconds to minutes.
    for (k, (name, run)) in papers.iter().enumerate() {
        eprintln!("reproduce [{}/{}]: {name} …", k + 1, papers.len());
        let paper_start = Instant::now();
        sections.push(run(out, effort)?);
        eprintln!(
            "reproduce [{}/{}]: {name} done in {:.0} s",
            k + 1,
            papers.len(),
            paper_start.elapsed().as_secs_f64()
        );
    }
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
