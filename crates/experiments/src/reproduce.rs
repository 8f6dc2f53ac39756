//! `reproduce`: every runner, then `REPORT.md` and `report.json` in the output directory.

use crate::common::Effort;
use crate::output::{ensure_dir, json};
use crate::progress::{Observer, Observing};
use crate::report::{markdown, PaperSection};
use crate::ExperimentError;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Runs all papers' runners into `out` and writes the report; returns the sections.
pub fn reproduce(out: &Path, quick: bool) -> Result<Vec<PaperSection>, ExperimentError> {
    reproduce_with_progress(out, quick, Arc::new(|_| {}))
}

/// [`reproduce`], telling `observer` as each paper starts, reaches each figure of its runner
/// and ends (see [`crate::progress`]). The results are the same.
pub fn reproduce_with_progress(
    out: &Path,
    quick: bool,
    observer: Arc<Observer>,
) -> Result<Vec<PaperSection>, ExperimentError> {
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
    let observing = Observing::start(observer, papers.len());
    for (k, (name, run)) in papers.iter().enumerate() {
        observing.paper(k + 1, name);
        sections.push(run(out, effort)?);
        observing.paper_done();
    }
    drop(observing);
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
