//! `activetouch`: the command-line front end of the toolkit.
//!
//! Every capability of the library crates is reachable from here with machine-readable output
//! (JSON, CSV or `.npz`), so that anyone can check a result from outside. Each area of the tool
//! lives in its own module under `commands/`.

mod commands;

use clap::{Parser, Subcommand};

/// Biomimetic active touch: Bayesian perception over taps, on a simulator or real hardware.
#[derive(Parser)]
#[command(name = "activetouch", version, about, long_about = None)]
struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `activetouch_control=debug`.
    #[arg(long, global = true, default_value = "warn", env = "ACTIVETOUCH_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    // -- perception: train, likelihood, validate
    #[command(hide = true)]
    Placeholder,
    // -- simulation: simulate
    // -- control and experiments: follow, manipulate, reproduce
    // -- vision: vision
    // -- abb: abb
    // -- sensors: pins, icub
    // -- workflow: collect
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_logging(&cli.log);
    let result: anyhow::Result<()> = match cli.command {
        // -- perception
        Command::Placeholder => Ok(()),
        // -- simulation
        // -- control and experiments
        // -- vision
        // -- abb
        // -- sensors
        // -- workflow
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn init_logging(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}
