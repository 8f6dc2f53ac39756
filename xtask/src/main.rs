//! Project automation, rust-analyzer style: `cargo xtask <task>`.
//!
//! - `cargo xtask reproduce [--quick] [--out DIR]` — regenerates every reproduced figure, CSV and
//!   `REPORT.md` on the embedded simulator (default `target/reproduce/`).
//! - `cargo xtask bench [FILTER]` — runs the criterion benchmarks and prints a summary table of the
//!   measured times against the project's budgets.
//! - `cargo xtask test` — the test command of the README (`cargo test --workspace`).

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let task = args.next().unwrap_or_else(|| "help".into());
    let rest: Vec<String> = args.collect();
    match task.as_str() {
        "reproduce" => reproduce(&rest),
        "bench" => bench(&rest),
        "test" => run(Command::new(cargo()).args(["test", "--workspace"])),
        "help" | "--help" | "-h" => {
            println!("{}", HELP);
            Ok(())
        }
        other => bail!("unknown task `{other}`\n\n{HELP}"),
    }
}

const HELP: &str = "usage: cargo xtask <task>
  reproduce [--quick] [--out DIR]   regenerate the papers' figures and REPORT.md (default target/reproduce)
  bench [FILTER]                    run criterion benchmarks and print a summary table
  test                              run the whole test suite (cargo test --workspace)";

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the workspace root")
        .to_path_buf()
}

fn run(command: &mut Command) -> Result<()> {
    let status = command
        .current_dir(workspace_root())
        .status()
        .with_context(|| format!("could not start {command:?}"))?;
    if !status.success() {
        bail!("{command:?} failed with {status}");
    }
    Ok(())
}

fn reproduce(args: &[String]) -> Result<()> {
    let mut out = workspace_root().join("target").join("reproduce");
    let mut passthrough = Vec::new();
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--out" => {
                let value = args.get(i + 1).context("--out needs a directory")?;
                out = PathBuf::from(value);
                i += 1;
            }
            other => passthrough.push(other.to_string()),
        }
        i += 1;
    }
    // Not `--quiet`: the first release build takes minutes and should be seen as such.
    run(Command::new(cargo())
        .args(["run", "--release", "--package", "activetouch", "--"])
        .arg("reproduce")
        .arg("--out")
        .arg(&out)
        .args(&passthrough))?;
    println!("report: {}", out.join("REPORT.md").display());
    Ok(())
}

fn bench(args: &[String]) -> Result<()> {
    let mut command = Command::new(cargo());
    // No HTML plots: the summary below is the output, and criterion's plotting panics on a
    // machine without fonts (a bare server or container).
    command.args([
        "bench",
        "--package",
        "activetouch-benches",
        "--benches",
        "--",
        "--noplot",
    ]);
    command.args(args);
    run(&mut command)?;
    let criterion_dir = workspace_root().join("target").join("criterion");
    print_summary(&criterion_dir)
}

/// Reads criterion's `new/estimates.json` files and prints one row per benchmark.
fn print_summary(criterion_dir: &Path) -> Result<()> {
    let mut rows = Vec::new();
    collect_estimates(criterion_dir, criterion_dir, &mut rows)?;
    rows.sort_by(|a, b| a.0.cmp(&b.0));
    println!("\n{:<70} {:>14} {:>14}", "benchmark", "mean", "median");
    println!("{}", "-".repeat(100));
    for (name, mean_ns, median_ns) in rows {
        println!(
            "{:<70} {:>14} {:>14}",
            name,
            human_time(mean_ns),
            human_time(median_ns)
        );
    }
    let extra = criterion_dir.join("summary-extra.txt");
    if let Ok(text) = std::fs::read_to_string(&extra) {
        println!("\n{text}");
    }
    Ok(())
}

fn collect_estimates(root: &Path, dir: &Path, rows: &mut Vec<(String, f64, f64)>) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if !path.is_dir() {
            continue;
        }
        let estimates = path.join("new").join("estimates.json");
        if estimates.is_file() {
            let text = std::fs::read_to_string(&estimates)?;
            if let (Some(mean), Some(median)) = (
                point_estimate(&text, "mean"),
                point_estimate(&text, "median"),
            ) {
                let name = path
                    .strip_prefix(root)
                    .unwrap_or(&path)
                    .display()
                    .to_string();
                rows.push((name, mean, median));
            }
        } else if path.file_name().is_some_and(|n| n != "report") {
            collect_estimates(root, &path, rows)?;
        }
    }
    Ok(())
}

/// Extracts `"<key>":{..."point_estimate":<number>` without a JSON dependency.
fn point_estimate(json: &str, key: &str) -> Option<f64> {
    let start = json.find(&format!("\"{key}\""))?;
    let rest = &json[start..];
    let p = rest.find("\"point_estimate\"")?;
    let after = &rest[p + "\"point_estimate\"".len()..];
    let after = after.trim_start().strip_prefix(':')?.trim_start();
    let end = after
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+')))
        .unwrap_or(after.len());
    after[..end].parse().ok()
}

fn human_time(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.1} ns")
    } else if ns < 1e6 {
        format!("{:.2} µs", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.2} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}
