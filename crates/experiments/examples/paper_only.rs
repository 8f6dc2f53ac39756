//! Runs one section of the reproduction alone and prints its claims, its numbers against the
//! paper's and its curve shapes: `cargo run --release -p activetouch-experiments --example
//! paper_only -- PAPER [--quick] [OUT_DIR]`, PAPER one of `angle-position`, `exploration`,
//! `manipulation`, `beyond` (default OUT_DIR `target/reproduce-PAPER`).

use activetouch_experiments::common::Effort;
use activetouch_experiments::{angle_position, beyond, exploration, manipulation};
use std::path::PathBuf;
use std::time::Instant;

const PAPERS: &str = "angle-position, exploration, manipulation or beyond";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let mut positional = args.iter().filter(|a| !a.starts_with("--"));
    let paper = positional
        .next()
        .ok_or(format!("name the paper: {PAPERS}"))?
        .clone();
    let runner = match paper.as_str() {
        "angle-position" => angle_position::run,
        "exploration" => exploration::run,
        "manipulation" => manipulation::run,
        "beyond" => beyond::run,
        other => return Err(format!("unknown paper {other:?}: expected {PAPERS}").into()),
    };
    let out = positional
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(format!("target/reproduce-{paper}")));
    std::fs::create_dir_all(&out)?;
    let start = Instant::now();
    let section = runner(&out, Effort { quick })?;
    for c in &section.claims {
        let holds = if c.holds { "yes" } else { "NO" };
        println!(
            "{} | {} | {} | {} | {holds}",
            c.figure, c.claim, c.paper, c.ours
        );
    }
    for n in &section.numbers {
        println!(
            "number: {} | paper {} | ours {:.3} | ratio {:.2} | {:?}",
            n.quantity, n.paper_value, n.ours, n.ratio, n.verdict
        );
    }
    for s in &section.shapes {
        println!("shape: {} | {} | holds {}", s.shape, s.ours, s.holds);
    }
    for n in &section.notes {
        println!("note: {n}");
    }
    println!(
        "{:.1} s, outputs in {}",
        start.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}
