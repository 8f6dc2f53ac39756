//! Runs only the "beyond the papers" runner (info-gain against passive and active fixation on
//! the iCub and TacTip edge setups) and prints its claims: `cargo run --release -p
//! activetouch-experiments --example beyond_only -- [--quick] [OUT_DIR]` (default
//! `target/reproduce-beyond`).

use activetouch_experiments::beyond;
use activetouch_experiments::common::Effort;
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let out = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/reproduce-beyond"));
    std::fs::create_dir_all(&out)?;
    let start = Instant::now();
    let section = beyond::run(&out, Effort { quick })?;
    for c in &section.claims {
        println!(
            "{} | {} | {} | {} | {}",
            c.figure,
            c.claim,
            c.paper,
            c.ours,
            if c.holds { "yes" } else { "NO" }
        );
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
