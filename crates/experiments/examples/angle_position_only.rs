//! Runs only the angle/position paper's runners (Figs. 5–8 on the simulated iCub fingertip) and
//! prints their claims: `cargo run --release -p activetouch-experiments --example
//! angle_position_only -- [--quick] [OUT_DIR]` (default `target/reproduce-angle-position`).

use activetouch_experiments::angle_position;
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
        .unwrap_or_else(|| PathBuf::from("target/reproduce-angle-position"));
    std::fs::create_dir_all(&out)?;
    let start = Instant::now();
    let section = angle_position::run(&out, Effort { quick })?;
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
    for n in &section.numbers {
        println!(
            "NUM {} | paper {} | ours {:.3} | ratio {:.2} | {:?}",
            n.quantity, n.paper_value, n.ours, n.ratio, n.verdict
        );
    }
    for sh in &section.shapes {
        println!("SHAPE {} | {} | {}", sh.shape, sh.ours, sh.holds);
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
