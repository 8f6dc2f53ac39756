//! Writing results: JSON (serde) and CSV beside each figure.

use crate::ExperimentError;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn io(path: &Path, source: std::io::Error) -> ExperimentError {
    ExperimentError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Creates `dir` (and parents).
pub fn ensure_dir(dir: &Path) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))
}

/// Writes `value` as pretty JSON to `dir/name.json`.
pub fn json<T: Serialize>(dir: &Path, name: &str, value: &T) -> Result<PathBuf, ExperimentError> {
    let path = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| ExperimentError::Other(format!("{}: {e}", path.display())))?;
    std::fs::write(&path, text).map_err(|e| io(&path, e))?;
    Ok(path)
}

/// A CSV cell.
pub enum Cell {
    F(f64),
    I(i64),
    S(String),
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::F(v)
    }
}
impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::I(v as i64)
    }
}
impl From<i64> for Cell {
    fn from(v: i64) -> Self {
        Cell::I(v)
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::S(v.to_string())
    }
}
impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::S(v)
    }
}
impl From<Option<f64>> for Cell {
    fn from(v: Option<f64>) -> Self {
        match v {
            Some(x) => Cell::F(x),
            None => Cell::S(String::new()),
        }
    }
}

/// Writes `dir/name.csv` with a header row.
pub fn csv(
    dir: &Path,
    name: &str,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<Cell>>,
) -> Result<PathBuf, ExperimentError> {
    let path = dir.join(format!("{name}.csv"));
    let mut text = header.join(",");
    text.push('\n');
    for row in rows {
        let cells: Vec<String> = row
            .into_iter()
            .map(|c| match c {
                Cell::F(v) if v.is_finite() => format!("{v}"),
                Cell::F(_) => String::new(),
                Cell::I(v) => v.to_string(),
                Cell::S(s) if s.contains(',') || s.contains('"') => {
                    format!("\"{}\"", s.replace('"', "\"\""))
                }
                Cell::S(s) => s,
            })
            .collect();
        let _ = writeln!(text, "{}", cells.join(","));
    }
    std::fs::write(&path, text).map_err(|e| io(&path, e))?;
    Ok(path)
}
