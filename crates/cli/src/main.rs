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
    /// Write a self-describing run directory (manifest with the resolved arguments, version,
    /// seed and status, plus the outputs). Handled before parsing; listed here for `--help`.
    #[arg(long, global = true, value_name = "DIR")]
    run_dir: Option<std::path::PathBuf>,
    /// With --run-dir: replace a run directory whose run did not succeed (a successful run is
    /// never replaced). Handled before parsing; listed here for `--help`.
    #[arg(long, global = true)]
    force: bool,
    /// train, likelihood, validate: take flags from a setup file's `[<command>]` table
    /// (command-line flags win). Handled before parsing; `follow`, `manipulate` and `collect`
    /// take their own `--setup`.
    #[arg(long, value_name = "FILE", hide = true)]
    setup: Option<std::path::PathBuf>,
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `activetouch_control=debug`.
    #[arg(long, global = true, default_value = "warn", env = "ACTIVETOUCH_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    // -- perception: train, likelihood, validate
    /// Train a histogram likelihood model from a dataset (.npz).
    Train(commands::perception::TrainArgs),
    /// Evaluate a model on a dataset: log-likelihoods of every tap (.npz).
    Likelihood(commands::perception::LikelihoodArgs),
    /// Offline Monte Carlo validation, passive or active (JSON).
    Validate(commands::perception::ValidateArgs),
    // -- simulation: simulate
    /// Simulated sensors: generate datasets, example taps, single physics taps.
    Simulate(commands::simulate::SimulateArgs),
    // -- control and experiments: follow, manipulate, reproduce
    /// Follow an object's edge with active touch (JSON run log: status, trajectory, errors).
    Follow(commands::control::FollowArgs),
    /// Roll the cylinder along the paper's trajectory with tactile feedback (JSON run log).
    Manipulate(commands::control::ManipulateArgs),
    /// Reproduce the papers' figures and write REPORT.md (claim · paper · ours · holds).
    Reproduce(commands::control::ReproduceArgs),
    // -- vision: vision
    /// Depth-camera vision: contour from a depth frame, simulated Kinect frames, normals.
    Vision(commands::vision::VisionArgs),
    // -- abb: abb
    /// ABB robot tools: `abb serve` runs a virtual ABB controller (RAPID server + EGM).
    Abb(commands::abb::AbbArgs),
    // -- sensors: pins, icub
    /// TacTip pins: `pins detect frame.png`, `pins track frames/ --reference ref.png`.
    Pins(commands::sensors::PinsArgs),
    /// iCub fingertip over CAN: `icub dump --candump file.log --out taps.npz`.
    Icub(commands::sensors::IcubArgs),
    // -- workflow: collect
    /// Collect a dataset over a setup's class grid (resumable; simulated or real rig).
    Collect(commands::workflow::CollectArgs),
}

fn main() -> std::process::ExitCode {
    let expanded = match commands::run_config::expand(std::env::args_os().collect()) {
        Ok(expanded) => expanded,
        Err(error) => {
            eprintln!("error: {}", commands::error_report(&error));
            return std::process::ExitCode::FAILURE;
        }
    };
    let cli = Cli::parse_from(&expanded.argv);
    if let Err(error) = init_logging(&cli.log) {
        eprintln!("error: --log (or ACTIVETOUCH_LOG) `{}`: {error}", cli.log);
        return std::process::ExitCode::FAILURE;
    }
    let run = match commands::run_config::begin(&expanded) {
        Ok(run) => run,
        Err(error) => {
            eprintln!("error: {}", commands::error_report(&error));
            return std::process::ExitCode::FAILURE;
        }
    };
    let result: anyhow::Result<()> = match cli.command {
        // -- perception
        Command::Train(args) => commands::perception::train(&args),
        Command::Likelihood(args) => commands::perception::likelihood(&args),
        Command::Validate(args) => commands::perception::validate(&args),
        // -- simulation
        Command::Simulate(args) => commands::simulate::run(&args),
        // -- control and experiments
        Command::Follow(args) => commands::control::follow(&args),
        Command::Manipulate(args) => commands::control::manipulate(&args),
        Command::Reproduce(args) => commands::control::reproduce(&args),
        // -- vision
        Command::Vision(args) => commands::vision::run(&args),
        // -- abb
        Command::Abb(args) => commands::abb::run(args),
        // -- sensors
        Command::Pins(args) => commands::sensors::pins(&args),
        Command::Icub(args) => commands::sensors::icub(&args),
        // -- workflow
        Command::Collect(args) => commands::workflow::collect_command(&args),
    };
    let result = match (
        commands::run_config::finish(&expanded, run, &result),
        result,
    ) {
        (Err(error), Ok(())) => Err(error),
        (_, result) => result,
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {}", commands::error_report(&error));
            std::process::ExitCode::from(commands::exit::exit_kind(&error).code())
        }
    }
}

/// A filter that does not parse is an error, not a silent fallback to the default.
fn init_logging(filter: &str) -> Result<(), tracing_subscriber::filter::ParseError> {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)?;
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    Ok(())
}
